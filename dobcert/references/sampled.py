"""Sampled stability: closed-loop eigenvalues at sampled plants and τ_v values.

**A necessary condition, not a certificate.** Every number here is the spectral
abscissa of the exact closed loop at one sampled point (τ_q, τ_v, plant). An unstable
sample refutes robust stability and is reported as a :class:`Witness`; stable samples
certify nothing about the points between them (docs/design.md, "Three kinds of answer").
A certified interval must lie inside :attr:`SampledStability.stable_intervals`.

What is sampled: every vertex of the box, ``n_random`` seeded uniform box points and the
actual plant (:func:`plant_samples`); ``n_tau_v`` geometric τ_v from TAU_V_MIN_RATIO·τ̄_v
to τ̄_v itself (:func:`tau_v_grid`; both regimes τ_v ≪ τ_q and Remark 1's τ_q ≪ τ_v); a
geometric τ_q grid, each verdict change bisected to the relative tolerance ``rtol``.

The matrix
----------
The implementable closed loop A_cl(τ_q, τ_v, θ) of :func:`dobcert.closed_loop` ((1)–(3),
(5), (6)–(9)) has the same eigenvalues as the descriptor form (17)–(18)/(27),
``E(τ_q, τ_v)⁻¹ M(θ)``, because the two differ only by the state scaling (15) and by
swapping two LTI blocks in series ((6)–(7) vs (11)–(12)), which preserves the
characteristic polynomial (the assembly test-suite checks the spectra agree). The
descriptor form is used because it is much better scaled (entries O(1/τ) instead of
O(1/τ_q^(l+ν))) and because M(θ) = M_0 + Σ θ_j M_j is built once per plant; the spectra of
all samples are then computed by one batched ``np.linalg.eigvals`` call on a stacked
(K, N, N) array.

Rounding: each spectrum is decided beyond eigenvalue rounding by
:func:`dobcert.core.spectra.spectral_abscissae`; no unstable verdict is taken from a float64
sign alone, and what cannot be resolved counts as not stable.

Examples
--------
>>> import dobcert
>>> s = sampled_stability(dobcert.examples.paper(), (0.01, 10.0), n_random=4)
>>> [(round(lo, 3), hi) for lo, hi in s.stable_intervals]
[(0.054, 10.0)]
>>> s.witnesses[0].abscissa > 0
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from dobcert.core.serial import jsonable
from dobcert.core.spectra import AMBIGUOUS_FACTOR, BACKWARD_FACTOR, MP_DPS, Abscissae, spectral_abscissae  # noqa: F401 (re-exported)
from dobcert.core.text import format_intervals
from dobcert.core.validate import check_count, check_fraction, check_positive, check_range
from dobcert.model.loop import DOBLoop, PlantPoint, resolve_tau_v_max
from dobcert.model.physical import is_physical
from dobcert.systems.scan import DescriptorSpectra, scan_tau_q

__all__ = [
    "Witness",
    "SampledStability",
    "Abscissae",
    "spectral_abscissae",
    "plant_samples",
    "tau_v_grid",
    "worst_abscissa",
    "sampled_stability",
    "AMBIGUOUS_FACTOR",
    "BACKWARD_FACTOR",
    "MP_DPS",
    "TAU_V_MIN_RATIO",
]

#: The smallest sampled τ_v is TAU_V_MIN_RATIO·τ̄_v.
TAU_V_MIN_RATIO = 1e-3


@dataclass(frozen=True)
class Witness:
    """One sample: the closed loop at (τ_q, τ_v, plant) has spectral abscissa ``abscissa``.

    Stable iff ``abscissa < 0``. Reproduce it with
    ``dobcert.model.loop.spectral_abscissa(dobcert.closed_loop(loop, w.tau_q, w.tau_v, w.plant))``.
    """

    tau_q: float
    tau_v: float
    plant: dict = field(hash=False)
    abscissa: float

    @property
    def stable(self) -> bool:
        return self.abscissa < 0

    def to_dict(self) -> dict:
        return jsonable({"tau_q": self.tau_q, "tau_v": self.tau_v, "plant": dict(self.plant), "abscissa": self.abscissa})


@dataclass(frozen=True)
class SampledStability:
    """Result of :func:`sampled_stability`: a necessary condition, **not** a certificate.

    Attributes
    ----------
    stable_intervals : list of (float, float)
        τ_q intervals on which every sample was stable. Inner ends were refined by
        bisection: each lies within a factor (1 + rtol) of a sample found unstable, on
        the stable side; an interval that reaches an end of ``tau_q_range`` keeps that end.
    witnesses : list of Witness
        One per unstable region (a maximal run of unstable τ_q samples): its worst sample.
    tau_q_range : (float, float)
    tau_v_max : float
    rtol : float
        Relative tolerance of the bisected ends.
    n_spectra : int
        Closed-loop spectra computed.
    n_plants, n_tau_v : int
        Plant samples and τ_v samples per τ_q.
    n_extended : int
        Samples whose verdict needed the extended-precision recomputation.
    n_marginal : int
        Samples that neither float64 nor extended precision could resolve (counted as not stable).
    n_lyapunov : int
        Samples in doubt after the eigenvalue bounds that a verified Lyapunov certificate
        proved stable, without the extended-precision recomputation.
    """

    stable_intervals: list
    witnesses: list
    tau_q_range: tuple
    tau_v_max: float
    rtol: float
    n_spectra: int
    n_plants: int
    n_tau_v: int
    n_extended: int = 0
    n_marginal: int = 0
    n_lyapunov: int = 0

    @property
    def kind(self) -> str:
        """Always ``"sampled (necessary condition, not a certificate)"``."""
        return "sampled (necessary condition, not a certificate)"

    def is_stable(self, tau_q: float) -> bool:
        """True iff tau_q lies in one of the sampled-stable intervals (closed)."""
        return any(lo <= tau_q <= hi for lo, hi in self.stable_intervals)

    def to_dict(self) -> dict:
        """JSON-ready, labelled as the necessary condition it is."""
        return jsonable({"kind": self.kind, "stable_intervals": [list(iv) for iv in self.stable_intervals],
                         "witnesses": [w.to_dict() for w in self.witnesses], "tau_q_range": list(self.tau_q_range),
                         "tau_v_max": self.tau_v_max, "rtol": self.rtol, "n_spectra": self.n_spectra,
                         "n_plants": self.n_plants, "n_tau_v": self.n_tau_v, "n_extended": self.n_extended,
                         "n_marginal": self.n_marginal, "n_lyapunov": self.n_lyapunov})

    def __repr__(self) -> str:
        return (f"SampledStability(stable={format_intervals(self.stable_intervals)}, witnesses={len(self.witnesses)}, "
                f"tau_v_max={self.tau_v_max:g}, spectra={self.n_spectra}; necessary condition only)")


# --------------------------------------------------------------------------- samples


def plant_samples(loop: DOBLoop, n_random: int = 16, seed: int = 0) -> list[PlantPoint]:
    """The sampled plants: box vertices, seeded uniform random points, the actual plant.

    Parameters
    ----------
    loop : DOBLoop
    n_random : int
        Random points drawn uniformly in the box (none when the box is a single point).
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    list of PlantPoint
        Vertices first (binary order), then the random points, then ``loop.actual``.

    Raises
    ------
    ModelError
        If ``n_random`` is negative.

    Examples
    --------
    >>> import dobcert
    >>> len(plant_samples(dobcert.examples.paper(), n_random=3))   # 4 vertices + 3 + actual
    8
    """
    n_random = check_count("n_random", n_random, 0)
    box = loop.plant
    pts = list(box.vertices())
    if is_physical(box):  # physical parameters: the midpoints of the box's edges too
        pts += box.edge_points()
    names = [p.name for p in box.parameters]
    if names:
        rng = np.random.default_rng(seed)
        for frac in rng.uniform(size=(n_random, len(names))):
            pts.append(box.point_from_fraction(dict(zip(names, frac.tolist()))))
    if loop.actual is not None:
        pts.append(loop.actual)
    return pts


def tau_v_grid(tau_v_max: float, n: int = 12) -> np.ndarray:
    """``n`` geometric τ_v values from ``TAU_V_MIN_RATIO·τ̄_v`` to τ̄_v (both included).

    Examples
    --------
    >>> tau_v_grid(0.02, 3)
    array([2.00000000e-05, 6.32455532e-04, 2.00000000e-02])
    """
    tau_v_max = check_positive("tau_v_max", tau_v_max)
    n = check_count("n_tau_v", n, 1)
    if n == 1:
        return np.array([float(tau_v_max)])
    return np.geomspace(TAU_V_MIN_RATIO * tau_v_max, tau_v_max, n)


class _Sampler(DescriptorSpectra):
    """The scanner's spectra, plus the worst sample of one τ_q as a :class:`Witness`."""

    def witness(self, tau_q: float, alpha_tp: np.ndarray) -> "Witness":
        t, p = np.unravel_index(int(np.argmax(alpha_tp)), alpha_tp.shape)
        return Witness(tau_q=float(tau_q), tau_v=float(self.tau_vs[t]), plant=self.plants[p].to_dict(),
                       abscissa=float(alpha_tp[t, p]))


