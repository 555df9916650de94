"""Soundness tests that ask the certifier the hard questions (issue 16).

Cells deep inside the stable region cannot tell a sound certifier from one that certifies
everything. These tests put the certifier where a wrong answer is possible and is
detected by an independent computation (closed-loop eigenvalues of the implementable
realization (6)–(9), tests/soundness.py):

* cells that straddle or touch the exact stability boundary of the paper example
  (τ̄_v = 0.02), the boundary computed here by bisection of eigenvalues;
* the driver with the refuter off, so that every cell, unstable ones included, goes to the
  certifier; its certified set must not change when the refuter is on;
* a loop whose box vertices are stable while an interior band of g is not (a Lemma 1
  Q-filter with a disconnected set): a certifier that only looks at vertices (no
  multiconvexity) certifies it, a sound one must not;
* a certify-everything test double, to show that the sampling check can fail.
"""

import numpy as np
import pytest

import dobcert
from dobcert.certificates.certifier import Certifier, CertifyOptions, verify
from dobcert.lmi.af import certify_af
from dobcert.lmi.status import CellStatus
from dobcert.references.lemma1 import af_exact
from dobcert.search.intervals import BisectOptions, bisect

from doubles import CertifyEverything
from soundness import BAND_TAU_Q, BAND_TAU_V_MAX, abscissa, band_loop, boundary, unstable_samples

#: One solver, one formulation: the cells below the boundary then fail in one or two
#: solves instead of going through SCS too (the answers that matter, certified or not,
#: are decided by the numeric check either way).
FAST = CertifyOptions(solvers=("CLARABEL",), formulations=("balanced",))


@pytest.fixture(scope="module")
def edge(paper_loop):
    """(τ_u, τ_s): τ_u is unstable at a box vertex (a fact), τ_s = τ_u (1 + 1e-9) is the first
    sampled-stable point; the exact boundary on the box is ≥ τ_u."""
    return boundary(paper_loop, 0.05, 0.06)


@pytest.fixture(scope="module")
def paper_pdlf(paper_loop):
    return Certifier(paper_loop, "pdlf", options=FAST)


def test_boundary_agrees_with_the_sampled_analysis(paper_loop, edge):
    """Two samplers: this bisection (box vertices, 41 τ_v) and dobcert.sampled_stability
    (its own plants, 12 τ_v, rtol 1e-3). The latter's lower end must lie above the fact
    τ_u and within its own tolerance (1 + 1e-3, doubled for its grid) of τ_s."""
    tau_u, tau_s = edge
    s = dobcert.sampled_stability(paper_loop, (0.04, 0.08))
    lo = s.stable_intervals[0][0]
    assert tau_u < lo <= tau_s * (1 + 2e-3)
    # the published figure (README, Fig. 4): 0.05 is unstable, 0.06 is stable
    assert 0.05 < tau_u < 0.06


@pytest.mark.parametrize("method", ["pdlf", "common"])
def test_cells_straddling_or_touching_the_boundary_are_not_certified(paper_loop, edge, method):
    """Every cell below contains τ_u or a smaller τ_q, where a box vertex is unstable at
    τ_v = τ̄_v: no certificate may exist. The wide ones have their midpoint well inside the
    stable region, so a check that looks at the midpoint instead of the cell end fails."""
    tau_u, _ = edge
    cells = [(0.99 * tau_u, 1.01 * tau_u), (tau_u * (1 - 1e-4), tau_u * (1 + 1e-4)), (0.98 * tau_u, tau_u),
             (tau_u, 1.02 * tau_u), (0.9 * tau_u, 1.3 * tau_u), (0.95 * tau_u, 1.1 * tau_u)]
    c = Certifier(paper_loop, method, options=FAST)
    for cell in cells:
        assert c.certify(cell).status is not CellStatus.CERTIFIED, cell


def test_cells_just_above_the_boundary_certify_and_survive_sampling(paper_loop, edge, paper_pdlf):
    """Non-vacuity of the test above (measured: pdlf certifies from 0.3 % above the boundary),
    and soundness at the closest certified cells: no unstable sample inside them."""
    tau_u, _ = edge
    cells = [(1.005 * tau_u, 1.02 * tau_u), (1.02 * tau_u, 1.05 * tau_u)]
    for cell in cells:
        cert = paper_pdlf.certify(cell)
        assert cert.status is CellStatus.CERTIFIED, cell
        assert verify(cert).ok
    check = unstable_samples(paper_loop, cells, n_grid=6, n_random=4, n_plants=4, n_tau_v=6)
    assert not check.counterexamples, check.counterexamples[:3]
    # the worst sample is close to marginal there: these cells are the hard questions
    assert -0.5 < check.worst[0] < 0


