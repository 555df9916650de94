"""The box certificate (one P, S-procedure multipliers; lmi.box, lmi.box_program).

* Whatever the box check accepts, the vertex check accepts too (the box condition
  implies the decay at every vertex), and the exact loop has no unstable sample there:
  p = 10 and p = 16 (65,536 box vertices, enumerated here in the test).
* The check depends on the multipliers: scaled far up or down, or of the wrong shape,
  or attached to a P that moves with θ, they are refused.
* The channels' residual bound covers the exact residual of a truncated channel.
* The certifier tries the box program first from ``box_from`` parameters on; its
  certificates are written, read back and verified like any other.
"""

import dataclasses
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dobcert.certificates.certificate import Certificate
from dobcert.certificates.certifier import Certifier, CertifyOptions, verify
from dobcert.lmi.box import residual_bound
from dobcert.lmi.check import VERTEX_MAX_P, check_solution
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structure import LoopData, LyapunovSolution, channels
from dobcert.model.examples import synthetic

from .test_conic import no_unstable_sample

CELL = (0.5, 0.6)


def wide_loop(p: int):
    """14 closed-loop states; p of the 17 slots (g, F2, F1, G) are intervals of ±20 %."""
    return synthetic(seed=3, nu=2, nz=7, nz_bar=0, h=0, l=2, m=1, n_uncertain=p, tau_max=0.005)


@pytest.fixture(scope="module")
def certified():
    out = {}
    for p in (10, 16):
        loop = wide_loop(p)
        cert = Certifier(loop, "common", options=CertifyOptions(reuse=False)).certify(CELL)
        out[p] = (loop, cert)
    return out


@pytest.mark.parametrize("p", [10, 16])
def test_a_box_certificate_passes_the_vertex_check_and_the_exact_loop_is_stable(certified, p):
    loop, cert = certified[p]
    assert cert.status is CellStatus.CERTIFIED and cert.formulation.endswith("/box")
    assert len(cert.lyapunov.multipliers) == 4
    names = {c.name for c in cert.verification.conditions}
    assert "decay_box" in names and ("decay" in names) == (p <= VERTEX_MAX_P)
    data = LoopData.from_loop(loop)
    plain = LyapunovSolution("common", cert.lyapunov.terms)  # no multipliers: all 2^p vertices, one by one
    vertex = check_solution(data, plain, CELL, loop.tau_v_max)
    assert vertex.ok and {c.name: c.vertices for c in vertex.conditions}["decay"] == 4 * 2 ** p
    box_margin = {c.name: c.margin for c in cert.verification.conditions}["decay_box"]
    # the box margin bounds the decay margin at every vertex from below (normalised P: same scale)
    assert box_margin <= {c.name: c.margin for c in vertex.conditions}["decay"] * (1 + 1e-9)
    assert no_unstable_sample(loop, cert, n_random=4, n_tv=3, n_tq=3) if p <= 10 else corners_stable(loop, cert)


def corners_stable(loop, cert, n=24, seed=0) -> bool:
    """The exact closed loop at n random box vertices and n random box points, τ_q at the
    cell's ends and τ_v at τ̄_v and τ̄_v / 10 (2^16 vertices are too many to visit all)."""
    import dobcert
    from dobcert.model.loop import spectral_abscissa

    rng = np.random.default_rng(seed)
    names = [q.name for q in loop.plant.parameters]
    fracs = [dict(zip(names, rng.integers(0, 2, len(names)).astype(float))) for _ in range(n)]
    fracs += [dict(zip(names, rng.uniform(size=len(names)))) for _ in range(n)]
    plants = [loop.plant.point_from_fraction(f) for f in fracs]
    return all(spectral_abscissa(dobcert.closed_loop(loop, tq, tv, pl)) < 0 for pl in plants
               for tq in cert.tau_q for tv in (cert.tau_v_max, cert.tau_v_max / 10))


