"""python-control in and out: interval transfer functions, their exact normal form, the export.

The checks are independent of the code they test: the normal form is compared with a
polynomial division done by hand and with the plant's transfer function evaluated
directly; the exported closed loop with the DOB loop's transfer-function algebra
(u_v = (u_r − Q P_n⁻¹ y)/(1 − Q), (6)–(9)) evaluated from the python-control inputs; its
poles with dobcert.closed_loop and the nominal loop; its time response with
dobcert.simulate.
"""

import math

import numpy as np
import pytest

control = pytest.importorskip("control")

import dobcert  # noqa: E402
from dobcert.core.exceptions import ModelError  # noqa: E402
from dobcert.model.config import loads  # noqa: E402
from dobcert.model.normal_form import shift_matrices  # noqa: E402
from dobcert.model.transfer import UncertainTF, normal_form  # noqa: E402
from dobcert.systems.control import from_control, simulation_to_control, to_control  # noqa: E402

s = control.tf("s")
PAPER_TF = UncertainTF(num=[[1, 4]], den=[1, [2, 3], 0])


def paper_from_control(**kw):
    return from_control(PAPER_TF, 1 / (s**2 + 3 * s), 3, 1 / (s + 1) ** 2, 1 / (s + 1) ** 2, tau_max=0.02, **kw)


def plant_tf_at(pt, S, s0):
    """C (sI − A)⁻¹ B of the normal form (1)–(2) at one complex s (independent of dobcert.model.transfer)."""
    nu, nz = pt.F2.size, pt.F1.size
    Ax, Bx, Cx = shift_matrices(nu)
    A = np.zeros((nu + nz, nu + nz))
    A[:nu, :nu] = Ax + Bx @ pt.F2[None, :]
    A[:nu, nu:] = Bx @ pt.F1[None, :]
    A[nu:, :nu] = pt.G[:, None] @ Cx
    A[nu:, nu:] = S
    B = np.concatenate([pt.g * Bx[:, 0], np.zeros(nz)])
    C = np.concatenate([Cx[0], np.zeros(nz)])
    return C @ np.linalg.solve(s0 * np.eye(nu + nz) - A, B)


# --------------------------------------------------------------------------- the normal form


def test_zeros_normal_form_matches_the_hand_division():
    """g (s + 2) / (s³ + d2 s² + 5 s + d0): dividing by hand, d = (s² + q1 s + q0)(s + 2) + r0 with
    q1 = d2 − 2, q0 = 5 − 2 q1, r0 = d0 − 2 q0, so F2 = [−q0, −q1], F1 = [−r0], G = [1], S = [−2]."""
    box = UncertainTF(num=[[1, 2], [2, 4]], den=[1, [3, 4], 5, [1, 2]]).to_box()
    assert [p.name for p in box.parameters] == ["num[0]", "den[1]", "den[3]"]
    assert box.nu == 2 and box.S.tolist() == [[-2.0]]
    for g, d2, d0 in [(1, 3, 1), (2, 4, 2), (1.3, 3.7, 1.9), (1.5, 3.5, 1.5)]:
        q1 = d2 - 2
        q0 = 5 - 2 * q1
        r0 = d0 - 2 * q0
        pt = box.point_at([g, d2, d0])
        # exact arithmetic on small integers and halves: equal to rounding
        np.testing.assert_allclose(pt.F2, [-q0, -q1], atol=1e-14)
        np.testing.assert_allclose(pt.F1, [-r0], atol=1e-14)
        np.testing.assert_allclose(pt.G, [1.0], atol=0)
        assert pt.g == g
        np.testing.assert_allclose(box.theta(pt), [g, d2, d0], rtol=1e-13)


