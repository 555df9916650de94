"""Time-domain simulation (dobcert.systems.simulation): the integrator against closed forms, a
stiff ODE solver and its own convergence order; the paper's Figs. 2–6 (Joo 2024,
Section 5); tail errors against the steady-state frequency response."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from dobcert.core.exceptions import ModelError
from dobcert.systems.realizations import closed_loop_system, descriptor
from dobcert.systems.signals import SignalError
from dobcert.systems.simulation import PAPER_EXPONENT, lsim, simulate, stable_tau_q_intervals, tail_error_sweep

FIG2 = dict(reference="tanh", disturbance="1+0.5sin")   # Joo 2024, Figs. 2–3 captions
FIG4 = dict(reference="tanh", disturbance="0.5sin")     # Joo 2024, Figs. 4–6 captions


def window_max(r, a, b, which="error"):
    e = getattr(r, which)
    return float(np.abs(e[(r.t >= a) & (r.t <= b)]).max())


def steady_amplitude(loop, tau_q, tau_v, amplitude, omega=1.0):
    """Independent prediction: amplitude of the steady-state response of y to
    d = amplitude·sin(ωt), |C (jωI − A)⁻¹ B_d|·amplitude."""
    A, B, C = closed_loop_system(loop, tau_q, tau_v)
    H = C @ np.linalg.solve(1j * omega * np.eye(A.shape[0]) - A, B[:, 1])
    return amplitude * abs(H[0])


# --------------------------------------------------------------------------- integrator


def test_foh_is_exact_for_ramps_and_zoh_for_constants():
    # ẋ = −x + u from rest: u = t gives x = t − 1 + e^{−t}; u = 1 gives 1 − e^{−t}.
    # Both holds are exact for these inputs; only expm's rounding remains (1e-12).
    t = np.linspace(0.0, 5.0, 51)
    ramp = lsim([[-1.0]], [[1.0]], [[1.0]], t[:, None], 0.1, hold="foh")
    np.testing.assert_allclose(ramp.y, t - 1 + np.exp(-t), atol=1e-12)
    const = lsim([[-1.0]], [[1.0]], [[1.0]], np.ones((51, 1)), 0.1, hold="zoh")
    np.testing.assert_allclose(const.y, 1 - np.exp(-t), atol=1e-12)
    assert not ramp.diverged and ramp.t_stop == pytest.approx(5.0)


@pytest.mark.parametrize("hold, order", [("foh", 2), ("zoh", 1)])
def test_converges_with_the_order_of_the_hold(paper_loop, hold, order):
    """Halving the step divides the error by 2^order (FOH: O(h²), ZOH: O(h) for smooth
    inputs), measured against a run with a 16× finer step."""
    ref = simulate(paper_loop, 0.1, t_final=8.0, dt=1.25e-3, hold="foh", **FIG2)
    errs = []
    for dt in (4e-2, 2e-2, 1e-2):
        r = simulate(paper_loop, 0.1, t_final=8.0, dt=dt, hold=hold, **FIG2)
        k = int(round(dt / 1.25e-3))
        errs.append(max(np.abs(r.y - ref.y[::k]).max(), np.abs(r.y_without_dob - ref.y_without_dob[::k]).max(),
                        np.abs(r.y_nominal - ref.y_nominal[::k]).max()))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    # The reference's own error is ≤ (1.25e-3/1e-2)^order of the finest one, so the
    # ratios sit within ~15 % of 2^order (measured: 4.00 and 2.00).
    assert np.all(np.abs(ratios / 2 ** order - 1) < 0.15), ratios
    # Absolute size at dt = 0.01 (measured 1.0e-5 FOH, 7.2e-3 ZOH): why FOH is the default.
    assert errs[-1] < (1e-4 if hold == "foh" else 1e-2)


def test_matches_a_stiff_ode_solver(paper_loop):
    """Against scipy's Radau (implicit, stiff) at tight tolerances: an independent method.
    FOH at dt = 1e-3 errs by ~4e-8 (the O(h²) constant measured above); Radau by ~1e-9."""
    tq, tv = 0.06, 0.005   # stiff: eigenvalues down to ~ −1/τ_v ≈ −400
    r = simulate(paper_loop, tq, tv, t_final=6.0, dt=1e-3, **FIG2)
    A, B, C = closed_loop_system(paper_loop, tq, tv)
    f = lambda t, x: A @ x + B @ np.array([np.tanh(t), 1 + 0.5 * np.sin(t)])
    sol = solve_ivp(f, (0.0, 6.0), np.zeros(A.shape[0]), method="Radau", jac=lambda t, x: A,
                    rtol=1e-10, atol=1e-12, t_eval=r.t[::50])
    assert sol.success
    assert np.abs(C @ sol.y - r.y[::50]).max() < 1e-6


@pytest.mark.parametrize("factory", ["zero_dynamics", "triple"])
def test_other_dimensions_match_radau(factory):
    """Loops with controller states and zero dynamics (h = 1, n − ν = 1) or ν = 3: the
    same Radau comparison with smooth inputs (a jump in an input would cost FOH an O(dt)
    time shift: sampled inputs are interpolated linearly across it). Tolerance as in the
    paper-example case: FOH's O(h²) error at dt = 1e-3 is ~1e-7."""
    import dobcert

    loop = getattr(dobcert.examples, factory)()
    tq, tv = 0.05, loop.tau_v_max
    r = simulate(loop, tq, tv, reference="1 - exp(-t)", disturbance="0.3 + 0.5*sin(2*t)", t_final=6.0, dt=1e-3)
    assert r.stable
    A, B, C = closed_loop_system(loop, tq, tv)
    f = lambda t, x: A @ x + B @ np.array([1 - np.exp(-t), 0.3 + 0.5 * np.sin(2 * t)])
    sol = solve_ivp(f, (0.0, 6.0), np.zeros(A.shape[0]), method="Radau", jac=lambda t, x: A,
                    rtol=1e-10, atol=1e-12, t_eval=r.t[::50])
    assert sol.success
    assert np.abs(C @ sol.y - r.y[::50]).max() < 1e-6


