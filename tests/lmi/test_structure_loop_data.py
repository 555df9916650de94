"""The loop data the certificate checks use: assembled exactly, rounded once, the error charged (issue 22, item 3).

The reference is exact rational arithmetic on the loop's own numbers
(:func:`dobcert.systems.realizations.rational_affine`, the same ``_descriptor_raw`` evaluated
on ``Fraction`` objects). The old assembly, M_j = M(e_j) − M(0) and M_c = M_0 + Σ c_j M_j in
floats, is rebuilt here from the float path of ``_descriptor_raw`` to show what it did.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dobcert
from dobcert.lmi.check import check_solution, normalise
from dobcert.lmi.rational import exact_check
from dobcert.lmi.structure import LoopData, LyapunovSolution, data_bound, p_matrix, tau_vertices, u_vertices
from dobcert.model.examples import config_path
from dobcert.systems.realizations import _descriptor_raw, rational, rounded

PAPER = config_path("paper").read_text(encoding="utf-8")


def cancelling(nominal_f2: float = -1e6, width: float = 10.0, gn: float = 3.0) -> str:
    """The paper example with the issue's numbers: F2[1] ∈ [f, f + width], nominal F2[1] = f, g_n = 3."""
    text = PAPER.replace("F2 = [0.0, [-3.0, -2.0]]", f"F2 = [0.0, [{nominal_f2!r}, {nominal_f2 + width!r}]]")
    text = text.replace("F2 = [0.0, -3.0]", f"F2 = [0.0, {nominal_f2!r}]").replace("g = 1.0\n", f"g = {gn!r}\n")
    return text.replace("F2 = [0.0, -2.0]", f"F2 = [0.0, {nominal_f2 + width / 2!r}]")


