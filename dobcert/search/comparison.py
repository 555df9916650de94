"""The references beside a certified set: Theorem 2's interval, the sampled exact set, and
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

if TYPE_CHECKING:
    from dobcert.systems.realizations import Descriptor

__all__ = ["Comparison", "reference_answers", "conservatism"]


@dataclass(frozen=True)
class Comparison:
    """The two references of a run: Theorem 2's interval and the sampled exact stable set.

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


class _Refuter:
    """Cheap answers from the sampled exact set: may a cell hold stable τ_q, and a witness
    that it holds an unstable one. Witnesses are re-checked before they are used."""

    def __init__(self, loop: DOBLoop, tau_v_max: float, stable: Sequence[tuple[float, float]],
                 witnesses: Sequence = (), sampled_rtol: float = 1e-3, find: Callable | None = None):
        self.loop, self.tau_v_max = loop, tau_v_max
        self.find = find or self._worst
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
        implementable loop's (tests/test_assembly.py) and whose entries stay ~1/τ: the
        implementable realization has entries ~1/τ_q^(l+ν) and loses digits for small τ_q.
        """
        from dobcert.systems.realizations import descriptor

        if not (0 < w.tau_v <= self.tau_v_max * (1 + 1e-12) and w.tau_q > 0):
            return False
        if self._descriptor is None:
            self._descriptor = descriptor(self.loop)
        d = self._descriptor
        M = d.M(self.loop.plant.theta(self.loop.point(w.plant)))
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

    def witness(self, a: float, b: float):
        for w in self.known:
            if a <= w.tau_q <= b:
                return w
        parts = self._unstable_parts(a, b)
        if not parts:
            return None
        lo, hi = max(parts, key=lambda p: p[1] / p[0])
        w = self.find(math.sqrt(lo * hi))
        if self._recheck(w):
            self.known.append(w)
            return w
        return None


def reference_answers(loop: DOBLoop, tau_q_range, options):
    """Theorem 2's interval and the sampled exact stable set; returns (Comparison, SampledStability)."""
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