def test_divergence_stops_the_run_and_never_leaks_nan_or_inf(paper_loop):
    r = simulate(paper_loop, 0.01, 0.04, t_final=5.0, dt=1e-3, **FIG4)   # Fig. 6 as printed
    assert r.diverged and not r.stable
    assert 0 < r.t_stop < 5.0
    assert np.all(np.isnan(r.y[r.t > r.t_stop + 1e-9]))
    assert np.all(np.isfinite(r.y[r.t <= r.t_stop]))
    assert r.max_error_tail == math.inf and r.rms_error == math.inf
    json.dumps(r.to_dict(), allow_nan=False)  # raises on NaN/inf


def test_result_is_immutable(paper_loop):
    r = simulate(paper_loop, 0.1, t_final=2.0, dt=1e-2)
    with pytest.raises(ValueError):
        r.y[0] = 1.0
    with pytest.raises(AttributeError):
        r.tau_q = 0.2


@pytest.mark.parametrize("kwargs, exc, field", [
    (dict(tau_q=-0.1), ModelError, "tau_q"),
    (dict(tau_q=0.1, tau_v=0.0), ModelError, "tau_v"),
    (dict(tau_q=0.1, hold="rk4"), ModelError, "hold"),
    (dict(tau_q=0.1, dt=-1e-3), ModelError, "dt"),
    (dict(tau_q=0.1, dt=1.0, t_final=2.0), ModelError, "dt"),
    (dict(tau_q=0.1, t_final=math.inf), ModelError, "t_final"),
    (dict(tau_q=0.1, plant={"h": 1.0}), ModelError, "plant"),
    (dict(tau_q=0.1, disturbance="sin(x)"), SignalError, "disturbance"),
    (dict(tau_q=0.1, reference="log(t)"), SignalError, "reference"),
])
def test_bad_input_names_the_field(paper_loop, kwargs, exc, field):
    with pytest.raises(exc) as info:
        simulate(paper_loop, **kwargs)
    assert info.value.field == field


# --------------------------------------------------------------------------- independent checks


def test_exact_model_without_disturbance_recovers_the_nominal_loop(paper_loop):
    """With g = g_n, F2 = F̄2 and d = 0, Q_p cancels P_n⁻¹Q_q exactly, u_v = u_r, and only
    the actuator lag separates the loop from the nominal one: the error is O(τ_v)
    (measured 2.09e-3, 2.02e-4, 2.01e-5; ratio 10 per decade within 10 %)."""
    nominal_plant = {"g": 1.0, "F2": [0.0, -3.0]}
    errs = [window_max(simulate(paper_loop, 0.1, tv, reference="tanh", disturbance="zero",
                                plant=nominal_plant, t_final=10.0, dt=1e-3), 0, 10) for tv in (1e-2, 1e-3, 1e-4)]
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(np.abs(ratios / 10 - 1) < 0.1), ratios