def load(text: str, tmp_path, name="loop.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return dobcert.load(path)


def float_family(loop) -> tuple:
    """The pre-fix M_0 and M_j = M(e_j) − M(0), in float64."""
    box = loop.plant
    p = len(box.parameters)

    def M(theta):
        v = box.raw_at(theta)
        return _descriptor_raw(loop, float(v["g"][0]), v["F1"], v["F2"], v["G"])[0]

    M0 = M(np.zeros(p))
    return M0, [M(np.eye(p)[j]) - M0 for j in range(p)]


def float_assembly(loop, data: LoopData) -> LoopData:
    """The pre-fix loop data: M_j = M(e_j) − M(0) and M_c = M_0 + Σ c_j M_j in float64."""
    M0, Mj = float_family(loop)
    c = (np.array(data.lo) + np.array(data.hi)) / 2
    r = (np.array(data.hi) - np.array(data.lo)) / 2
    return LoopData(descriptor=data.descriptor, lo=data.lo, hi=data.hi, Mc=M0 + sum(cj * m for cj, m in zip(c, Mj)),
                    Mt=tuple(rj * m for rj, m in zip(r, Mj)), scale=data.scale)


def he_error(sol: LyapunovSolution, data: LoopData, floats: LoopData, tau_q, tau_v_max) -> float:
    """max over the (u, τ) vertices of ‖He(P (M̂(u) − M(u)))‖₂, M̂ from ``floats``, M exact (``data.exact``)."""
    worst = 0.0
    for u in u_vertices(data.p):
        exact = data.exact[0] + sum((Fraction(int(x)) * m for x, m in zip(u, data.exact[1:])),
                                    np.zeros((data.n, data.n), dtype=object))
        # M̂(u) as the check forms it; its difference to the exact M(u) is formed exactly, then rounded
        D = rounded(rational(floats.M(u)) - exact)
        for tq, tv in tau_vertices(*tau_q, tau_v_max):
            PD = sol.P(u, tq, tv) @ D
            worst = max(worst, float(np.linalg.norm(PD + PD.T, 2)))
    return worst


def required_bound(sol: LyapunovSolution, data: LoopData, tau_q, tau_v_max) -> float:
    """data_bound as the check charges it, the worst over the τ vertices (|P(u)| ≤ Σ_k |P_k|)."""
    absM = np.abs(data.Mc) + sum(np.abs(m) for m in data.Mt)
    return max(data_bound(sum(np.abs(p_matrix(t, tq, tv)) for t in sol.terms), absM)
               for tq, tv in tau_vertices(*tau_q, tau_v_max))


@pytest.fixture(scope="module")
def cancel(tmp_path_factory):
    loop = load(cancelling(), tmp_path_factory.mktemp("cancel"))
    cert = dobcert.certify(loop, (0.1, 0.12))
    assert cert.status.value == "certified"
    return loop, cert


def test_cancelling_loop_old_error_exceeds_allowance_new_is_covered(cancel):
    loop, cert = cancel
    data = LoopData.from_loop(loop)
    old = float_assembly(loop, data)
    # the old M_j: 1/3 lost in the cancellation of (1 + 1e6)/3 − 1e6/3 (the 0.33333333337)
    j = data.names.index("F2[1]")
    xi, x2 = data.descriptor.blocks.sl("xi"), data.descriptor.blocks.start["x"] + 1
    old_mj, new_mj = float_family(loop)[1][j][xi, x2], data.descriptor.Mj[j][xi, x2]
    assert np.any(new_mj == 1 / 3) and np.max(np.abs(old_mj - new_mj)) > 1e-11, (old_mj, new_mj)
    assert np.max(np.abs(old.Mc - data.Mc)) > 1e-5  # the M_c entry off by 4e-5
    # the new data are the exact family rounded once: every entry within ulp/2
    for q, f in zip(data.exact, (data.Mc, *data.Mt)):
        assert np.array_equal(rounded(q), f)
        assert np.all(np.abs(rounded(rational(f) - q)) <= np.spacing(np.abs(f)) / 2)
    sol, _, _ = normalise(cert.lyapunov)  # the margins the check reports are those of P·2^-e
    report = check_solution(data, cert.lyapunov, cert.tau_q, cert.tau_v_max)
    decay = next(c for c in report.conditions if c.name == "decay")
    err_old = he_error(sol, data, old, cert.tau_q, cert.tau_v_max)
    err_new = he_error(sol, data, data, cert.tau_q, cert.tau_v_max)
    bound = required_bound(sol, data, cert.tau_q, cert.tau_v_max)
    # old: He(PM) moved far beyond the check's whole allowance; new: inside the charged bound
    assert err_old > 100 * decay.required, (err_old, decay.required)
    assert err_new <= bound <= decay.required, (err_new, bound, decay.required)
    assert report.ok and exact_check(data, cert.lyapunov, cert.tau_q, cert.tau_v_max).ok


def test_exact_check_starts_from_the_configs_numbers(cancel):
    loop, _ = cancel
    data = LoopData.from_loop(loop)
    j = data.names.index("F2[1]")
    xi = data.descriptor.blocks.start["xi"]
    x2 = data.descriptor.blocks.start["x"] + 1
    # the F2[1] entry of the ξ rows is exactly r_j / g_n = 5 / 3, as (F2 − F2_n)/g_n says
    col = data.exact[1 + j][xi:xi + loop.qfilter.order, x2]
    assert any(v == Fraction(5, 3) for v in col), col


def random_solution(rng, data: LoopData, scale: float) -> LyapunovSolution:
    shapes = data.block_shapes()
    terms = []
    for _ in range(1 + data.p):
        t = {k: rng.standard_normal(s) * scale for k, s in shapes.items()}
        for k in ("P11", "P22", "P33"):
            t[k] = (t[k] + t[k].T) / 2
        terms.append(t)
    return LyapunovSolution("pdlf", tuple(terms))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(k=st.integers(-5, 6), mant=st.floats(0.1, 1.0), wfrac=st.floats(1e-6, 1.0), gn=st.floats(0.3, 3.0),
       seed=st.integers(0, 2**31 - 1))
def test_allowance_covers_the_loop_data_error_at_every_scale(k, mant, wfrac, gn, seed, tmp_path):
    """Entries from 1e-6 to 1e6: the charged bound covers ‖He(P(M̂ − M))‖ for any P (drawn)."""
    f = -mant * 10.0 ** k
    loop = load(cancelling(f, wfrac * abs(f), gn), tmp_path)
    data = LoopData.from_loop(loop)
    rng = np.random.default_rng(seed)
    sol = random_solution(rng, data, 1.0)
    cell = (0.1, 0.12)
    err = he_error(sol, data, data, cell, loop.tau_v_max)
    assert err <= required_bound(sol, data, cell, loop.tau_v_max)
    for q, fl in zip(data.exact, (data.Mc, *data.Mt)):
        assert np.array_equal(rounded(q), fl)  # rounded once, to nearest


def test_exact_check_decides_on_the_exact_family_not_the_floats(cancel):
    """exact_check reads ``data.exact``: moving only the exact M_c (floats kept) changes its verdict."""
    from dataclasses import replace

    loop, cert = cancel
    data = LoopData.from_loop(loop)
    assert exact_check(data, cert.lyapunov, cert.tau_q, cert.tau_v_max).ok
    n = data.n
    shift = np.array([[Fraction(int(i == k)) for k in range(n)] for i in range(n)], dtype=object) * Fraction(10 ** 7)
    moved = replace(data, exact=(data.exact[0] + shift, *data.exact[1:]))  # M_c + 1e7 I: He(P M) ≻ 0 somewhere
    assert np.array_equal(moved.Mc, data.Mc)
    assert not exact_check(moved, cert.lyapunov, cert.tau_q, cert.tau_v_max).ok