@pytest.fixture(scope="module")
def runs(paper_loop):
    """bisect on (0.05, 0.07) with the refuter on and off (every cell then goes to the certifier)."""
    out = {}
    for refute in (True, False):
        out[refute] = bisect(paper_loop, (0.05, 0.07), options=BisectOptions(refute=refute),
                             certifier=Certifier(paper_loop, "pdlf", options=FAST))
    return out


@pytest.mark.parametrize("refute", [True, False])
def test_driver_certified_set_is_sound_near_the_boundary(paper_loop, edge, runs, refute):
    tau_u, _ = edge
    r = runs[refute]
    assert r.intervals, "nothing certified, so nothing was checked"
    assert all(lo > tau_u for lo, _ in r.intervals), (r.intervals, tau_u)
    if not refute:  # every cell was solved, the unstable ones too
        assert all(c.solved for c in r.cells)
        assert any(c.hi <= tau_u for c in r.cells)
    check = unstable_samples(paper_loop, r.intervals, n_grid=8, n_random=6, n_plants=6, n_tau_v=6)
    assert not check.counterexamples, check.counterexamples[:3]


def test_refuter_does_not_change_the_certified_set(runs):
    """The refuter only skips cells that hold an unstable sample; no certificate exists there,
    so the certified set is the same. (Both runs split the same coarse grid at geometric
    midpoints, so their edges fall on the same points.)"""
    assert runs[True].intervals == runs[False].intervals
    assert runs[False].n_solves > runs[True].n_solves


@pytest.mark.parametrize("refute", [True, False])
def test_every_point_of_every_interval_lies_in_a_verified_certificate(paper_loop, runs, refute):
    """The merge property on a real run, from the certificates themselves (not the cell
    labels): their τ_q cells cover each reported interval without a gap, and each one
    passes dobcert.verify (numpy re-check of every vertex condition)."""
    r = runs[refute]
    certs = sorted((c.certificate for c in r.cells if c.certified), key=lambda c: c.tau_q[0])
    for lo, hi in r.intervals:
        reach = lo
        for cert in certs:
            a, b = cert.tau_q
            if a <= reach < b:
                assert verify(cert, paper_loop).ok
                assert cert.tau_v_max >= r.tau_v_max
                reach = b
        assert reach >= hi, f"[{lo}, {hi}] covered by certificates only up to {reach}"


# ------------------------------------------------------------------ vertices stable, band not


@pytest.fixture(scope="module")
def band():
    return band_loop()


def test_band_loop_has_stable_vertices_and_an_unstable_band(band):
    """Lemma 1 exactly (dobcert af): two intervals with a gap inside the box; eigenvalues:
    every vertex loop stable on a τ_q, τ_v grid of the test range, a band loop unstable."""
    af = af_exact(band)
    (_, e1), (s2, _) = af.g_intervals
    g_lo, g_hi = band.plant.g[0]
    assert g_lo < e1 < s2 < g_hi and not af.box_inside
    assert af.contains(g_lo) and af.contains(g_hi)
    tqs = np.geomspace(*BAND_TAU_Q, 5)
    tvs = BAND_TAU_V_MAX * np.geomspace(1e-3, 1, 4)
    mid = band.plant.point_from_fraction({"g": ((e1 + s2) / 2 - g_lo) / (g_hi - g_lo)})
    for tq in tqs:
        assert max(abscissa(band, tq, tv, p) for p in band.plant.vertices() for tv in tvs) < 0
        assert abscissa(band, tq, BAND_TAU_V_MAX, mid) > 0


def test_no_cell_of_the_band_loop_is_certified(band):
    """Measured: without multiconvexity the pdlf program and check certify (1e-3, 1.2e-3)."""
    cells = [(1e-3, 1.2e-3), (1.5e-3, 1.8e-3)]
    pdlf = Certifier(band, "pdlf", options=FAST)
    for cell in cells:
        assert pdlf.certify(cell).status is not CellStatus.CERTIFIED, cell
    assert Certifier(band, "common", options=FAST).certify(cells[0]).status is not CellStatus.CERTIFIED
    for method in ("common", "pdlf"):
        assert certify_af(band, method).status is not CellStatus.CERTIFIED
    r = bisect(band, BAND_TAU_Q, certifier=pdlf, max_cells=2, options=BisectOptions(refute=False), compare=False)
    assert r.intervals == () and r.n_solves == 2


# ------------------------------------------------------------------ the check can fail


def test_sampling_check_flags_a_certify_everything_certifier(paper_loop):
    """With the refuter off, a certifier that certifies every cell gets the whole range, and
    the sampling check finds the unstable loops in it (0.05 is unstable, Fig. 4)."""
    r = bisect(paper_loop, (0.01, 10.0), certifier=CertifyEverything(), options=BisectOptions(refute=False))
    assert r.intervals == ((0.01, 10.0),)
    check = unstable_samples(paper_loop, r.intervals, n_grid=8, n_random=4, n_plants=2, n_tau_v=4)
    assert check.counterexamples and check.worst[0] > 1