# --------------------------------------------------------------------------- the paper's figures


def test_figs_2_3_stable_error_shrinks_with_tau_q(paper_loop):
    """Joo 2024, Figs. 2–3: τ_v = 0.02, y_r = tanh t, d = 1 + 0.5 sin t, τ_q = 0.1, 0.2, 0.3.
    All stable; the tail error shrinks as τ_q does; without DOB it stays far larger."""
    runs = [simulate(paper_loop, tq, 0.02, **FIG2) for tq in (0.1, 0.2, 0.3)]
    assert all(r.stable and not r.diverged for r in runs)
    tails = [r.max_error_tail for r in runs]
    assert tails[0] < tails[1] < tails[2]            # measured 0.0250, 0.0456, 0.0630
    assert [r.rms_error for r in runs] == sorted(r.rms_error for r in runs)
    wo = runs[0].max_error_tail_without_dob          # measured 0.486: 7.7× the worst DOB run
    assert runs[0].stable_without_dob and wo > 5 * tails[2]
    last_period = runs[0].t >= runs[0].t[-1] - 2 * np.pi
    # Without DOB the constant part of d leaves the DC offset g·d/(g·H) = 1/3 of the
    # static loop u = 3(y_r − y) (the sinusoid averages out over a full period; the
    # transient is below 1e-4 by then), so 1e-3.
    assert np.mean(runs[0].error_without_dob[last_period]) == pytest.approx(1 / 3, abs=1e-3)
    # With DOB the constant disturbance is rejected completely (Q(0) = 1): the error
    # oscillates about 0 (mean measured ~5e-6 against amplitudes 0.025–0.063).
    for r in runs:
        assert abs(np.mean(r.error[last_period])) < 1e-4


def test_tail_error_is_the_steady_state_sinusoid(paper_loop):
    """The tail error equals the frequency-response amplitude 0.5·|H_d(j1)| (reference
    constant in the tail: tanh 16 = 1 − 2e-14, and the DOB loop's DC gain from y_r is
    1 like the nominal one). Tolerance 1e-5: the transient left at t = 16 is below
    e^{−0.8·16} ≈ 3e-6, the FOH error ~4e-8, the grid-sampled maximum within 1e-7."""
    for tq in (0.1, 0.2, 0.3):
        r = simulate(paper_loop, tq, 0.02, **FIG2)
        assert r.max_error_tail == pytest.approx(steady_amplitude(paper_loop, tq, 0.02, 0.5), abs=1e-5)


def test_figs_4_5_the_eigenvalue_unstable_run_diverges(paper_loop):
    """Joo 2024, Figs. 4–5: d = 0.5 sin t, τ_q = 0.05, 0.06, 0.12 at τ_v = 0.02. The
    eigenvalues call 0.05 unstable (abscissa +0.30) and 0.06, 0.12 stable; in simulation
    0.05 grows and the others do not."""
    runs = {tq: simulate(paper_loop, tq, 0.02, **FIG4) for tq in (0.05, 0.06, 0.12)}
    assert [r.stable for r in runs.values()] == [False, True, True]
    u = runs[0.05]
    grow = [window_max(u, a, a + 4) for a in (8, 12, 16)]
    # Growth e^{0.30·4} ≈ 3.4 per 4-s window once the unstable mode dominates
    # (measured 0.025 → 0.071 → 0.216).
    assert grow[0] < grow[1] < grow[2] and grow[2] > 4 * grow[0]
    for tq in (0.06, 0.12):
        r = runs[tq]
        assert not r.diverged
        assert window_max(r, 16, 20) < 1.2 * window_max(r, 8, 12)   # no growth
        assert r.max_error_tail < 0.05                             # measured 0.0156, 0.0294
    # Over a longer horizon the unstable run leaves the state bound and is stopped.
    long = simulate(paper_loop, 0.05, 0.02, t_final=60.0, dt=1e-2, **FIG4)
    assert long.diverged and long.t_stop < 60.0
    assert not simulate(paper_loop, 0.06, 0.02, t_final=60.0, dt=1e-2, **FIG4).diverged