@pytest.mark.parametrize("num,den", [
    ([[1, 4]], [1, [2, 3], 0]),                                   # the paper's plant
    ([[0.5, 2], [1.5, 6], [1, 4]], [1, [6, 7], 11, [6, 8], 1]),    # two zeros (s+1)(s+2), nu = 2
    ([[1, 3], [3, 9]], [2, [4, 6], [2, 5]]),                        # non-monic denominator, nu = 1
])
def test_affine_normal_form_reproduces_the_transfer_function(num, den):
    """At random θ of the box, the normal form's C (sI − A)⁻¹ B equals num(s)/den(s) at test frequencies."""
    tf = UncertainTF(num=num, den=den)
    box = tf.to_box()
    rng = np.random.default_rng(1)
    for _ in range(5):
        theta = box.lo + rng.uniform(size=box.lo.size) * (box.hi - box.lo)
        nvals = [float(a) if a == b else None for a, b in tf.num]
        dvals = [float(a) if a == b else None for a, b in tf.den]
        it = iter(theta)
        lead = next(it) if nvals[0] is None else nvals[0]
        numc = [lead] + [tf.num[i, 0] / tf.num[0, 0] * lead for i in range(1, len(nvals))]
        denc = [next(it) if v is None else v for v in dvals]
        pt = box.point_at(theta)
        for s0 in (0.3j, 1 + 2j, -0.4 + 5j, 20j):
            want = np.polyval(numc, s0) / np.polyval(denc, s0)
            got = plant_tf_at(pt, box.S, s0)
            # O(10) condition numbers at these frequencies: agreement to ~1e-13 relative
            assert abs(got - want) <= 1e-11 * abs(want)


def test_the_hull_and_contains_are_those_of_the_family():
    box = UncertainTF(num=[[1, 2], [2, 4]], den=[1, [3, 4], 5, [1, 2]]).to_box()
    verts = box.vertices()
    assert len(verts) == 8
    stack = np.array([np.concatenate([[v.g], v.F1, v.F2, v.G]) for v in verts])
    hull = np.vstack([box.g, box.F1, box.F2, box.G])
    # an affine image of a box attains its hull at vertices
    np.testing.assert_allclose(hull[:, 0], stack.min(axis=0), atol=1e-14)
    np.testing.assert_allclose(hull[:, 1], stack.max(axis=0), atol=1e-14)
    assert all(box.contains(v) is None for v in verts)
    assert box.contains(box.point_at([1.5, 4.5, 1.5])) == "den[1]"
    c = box.center()
    off = dobcert.PlantPoint(g=c.g, F1=c.F1, F2=c.F2, G=c.G + 0.1)   # G = e_1 on the whole family
    assert box.contains(off) == "family"
    with pytest.raises(ModelError, match="not in the affine family"):
        box.theta(off)


def test_descriptor_of_the_affine_box_is_exact_at_random_points():
    """E⁻¹ M(θ) with M(θ) = M_0 + Σ θ_j M_j of the affine box has the spectrum of the plant at θ's loop."""
    nominal = 2 * (s + 3) / (s**3 + 4 * s**2 + 5 * s + 1)
    loop = from_control(UncertainTF(num=[[1, 2], [2, 4]], den=[1, [3, 4], 5, [1, 2]]), nominal,
                        control.tf([1, 1], [1, 0]), 1 / (s + 1) ** 2, 1 / (s + 1), tau_max=0.01)
    d = dobcert.descriptor(loop)
    rng = np.random.default_rng(2)
    for _ in range(4):
        theta = loop.plant.lo + rng.uniform(size=3) * (loop.plant.hi - loop.plant.lo)
        pt = loop.plant.point_at(theta)
        # eigenvalues of E⁻¹ M(θ) against the implementable realization (6)-(9) at that plant
        ev1 = np.sort_complex(np.linalg.eigvals(d.state_matrix(theta, 0.1, 0.01)))
        ev2 = np.sort_complex(np.linalg.eigvals(dobcert.closed_loop(loop, 0.1, 0.01, pt)))
        # same spectrum, different realization; Q = 1/(tau_q s + 1)^2 puts a double eigenvalue near
        # -1/tau_q whose computed pair is perturbed by ~sqrt(eps ||A||) ~ 1e-6
        np.testing.assert_allclose(ev1, ev2, rtol=1e-9, atol=1e-5)


# --------------------------------------------------------------------------- the paper example


