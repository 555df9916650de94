"""The Lyapunov step of the rounding-safe spectra (dobcert/core/spectra.py, step 4; issue 23).

It may only ever say "stable" for a Hurwitz matrix. These tests hold it against matrices
whose exact spectrum is known in rationals (tests/test_exact.py's construction) and against
50-digit mpmath, including unstable matrices that float64 calls stable, and check that it
is not vacuous: it settles the stiff samples that used to go to mpmath one by one.
"""

from __future__ import annotations

import sys
from pathlib import Path

import mpmath
import numpy as np
import pytest

from dobcert.core.spectra import lyapunov_certifies_stable, lyapunov_inertia, spectral_abscissae

from ..references.test_sampled import exact_nonnormal_matrix


def mp_real_parts(A: np.ndarray, dps: int = 50) -> list[float]:
    with mpmath.workdps(dps):
        return [float(mpmath.re(z)) for z in mpmath.eig(mpmath.matrix(A.tolist()), left=False, right=False)]


def mp_abscissa(A: np.ndarray, dps: int = 50) -> float:
    return max(mp_real_parts(A, dps))


@pytest.mark.parametrize("seed", range(6))
def test_exactly_known_unstable_defective_matrices_are_never_certified(seed):
    """Exact abscissa +2⁻²⁰ (a Jordan pair, integer couplings up to 64), and +2⁻²¹ after an
    exact shift: the certificate must fail on both, whatever float64's eigenvalues say."""
    A = exact_nonnormal_matrix(1, seed=seed)
    for M in (A, A - 2.0**-21 * np.eye(8)):
        assert not lyapunov_certifies_stable(M)
        assert lyapunov_inertia(M) in (None, 2)   # the Jordan pair: two eigenvalues at +2⁻²⁰ (+2⁻²¹)


def _near_marginal(rng, n, shift, coupling):
    """A non-normal matrix (eigenvector condition up to ~``coupling``², entries up to ~100·coupling)
    shifted so that its exact (50-digit) abscissa is about ``shift``."""
    S = np.eye(n) + np.triu(rng.standard_normal((n, n)) * coupling * 10.0 ** rng.uniform(-1, 0), 1)
    T = np.diag(-rng.uniform(0.1, 3.0, n)) + np.triu(rng.standard_normal((n, n)), 1) * coupling / 100
    A = S @ T @ np.linalg.inv(S)
    return A - (mp_abscissa(A) - shift) * np.eye(n)


@pytest.mark.parametrize("coupling, shifts", [(100.0, (-1e-6, -1e-9, 1e-9, 1e-6)),
                                              (1e4, (-1e-10, -1e-12, 1e-12, 1e-10))])
def test_never_certifies_an_unstable_matrix_against_mpmath(coupling, shifts):
    """200 seeded non-normal matrices with exact abscissa just either side of the axis: every
    certified one is Hurwitz in 50-digit arithmetic (the truth is taken on the float matrix
    itself, after the shift's rounding), every inertia given is the exact count of right
    half-plane eigenvalues, and the certificate is not vacuous."""
    rng = np.random.default_rng(20261218)
    certified = stable = 0
    for _ in range(200):
        A = _near_marginal(rng, int(rng.integers(3, 9)), float(rng.choice(shifts)), coupling)
        re = mp_real_parts(A)
        truth = max(re)
        stable += truth < 0
        k = lyapunov_inertia(A)
        if k is not None:   # a count, when given, is the exact one
            assert k == sum(x > 0 for x in re), (k, re, A.tolist())
        if lyapunov_certifies_stable(A):
            certified += 1
            assert truth < 0, (truth, A.tolist())
    assert stable > 50 and certified > stable // 2   # measured: 102 of 102 in both sets


def test_the_stiff_family_samples_no_longer_go_to_mpmath():
    """A 15-state family loop with 10 uncertain coefficients at τ_q = 1e-5 ≪ τ_v = 0.01
    (‖A‖ ~ 1e10, slow eigenvalues ~ −0.17): float64's bounds leave its spectra in doubt.
    The Lyapunov step settles them all as stable, as 50-digit mpmath agrees."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    family = pytest.importorskip("family")
    family_gen = pytest.importorskip("family_gen")
    pytest.importorskip("control")
    from dobcert.references.sampled import plant_samples
    from dobcert.systems.scan import DescriptorSpectra

    loop = family.build(family_gen.draw(family_gen.SHAPES[8], family_gen.SEED + 8000))   # a draw of shape f09
    ds = DescriptorSpectra(loop, plant_samples(loop, n_random=0)[:6], [0.01])
    e = np.ones(ds.M.shape[1])
    e[ds.n_slow:ds.n_slow + ds.n_fast] = 1e-5
    e[ds.n_slow + ds.n_fast:] = 0.01
    A = ds.M / e[None, :, None]
    r = spectral_abscissae(A)
    assert r.n_extended == 0 and r.n_lyapunov >= 1
    for Ai, v in zip(A, r.values):
        assert (v < 0) == (mp_abscissa(Ai) < 0)
