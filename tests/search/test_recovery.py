"""Certified recovery gains (issue: performance recovery) against independent references.

Three independent answers are compared:

* the certified γ (bounded-real-lemma LMI, checked in numpy at every vertex);
* the exact H∞ norm at sampled plants from python-control's Hamiltonian bisection
  (``control.system_norm(..., p="inf", method="scipy")``) on T(s) = −C_e (sE − M)⁻¹ E Z_ss;
* the frequency response of the *implementable* loop (1)–(3), (5)–(9) minus the nominal
  loop (dobcert.references.recovery), which validates that realization of T.

A certified γ below any sampled value fails. The time-domain check uses the Figs. 2–3
signals: d = 1 + 0.5 sin t, so |ḋ| ≤ 0.5 and γ_d · 0.5 bounds the steady-state error.
"""

import itertools
import json
import math

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dobcert
from dobcert.certificates.verify import read_certificate, verify
from dobcert.cli import main
from dobcert.lmi.recovery import check_channel
from dobcert.lmi.solvers import SolveOutcome, SolverStatus
from dobcert.lmi.status import CellStatus
from dobcert.references.recovery import error_transfer, sampled_gains
from dobcert.systems.error import error_system
from dobcert.systems.simulation import simulate
from tests.strategies import box_samples, loops

PAPER_CELL = (0.1, 0.105)
#: The issue's tightness target: certified within 10 % above the sampled lower bound.
TIGHT = 1.10


def _hinf(es, k, theta, tau_q, tau_v) -> float:
    """Exact ‖T_k‖∞ at one point by python-control (Hamiltonian bisection, scipy method)."""
    d = es.descriptor
    e = d.e_diag(tau_q, tau_v)
    A = d.M(theta) / e[:, None]
    B = np.linalg.solve(d.M(theta), d.N(theta)[:, [es.channels[k].column]])  # −Z_ss(θ), θ-free or not
    sys = control.ss(A, B, es.C, 0)
    return float(control.system_norm(sys, p="inf", method="scipy", tol=1e-9, print_warning=False))


def _noise_hinf(es, name, theta, tau_q, tau_v) -> float:
    """Exact ‖T_n→z‖∞ of a noise channel at one point: E Ż = M Z + B_n(τ_q) n, z = C Z + D n."""
    d, ch = es.descriptor, es.noise_channel(name)
    e = d.e_diag(tau_q, tau_v)
    sys = control.ss(d.M(theta) / e[:, None], ch.B(tau_q) / e[:, None], ch.C, ch.D)
    return float(control.system_norm(sys, p="inf", method="scipy", tol=1e-9, print_warning=False))


def _exact_max(loop, cell, tau_vs=(1e-4, 0.005, 0.02), noise=False):
    """max over box vertices, cell ends and τ_v of the exact H∞ norm, per channel (the noise
    channels too with ``noise``)."""
    es = error_system(loop)
    points = [(np.array(th), tq, tv) for th in itertools.product(*zip(es.lo, es.hi)) for tq in cell for tv in tau_vs]
    out = {}
    for k, c in enumerate(es.channels):
        out[c.name] = max(_hinf(es, k, *pt) for pt in points)
    for c in es.noise if noise else ():
        out[c.name] = max(_noise_hinf(es, c.name, *pt) for pt in points)
    return out


@pytest.fixture(scope="module")
def paper_result():
    """The recovery pair alone: these tests are about d_dot and yr_dot (the noise channels have
    tests/lmi/test_recovery_noise.py), and the pair is half the solves."""
    return dobcert.recovery_gains(dobcert.examples.paper(), PAPER_CELL, n_random=2, n_tau_v=4,
                                  channels=("d_dot", "yr_dot"))


# ----------------------------------------------------------------------------- the error system


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(loop=loops(max_l=4, max_uncertain=2), frac=st.floats(0, 1), tq=st.floats(0.2, 2.0))
def test_no_dc_term_and_realizations_agree(loop, frac, tq):
    """G_k(0) = 0 (Q(0) = 1), and T from the implementable loop equals the descriptor realization."""
    es = error_system(loop)
    pt = box_samples(loop, 1, np.random.default_rng(int(frac * 1e6)))[-1]
    theta = loop.plant.theta(pt)
    tv = loop.tau_v_max
    A = dobcert.closed_loop(loop, tq, tv, pt)
    if np.max(np.linalg.eigvals(A).real) >= -1e-9:
        return  # unstable sample: T is not a stable transfer there (nothing to compare)
    w = np.array([0.0, 0.3, 3.0, 30.0])
    for k, c in enumerate(es.channels):
        assert abs(es.dc_gain(k, theta, tq, tv)) <= 1e-8 * (1 + np.abs(c.z_ss).max())
        direct = error_transfer(loop, c.name, tq, tv, pt)(w)
        other = es.transfer(k, theta, tq, tv, w)
        np.testing.assert_allclose(other, direct, rtol=1e-6, atol=1e-9)
        if c.theta_free:
            np.testing.assert_allclose(es.transfer_realization(k, theta, tq, tv, w[1:]), direct[1:], rtol=1e-6, atol=1e-9)


