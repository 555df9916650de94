"""Soundness of the main job: every certified τ_q interval lies inside the sampled stable set.

A certificate claims stability for every plant of the box, every 0 < τ_v ≤ τ̄_v and every
τ_q of its cell, so every closed loop sampled inside a certified interval must be
Hurwitz. The samples are drawn here, independently of dobcert.references.sampled: seeded τ_q points
(both ends of each interval, a geometric grid and log-uniform random points), the box's
vertices, seeded random box points and the actual plant, and a τ_v grid in (0, τ̄_v] —
a few thousand spectra of :func:`dobcert.closed_loop` per system. A single unstable
sample fails the test and is printed as the counterexample.

Systems: the paper example (Section 5 of Joo 2024), ``zero_dynamics()`` (zero dynamics +
PI controller) and ``triple()`` (ν = 3), at their shipped τ̄_v = 0.02 and the CLI's
default range [0.01, 10].
"""

import numpy as np
import pytest
from scipy.linalg import matrix_balance

import dobcert
from dobcert.search.intervals import bisect

SYSTEMS = ["paper", "zero_dynamics", "triple"]


def rounding_tol(A: np.ndarray) -> float:
    """Eigenvalue rounding of LAPACK's balanced eigensolver, ~ n·eps·‖D⁻¹AD‖ with D the
    balancing (numpy's eigvals balances), times 1e3 for the eigenvector conditioning: a
    larger positive real part is a real counterexample, not rounding. The implementable
    realization has entries ~1/τ_q^(l+ν) (‖A‖ ≈ 5e13 for triple() at τ_q = 0.01), but its
    balanced norm stays below ~1e3 for τ_q ≥ 0.01, so the tolerance stays ~1e-9."""
    return 1e3 * A.shape[0] * np.finfo(float).eps * np.linalg.norm(matrix_balance(A, permute=False)[0], 1)


def samples(loop, interval, rng, n_grid=12, n_random=12, n_plants=12, n_tau_v=8):
    lo, hi = interval
    taus = np.concatenate([[lo, hi], np.geomspace(lo, hi, n_grid), np.exp(rng.uniform(np.log(lo), np.log(hi), n_random))])
    names = [p.name for p in loop.plant.parameters]
    plants = loop.plant.vertices() + [loop.plant.point_from_fraction(dict(zip(names, rng.uniform(0, 1, len(names)))))
                                      for _ in range(n_plants)] + [loop.default_point()]
    tv = loop.tau_v_max
    tau_vs = np.concatenate([[tv], tv * np.geomspace(1e-3, 1.0, n_tau_v - 1)])
    return taus, plants, tau_vs


@pytest.fixture(scope="module", params=SYSTEMS)
def run(request):
    loop = getattr(dobcert.examples, request.param)()
    return loop, bisect(loop, (0.01, 10.0), method="pdlf")


@pytest.mark.slow
def test_certified_intervals_hold_no_unstable_sample(run):
    loop, result = run
    rng = np.random.default_rng(20241107)
    n_spectra, worst = 0, (-np.inf, None)
    for interval in result.intervals:
        taus, plants, tau_vs = samples(loop, interval, rng)
        for tq in taus:
            for pt in plants:
                for tv in tau_vs:
                    A = dobcert.closed_loop(loop, float(tq), float(tv), plant=pt)
                    alpha = float(np.linalg.eigvals(A).real.max())
                    n_spectra += 1
                    witness = (alpha, dict(tau_q=float(tq), tau_v=float(tv), plant=pt.to_dict()))
                    worst = max(worst, witness, key=lambda w: w[0])
                    assert alpha <= rounding_tol(A), (
                        f"{loop.name}: certified interval [{interval[0]:.6g}, {interval[1]:.6g}] holds an unstable "
                        f"closed loop: abscissa {alpha:.3g} at {witness[1]}")
    print(f"\n{loop.name}: certified {result.intervals}, {n_spectra} spectra, worst abscissa {worst[0]:.3g} "
          f"at {worst[1]}")
    assert result.intervals, f"{loop.name}: nothing certified, so nothing was checked"
    assert n_spectra >= 2000


@pytest.mark.slow
def test_certified_intervals_lie_inside_the_sampled_stable_set(run):
    """The same claim against dobcert.references.sampled's sampled stable set (another sampler: its own
    plants, τ_v grid and bisected ends), computed by the run itself."""
    loop, result = run
    stable = result.comparison.sampled_stable
    for lo, hi in result.intervals:
        assert any(a <= lo and hi <= b for a, b in stable), (
            f"{loop.name}: certified [{lo:.6g}, {hi:.6g}] is not inside the sampled stable set {stable}")
    print(f"\n{loop.name}: certified {result.intervals} inside sampled {stable}; ratios {result.ratios}")
