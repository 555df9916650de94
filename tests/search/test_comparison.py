"""The refuter's witness re-check, a brute-force check of the dual τ̄_v search, and soundness
sampling of "relaxed" curvature certificates (issue 16, missing tests)."""

import numpy as np
import pytest
from scipy.optimize import brentq

from dobcert.certificates.certifier import Certifier, CertifyOptions, verify
from dobcert.lmi.check import check_solution
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structure import LoopData
from dobcert.references.sampled import Witness
from dobcert.search.comparison import Refuter
from dobcert.search.tau_v import bisect_tau_v

from soundness import abscissa, band_loop, boundary, unstable_samples

FAST = CertifyOptions(solvers=("CLARABEL",), formulations=("balanced",))
VERTEX = {"g": 4.0, "F2": [0.0, -2.0]}  # where the paper example's instability appears first


# ------------------------------------------------------------------ the refuter's re-check


@pytest.fixture(scope="module")
def edge(paper_loop):
    return boundary(paper_loop, 0.05, 0.06)


def refuter_with(loop, witness):
    """A refuter whose sampled set says nothing is stable and whose sampler returns ``witness``."""
    return Refuter(loop, loop.tau_v_max, [], (), find=lambda tq: witness)


def test_a_real_witness_refutes(paper_loop):
    """Positive control: 0.05 at τ_v = τ̄_v is unstable (Fig. 4; abscissa +0.3 at the vertex)."""
    w = Witness(0.05, 0.02, VERTEX, abscissa(paper_loop, 0.05, 0.02, paper_loop.point(VERTEX)))
    assert w.abscissa > 0.1
    assert refuter_with(paper_loop, w).witness(0.049, 0.051) == w


def test_a_witness_beyond_tau_v_max_is_refused(paper_loop):
    """τ_q = 0.1 is unstable at τ_v = 0.04 (README, Fig. 6), but the cell is only claimed for
    τ_v ≤ 0.02: that witness says nothing about it."""
    alpha = abscissa(paper_loop, 0.1, 0.04, paper_loop.point(VERTEX))
    assert alpha > 0
    w = Witness(0.1, 0.04, VERTEX, alpha)
    r = refuter_with(paper_loop, w)
    assert r.witness(0.09, 0.11) is None
    # and as a recorded witness of the sampled analysis it is dropped, not trusted
    assert Refuter(paper_loop, 0.02, [], [w]).known == []


def test_a_witness_near_the_axis_is_refused(paper_loop, edge):
    """Just above the boundary, at τ_q = r (1 + 1e-12) with r the root of the vertex's
    abscissa (brentq inside the bracket ``edge``), the loop is stable by ~4e-12 (slope ~4
    relative), two orders below float64 eigenvalue rounding here (~4e-10): a witness there,
    whatever abscissa it carries, must be refused (dobcert.core.spectra resolves the sign;
    taking rounding for instability would skip a cell that may be certifiable). Just below
    the root the loop is unstable by as little; refuting there is sound, so that side is not
    asserted. The bracket's own lower end is no near-axis point: it is unstable by ~2e-9."""
    vertex = paper_loop.point(VERTEX)
    root = brentq(lambda t: abscissa(paper_loop, t, 0.02, vertex), *edge, xtol=1e-18, rtol=1e-15)
    tq = root * (1 + 1e-12)
    assert -4e-11 < abscissa(paper_loop, tq, 0.02, vertex) < 0
    assert refuter_with(paper_loop, Witness(tq, 0.02, VERTEX, 1.0)).witness(tq * 0.999, tq * 1.001) is None
    # positive control at the same vertex, 1e-6 below the root: abscissa ~4e-6, a real witness
    far = Witness(root * (1 - 1e-6), 0.02, VERTEX, 1.0)
    assert refuter_with(paper_loop, far).witness(root * 0.999, root * 1.001) == far


def test_a_stable_witness_is_refused(paper_loop):
    """A 'witness' that claims instability where the loop is stable (0.1, τ_v = 0.02: abscissa
    < 0) is re-computed and refused, whatever abscissa it carries."""
    assert abscissa(paper_loop, 0.1, 0.02, paper_loop.point(VERTEX)) < 0
    lying = Witness(0.1, 0.02, VERTEX, abscissa=5.0)
    assert refuter_with(paper_loop, lying).witness(0.09, 0.11) is None
    assert Refuter(paper_loop, 0.02, [], [lying]).known == []


def test_the_probe_refutes_a_cell_reaching_just_past_the_sampled_end(paper_loop, edge):
    """A cell that reaches 0.1 % below the sampled lower end lies inside the widened set (2 ×
    sampled rtol), so no part of it is "outside"; the probe (the worst-case search) at its
    lower end finds the unstable plant, and the exact abscissa at the witness agrees."""
    vertex = paper_loop.point(VERTEX)
    root = brentq(lambda t: abscissa(paper_loop, t, 0.02, vertex), *edge, xtol=1e-15, rtol=1e-13)
    r = Refuter(paper_loop, 0.02, [(root, 10.0)])
    a, b = root * (1 - 1e-3), root * 1.05
    assert not r._unstable_parts(a, b)            # nothing outside the widened set
    w = r.witness(a, b)
    assert w is not None and w.tau_q == a
    assert abscissa(paper_loop, w.tau_q, w.tau_v, paper_loop.point(w.plant)) > 0