def test_d_dot_steady_state_is_theta_free_on_every_example():
    for name in ("paper", "zero_dynamics", "triple"):
        assert error_system(getattr(dobcert.examples, name)()).channel("d_dot").theta_free


# ----------------------------------------------------------------------------- certificate vs references


def test_paper_cell_certified_above_exact_norm_and_tight(paper_result):
    r = paper_result
    assert r.status is CellStatus.CERTIFIED, r.reasons
    exact = _exact_max(dobcert.examples.paper(), PAPER_CELL)
    for k in ("d_dot", "yr_dot"):
        s = r.sampled[k].value
        assert r.gains[k] >= s, (k, r.gains[k], s)
        assert r.gains[k] >= exact[k] * (1 - 1e-8), (k, r.gains[k], exact[k])
        # the sampled bound and python-control's exact norm agree (both are lower bounds on the sup)
        assert s == pytest.approx(exact[k], rel=2e-2)
    assert r.gains["d_dot"] <= TIGHT * r.sampled["d_dot"].value


def test_dc_value_of_t_d_is_a_lower_bound_reached(paper_result):
    """T_d(0) = G_d'(0) is finite and nonzero: e tracks ḋ at low frequency (not d)."""
    s = paper_result.sampled["d_dot"]
    T = error_transfer(dobcert.examples.paper(), "d_dot", s.tau_q, s.tau_v, s.plant)
    assert 0 < abs(T([0.0])[0]) <= paper_result.gains["d_dot"]


def test_simulated_tail_error_below_gamma_d_times_ddot_bound(paper_result):
    """Figs. 2–3 at τ_q = 0.1: max |e| over the tail ≤ γ_d · sup|ḋ| (d = 1 + 0.5 sin t)."""
    loop = dobcert.examples.paper()
    sim = simulate(loop, 0.1, reference="tanh", disturbance="1+0.5sin", t_final=40.0, dt=1e-3)
    bound = paper_result.gains["d_dot"] * 0.5
    assert sim.max_error_tail <= bound
    # and not vacuous: the bound is within a factor 2 of what is observed
    assert sim.max_error_tail >= 0.5 * bound


@pytest.mark.slow
@pytest.mark.parametrize("tq", [0.2, 0.3])
def test_simulated_tail_error_bound_at_larger_tau_q(tq):
    loop = dobcert.examples.paper()
    r = dobcert.recovery_gains(loop, (tq, tq * 1.05), n_random=0, n_tau_v=3)
    assert r.status is CellStatus.CERTIFIED, r.reasons
    sim = simulate(loop, tq, reference="tanh", disturbance="1+0.5sin", t_final=40.0, dt=1e-3)
    assert sim.max_error_tail <= r.gains["d_dot"] * 0.5


@pytest.mark.slow
def test_paper_second_cell_both_channels():
    loop = dobcert.examples.paper()
    r = dobcert.recovery_gains(loop, (0.2, 0.21), n_random=2, n_tau_v=4)
    assert r.status is CellStatus.CERTIFIED, r.reasons
    exact = _exact_max(loop, (0.2, 0.21))
    for k in ("d_dot", "yr_dot"):
        assert r.gains[k] >= max(r.sampled[k].value, exact[k] * (1 - 1e-8)), k
    assert r.gains["d_dot"] <= TIGHT * r.sampled["d_dot"].value


@pytest.mark.slow
@pytest.mark.parametrize("name", ["zero_dynamics", "triple"])
def test_other_examples_gamma_d_within_ten_percent(name):
    """γ_d only (the θ-dependent ẏ_r channel of these loops is a larger lifted SDP: minutes each)."""
    loop = getattr(dobcert.examples, name)()
    cert = dobcert.certify_recovery(loop, PAPER_CELL, channels=("d_dot",))
    assert cert.status is CellStatus.CERTIFIED
    sampled = sampled_gains(loop, PAPER_CELL, loop.tau_v_max, n_random=2, n_tau_v=4)["d_dot"].value
    exact = _exact_max(loop, PAPER_CELL)["d_dot"]
    g = cert.gains["d_dot"]
    assert g >= max(sampled, exact * (1 - 1e-8))
    assert g <= TIGHT * sampled