def test_paper_through_from_control_is_the_paper_loop():
    """M(θ) coincides at every vertex (θ = (g, f) maps to the paper's (g, F2[1] = −f))."""
    loop, ref = paper_from_control(), dobcert.examples.paper()
    d1, d0 = dobcert.descriptor(loop), dobcert.descriptor(ref)
    for g in (1.0, 4.0):
        for f in (2.0, 3.0):
            assert np.array_equal(d1.M(np.array([g, f])), d0.M(np.array([g, -f])))
    np.testing.assert_array_equal(loop.plant.F2, ref.plant.F2)
    np.testing.assert_array_equal(loop.plant.g, ref.plant.g)
    assert loop.unmodeled.A.tolist() == ref.unmodeled.A.tolist()
    assert loop.qfilter.a.tolist() == ref.qfilter.a.tolist() and loop.qfilter.c.tolist() == ref.qfilter.c.tolist()


@pytest.mark.slow
def test_paper_through_from_control_gives_the_same_bisect_intervals():
    """The issue's requirement: the same intervals as examples.paper() to 1e-9 relative."""
    a = dobcert.bisect(paper_from_control())
    b = dobcert.bisect(dobcert.examples.paper())
    assert len(a.intervals) == len(b.intervals) == 1
    for (lo1, hi1), (lo2, hi2) in zip(a.intervals, b.intervals):
        assert math.isclose(lo1, lo2, rel_tol=1e-9) and math.isclose(hi1, hi2, rel_tol=1e-9)


def test_to_toml_round_trip():
    loop = paper_from_control(name="from control")
    back = loads(loop.to_toml(), "x.toml")
    assert back.fingerprint() == loop.fingerprint()
    assert [p.name for p in back.plant.parameters] == ["num[0]", "den[1]"]
    assert "num = [[1.0, 4.0]]" in loop.to_toml()
    # an old normal-form config still round-trips
    ref = dobcert.examples.paper()
    assert loads(ref.to_toml()).fingerprint() == ref.fingerprint()


def test_tf_plant_config_errors():
    text = dobcert.examples.paper().to_toml().replace("nu = 2", "num = [[1.0, 4.0]]\nden = [1.0, [2.0, 3.0], 0.0]")
    with pytest.raises(dobcert.ConfigError, match="plant.F1: a transfer-function plant"):
        loads(text, "mixed.toml")
    with pytest.raises(dobcert.ConfigError, match="plant.den: required"):
        loads(paper_from_control().to_toml().replace("den = [1.0, [2.0, 3.0], 0.0]", ""), "x.toml")


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize("kw,field,match", [
    (dict(num=[1, -1], den=[1, 2, 3]), "plant.num", "non-minimum-phase zero at s = 1"),
    (dict(num=[1, 0], den=[1, 2, 3]), "plant.num", "non-minimum-phase zero at s = 0"),
    (dict(num=[[1, 2], [-2, -1], [5, 10]], den=[1, 2, 3, 4]), "plant.num", r"zero at s = 0.5[+-]2.17945j"),
    (dict(num=[[-1, 4]], den=[1, 2, 0]), "plant.num[0]", "relative degree varies"),
    (dict(num=[1], den=[[-1, 1], 2, 0]), "plant.den[0]", "contains 0"),
    (dict(num=[1], den=[[1, 2], 2, 0]), "plant.den[0]", "must be a number"),
    (dict(num=[1, 2, 3], den=[1, 2, 3]), "plant.num", "strictly proper"),
    (dict(num=[[1, 2], 3], den=[1, 2, 3]), "plant.num[1]", "zeros must be fixed"),
    (dict(num=[[1, 2], [3, 5]], den=[1, 2, 3]), "plant.num[1]", "zeros must be fixed"),
    (dict(num=[[-2, -1]], den=[1, 2, 0]), "plant.num[0]", "must be positive"),
])
def test_uncertain_tf_errors_name_the_field(kw, field, match):
    with pytest.raises(ModelError, match=match) as err:
        UncertainTF(**kw)
    assert err.value.field == field