def test_fig_6_as_printed_every_run_is_unstable(paper_loop):
    """Joo 2024, Fig. 6 as printed: τ_q = 0.01, τ_v = 0.04, 0.035, 0.03, d = 0.5 sin t.
    The caption says larger τ_v destabilises; the package finds all three unstable by
    eigenvalues (abscissae 11.4, 11.9, 12.3: the *smaller* τ_v grows faster) and all
    three diverge in simulation within 2 s."""
    runs = [simulate(paper_loop, 0.01, tv, t_final=5.0, dt=1e-3, **FIG4) for tv in (0.04, 0.035, 0.03)]
    assert not any(r.stable for r in runs)
    assert all(r.diverged and r.t_stop < 2.0 for r in runs)
    abscissae = [r.spectral_abscissa for r in runs]
    assert abscissae[0] < abscissae[1] < abscissae[2]


def test_fig_6_caption_holds_for_tau_q_between_the_stability_floors(paper_loop):
    """The stable range at each τ_v is τ_q > τ*(τ_v) (τ* ≈ 0.147, 0.114, 0.090 for
    τ_v = 0.04, 0.035, 0.03), so the caption's ordering holds for τ_q in (0.090, 0.147),
    e.g. τ_q = 0.1: τ_v = 0.04, 0.035 unstable, 0.03 stable — by eigenvalues and in
    simulation."""
    floors = []
    d = descriptor(paper_loop)
    theta = paper_loop.plant.theta(paper_loop.actual)
    for tv in (0.04, 0.035, 0.03):
        (lo, hi), = stable_tau_q_intervals(paper_loop, tv)
        assert hi == 10.0                    # stable up to the end of the scan
        # Independent check, in the other realization (the descriptor form (27), E⁻¹M(θ),
        # not the implementable (6)–(9) the scan used): its own root of the abscissa, by
        # brentq to 1e-12. The scan brackets its end to 1e-6 relative (checked above it
        # in the same form); the two realizations' eigenvalues agree to ~1e-9 here.
        sa = lambda tq, tv=tv: np.linalg.eigvals(d.state_matrix(theta, tq, tv)).real.max()
        root = brentq(sa, 0.5 * lo, 2 * lo, xtol=1e-14, rtol=1e-12)
        assert lo == pytest.approx(root, rel=2e-6)
        floors.append(lo)
    assert floors[0] > floors[1] > floors[2]
    np.testing.assert_allclose(floors, [0.1471, 0.1138, 0.0897], atol=5e-5)  # the 4 digits of docs/simulation.md
    runs = [simulate(paper_loop, 0.1, tv, **FIG4) for tv in (0.04, 0.035, 0.03)]
    assert [r.stable for r in runs] == [False, False, True]
    assert runs[2].max_error_tail < 0.05                 # measured 0.025: tracks the nominal loop
    assert min(runs[0].max_error_tail, runs[1].max_error_tail) > 5 * runs[2].max_error_tail


def test_fig_4_stability_floor_at_tau_v_002(paper_loop):
    # The floor between Fig. 4's τ_q = 0.05 (unstable) and 0.06 (stable).
    (lo, _), = stable_tau_q_intervals(paper_loop, 0.02)
    assert 0.05 < lo < 0.06


# --------------------------------------------------------------------------- √τ_q sweep


def test_sweep_slope_matches_the_frequency_response(paper_loop):
    """The sweep's slope against the slope of the independently computed steady-state
    amplitudes at the same τ_q (tail errors agree to 1e-5 absolute on values ≥ 0.02,
    so the log-log slopes agree to ~1e-3). The paper's exponent 1/2 is an upper
    bound's, reported beside it, not asserted."""
    sw = tail_error_sweep(paper_loop, 0.02, n=5, t_final=20.0, dt=2e-3, **FIG2)
    a, b = sw.stable_interval
    assert a < sw.tau_q[0] < sw.tau_q[-1] < b and np.all(sw.spectral_abscissa < 0)
    predicted = [steady_amplitude(paper_loop, tq, 0.02, 0.5) for tq in sw.tau_q]
    np.testing.assert_allclose(sw.max_error_tail, predicted, atol=2e-5)
    slope_fr = np.polyfit(np.log(sw.tau_q), np.log(predicted), 1)[0]
    assert sw.slope == pytest.approx(slope_fr, abs=2e-3)
    assert sw.paper_exponent == PAPER_EXPONENT == 0.5


def test_sweep_refuses_a_range_outside_the_stable_interval(paper_loop):
    with pytest.raises(ModelError, match="inside the stable interval"):
        tail_error_sweep(paper_loop, 0.02, tau_q_range=(0.04, 0.2), n=3, t_final=5.0, dt=1e-2)
    with pytest.raises(ModelError, match="at least 3"):
        tail_error_sweep(paper_loop, 0.02, n=2)