def test_the_check_depends_on_the_multipliers(certified):
    loop, cert = certified[10]
    data = LoopData.from_loop(loop)
    sol = cert.lyapunov
    assert check_solution(data, sol, CELL, loop.tau_v_max).ok
    for factor in (1e4, 1e-4, -1.0):
        bad = dataclasses.replace(sol, multipliers=tuple(factor * m for m in sol.multipliers))
        report = check_solution(data, bad, CELL, loop.tau_v_max)
        assert not report.ok and "decay_box" in report.reasons[0], factor
    short = dataclasses.replace(sol, multipliers=sol.multipliers[:3])
    assert "4 rows" in check_solution(data, short, CELL, loop.tau_v_max).reasons[0]
    nan = dataclasses.replace(sol, multipliers=(sol.multipliers[0] * np.nan,) + sol.multipliers[1:])
    assert not check_solution(data, nan, CELL, loop.tau_v_max).ok
    moving = {k: np.ones_like(v) * 1e-3 for k, v in sol.terms[0].items()}
    pdlf = LyapunovSolution("pdlf", (sol.terms[0], moving) + tuple(
        {k: np.zeros_like(v) for k, v in sol.terms[0].items()} for _ in range(data.p - 1)), (), sol.multipliers)
    assert "constant over the box" in " ".join(check_solution(data, pdlf, CELL, loop.tau_v_max).reasons)


def test_the_residual_bound_covers_a_truncated_channel():
    rng = np.random.default_rng(0)
    u, v = rng.normal(size=(2, 6, 2))
    m = 3.0 * np.outer(u[:, 0], v[:, 0]) + 1e-12 * np.outer(u[:, 1], v[:, 1])  # σ2/σ1 below CHANNEL_RTOL
    L, R, owner, E = channels([m])
    assert owner == (0,)
    P = rng.normal(size=(6, 6))
    q = lambda a: [[Fraction(float(x)) for x in row] for row in np.atleast_2d(a)]
    M, Lq, Rq = q(m), q(L[:, 0]), q(R[:, 0])
    exact = [[M[i][j] - Lq[0][i] * Rq[0][j] for j in range(6)] for i in range(6)]
    fro2 = sum(x * x for row in exact for x in row)
    p_fro = float(np.linalg.norm(P))
    assert 2 * p_fro * float(fro2) ** 0.5 <= residual_bound(P, [m], L, R, owner, E) <= 1e-9 * p_fro


def test_a_box_certificate_file_verifies(tmp_path, certified):
    loop, cert = certified[16]
    back = Certificate.from_json(cert.to_json(tmp_path / "box.json"))
    assert back.lyapunov.multipliers and all(np.array_equal(a, b) for a, b in
                                            zip(back.lyapunov.multipliers, cert.lyapunov.multipliers))
    assert verify(back, loop).ok


@pytest.mark.slow
def test_box_from_switches_the_box_program():
    off = Certifier(wide_loop(8), "pdlf", options=CertifyOptions(reuse=False, box_from=100)).certify(CELL)
    assert not any(a.formulation.endswith("/box") for a in off.attempts)
    on = Certifier(wide_loop(8), "pdlf", options=CertifyOptions(reuse=False)).certify(CELL)
    assert on.attempts[0].formulation.endswith("/box") and on.status is CellStatus.CERTIFIED
    assert on.method == "pdlf" and verify(on, wide_loop(8)).ok


NEVER = 10 ** 9


@pytest.mark.slow
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 31 - 1), nz=st.integers(3, 5), nz_bar=st.integers(0, 1), h=st.integers(0, 1),
       l=st.just(2), m=st.integers(1, 2), p=st.integers(6, 9), method=st.sampled_from(["common", "pdlf"]),
       lo=st.sampled_from([0.2, 0.5, 1.0]))
def test_on_drawn_big_loops_the_new_plan_certifies_whatever_the_old_one_does(seed, nz, nz_bar, h, l, m, p, method,
                                                                              lo):
    """CVXOPT first (from 12 states) and the box program first (from 8 parameters) against the
    plan without either, on the same cell; every new certificate verifies and has no unstable sample."""
    # 10 to 15 states; pdlf up to 7 parameters (the old plan's pdlf program on 2^8 vertices takes minutes)
    loop = synthetic(seed=seed, nu=2, nz=nz, nz_bar=nz_bar, h=h, l=l, m=m, n_uncertain=p if method == "common"
                     else min(p, 7), tau_max=0.005)
    cell = (lo, 1.2 * lo)
    old = Certifier(loop, method, options=CertifyOptions(reuse=False, dense_from=NEVER, box_from=NEVER)).certify(cell)
    new = Certifier(loop, method, options=CertifyOptions(reuse=False)).certify(cell)
    if old.status is CellStatus.CERTIFIED:
        assert new.status is CellStatus.CERTIFIED, (old.attempts, new.attempts)
    if new.status is CellStatus.CERTIFIED:
        assert verify(new, loop).ok and corners_stable(loop, new, n=12)