def test_from_control_errors_name_the_argument():
    ok = dict(nominal=1 / (s**2 + 3 * s), controller=3, qfilter=1 / (s + 1) ** 2, unmodeled=1 / (s + 1) ** 2)
    cases = [
        (dict(qfilter=2 / (s + 1) ** 2), "qfilter", "Q\\(0\\) must be 1"),
        (dict(qfilter=1 / (s + 1)), "qfilter", "l - k = 1 - 0 = 1 is below nu = 2"),
        (dict(unmodeled=2 / (s + 1) ** 2), "unmodeled", "DC gain must be 1"),
        (dict(unmodeled=(s + 2) / (s + 2)), "unmodeled", "strictly proper"),
        (dict(nominal=control.tf([[[1]], [[1]]], [[[1, 0]], [[1, 1]]])), "nominal", "SISO"),
        (dict(nominal=control.tf([1], [1, 3, 0], dt=0.1)), "nominal", "continuous-time"),
        (dict(nominal=(s + 1) / (s**2 + 3 * s)), "nominal.F2", "nu = 2"),
        (dict(nominal=(s - 1) / (s**3 + 3 * s)), "nominal.num", "non-minimum-phase"),
        (dict(controller=(s**2 + 1) / (s + 1)), "controller", "must be proper"),
    ]
    for change, field, match in cases:
        with pytest.raises(ModelError, match=match) as err:
            from_control(PAPER_TF, tau_max=0.02, **{**ok, **change})
        assert err.value.field == field, (change, err.value)
    with pytest.raises(ModelError, match="plant.num"):
        from_control((s**2 + 1) / (s**2 + 2 * s), tau_max=0.02, **ok)


def test_normal_form_of_a_fixed_plant_and_a_fixed_box():
    nf = normal_form([2.0, 2.0], [1.0, 3.0, 2.0, 0.0])
    loop = from_control(2 * (s + 1) / (s**3 + 3 * s**2 + 2 * s), 2 * (s + 1) / (s**3 + 3 * s**2 + 2 * s),
                        control.tf([1, 1], [1, 0]), 1 / (s + 1) ** 2, 1 / (s + 1), tau_max=0.01)
    assert loop.plant.parameters == () and len(loop.plant.vertices()) == 1
    np.testing.assert_array_equal(loop.nominal.F2, nf["F2"])
    assert loop.plant.center().g == nf["g"] == 2.0


# --------------------------------------------------------------------------- export


def _dob_closed_loop_response(loop_tfs, tau_q, tau_v, s0):
    """(y, e) per (y_r, d) of the DOB loop from its transfer functions (independent of dobcert's realizations).

    u_r = C (y_r − y); the DOB (6)–(9) gives u_v = (u_r − Q P_n⁻¹ y) / (1 − Q); u = P_v u_v;
    y = P (u + d). So y (1 + K C + K Q / P_n) = K C y_r + P d with K = P P_v / (1 − Q), and
    the nominal loop y_n = P_n C / (1 + P_n C) y_r.
    """
    P, Pn, C, Qs, Pvs = (complex(loop_tfs[0](s0)), complex(loop_tfs[1](s0)), complex(loop_tfs[2](s0)),
                         complex(loop_tfs[3](tau_q * s0)), complex(loop_tfs[4](tau_v * s0)))
    K = P * Pvs / (1 - Qs)
    den = 1 + K * C + K * Qs / Pn
    y_r, y_d = K * C / den, P / den
    yn = Pn * C / (1 + Pn * C)
    return np.array([[y_r, y_d], [y_r - yn, y_d]])


def test_exported_frequency_response_matches_the_transfer_function_algebra():
    g, f = 3.0, 2.5
    P = g / (s**2 + f * s)
    tfs = (P, 1 / (s**2 + 3 * s), control.tf(3, 1), 1 / (s + 1) ** 2, 1 / (s + 1) ** 2)
    loop = paper_from_control()
    sys = to_control(loop, loop.plant.point_at([g, f]), tau_q=0.1, tau_v=0.02)
    for w in (0.1, 1.0, 7.0, 40.0):
        got = np.asarray(sys(1j * w))
        want = _dob_closed_loop_response(tfs, 0.1, 0.02, 1j * w)
        # both are rational functions of moderate condition at these frequencies
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_exported_poles_are_the_closed_loop_and_nominal_eigenvalues():
    loop = dobcert.examples.zero_dynamics()
    sys = to_control(loop, {"g": 1.2}, tau_q=0.2, tau_v=0.01)
    A = dobcert.closed_loop(loop, tau_q=0.2, tau_v=0.01, plant={"g": 1.2})
    from dobcert.model.normal_form import nominal_closed_loop

    want = np.sort_complex(np.concatenate([np.linalg.eigvals(A), np.linalg.eigvals(nominal_closed_loop(loop)[0])]))
    np.testing.assert_allclose(np.sort_complex(sys.poles()), want, rtol=1e-10, atol=1e-10)
    assert sys.input_labels == ["y_r", "d"] and sys.output_labels == ["y", "e"]
    assert sys.state_labels[:3] == ["eta[0]", "x[0]", "z[0]"] and sys.state_labels[-2:] == ["nominal_eta[0]", "nominal_x[0]"]


