"""The references beside a certified set: Theorem 2's interval, the sampled set, and
the conservatism figures; and the refuter that lets the driver skip cells the sampled
analysis has already shown to hold an unstable τ_q (a necessary condition, so a skipped
cell could never have been certified: soundness is untouched, only solves are saved).

Examples
--------
>>> c = Comparison(None, "empty", ((0.0535, 10.0),), 0, 0.0, 0.0)
>>> conservatism(((0.0537, 10.0),), c)["certified_lower"]  # doctest: +ELLIPSIS
1.003...
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from dobcert.core.spectra import spectral_abscissae
from dobcert.model.loop import DOBLoop
from dobcert.model.physical import coefficient_loop

if TYPE_CHECKING:
    from dobcert.systems.descriptor import Descriptor

__all__ = ["Comparison", "reference_answers", "conservatism", "interval_ratios", "refute_cell", "Refuter"]


@dataclass(frozen=True)
class Comparison:
    """The two references of a run: Theorem 2's interval and the sampled stable set.

    ``analytic_interval`` is ``None`` exactly when Theorem 2 gives no interval at this τ̄_v;
    ``analytic_reason`` then says which condition emptied it. ``sampled_stable`` is the
    seeded-sample set after the worst-case search moved its inner ends
    (:func:`dobcert.references.worst_case.search_edges`, one
    :class:`~dobcert.references.worst_case.EdgeMove` per end in ``worst_case``);
    ``sampled_seeded`` is the set before it. Both are necessary conditions only.
    """

    analytic_interval: tuple[float, float] | None
    analytic_reason: str
    sampled_stable: tuple[tuple[float, float], ...]
    n_spectra: int
    analytic_time: float
    sampled_time: float
    worst_case: tuple = ()
    sampled_seeded: tuple = ()


class Refuter:
    """Cheap answers from the sampled set: may a cell hold stable τ_q, and a witness
    that it holds an unstable one. Witnesses are re-checked before they are used.

    Used by the bisection driver (:func:`dobcert.search.intervals.bisect`), the batch
    records' re-check and :func:`dobcert.batch.design.design`'s refuted cells: a witness
    (:meth:`confirms`) is an unstable sample whose spectral abscissa is re-computed on the
    descriptor form (27) before a cell is called refuted.

    Parameters
    ----------
    loop : DOBLoop
    tau_v_max : float
    stable : sequence of (lo, hi)
        The sampled stable τ_q set (widened by 2 ``sampled_rtol`` on each side).
    witnesses : sequence, optional
        Known unstable samples; only those that re-check are kept (``known``).
    sampled_rtol : float
    find : callable, optional
        ``find(tau_q)`` → a sample (default: the worst sampled abscissa at τ_q).
    probe : callable, optional
        ``probe(tau_q)`` → a sample, for a cell that reaches past an end of the sampled set
        by less than the widening (so no part of it lies outside the widened set): the
        cell's end beyond the sampled end is searched, and an unstable answer refutes the
        cell. Default: the worst-case search (:func:`~dobcert.references.worst_case.worst_case_finder`),
        built on first use. Such a cell holds τ_q the sampled analysis did not find stable;
        without the probe it would be solved, and a solver spends its whole plan and the box
        partition on a cell that holds an unstable plant.

    Examples
    --------
    >>> import dobcert
    >>> r = Refuter(dobcert.examples.paper(), 0.02, [(0.05, 1.0)])
    >>> r.may_be_stable(0.1, 0.2), r.may_be_stable(2.0, 3.0)
    (True, False)

    A cell reaching 0.05 % past the paper example's sampled lower end (0.05356), inside the
    widening, is refuted by the probe at its lower end:

    >>> r = Refuter(dobcert.examples.paper(), 0.02, [(0.05356, 10.0)])
    >>> w = r.witness(0.05353, 0.056)
    >>> w.tau_q, w.abscissa > 0
    (0.05353, True)
    """

    def __init__(self, loop: DOBLoop, tau_v_max: float, stable: Sequence[tuple[float, float]],
                 witnesses: Sequence = (), sampled_rtol: float = 1e-3, find: Callable | None = None,
                 probe: Callable | None = None):
        self.loop, self.tau_v_max = loop, tau_v_max
        self.find = find or self._worst
        self._probe = probe
        self.sampled = [(float(lo), float(hi)) for lo, hi in stable]
        self._descriptor: Descriptor | None = None  # built on the first recheck
        # Each sampled end is known to sampled_rtol; widen the stable set by twice that so
        # that "outside" means unstable at a sample, not merely near the boundary.
        pad = 1.0 + 2.0 * sampled_rtol
        self.stable = [(lo / pad, hi * pad) for lo, hi in stable]
        self.known = [w for w in witnesses if self._recheck(w)]

    def may_be_stable(self, a: float, b: float) -> bool:
        return any(lo < b and hi > a for lo, hi in self.stable)

    def _unstable_parts(self, a: float, b: float) -> list[tuple[float, float]]:
        parts, x = [], a
        for lo, hi in sorted(self.stable):
            if hi <= x or lo >= b:
                continue
            if lo > x:
                parts.append((x, lo))
            x = max(x, hi)
        if x < b:
            parts.append((x, b))
        return [p for p in parts if p[1] > p[0]]

    def _recheck(self, w) -> bool:
        """Is the witness's closed loop unstable beyond eigenvalue rounding?

        Recomputed from the descriptor form (27), E⁻¹M(θ), whose spectrum equals the
        implementable loop's (tests/systems/test_realizations.py) and whose entries stay ~1/τ: the
        implementable realization has entries ~1/τ_q^(l+ν) and loses digits for small τ_q.
        """
        from dobcert.systems.descriptor import descriptor

        if not (0 < w.tau_v <= self.tau_v_max * (1 + 1e-12) and w.tau_q > 0):
            return False
        if self._descriptor is None:
            self._descriptor = descriptor(self.loop)
        d = self._descriptor
        coef = coefficient_loop(self.loop)  # physical parameters: θ of the enclosure the descriptor is in
        M = d.M(coef.plant.theta(self.loop.point(w.plant)))
        e = d.e_diag(w.tau_q, w.tau_v)
        # The package's one sign rule (dobcert.core.spectra), with A⁻¹ = M⁻¹E for stiff
        # samples; only a resolved positive abscissa confirms the witness (a marginal one
        # would only cost completeness: the cell is then solved, never wrongly skipped).
        ab = spectral_abscissae((M / e[:, None])[None], inverse=np.linalg.solve(M, np.diag(e))[None])
        return bool(ab.values[0] > 0 and ab.n_marginal == 0)

    def confirms(self, w) -> bool:
        """Is ``w`` (a :class:`~dobcert.references.sampled.Witness`) unstable when recomputed? The
        check every witness passes before it refutes a cell, also used on a record's witnesses."""
        return self._recheck(w)

    def _worst(self, tau_q: float):
        from dobcert.references.sampled import worst_abscissa

        return worst_abscissa(self.loop, tau_q, tau_v_max=self.tau_v_max)

    def probe(self, tau_q: float):
        """The probe's sample at ``tau_q`` (the worst-case search unless one was given)."""
        if self._probe is None:
            from dobcert.references.worst_case import worst_case_finder

            self._probe = worst_case_finder(self.loop, tau_v_max=self.tau_v_max)
        return self._probe(tau_q)

    def _past_ends(self, a: float, b: float) -> list[float]:
        """The ends of [a, b] that lie past an end of the (unwidened) sampled set, on a side
        where the cell overlaps that interval: a below its lower end, b above its upper end."""
        out = []
        for lo, hi in self.sampled:
            if lo < b and hi > a:
                out += [a] if a < lo else []
                out += [b] if b > hi else []
        return sorted(set(out))

    def witness(self, a: float, b: float):
        """A re-checked unstable sample with τ_q in [a, b], or ``None`` (proves nothing).

        In order: a known witness in the cell; the sample ``find`` gives at the middle of
        the widest part of the cell outside the widened sampled set; the probe at the
        cell's ends past the sampled ends (when no part lies outside the widened set)."""
        for w in self.known:
            if a <= w.tau_q <= b:
                return w
        parts = self._unstable_parts(a, b)
        if parts:
            lo, hi = max(parts, key=lambda p: p[1] / p[0])
            asks: list[tuple[Callable, float]] = [(self.find, math.sqrt(lo * hi))]
        else:
            asks = [(self.probe, t) for t in self._past_ends(a, b)]
        for ask, tau_q in asks:
            w = ask(tau_q)
            if self._recheck(w):
                self.known.append(w)
                return w
        return None