def _plants(loop: DOBLoop, plants: Sequence[Mapping | PlantPoint] | Mapping | PlantPoint | None, n_random: int,
            seed: int) -> list[PlantPoint]:
    if plants is None:
        return plant_samples(loop, n_random=n_random, seed=seed)
    if isinstance(plants, (Mapping, PlantPoint)):
        plants = [plants]
    return [loop.point(p) for p in plants]


def worst_abscissa(loop: DOBLoop, tau_q: float, *, tau_v_max: float | None = None,
                   plants: Sequence | None = None, n_tau_v: int = 12, n_random: int = 16, seed: int = 0) -> Witness:
    """The worst (largest) closed-loop spectral abscissa at one τ_q over plants and τ_v.

    A necessary condition: the loop is robustly stable at this τ_q only if the returned
    abscissa is negative; a negative value certifies nothing between the samples.

    Parameters
    ----------
    loop : DOBLoop
    tau_q : float
        Q-filter time constant, > 0.
    tau_v_max : float, optional
        τ̄_v (default: the loop's). τ_v runs over :func:`tau_v_grid` ``(tau_v_max, n_tau_v)``.
    plants : sequence of mappings or PlantPoint, optional
        Default: :func:`plant_samples` ``(loop, n_random, seed)``.
    n_tau_v, n_random, seed : int

    Returns
    -------
    Witness
        The sample with the largest abscissa (stable iff ``abscissa < 0``).

    Raises
    ------
    ModelError
        If tau_q or tau_v_max is not a positive number.

    Examples
    --------
    >>> import dobcert
    >>> w = worst_abscissa(dobcert.examples.paper(), 0.05, plants=[None])   # the actual plant, Fig. 4
    >>> w.tau_v, w.abscissa > 0
    (0.02, True)
    """
    tq = check_positive("tau_q", tau_q)
    s = _Sampler(loop, _plants(loop, plants, n_random, seed), tau_v_grid(resolve_tau_v_max(loop, tau_v_max), n_tau_v))
    return s.witness(tq, s.abscissae(np.array([tq]))[0])


