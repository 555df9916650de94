"""What the soundness tests share: the sampling check, an independent boundary, a loop with an
unstable interior band.

Everything here computes closed-loop eigenvalues of the implementable realization
(6)–(9) (:func:`dobcert.closed_loop`), which is independent of the descriptor form (27)
the LMIs are written for, and of :mod:`dobcert.references.sampled`. A certifier that
shares a bug with its own check (a wrong vertex set in ``dobcert.lmi.structure``) is
caught only by such comparisons.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import matrix_balance

import dobcert
from dobcert.model.loop import PlantBox, QFilter


def rounding_tol(A: np.ndarray) -> float:
    """Eigenvalue rounding of LAPACK's balanced eigensolver, ~ n·eps·‖D⁻¹AD‖ with D the
    balancing (numpy's eigvals balances), times 1e3 for the eigenvector conditioning: a
    larger positive real part is a real counterexample, not rounding. The implementable
    realization has entries ~1/τ_q^(l+ν) (‖A‖ ≈ 5e13 for triple() at τ_q = 0.01), but its
    balanced norm stays below ~1e3 for τ_q ≥ 0.01, so the tolerance stays ~1e-9."""
    return 1e3 * A.shape[0] * np.finfo(float).eps * np.linalg.norm(matrix_balance(A, permute=False)[0], 1)


def pencil_abscissa(loop, tau_q: float, tau_v: float, plant) -> float:
    """Largest real part of the finite generalized eigenvalues of the descriptor pencil
    (M(θ), E(τ_q, τ_v)) of (27), by QZ (scipy.linalg.eigvals(M, E)): no inversion and no
    1/τ^(l+ν) entries. Used to confirm an unstable verdict of the implementable form,
    whose float64 entries reach 1e38 at τ_q ~ 2e-5, τ_v ~ 1e-11 and so are themselves
    rounded beyond use (measured on triple(): implementable float +60.0 and +0.21 even in
    78-digit mpmath on the rounded matrix; the pencil by QZ −0.49999, agreeing with 50-digit
    mpmath on E⁻¹M to 1e-15)."""
    from scipy.linalg import eigvals

    from dobcert.systems.realizations import descriptor

    d = descriptor(loop)
    pt = loop.point(plant)
    ev = eigvals(d.M(loop.plant.theta(pt)), np.diag(d.e_diag(float(tau_q), float(tau_v))))
    return float(np.real(ev[np.isfinite(ev)]).max())


def abscissa(loop, tau_q: float, tau_v: float, plant) -> float:
    return float(np.linalg.eigvals(dobcert.closed_loop(loop, float(tau_q), float(tau_v), plant)).real.max())


def samples(loop, interval, rng, n_grid=12, n_random=12, n_plants=12, n_tau_v=8, tau_v_max=None):
    """τ_q points (both ends, a geometric grid, log-uniform random points), plants (every box
    vertex, seeded random box points, the default point) and τ_v in (0, τ̄_v] (τ̄_v itself
    and a geometric grid down to 1e-3 τ̄_v)."""
    lo, hi = interval
    taus = np.concatenate([[lo, hi], np.geomspace(lo, hi, n_grid), np.exp(rng.uniform(np.log(lo), np.log(hi), n_random))])
    names = [p.name for p in loop.plant.parameters]
    plants = loop.plant.vertices() + [loop.plant.point_from_fraction(dict(zip(names, rng.uniform(0, 1, len(names)))))
                                      for _ in range(n_plants)] + [loop.default_point()]
    tv = loop.tau_v_max if tau_v_max is None else tau_v_max
    tau_vs = np.concatenate([[tv], tv * np.geomspace(1e-3, 1.0, n_tau_v - 1)])
    return taus, plants, tau_vs


@dataclasses.dataclass(frozen=True)
class SamplingCheck:
    """Outcome of :func:`unstable_samples`: how many spectra, the worst one, the counterexamples."""

    n_spectra: int
    worst: tuple
    counterexamples: tuple


def unstable_samples(loop, intervals, seed=20241107, tau_v_max=None, **kw) -> SamplingCheck:
    """Sample every interval claimed certified; a closed loop with abscissa above the
    rounding tolerance is a counterexample to the claim."""
    rng = np.random.default_rng(seed)
    n, worst, bad = 0, (-np.inf, None), []
    for interval in intervals:
        taus, plants, tau_vs = samples(loop, interval, rng, tau_v_max=tau_v_max, **kw)
        for tq in taus:
            for pt in plants:
                for tv in tau_vs:
                    A = dobcert.closed_loop(loop, float(tq), float(tv), plant=pt)
                    alpha = float(np.linalg.eigvals(A).real.max())
                    flagged = alpha > rounding_tol(A)
                    if flagged:   # confirm on the well-scaled pencil before calling it a counterexample
                        alpha = pencil_abscissa(loop, tq, tv, pt)
                    n += 1
                    where = dict(interval=tuple(interval), tau_q=float(tq), tau_v=float(tv), plant=pt.to_dict())
                    worst = max(worst, (alpha, where), key=lambda w: w[0])
                    if flagged and alpha > 0:
                        bad.append((alpha, where))
    return SamplingCheck(n, worst, tuple(bad))


def boundary(loop, lo: float, hi: float, tau_v_max=None, rtol: float = 1e-9) -> tuple[float, float]:
    """Bracket (unstable, stable) of the lowest stable τ_q in [lo, hi], by geometric bisection
    of the worst abscissa over the box vertices and a τ_v grid (τ̄_v and 40 geometric points
    down to 1e-4 τ̄_v). ``lo`` must be unstable and ``hi`` stable there.

    Instability on these samples is a fact, so every τ_q ≤ the first value is unstable;
    the second value is only sampled-stable (the box interior is not searched)."""
    tv = loop.tau_v_max if tau_v_max is None else tau_v_max
    tvs = np.concatenate([[tv], tv * np.geomspace(1e-4, 1.0, 40)])
    verts = loop.plant.vertices()

    def worst(tq):
        return max(abscissa(loop, tq, v, p) for p in verts for v in tvs)

    assert worst(lo) > 0 > worst(hi), "boundary(): lo must be unstable and hi stable"
    while hi / lo - 1 > rtol:
        m = np.sqrt(lo * hi)
        lo, hi = (m, hi) if worst(m) > 0 else (lo, m)
    return lo, hi


#: The band loop's τ̄_v and its τ_q range (measured with eigenvalues, re-checked by the tests):
#: there the box vertices are stable at every sampled τ_v ≤ τ̄_v and the band g ∈ (1.30, 1.60)
#: is not (abscissa +0.2 to +4).
BAND_TAU_V_MAX = 1e-6
BAND_TAU_Q = (1e-3, 1.8e-3)


def band_loop():
    """``zero_dynamics()`` with g ∈ [1, 1.9] (F1, F2 fixed) and a third-order Q-filter whose
    Lemma 1 set is (0, 1.302) ∪ (1.597, ∞): both box vertices are A_f-stable, the band
    between is not, so for small τ_q the vertex loops are stable and the band loops are not.

    Construction: with g_n = 1 and r = g − 1, p_b(s) = s³ + b_2 s² + b_1 s + b_0 with
    b_0 = a_0 (1 + r), b_i = a_i + c_i r. Routh: b_2 b_1 − b_0 = β² r² + (4β − a_0) r + 4 − a_0
    for a_1 = a_2 = 2, c_1 = c_2 = β, a convex quadratic; β = 0.819, a_0 = 3.879 put its
    roots near r = 0.3 and 0.6 (``dobcert af`` gives the set exactly)."""
    base = dobcert.examples.zero_dynamics()
    beta, a0 = 0.819, 3.879
    loop = dataclasses.replace(base, qfilter=QFilter(a=(a0, 2.0, 2.0), c=(a0, beta, beta)),
                               plant=PlantBox(nu=1, g=(1.0, 1.9), F1=(0.8,), F2=(-1.0,), G=(1.0,), S=[[-2.0]]),
                               actual=None)
    return loop.with_tau_v_max(BAND_TAU_V_MAX)