def test_forced_response_matches_simulate():
    loop = dobcert.examples.paper()
    r = dobcert.simulate(loop, 0.1, 0.02, t_final=5.0, dt=1e-3)
    sys = to_control(loop, tau_q=0.1, tau_v=0.02)
    data = simulation_to_control(r)
    assert isinstance(data, control.TimeResponseData)
    assert data.output_labels == ["y", "e"] and data.input_labels == ["y_r", "d"]
    np.testing.assert_array_equal(r.to_control().outputs, data.outputs)
    fr = control.forced_response(sys, T=r.t, U=data.inputs)
    # both integrate the same LTI system exactly for piecewise-linear inputs (first-order
    # hold); the differences are rounding in the matrix exponentials, |y| = O(1) (measured 9e-15)
    np.testing.assert_allclose(fr.outputs[0], r.y, atol=1e-10)
    np.testing.assert_allclose(fr.outputs[1], r.error, atol=1e-10)


def test_exported_poles_match_the_descriptor_state_matrix_and_python_controls_nominal_loop():
    """A plant with a zero, built from transfer functions: the DOB part of the export has the spectrum of
    dobcert's descriptor state matrix E⁻¹ M(θ) (another realization), the nominal part the poles of
    python-control's own feedback(P_n C)."""
    Pn, C = 2 * (s + 3) / (s**3 + 4 * s**2 + 5 * s + 1), control.tf([1, 1], [1, 0])
    loop = from_control(UncertainTF(num=[[1, 2], [2, 4]], den=[1, [3, 4], 5, [1, 2]]), Pn, C,
                        1 / (s + 1) ** 2, 1 / (s + 1), tau_max=0.01)
    theta = np.array([1.7, 3.2, 1.4])
    sys = to_control(loop, loop.plant.point_at(theta), tau_q=0.1, tau_v=0.01)
    n_dob = sys.nstates - loop.controller.h - loop.plant.nu - loop.nominal.nz
    A = np.asarray(sys.A)
    ev = np.sort_complex(np.linalg.eigvals(A[:n_dob, :n_dob]))
    want = np.sort_complex(np.linalg.eigvals(dobcert.descriptor(loop).state_matrix(theta, 0.1, 0.01)))
    # double eigenvalue of Q = 1/(tau_q s + 1)^2 near -1/tau_q: ~sqrt(eps ||A||) ~ 1e-6 apart
    np.testing.assert_allclose(ev, want, rtol=1e-9, atol=1e-5)
    nominal = np.sort_complex(control.feedback(Pn * C, 1).poles())
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A[n_dob:, n_dob:])), nominal, rtol=1e-9, atol=1e-9)
    # and python-control's poles() of the whole export are the union
    np.testing.assert_allclose(np.sort_complex(sys.poles()), np.sort_complex(np.concatenate([want, nominal])),
                               rtol=1e-9, atol=1e-5)


@pytest.mark.parametrize("channel", ["y_r", "d"])
def test_step_response_matches_simulate(channel):
    """control.step_response of the export against dobcert.simulate with a unit step on one input.

    Both discretise the same LTI system exactly for a constant input (python-control through
    its own matrix exponential, dobcert through scipy.signal.cont2discrete with first-order
    hold); on a 5 s horizon with |y| = O(1) they agree to rounding (measured 1e-13; asserted 1e-10).
    """
    loop = dobcert.examples.paper()
    plant = {"g": 4.0, "F2": [0.0, -2.0]}     # a vertex, not the default actual plant
    r = dobcert.simulate(loop, 0.08, 0.02, plant=plant, t_final=5.0, dt=1e-3,
                         reference="step" if channel == "y_r" else "zero",
                         disturbance="step" if channel == "d" else "zero")
    sys = to_control(loop, plant, tau_q=0.08, tau_v=0.02)
    step = control.step_response(sys, T=r.t, input=sys.input_labels.index(channel))
    y = step.outputs[:, 0, :]                # (outputs, the one input stepped, time)
    assert y.shape == (2, r.t.size)
    np.testing.assert_allclose(y[0], r.y, atol=1e-10)
    np.testing.assert_allclose(y[1], r.error, atol=1e-10)
    assert abs(r.y[-1] - (1.0 if channel == "y_r" else 0.0)) < 0.05   # the DOB loop settles: y -> y_r, d rejected