def reference_answers(loop: DOBLoop, tau_q_range, options):
    """Theorem 2's interval and the sampled stable set; returns (Comparison, SampledStability)."""
    from dobcert.references.sampled import sampled_stability
    from dobcert.references.theorem2 import analytic_bounds
    from dobcert.references.worst_case import search_edges

    t0 = time.perf_counter()
    ab = analytic_bounds(loop)
    t1 = time.perf_counter()
    kw = {k: getattr(options, k) for k in ("n_random", "n_tau_v", "n_grid") if getattr(options, k) is not None}
    seeded = sampled_stability(loop, tau_q_range=tau_q_range, tau_v_max=loop.tau_v_max, seed=options.seed, **kw)
    moves: tuple = ()
    ss = seeded
    if getattr(options, "worst_case", True):
        wkw = {k: getattr(options, k) for k in ("n_random", "n_tau_v") if getattr(options, k) is not None}
        ss, moves = search_edges(loop, seeded, seed=options.seed, **wkw)
    t2 = time.perf_counter()
    iv = None if ab.interval is None else (float(ab.interval[0]), float(ab.interval[1]))
    comp = Comparison(iv, str(ab.reason), tuple((float(a), float(b)) for a, b in ss.stable_intervals),
                      int(seeded.n_spectra), t1 - t0, t2 - t1, worst_case=moves,
                      sampled_seeded=tuple((float(a), float(b)) for a, b in seeded.stable_intervals))
    return comp, ss


