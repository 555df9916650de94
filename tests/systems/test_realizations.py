"""The closed-loop assembly: implementable form (6)–(9) vs descriptor form (27),
reduced system vs nominal loop, A_f vs Lemma 1, and the paper's Figs. 2 and 4."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

import dobcert
from dobcert.systems.realizations import closed_loop, descriptor, nominal_closed_loop, reduced

from strategies import loops


def match_spectra(A, B):
    """Largest distance between optimally paired eigenvalues of A and B, relative to
    the spectral radius (pairing by assignment, not by sorting: sorting complex numbers
    is unstable for near-equal real parts)."""
    ea, eb = np.linalg.eigvals(A), np.linalg.eigvals(B)
    cost = np.abs(ea[:, None] - eb[None, :])
    r, c = linear_sum_assignment(cost)
    return cost[r, c].max() / max(1.0, np.abs(ea).max())


# Tolerance: both matrices hold the same loop in coordinates related by the scaling (15)
# (entries up to 1/τ_q^l) and the swap of P_n⁻¹ and Q_q. Backward-stable eigensolvers
# give errors ~ n·eps·‖A‖·κ(V); for the random loops (distinct roots, τ ≥ 0.05, l ≤ 5)
# κ(V)‖A‖/ρ(A) stays below ~1e6, so 1e-7 relative leaves a wide margin while any
# wrong sign or gain in the assembly moves eigenvalues by O(1).
SPECTRUM_RTOL = 1e-7


@settings(max_examples=200, deadline=None)
@given(loop=loops(), tq=st.floats(0.05, 2.0), tv_frac=st.floats(0.05, 1.0), frac=st.floats(0, 1))
def test_implementable_and_descriptor_spectra_agree(loop, tq, tv_frac, frac):
    tv = tv_frac * loop.tau_v_max
    pt = loop.plant.point_from_fraction({p.name: frac for p in loop.plant.parameters})
    d = descriptor(loop)
    A = closed_loop(loop, tq, tv, pt)
    B = d.state_matrix(loop.plant.theta(pt), tq, tv)
    assert A.shape == B.shape == (loop.n_states, loop.n_states)
    assert match_spectra(A, B) < SPECTRUM_RTOL


def test_paper_spectra_agree(paper_loop):
    # The paper's Q = 1/(τs+1)² and actuator 1/(τ_v s+1)² have double poles, so
    # eigenvalues are only ~sqrt(eps)-conditioned: 1e-5 relative.
    d = descriptor(paper_loop)
    for pt in paper_loop.plant.vertices() + [paper_loop.actual]:
        for tq in (0.05, 0.1, 0.3, 1.0):
            A = closed_loop(paper_loop, tq, 0.02, pt)
            B = d.state_matrix(paper_loop.plant.theta(pt), tq, 0.02)
            assert match_spectra(A, B) < 1e-5


@settings(max_examples=50, deadline=None)
@given(loop=loops(), frac=st.floats(0, 1))
def test_descriptor_is_affine_in_theta(loop, frac):
    """M(θ) = M_0 + Σ θ_j M_j reproduces the matrix built directly at the point."""
    from dobcert.systems.realizations import _descriptor_raw

    pt = loop.plant.point_from_fraction({p.name: frac for p in loop.plant.parameters})
    M, _, _ = _descriptor_raw(loop, pt.g, pt.F1, pt.F2, pt.G)
    assert np.allclose(descriptor(loop).M(loop.plant.theta(pt)), M, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(loop=loops())
def test_reduced_system_is_the_nominal_closed_loop(loop):
    """F_s (23) restricted to (η, x, z̄) equals (4)+(5) written directly, and z is driven only."""
    for pt in loop.plant.vertices()[:4]:
        r = reduced(loop, pt)
        h, nu, nz, nzb = loop.controller.h, loop.plant.nu, loop.plant.nz, loop.nominal.nz
        keep = np.r_[0:h + nu, h + nu + nz:h + nu + nz + nzb]
        zi = np.arange(h + nu, h + nu + nz)
        A_nom = nominal_closed_loop(loop)[0]
        assert np.allclose(r.F_s[np.ix_(keep, keep)], A_nom, atol=1e-9, rtol=0)
        # the plant's own zero dynamics do not feed back into the nominal behaviour
        assert np.allclose(r.F_s[np.ix_(keep, zi)], 0, atol=1e-9)


def test_reduced_closed_forms_match_equations_md(paper_loop):
    """A_f (24), A_s, A_xq against the closed forms of docs/theory.md §3 (−C_v A_v⁻¹ B_v = 1)."""
    qf = paper_loop.qfilter
    Axi, Bxi, Cxi = qf.A(1.0), qf.B(), qf.C(1.0)
    for pt in paper_loop.plant.vertices():
        r = reduced(paper_loop, pt)
        rr = pt.g / paper_loop.nominal.g
        A_f = np.block([[Axi - rr * Bxi @ Cxi, rr * Bxi @ Cxi], [-Bxi @ Cxi, Axi + Bxi @ Cxi]])
        assert np.allclose(r.A_f, A_f, atol=1e-12)
        A = np.array([[0.0, 1.0], [0.0, 0.0]]); B = np.array([[0.0], [1.0]]); C = np.array([[1.0, 0.0]])
        A_s = A + B @ (pt.F2[None, :] - pt.g * paper_loop.controller.H * C)
        assert np.allclose(r.A_s, A_s, atol=1e-12)
        assert np.allclose(r.A_xq, pt.g * B @ np.hstack([-Cxi, Cxi]), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(loop=loops(), frac=st.floats(0, 1))
def test_af_eigenvalues_are_roots_of_pa_and_pb(loop, frac):
    """Lemma 1: spec(A_f) = roots(p_a) ∪ roots(p_b)."""
    pt = loop.plant.point_from_fraction({p.name: frac for p in loop.plant.parameters})
    qf = loop.qfilter
    a = qf.a.copy()
    b = a.copy()
    b[: qf.c.size] += (pt.g - loop.nominal.g) / loop.nominal.g * qf.c
    roots = np.concatenate([np.roots(np.r_[1.0, a[::-1]]), np.roots(np.r_[1.0, b[::-1]])])
    A_f = reduced(loop, pt).A_f
    assert match_spectra(A_f, np.diag(roots)) < 1e-6


@pytest.mark.parametrize("tau_q, stable", [(0.1, True), (0.2, True), (0.3, True), (0.06, True),
                                            (0.12, True), (0.05, False)])
def test_paper_figures_2_and_4(paper_loop, tau_q, stable):
    """Joo (2024) Figs. 2 and 4: τ_v = 0.02, actual plant g = 4, F2 = [0, −2]."""
    alpha = np.linalg.eigvals(dobcert.closed_loop(paper_loop, tau_q, 0.02)).real.max()
    assert (alpha < 0) == stable


def test_closed_loop_plant_argument(paper_loop):
    """Missing keys take the actual plant's values; the box centre when there is none."""
    A_actual = closed_loop(paper_loop, 0.1, 0.02)
    assert np.allclose(closed_loop(paper_loop, 0.1, 0.02, {"g": 4.0}), A_actual)
    assert not np.allclose(closed_loop(paper_loop, 0.1, 0.02, {"g": 1.0}), A_actual)
    import dataclasses
    no_actual = dataclasses.replace(paper_loop, actual=None)
    centre = paper_loop.plant.center()
    assert centre.g == 2.5 and centre.F2[1] == -2.5
    assert np.allclose(closed_loop(no_actual, 0.1, 0.02), closed_loop(paper_loop, 0.1, 0.02, centre))


def test_vertices_of_the_paper_box(paper_loop):
    got = sorted((v.g, v.F2[1]) for v in paper_loop.plant.vertices())
    assert got == [(1.0, -3.0), (1.0, -2.0), (4.0, -3.0), (4.0, -2.0)]
    assert descriptor(paper_loop).names == ("g", "F2[1]")