def test_round_trip_state_space_inputs_toml_and_export():
    """from_control with StateSpace blocks, and the same loop written to TOML and read back, export the
    same input-output system as the transfer-function build (compared by frequency response)."""
    Pn, C, Pv = 1 / (s**2 + 3 * s), control.tf([2, 1], [1, 0]), 1 / (s + 1) ** 2
    a = from_control(PAPER_TF, Pn, C, 1 / (s + 1) ** 2, Pv, tau_max=0.02)
    b = from_control(PAPER_TF, control.tf2ss(Pn), control.tf2ss(C), 1 / (s + 1) ** 2, control.tf2ss(Pv),
                     tau_max=0.02)
    c = loads(a.to_toml(), "a.toml")
    pt = {"g": 1.5, "F2": [0.0, -2.8]}
    sa, sb, sc = (to_control(lp, pt, tau_q=0.1, tau_v=0.015) for lp in (a, b, c))
    for w in (0.05, 0.7, 3.0, 30.0):
        ga = np.asarray(sa(1j * w))
        # realizations differ (companion vs python-control's); the responses agree to rounding
        np.testing.assert_allclose(np.asarray(sb(1j * w)), ga, rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(np.asarray(sc(1j * w)), ga)


def test_the_loop_method_is_the_function(paper_loop):
    """``loop.to_control(...)`` (the issue's spelling) forwards to ``dobcert.to_control``."""
    a = paper_loop.to_control({"g": 2.0}, tau_q=0.1, tau_v=0.01)
    b = dobcert.to_control(paper_loop, {"g": 2.0}, tau_q=0.1, tau_v=0.01)
    for x, y in zip((a.A, a.B, a.C, a.D), (b.A, b.B, b.C, b.D)):
        np.testing.assert_array_equal(x, y)
    assert a.output_labels == b.output_labels == ["y", "e"]


def test_a_plant_point_in_the_names_check_lists(paper_loop):
    """Issue 24, item 7: `dobcert check` lists a from_control loop's parameters as num[0], den[1];
    the same names give the same plant as g, F2 (num[0] = g, den[1] = -F2[1] on this family)."""
    loop = paper_from_control()
    assert [p.name for p in loop.plant.parameters] == ["num[0]", "den[1]"]
    by_name = loop.point({"num[0]": 1.25, "den[1]": 0.04167})
    by_field = loop.point({"g": 1.25, "F2": [0.0, -0.04167]})
    assert by_name.g == by_field.g and by_name.F2.tolist() == by_field.F2.tolist()
    a = loop.to_control({"num[0]": 1.25, "den[1]": 0.04167}, tau_q=0.01)
    b = loop.to_control({"g": 1.25, "F2": [0.0, -0.04167]}, tau_q=0.01)
    np.testing.assert_array_equal(a.A, b.A)
    # a name left out keeps the default plant's value (the actual plant, else the centre)
    assert loop.point({"num[0]": 4.0}).F2.tolist() == loop.point({"g": 4.0}).F2.tolist()
    # the paper's own box names its entries F2[1]: that works too
    assert paper_loop.point({"F2[1]": -2.5}).F2.tolist() == [0.0, -2.5]


@pytest.mark.parametrize("values, match", [
    ({"num[0]": 1.0, "g": 2.0}, "not both"),
    ({"nm[0]": 1.0}, r"unknown key.*num\[0\], den\[1\]"),
    ({"num[0]": "one"}, r"plant.num\[0\]: must be a number"),
    ({"num[0]": float("nan")}, "finite"),
])
def test_a_plant_point_by_name_refuses_bad_input_naming_the_key(values, match):
    with pytest.raises(ModelError, match=match):
        paper_from_control().point(values)