def interval_ratios(intervals, comparison: Comparison | None) -> tuple[tuple[float | None, float | None], ...]:
    """(lower, upper) end over the sampled ends, one pair per interval of a union.

    Each interval is compared with the sampled stable interval that contains its
    geometric centre (as :func:`conservatism` does for the widest one); ``(None, None)``
    when there is none, and an empty tuple for an empty set: an empty set has no ratio.

    Examples
    --------
    >>> c = Comparison(None, "", ((0.01, 0.02), (0.05, 10.0)), 0, 0.0, 0.0)
    >>> [(round(a, 3), round(b, 3)) for a, b in interval_ratios(((0.011, 0.02), (0.06, 10.0)), c)]
    [(1.1, 1.0), (1.2, 1.0)]
    >>> interval_ratios((), c)
    ()
    """
    out = []
    for lo, hi in intervals:
        mid = math.sqrt(lo * hi)
        ref = next(((a, b) for a, b in (comparison.sampled_stable if comparison else ()) if a <= mid <= b), None)
        out.append((None, None) if ref is None else (lo / ref[0], hi / ref[1]))
    return tuple(out)


def refute_cell(loop: DOBLoop, cell: tuple[float, float], tau_v_max: float | None = None, *, seed: int = 0):
    """A re-checked unstable sampled plant in one τ_q cell, or ``None`` when sampling finds none.

    The driver's refuter (:class:`Refuter`, as :func:`dobcert.search.intervals.bisect`
    uses it) on the sampled set over the cell itself: box vertices, seeded random
    points and the actual plant, τ_v up to τ̄_v. A returned witness is re-checked from
    the descriptor form (27) beyond eigenvalue rounding, so no certificate can exist for
    the cell; ``None`` proves nothing (sampling is a necessary condition).

    Examples
    --------
    >>> import dobcert
    >>> w = refute_cell(dobcert.examples.paper(), (0.04, 0.05))     # below the sampled boundary 0.05356
    >>> 0.04 <= w.tau_q <= 0.05 and w.abscissa > 0
    True
    >>> refute_cell(dobcert.examples.paper(), (0.1, 0.12)) is None
    True
    """
    from dobcert.references.sampled import sampled_stability

    if tau_v_max is not None:
        loop = loop.with_tau_v_max(tau_v_max)
    a, b = (float(cell[0]), float(cell[1]))
    if a == b:   # a point cell: its worst sample is the only candidate
        w = Refuter(loop, loop.tau_v_max, ()).find(a)
        return w if Refuter(loop, loop.tau_v_max, (), witnesses=[w]).known else None
    ss = sampled_stability(loop, (a, b), tau_v_max=loop.tau_v_max, seed=seed)
    return Refuter(loop, loop.tau_v_max, ss.stable_intervals, ss.witnesses).witness(a, b)


def conservatism(intervals, comparison: Comparison | None) -> dict:
    """Ratios certified/sampled and analytic/sampled of lower and upper ends.

    The certified (and analytic) interval is compared with the sampled stable interval
    that contains its geometric centre; a ratio is ``None`` when there is nothing to compare.
    Lower ratios are ≥ 1 and upper ratios ≤ 1 when the answers are consistent.
    """
    out = {"certified_lower": None, "certified_upper": None, "analytic_lower": None, "analytic_upper": None}
    if comparison is None:
        return out

    def against(iv, key):
        mid = math.sqrt(iv[0] * iv[1])
        for lo, hi in comparison.sampled_stable:
            if lo <= mid <= hi:
                out[f"{key}_lower"], out[f"{key}_upper"] = iv[0] / lo, iv[1] / hi
                return

    if intervals:
        against(max(intervals, key=lambda iv: iv[1] / iv[0]), "certified")
    if comparison.analytic_interval is not None:
        against(comparison.analytic_interval, "analytic")
    return out