@pytest.mark.slow
@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(loop=loops(max_l=3, max_uncertain=1))
def test_hypothesis_loops_never_below_sampled(loop):
    s = dobcert.sampled_stability(loop, (0.01, 10.0), n_random=2)
    if not s.stable_intervals:
        return  # no stable τ_q: nothing can be certified (checked by the stability tests)
    lo, hi = max(s.stable_intervals, key=lambda ab: ab[1] / ab[0])
    t = math.sqrt(lo * hi) if hi / lo > 1.2 else lo
    r = dobcert.recovery_gains(loop, (t, t * 1.02), n_random=2, n_tau_v=3)
    # not certified is an allowed answer; a certified gain under a sampled one never is
    assert not any("below the sampled" in x for x in r.reasons), r.reasons
    if r.status is not CellStatus.CERTIFIED:
        return
    exact = _exact_max(loop, r.tau_q, (loop.tau_v_max * 1e-3, loop.tau_v_max), noise=True)
    assert set(r.gains) == set(exact)  # all four channels, the noise gains included
    for k in r.gains:
        assert r.gains[k] >= max(r.sampled[k].value, exact[k] * (1 - 1e-8)), k


@pytest.mark.slow
def test_a_physical_loop_is_certified_over_its_enclosure():
    """The DC motor in (J, b): the gains are certified over the rigorous enclosure (before,
    the error system took the (J, b) box for its (g, F2[1]) box), so they lie above the exact
    H-infinity norms at the enclosure's vertices (python-control, another realization) and
    above the sampled ones at points of the physical box; the certificate verifies against
    the loop, and the command line says which box the gains are over."""
    from dobcert.certificates.recovery_certificate import verify_recovery
    from dobcert.cli.recovery import _plant_line
    from dobcert.model.physical import coefficient_loop

    motor = dobcert.examples.dc_motor()
    r = dobcert.recovery_gains(motor, PAPER_CELL, n_random=2, n_tau_v=4, channels=("d_dot", "yr_dot"))
    assert r.status is CellStatus.CERTIFIED
    exact = _exact_max(coefficient_loop(motor), PAPER_CELL, (1e-4, 0.005, motor.tau_v_max))
    for k in ("d_dot", "yr_dot"):
        assert r.gains[k] >= max(r.sampled[k].value, exact[k] * (1 - 1e-8)), k
    assert all("J" in r.sampled[k].plant for k in r.sampled)   # sampled at physical points
    assert verify_recovery(r.certificate, motor).ok
    assert _plant_line(motor)[0].startswith("plant set       certified over g in [0.833333, 1.25], F2[1] in [-0.25,")
    assert _plant_line(dobcert.examples.paper()) == []


# ----------------------------------------------------------------------------- verification


def test_saved_certificate_reverifies_and_tampering_fails(paper_result, tmp_path):
    cert = paper_result.certificate
    path = cert.to_json(tmp_path / "rec.json")
    back = read_certificate(path)
    assert type(back).__name__ == "RecoveryCertificate"
    assert verify(back).ok
    assert main(["verify", str(path)]) == 0
    d = json.loads(path.read_text())
    # lower the claimed γ_d (and its stored γ²) by 5 %: the BRL must fail at some vertex
    ch = next(c for c in d["channels"] if c["channel"] == "d_dot")
    ch["solution"]["gamma2"] *= 0.9025
    ch["gamma"] *= 0.95
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    assert not verify(read_certificate(bad)).ok
    assert main(["verify", str(bad)]) == 1


def test_check_fails_below_the_sampled_gain(paper_result):
    """The numpy BRL check itself rejects γ just below the sampled lower bound (it can fail)."""
    from dataclasses import replace

    es = error_system(dobcert.examples.paper())
    sol = paper_result.certificate.channel("d_dot").solution
    low = replace(sol, gamma2=0.99 * paper_result.sampled["d_dot"].value ** 2)
    assert not check_channel(es, low, PAPER_CELL, 0.02).ok


class _Garbage:
    name = "garbage"

    def solve(self, problem):
        return SolveOutcome(status=SolverStatus.SOLVER_ERROR, message="injected")


def test_broken_solver_is_inconclusive_never_certified():
    cert = dobcert.certify_recovery(dobcert.examples.paper(), PAPER_CELL, solver=_Garbage())
    assert cert.status is CellStatus.INCONCLUSIVE
    assert all(math.isinf(g) for g in cert.gains.values())
    assert not dobcert.verify_recovery(cert).ok


# ----------------------------------------------------------------------------- CLI


def test_cli_json_keys(paper_result, capsys):
    assert main(["recovery", "--tau-q", *map(str, PAPER_CELL), "--json", "--samples", "0"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"status", "tau_q", "tau_v_max", "gains", "sampled", "norm"} <= set(d)
    assert d["norm"] == "hinf" and set(d["gains"]) == set(d["sampled"]) == {"d_dot", "yr_dot", "n_y", "n_u"}
    assert d["gains"]["d_dot"] == pytest.approx(paper_result.gains["d_dot"], rel=1e-3)


@pytest.mark.parametrize("argv,word", [(["--tau-q", "0.2", "0.1"], "--tau-q"),
                                       (["--tau-q", "0.1", "0.1", "--sweep"], "--sweep"),
                                       (["--tau-q", "0.1", "0.2", "--samples", "-1"], "--samples")])
def test_cli_bad_input_is_one_line_exit_2(argv, word, capsys):
    assert main(["recovery", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0]
