"""Lemma 1, exact (dobcert.references.lemma1) against eigenvalues of A_f and a case solved by hand."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dobcert
from dobcert.model.examples.synthetic import hurwitz_poly
from dobcert.model.loop import NominalModel, PlantBox, QFilter
from dobcert.references.lemma1 import af_exact

from strategies import loops

# Points of the g grid this close (relatively) to an interval end are not classified.
# Near a simple crossing g*, the crossing root of p_b moves at a finite speed
# |dλ/dg| = |∂p_b/∂g| / |p_b'(λ)|, so at |g − g*| = 1e-6·g* the abscissa of A_f is of
# order 1e-6 (times an O(1) factor for these filters: distinct roots in [0.5, 3], c_i of
# the size of a_i), some eight orders above the eigenvalue rounding (~1e-15·‖A_f‖·κ).
END_RTOL = 1e-6


def af_matrices(loop, gs):
    """A_f at every g of ``gs``, from the assembly (dobcert.reduced), not from Lemma 1.

    A_f (24) is affine in g, so two evaluations give it everywhere exactly:
    A_f(g) = A_f(g_n) + (g − g_n)/g_n · (A_f(2 g_n) − A_f(g_n)).
    """
    g_n = loop.nominal.g
    A0 = dobcert.reduced(loop, {"g": g_n}).A_f
    A1 = dobcert.reduced(loop, {"g": 2 * g_n}).A_f
    gs = np.asarray(gs)
    return A0[None] + ((gs - g_n) / g_n)[:, None, None] * (A1 - A0)[None]


def check_against_eigenvalues(loop):
    af = af_exact(loop)
    ends = [e for iv in af.g_intervals for e in iv if 0 < e < math.inf] + list(af.critical_points)
    top = 4 * max([loop.nominal.g, loop.plant.g[0, 1]] + ends)
    gs = np.unique(np.concatenate([np.geomspace(1e-3 * loop.nominal.g, top, 1500), np.linspace(top / 1500, top, 1500)]))
    keep = np.all([np.abs(gs - e) > END_RTOL * e for e in ends], axis=0) if ends else np.ones(gs.size, bool)
    gs = gs[keep]
    alpha = np.linalg.eigvals(af_matrices(loop, gs)).real.max(axis=1)
    inside = np.array([af.contains(g) for g in gs])
    bad_in = gs[inside & ~(alpha < 0)]
    bad_out = gs[~inside & ~(alpha > 0)]
    assert bad_in.size == 0, f"A_f not Hurwitz inside {af.g_intervals} at g = {bad_in[:5]}"
    assert bad_out.size == 0, f"A_f Hurwitz outside {af.g_intervals} at g = {bad_out[:5]}"
    # the nominal gain is always inside: p_b = p_a there
    assert af.contains(loop.nominal.g)
    return af


def with_qfilter(loop, a, c):
    return dataclasses.replace(loop, qfilter=QFilter(a=a, c=c))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), l=st.integers(1, 5), data=st.data())
def test_intervals_match_af_eigenvalues_on_random_qfilters(seed, l, data):
    """Random Hurwitz denominators (l ≤ 5) and numerators with c_i up to ±3 a_i, so that
    finite upper ends, positive lower ends and (rarely) several intervals all occur."""
    k = data.draw(st.integers(0, l - 1))
    rng = np.random.default_rng(seed)
    a = hurwitz_poly(rng, l)
    c = np.r_[a[0], rng.uniform(-3, 3, k) * np.maximum(a[1:k + 1], 1.0)]
    # ν = 1 base loop, so that any k ≤ l − 1 keeps l − k ≥ ν
    check_against_eigenvalues(with_qfilter(dobcert.examples.zero_dynamics(), a, c))


@settings(max_examples=25, deadline=None)
@given(loop=loops(max_l=5))
def test_intervals_match_af_eigenvalues_on_random_loops(loop):
    """The random loops of tests/strategies.py (dobcert.model.examples.synthetic)."""
    af = check_against_eigenvalues(loop)
    # Theorem 1's condition agrees with the intervals
    lo, hi = af.g_box
    assert af.box_inside == any(a < lo and hi < b for a, b in af.g_intervals)


def test_triple_by_hand():
    """dobcert.examples.triple(): p_b(s) = s³ + 3s² + 3s + g/g_n; Routh: a_2·a_1 > a_0, i.e.
    9 > g/g_n, and a_0 = g/g_n > 0. So the set is exactly (0, 9 g_n)."""
    loop = dobcert.examples.triple()
    af = af_exact(loop)
    assert af.g_intervals == [(0.0, 9.0 * loop.nominal.g)]
    assert af.box_inside  # g ∈ [0.5, 2]
    # the same with g_n = 2: (0, 18); the end is exact (a rational root), not a grid point
    nb = loop.nominal
    loop2 = dataclasses.replace(loop, nominal=NominalModel(g=2.0, F2=nb.F2))
    assert af_exact(loop2).g_intervals == [(0.0, 18.0)]


def test_paper_example():
    """Q = 1/(τs + 1)²: p_b = s² + 2s + g/g_n is Hurwitz for every g > 0 (Joo 2024, Sec. 5)."""
    af = af_exact(dobcert.examples.paper())
    assert af.g_intervals == [(0.0, math.inf)]
    assert af.box_inside


@pytest.mark.parametrize("g, inside", [((0.5, 8.999), True), ((0.5, 9.0), False), ((0.5, 12.0), False),
                                       ((9.5, 12.0), False), (3.0, True)])
def test_box_inside_is_exact_at_the_ends(g, inside):
    """The set is open: a g-box that reaches g = 9 of the triple example is not inside."""
    loop = dobcert.examples.triple()
    p = loop.plant
    box = PlantBox(nu=p.nu, g=g, F2=[tuple(r) if r[0] < r[1] else float(r[0]) for r in p.F2])
    loop = dataclasses.replace(loop, plant=box, actual=None)
    assert af_exact(loop).box_inside is inside


def test_finite_ends_from_the_numerator_by_hand():
    """p_a = s² + 3s + 2 (a = (2, 3)), g_n = 1, r = g − 1, c = (2, c_1):
    b_0 = 2 + 2r = 2g > 0 for every g > 0, and b_1 = 3 + c_1 r."""
    base = dobcert.examples.zero_dynamics()   # g_n = 1
    # c_1 = −2: b_1 = 5 − 2g > 0 iff g < 2.5 (finite upper end)
    assert af_exact(with_qfilter(base, (2.0, 3.0), (2.0, -2.0))).g_intervals == [(0.0, 2.5)]
    # c_1 = 4: b_1 = 4g − 1 > 0 iff g > 0.25 (positive lower end)
    assert af_exact(with_qfilter(base, (2.0, 3.0), (2.0, 4.0))).g_intervals == [(0.25, math.inf)]
    # c_1 = 2: b_1 = 2g + 1 > 0 always
    assert af_exact(with_qfilter(base, (2.0, 3.0), (2.0, 2.0))).g_intervals == [(0.0, math.inf)]


@pytest.mark.parametrize("a, c", [((33.19, 40.08, 17.24, 5.01), (33.19, 37.44, 10.71, -21.44)),
                                  ((109.35, 107.68, 72.86, 32.85, 8.46), (109.35, 87.22, -33.03, 4.45, -7.88))])
def test_disconnected_sets(a, c):
    """Two Q-filters (found by a random search) whose Lemma 1 set is two disjoint intervals:
    a one-parameter affine family of polynomials can leave and re-enter the Hurwitz set."""
    loop = with_qfilter(dobcert.examples.zero_dynamics(), a, c)
    af = check_against_eigenvalues(loop)
    assert len(af.g_intervals) == 2 and af.g_intervals[0][1] < af.g_intervals[1][0]
