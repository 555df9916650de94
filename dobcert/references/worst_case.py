"""Worst-case search: local maximisation of the spectral abscissa over θ and τ_v.

**A necessary condition, not a certificate**, like :mod:`dobcert.references.sampled`:
seeded random plants do not find a thin unstable band of the box reliably (the ``gap``
example: Lemma 1's set is two intervals and the band between them is narrow), so the
sampled stable set can be optimistic. From the worst samples at one τ_q,
:func:`worst_case` maximises α(E(τ_q, τ_v)⁻¹ M(θ)) over the box θ and
log τ_v ∈ [log(TAU_V_MIN_RATIO·τ̄_v), log τ̄_v] with scipy's bounded L-BFGS-B, and
returns the maximiser as the witness (as robstab's worst-case uncertainty does); its
abscissa is re-decided beyond rounding by :func:`dobcert.core.spectra.spectral_abscissae`.

:func:`search_edges` moves each inner end of the sampled stable set inward while the
search finds an unstable point there, then bisects between the last unstable and the
first stable τ_q to the relative tolerance. The result only ever shrinks the sampled
set, and each moved end lies within a factor 1 + rtol of a witness found unstable.

Examples
--------
>>> import dobcert
>>> from dobcert.references.sampled import worst_abscissa
>>> loop = dobcert.examples.paper()
>>> w = worst_case(loop, 0.0535)
>>> w.abscissa >= worst_abscissa(loop, 0.0535).abscissa   # never below the samples it starts from
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from dobcert.core.serial import jsonable
from dobcert.core.spectra import spectral_abscissae
from dobcert.core.validate import check_positive
from dobcert.model.loop import DOBLoop, resolve_tau_v_max
from dobcert.model.physical import coefficient_loop
from dobcert.references.sampled import TAU_V_MIN_RATIO, SampledStability, Witness, _Sampler, plant_samples, tau_v_grid
from dobcert.systems.descriptor import descriptor

__all__ = ["worst_case", "worst_case_finder", "search_edges", "EdgeMove", "KIND"]

#: Label of every answer of this module.
KIND = "worst-case search (necessary condition, not a certificate)"


@dataclass(frozen=True)
class EdgeMove:
    """One inner end of the sampled stable set before (``sampled``) and after (``searched``)
    the worst-case search; ``witness`` is the unstable maximiser next to the new end (None
    when the search found nothing unstable at the sampled end, which then stays)."""

    side: str
    sampled: float
    searched: float
    witness: Witness | None = None

    def to_dict(self) -> dict:
        return jsonable({"kind": KIND, "side": self.side, "sampled": self.sampled, "searched": self.searched,
                         "witness": None if self.witness is None else self.witness.to_dict()})


class _Objective:
    """α(E⁻¹M(θ)) as a function of x = (θ as box fractions, log τ_v), at one τ_q."""

    def __init__(self, loop: DOBLoop, tau_q: float, tau_v_max: float):
        self.loop, self.tau_q = loop, float(tau_q)
        self.coef = coefficient_loop(loop)  # physical parameters: searched in J, b; M built in the enclosure's θ
        self.d = descriptor(self.coef)
        self.pars = loop.plant.parameters
        self.lo = np.array([p.lo for p in self.pars])
        self.span = np.array([p.hi - p.lo for p in self.pars])
        self.u_lo, self.u_hi = math.log(TAU_V_MIN_RATIO * tau_v_max), math.log(tau_v_max)

    def point(self, x: np.ndarray):
        """(the descriptor's θ, τ_v) at x; a physical point is mapped through its exact normal form."""
        theta = self.lo + np.clip(x[:-1], 0.0, 1.0) * self.span
        if self.coef is not self.loop:
            pt = self.loop.plant.make_point(dict(zip((p.name for p in self.pars), theta.tolist())))
            theta = self.coef.plant.theta(pt)
        return theta, float(math.exp(min(max(x[-1], self.u_lo), self.u_hi)))

    def __call__(self, x: np.ndarray) -> float:
        theta, tv = self.point(x)
        with np.errstate(all="ignore"):
            ev = np.linalg.eigvals(self.d.state_matrix(theta, self.tau_q, tv))
        a = float(ev.real.max()) if np.all(np.isfinite(ev)) else 0.0
        return -a * self.tau_q  # minimised; τ_q-scaled so that the steps are O(1)

    def witness(self, x: np.ndarray) -> Witness:
        theta, tv = self.point(x)
        A = self.d.state_matrix(theta, self.tau_q, tv)
        alpha = float(spectral_abscissae(A[None]).values[0])
        frac = {p.name: float(f) for p, f in zip(self.pars, np.clip(x[:-1], 0.0, 1.0))}
        plant = self.loop.plant.point_from_fraction(frac)
        return Witness(tau_q=self.tau_q, tau_v=tv, plant=plant.to_dict(), abscissa=alpha)


class _Searcher:
    """The samples and the descriptor of one loop, shared by the worst-case searches at many τ_q."""

    def __init__(self, loop: DOBLoop, tau_v_max: float | None = None, n_starts: int = 2, n_random: int = 16,
                 n_tau_v: int = 12, seed: int = 0, maxiter: int = 40):
        self.loop, self.tv = loop, resolve_tau_v_max(loop, tau_v_max)
        self.plants = plant_samples(loop, n_random=n_random, seed=seed)
        self.sampler = _Sampler(loop, self.plants, tau_v_grid(self.tv, n_tau_v))
        self.n_starts, self.maxiter = max(1, int(n_starts)), int(maxiter)

    def at(self, tau_q: float) -> Witness:
        from scipy.optimize import minimize

        tau_q = check_positive("tau_q", tau_q)
        s = self.sampler
        alpha = s.abscissae(np.array([float(tau_q)]))[0]          # (T, P)
        obj = _Objective(self.loop, tau_q, self.tv)
        best = s.witness(float(tau_q), alpha)
        bounds = [(0.0, 1.0)] * len(obj.pars) + [(obj.u_lo, obj.u_hi)]
        scale = np.where(obj.span > 0, obj.span, 1.0)
        for k in np.argsort(alpha, axis=None)[::-1][:self.n_starts]:
            t, p = np.unravel_index(int(k), alpha.shape)
            x0 = np.r_[(self.loop.plant.theta(self.plants[p]) - obj.lo) / scale, math.log(s.tau_vs[t])]
            res = minimize(obj, x0, method="L-BFGS-B", bounds=bounds, options={"maxiter": self.maxiter})
            w = obj.witness(res.x)
            if w.abscissa > best.abscissa:
                best = w
        return best


def worst_case(loop: DOBLoop, tau_q: float, *, tau_v_max: float | None = None, n_starts: int = 2,
               n_random: int = 16, n_tau_v: int = 12, seed: int = 0, maxiter: int = 40) -> Witness:
    """The largest spectral abscissa found at ``tau_q`` by L-BFGS-B over θ and τ_v.

    Starts from the ``n_starts`` worst (plant, τ_v) samples of
    :func:`~dobcert.references.sampled.plant_samples` × :func:`~dobcert.references.sampled.tau_v_grid`;
    the answer is never below the best sample. Stable iff ``abscissa < 0`` — a necessary
    condition only: a local maximiser may miss the global one.

    Examples
    --------
    >>> import dobcert
    >>> w = worst_case(dobcert.examples.gap(), 6e-4)   # inside the g band of Lemma 1's gap
    >>> 2.9 < w.plant["g"] < 3.2, w.abscissa > 0
    (True, True)
    """
    return _Searcher(loop, tau_v_max, n_starts, n_random, n_tau_v, seed, maxiter).at(tau_q)


def worst_case_finder(loop: DOBLoop, *, tau_v_max: float | None = None, seed: int = 0) -> Callable[[float], Witness]:
    """:func:`worst_case` at many τ_q of one loop, its samples and descriptor built once.

    Returns ``find(tau_q) -> Witness`` (the default settings of :func:`worst_case`).
    The driver's refuter probes with it the cells that reach past an end of the sampled set
    (:class:`dobcert.search.comparison.Refuter`).

    Examples
    --------
    >>> import dobcert
    >>> find = worst_case_finder(dobcert.examples.paper())
    >>> find(0.04).abscissa > 0, find(0.2).abscissa < 0     # the sampled lower end is about 0.0536
    (True, True)
    """
    return _Searcher(loop, tau_v_max, seed=seed).at


def _move(find, end: float, limit: float, rtol: float) -> tuple[float, Witness | None]:
    """Move ``end`` toward ``limit`` while ``find`` (the search) finds it unstable: steps of
    1 %, 2 %, 4 %, … inward, then bisection to ``rtol`` between the last unstable and the first stable τ_q."""
    w = find(end)
    if w is None:
        return end, None
    inward = limit > end
    bad, step = end, 0.01
    while True:
        x = bad * (1 + step) if inward else bad / (1 + step)
        if (x >= limit) if inward else (x <= limit):
            return limit, w  # the whole interval is unstable at the search's witnesses
        wx = find(x)
        if wx is None:
            good = x
            break
        bad, w, step = x, wx, 2 * step
    while max(good, bad) / min(good, bad) - 1 > rtol:
        m = math.sqrt(good * bad)
        wm = find(m)
        if wm is None:
            good = m
        else:
            bad, w = m, wm
    return good, w


def search_edges(loop: DOBLoop, sampled: SampledStability, **kw) -> tuple[SampledStability, tuple[EdgeMove, ...]]:
    """Move the inner ends of ``sampled.stable_intervals`` to where :func:`worst_case` finds
    them unstable; returns the shrunk :class:`SampledStability` and one :class:`EdgeMove` per end.

    Extra keywords go to :func:`worst_case`. An interval the search empties is dropped.

    Examples
    --------
    >>> import dobcert
    >>> from dobcert.references.sampled import sampled_stability
    >>> s = sampled_stability(dobcert.examples.paper(), (0.01, 10.0), n_random=4)
    >>> moved, edges = search_edges(dobcert.examples.paper(), s)
    >>> [e.side for e in edges], edges[0].searched >= edges[0].sampled
    (['lower'], True)
    """
    lo_range, hi_range = sampled.tau_q_range
    rtol = sampled.rtol
    searcher = _Searcher(loop, sampled.tau_v_max, **kw)

    def find(tau_q):
        w = searcher.at(tau_q)
        return w if w.abscissa >= 0 else None

    intervals, moves = [], []
    for lo, hi in sampled.stable_intervals:
        if lo > lo_range:
            new, w = _move(find, lo, hi, rtol)
            moves.append(EdgeMove("lower", lo, new, w))
            lo = new
        if hi < hi_range and lo < hi:
            new, w = _move(find, hi, lo, rtol)
            moves.append(EdgeMove("upper", hi, new, w))
            hi = new
        if lo < hi:
            intervals.append((float(lo), float(hi)))
    extra = [m.witness for m in moves if m.witness is not None]
    return replace(sampled, stable_intervals=intervals, witnesses=list(sampled.witnesses) + extra), tuple(moves)