def test_the_probe_runs_only_past_a_sampled_end(paper_loop):
    """Inside the sampled set the probe is never asked (it would raise here), and a probe that
    claims instability where the loop is stable is refused by the re-check."""
    def never(tq):
        raise AssertionError(f"probed at {tq}")

    assert Refuter(paper_loop, 0.02, [(0.0536, 10.0)], probe=never).witness(0.1, 0.12) is None
    assert abscissa(paper_loop, 0.0537, 0.02, paper_loop.point(VERTEX)) < 0   # stable there, independently
    lying = Witness(0.0537, 0.02, VERTEX, abscissa=5.0)
    r = Refuter(paper_loop, 0.02, [(0.05375, 10.0)], probe=lambda tq: lying)
    assert r.witness(0.0537, 0.06) is None and r.known == []


# ------------------------------------------------------------------ the dual τ̄_v search, by brute force


def test_dual_search_against_brute_force(paper_loop):
    """bisect_tau_v on [0.1, 0.2] at rtol 0.05, then every τ̄_v of a grid certified directly.

    A certificate for τ̄_v holds for every smaller τ̄_v with the same P (T and S shrink into
    the hull of the old vertices; docs/theory.md), so: the returned P passes the numeric check
    at every grid point up to the answer; the certifier certifies every grid point below the
    answer and none above the first failure; and no grid point above the independent
    eigenvalue limit (a vertex unstable) is certified."""
    cell = (0.1, 0.2)
    c = Certifier(paper_loop, "pdlf", options=FAST)
    r = bisect_tau_v(paper_loop, cell, rtol=0.05, certifier=c, compare=False)
    tv, failed = r.tau_v_max, r.failed_at
    assert tv is not None and failed is not None and tv < failed <= tv * 1.05
    data = LoopData.from_loop(paper_loop)
    grid = np.geomspace(tv / 4, failed * 2, 7)
    for x in grid[grid <= tv]:
        assert check_solution(data, r.certificate.lyapunov, cell, x).ok, x
    answers = {float(x): c.certify(cell, tau_v_max=float(x)).status is CellStatus.CERTIFIED for x in grid}
    assert all(answers[x] for x in answers if x <= tv), answers
    assert not any(answers[x] for x in answers if x >= failed), answers
    # independent: at 2·failed a vertex of the cell is unstable, so no certificate can exist
    assert max(abscissa(paper_loop, tq, 2 * failed, paper_loop.point(VERTEX)) for tq in cell) > 0


# ------------------------------------------------------------------ relaxed curvature certificates


def lyapunov_at_interior_points(loop, sol, cell, rng, n=200):
    """Worst λ_max(He(P(u, τ) M(u))) and worst λ_min of the symmetric part of P E, and the
    largest asymmetry of P E, at random interior points u ∈ [−1, 1]^p, τ_q in the cell,
    τ_v ∈ (0, τ̄_v]: the claim itself, not its vertex conditions."""
    data = LoopData.from_loop(loop)
    ns, nf, m = data.sizes
    worst_decay, worst_pe, asym = -np.inf, np.inf, 0.0
    for _ in range(n):
        u = rng.uniform(-1, 1, data.p)
        tq = float(np.exp(rng.uniform(*np.log(cell))))
        tv = float(loop.tau_v_max * rng.uniform(1e-6, 1))
        P = sol.P(u, tq, tv)
        H = P @ data.M(u)
        worst_decay = max(worst_decay, float(np.linalg.eigvalsh(H + H.T)[-1]))
        PE = P * np.concatenate([np.ones(ns), np.full(nf, tq), np.full(m, tv)])[None, :]
        asym = max(asym, float(np.abs(PE - PE.T).max() / np.abs(PE).max()))
        worst_pe = min(worst_pe, float(np.linalg.eigvalsh((PE + PE.T) / 2)[0]))
    return worst_decay, worst_pe, asym


@pytest.mark.parametrize("where", ["near the boundary", "inside"])
def test_relaxed_certificates_survive_sampling(paper_loop, edge, where):
    cell = (1.005 * edge[0], 1.02 * edge[0]) if where == "near the boundary" else (0.3, 0.4)
    c = Certifier(paper_loop, "pdlf", options=CertifyOptions(curvature="relaxed", solvers=("CLARABEL",),
                                                             formulations=("balanced",)))
    cert = c.certify(cell)
    assert cert.status is CellStatus.CERTIFIED and verify(cert).ok
    assert len(cert.lyapunov.curvature) == 2  # relaxed: one Λ_j per uncertain parameter
    decay, pe, asym = lyapunov_at_interior_points(paper_loop, cert.lyapunov, cell, np.random.default_rng(5))
    # strict inequalities with room for rounding (‖He‖ ~ 1e3 here, eps·1e3 ~ 1e-13)
    assert decay < -1e-9 and pe > 1e-9 and asym < 1e-12
    check = unstable_samples(paper_loop, [cell], n_grid=6, n_random=4, n_plants=4, n_tau_v=6)
    assert not check.counterexamples, check.counterexamples[:3]


def test_relaxed_does_not_certify_the_band_loop():
    """The relaxed program may trade curvature for decay margin; it still must not certify a
    cell whose interior band is unstable (tests/integration/test_hard_questions.py)."""
    band = band_loop()
    c = Certifier(band, "pdlf", options=CertifyOptions(curvature="relaxed", solvers=("CLARABEL",),
                                                       formulations=("balanced",)))
    assert c.certify((1e-3, 1.2e-3)).status is not CellStatus.CERTIFIED