def sampled_stability(loop: DOBLoop, tau_q_range: tuple[float, float] = (0.01, 10.0), *,
                      tau_v_max: float | None = None, n_random: int = 16, n_tau_v: int = 12, n_grid: int = 48,
                      rtol: float = 1e-3, seed: int = 0, plants: Sequence | None = None) -> SampledStability:
    """τ_q intervals on which every sampled closed loop is stable (a necessary condition).

    For every τ_q of a geometric grid over ``tau_q_range``, the worst spectral abscissa
    over the plant samples and the τ_v grid decides "all stable" or "unstable"; each
    grid step where the verdict changes is bisected (geometric midpoints, all steps in
    one batch per round) until its end points differ by a factor of at most 1 + rtol.

    Parameters
    ----------
    loop : DOBLoop
    tau_q_range : (float, float)
        0 < lo < hi.
    tau_v_max : float, optional
        τ̄_v (default: the loop's).
    n_random : int
        Random box points besides the vertices and the actual plant (:func:`plant_samples`).
    n_tau_v : int
        τ_v samples (:func:`tau_v_grid`).
    n_grid : int
        Geometric τ_q grid points (>= 2). An unstable region narrower than a grid step
        can be missed: this is sampling.
    rtol : float
        Relative tolerance of the refined interval ends.
    seed : int
    plants : sequence, optional
        Explicit plant points instead of :func:`plant_samples`.

    Returns
    -------
    SampledStability
        ``stable_intervals``, one ``Witness`` per unstable region, and the sample counts.

    Raises
    ------
    ModelError
        On a bad range, tolerance, or count.

    Examples
    --------
    >>> import dobcert
    >>> s = sampled_stability(dobcert.examples.paper(), (0.03, 0.3), plants=[None], n_grid=8)
    >>> lo, hi = s.stable_intervals[0]
    >>> 0.05 < lo < 0.06, hi   # Fig. 4 (actual plant, τ_v up to 0.02): 0.05 unstable, 0.06 stable
    (True, 0.3)
    """
    lo, hi = check_range("tau_q_range", tau_q_range)
    rtol = check_fraction("rtol", rtol)
    tv = resolve_tau_v_max(loop, tau_v_max)
    pts = _plants(loop, plants, n_random, seed)
    s = _Sampler(loop, pts, tau_v_grid(tv, n_tau_v))

    scan = scan_tau_q(s, (lo, hi), n_grid=n_grid, rtol=rtol)
    intervals, witnesses = [], []
    for stable, a, b in scan.runs():
        if stable:
            intervals.append((a, b))
        else:  # the worst evaluated sample of the unstable run
            region = {t: v for t, v in scan.seen.items() if a <= t <= b and v.max() >= 0}
            t_w = max(region, key=lambda t: region[t].max())
            witnesses.append(s.witness(t_w, region[t_w]))
    return SampledStability(stable_intervals=intervals, witnesses=witnesses, tau_q_range=(lo, hi), tau_v_max=tv,
                            rtol=float(rtol), n_spectra=s.n_spectra, n_plants=len(pts), n_tau_v=s.tau_vs.size,
                            n_extended=s.n_extended, n_marginal=s.n_marginal, n_lyapunov=s.n_lyapunov)
