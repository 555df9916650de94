"""A_f programs (Theorem 1) against Lemma 1's exact set and against eigenvalues of A_f
(24) on a g grid. triple: Lemma 1 by hand gives 0 < g/g_n < 9 (Routh, see its factory)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dobcert
from dobcert.lmi.af import af_matrices, certify_af
from dobcert.lmi.status import CellStatus
from dobcert.model.examples import synthetic


def grid_abscissa(loop, g_range, n=200):
    """Largest real part of eig(A_f(g)) over a g grid (from dobcert.reduced, independent of the LMI)."""
    gs = np.linspace(*g_range, n)
    return max(np.linalg.eigvals(dobcert.reduced(loop, {"g": g}).A_f).real.max() for g in gs)


def test_af_matrices_are_affine_in_g(paper_loop):
    Ac, Ar, (glo, ghi) = af_matrices(paper_loop)
    g = 2.7
    u = (g - (glo + ghi) / 2) / ((ghi - glo) / 2)
    np.testing.assert_allclose(Ac + u * Ar, dobcert.reduced(paper_loop, {"g": g}).A_f, atol=1e-12)


@pytest.mark.parametrize("method", ["common", "pdlf"])
@pytest.mark.parametrize("name", ["paper", "triple", "zero_dynamics"])
def test_builtin_boxes_certified_and_agree_with_lemma1(name, method):
    loop = dobcert.examples.BUILTIN[name]()
    cert = certify_af(loop, method)
    assert cert.status is CellStatus.CERTIFIED and cert.exact
    assert cert.lemma1_box_inside is True
    assert grid_abscissa(loop, cert.g_range) < 0


def test_triple_pdlf_reaches_lemma1s_end_common_does_not():
    """Lemma 1: A_f Hurwitz iff g < 9. pdlf certifies [0.5, 8.99]; the common P does not
    (measured: inconclusive), and neither certifies a range containing 9."""
    loop = dobcert.examples.triple()
    assert certify_af(loop, "pdlf", g_range=(0.5, 8.99)).status is CellStatus.CERTIFIED
    assert certify_af(loop, "common", g_range=(0.5, 8.99)).status is not CellStatus.CERTIFIED
    for method in ("common", "pdlf"):
        cert = certify_af(loop, method, g_range=(0.5, 9.5))
        assert cert.status is not CellStatus.CERTIFIED and cert.lemma1_box_inside is False
        assert grid_abscissa(loop, (0.5, 9.5)) > 0


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10**6), nu=st.integers(1, 3), k=st.integers(0, 1),
       lo=st.floats(0.05, 3.0), ratio=st.floats(1.0, 20.0))
def test_certified_ranges_are_hurwitz_on_a_grid(seed, nu, k, lo, ratio):
    loop = synthetic(seed=seed, nu=nu, k=k, l=nu + k)
    grange = (lo, lo * ratio)
    for method in ("common", "pdlf"):
        cert = certify_af(loop, method, g_range=grange)
        if cert.status is CellStatus.CERTIFIED:
            assert cert.lemma1_box_inside is True
            assert grid_abscissa(loop, grange, n=60) < 0


def test_injected_raising_solver_is_inconclusive(paper_loop):
    class Raising:
        name = "raising"

        def solve(self, problem):
            raise RuntimeError("boom")

    assert certify_af(paper_loop, "pdlf", solvers=[Raising()]).status is CellStatus.INCONCLUSIVE