@pytest.mark.parametrize("hold", ["foh", "zoh"])
def test_lsim_agrees_with_scipy_signal_lsim(hold):
    """Our discretised recursion (built on scipy.signal.cont2discrete, with a divergence
    stop) against scipy.signal.lsim, an independent implementation, on the paper's
    closed loop driven by y_r = tanh t, d = 1 + 0.5 sin t. scipy.signal.lsim uses linear
    interpolation (FOH) by default and ``interp=False`` for ZOH; both are exact for the
    hold, so they agree to rounding: 1e-9 relative to the output's peak (measured 5.7e-14)."""
    import scipy.signal

    import dobcert

    A, B, C = closed_loop_system(dobcert.examples.paper(), 0.1, 0.02)[:3]
    t = np.arange(0.0, 5.0 + 1e-12, 1e-2)
    u = np.column_stack([np.tanh(t), 1 + 0.5 * np.sin(t)])
    ours = lsim(A, B, C, u, 1e-2, hold=hold)
    _, y_ref, _ = scipy.signal.lsim((A, B, C, np.zeros((C.shape[0], B.shape[1]))), u, t, interp=(hold == "foh"))
    y_ref = np.asarray(y_ref).reshape(-1)
    assert not ours.diverged
    assert np.max(np.abs(ours.y - y_ref)) <= 1e-9 * np.max(np.abs(y_ref))


@pytest.mark.parametrize("stable, diverged, outcome", [
    (True, False, "bounded"), (False, False, "growing"), (False, True, "diverged"), (True, True, "diverged")])
def test_run_outcome_is_never_bounded_for_an_unstable_or_diverged_run(stable, diverged, outcome):
    from dobcert.systems.simulation import RunOutcome

    assert RunOutcome.of(stable, diverged).value == outcome


def test_outcome_of_real_runs(paper_loop):
    """Fig. 4 (tau_v = 0.02): 0.05 unstable, grows over 20 s and leaves the bound by 60 s; 0.06 bounded."""
    grow = simulate(paper_loop, 0.05, 0.02, disturbance="0.5sin", t_final=20.0, dt=1e-2)
    assert not grow.stable and grow.outcome.value == "growing" and grow.to_dict()["outcome"] == "growing"
    assert simulate(paper_loop, 0.05, 0.02, disturbance="0.5sin", t_final=60.0, dt=1e-2).outcome.value == "diverged"
    assert simulate(paper_loop, 0.06, 0.02, disturbance="0.5sin", t_final=20.0, dt=1e-2).outcome.value == "bounded"


def test_control_effort_balances_a_constant_disturbance(paper_loop):
    """The paper's plant integrates g (u + d) (ẍ = f ẋ + g(u + d)), so at rest u = −d, with
    the DOB and without it (Joo 2024, Section 5). Step reference and d = 1: after 40 s both
    loops have settled (slowest pole −0.75 1/s, e^{−30} ≈ 1e−13)."""
    r = simulate(paper_loop, 0.1, reference="1", disturbance="1", t_final=40.0, dt=1e-2)
    assert abs(r.u[-1] + 1.0) < 1e-6 and abs(r.u_without_dob[-1] + 1.0) < 1e-6
    assert r.u_peak == float(np.max(np.abs(r.u))) >= 1.0
    assert r.u[0] == 0.0   # from rest, and the actuator (3) has no feedthrough


def test_control_effort_against_radau(paper_loop):
    """u = C_v v (3) read off the Radau state of closed_loop_system (v is the last block)."""
    tq, tv = 0.1, 0.02
    r = simulate(paper_loop, tq, tv, t_final=4.0, dt=1e-3, **FIG2)
    A, B, _ = closed_loop_system(paper_loop, tq, tv)
    f = lambda t, x: A @ x + B @ np.array([np.tanh(t), 1 + 0.5 * np.sin(t)])
    sol = solve_ivp(f, (0.0, 4.0), np.zeros(A.shape[0]), method="Radau", jac=lambda t, x: A,
                    rtol=1e-10, atol=1e-12, t_eval=r.t[::50])
    m = paper_loop.unmodeled.m
    assert np.abs(paper_loop.unmodeled.C @ sol.y[-m:] - r.u[::50]).max() < 1e-6   # as the y check above


def test_control_effort_is_inf_when_diverged(paper_loop):
    r = simulate(paper_loop, 0.05, disturbance="0.5sin", t_final=60.0, dt=1e-2)   # Fig. 4: diverges
    assert r.diverged and r.u_peak == math.inf and r.to_dict()["u_peak"] == "inf"
