"""The robust stability margin: how far the plant box may grow before the cell fails.

The box is scaled by k about its centre (each θ_j ∈ [c_j − k r_j, c_j + k r_j]; for an
:class:`~dobcert.model.affine.AffinePlantBox` the θ box, so the family keeps its shape).
The margin of a τ_q cell [a, b] at τ̄_v is the largest k for which every plant of the
scaled box is stable for every τ_q in the cell and 0 < τ_v ≤ τ̄_v — the multivariable
stability margin of robustness analysis, restricted to this loop class. Two bounds,
kept apart:

* **certified** (lower bound): the largest k at which the scaled loop's cell holds a
  verified certificate (:class:`~dobcert.certificates.certifier.Certifier`, one per k, through
  the injected certifier factory). Bisection on k; every step is its own certificate.
* **refuted** (upper bound, sampled): the smallest k at which a sampled point of the
  scaled box (vertices, seeded random points, a τ_q grid on the cell, a τ_v grid) is
  unstable, with that witness. The witness is a real plant of the box at that scale, so
  no k at or above it can be certified.

A structural limit can come first: g's lower end reaches 0 at k = c_g / r_g
(Assumption 1), or the scaled loop fails validation for another reason. Then the search
stops below it, ``refuted_scale`` is None and ``limit`` says which limit was reached.

Examples
--------
>>> from types import SimpleNamespace
>>> import dobcert
>>> from dobcert.lmi.status import CellStatus
>>> def factory(loop):   # a double: certified while g's upper end is <= 4.75
...     ok = loop.plant.g[0, 1] <= 4.75
...     return SimpleNamespace(method="double", certify=lambda cell, tau_v_max=None: SimpleNamespace(
...         tau_q=cell, tau_v_max=tau_v_max, status=CellStatus.CERTIFIED if ok else CellStatus.INFEASIBLE))
>>> r = stability_margin(dobcert.examples.paper(), (0.2, 0.3), certifier_factory=factory, rtol=1e-3)
>>> round(r.certified_scale, 3), r.status.value, round(r.limit.scale, 3)   # g_hi = 2.5 + 1.5 k <= 4.75
(1.5, 'limit', 1.667)
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.html import html_table
from dobcert.core.progress import ProgressCallback, report
from dobcert.core.serial import jsonable
from dobcert.core.validate import check_cell, check_count, check_positive
from dobcert.lmi.status import CellStatus
from dobcert.model.loop import DOBLoop, resolve_tau_v_max
from dobcert.model.physical import is_physical
from dobcert.references.sampled import Witness, plant_samples, worst_abscissa
from dobcert.search.common import CellCertifier, check_rtol, default_certifier
from dobcert.search.common import ask as ask_certifier
from dobcert.search.scalar import Answer, ScalarSearch, SearchStop, Step

__all__ = ["stability_margin", "MarginResult", "MarginStep", "MarginStatus", "LimitKind", "MarginLimit", "scaled_loop"]


#: Relative distance from a g limit at which sampling stops (g's lower end is then
#: LIMIT_GAP times its value at the centre, still positive).
LIMIT_GAP = 1e-3


class MarginStatus(enum.Enum):
    """How the search ended."""

    BRACKETED = "bracketed"        #: certified below, sampled-unstable above
    LIMIT = "limit"                #: a structural limit came before any sampled instability
    NOTHING_CERTIFIED = "nothing certified"   #: no scale tried was certified
    BUDGET = "budget"              #: the solve budget ran out before rtol was reached


class LimitKind(enum.Enum):
    G_POSITIVE = "g reaches 0"                 #: Assumption 1 (0 < g) fails beyond this scale
    MODEL_INVALID = "model invalid"            #: the scaled loop fails validation
    DECLARED_BOUND = "declared bound"          #: a physical parameter would cross its declared min/max
    SEARCH_CAP = "search cap"                  #: no instability sampled up to ``k_max``


@dataclass(frozen=True)
class MarginLimit:
    """The scale the search could not pass, and why."""

    scale: float
    kind: LimitKind
    reason: str

    def to_dict(self) -> dict:
        return {"scale": self.scale, "kind": self.kind.value, "reason": self.reason}


@dataclass(frozen=True)
class MarginStep:
    """One evaluation: ``kind`` "certify" (status a CellStatus value) or "sample" (stable/unstable)."""

    kind: str
    scale: float
    outcome: str
    abscissa: float = math.nan


@dataclass(frozen=True, eq=False)
class MarginResult:
    """Outcome of :func:`stability_margin`.

    Attributes
    ----------
    certified_scale : float
        The largest k whose scaled box holds a verified certificate on the cell (0 when
        none did; ``status`` is then NOTHING_CERTIFIED).
    refuted_scale : float or None
        The smallest k at which a sampled box point was unstable (None if none was found
        below ``limit``); 0 when the box centre itself is unstable on the cell (then no
        scale can be certified and no solve is made).
    witness : Witness or None
        That unstable sample (τ_q, τ_v, plant point, spectral abscissa).
    limit : MarginLimit or None
        The structural limit (or search cap) that ended the search, when no instability
        was sampled below it.
    certificate : Certificate or None
        The certificate at ``certified_scale``.
    """

    loop_name: str
    method: str
    tau_q: tuple
    tau_v_max: float
    rtol: float
    certified_scale: float
    refuted_scale: float | None
    witness: Witness | None
    limit: MarginLimit | None
    status: MarginStatus
    steps: tuple
    certificate: object = None
    n_solves: int = 0
    wall_time: float = 0.0

    @property
    def ratio(self) -> float | None:
        """certified / refuted (≤ 1), or None without a refutation."""
        return None if not self.refuted_scale else self.certified_scale / self.refuted_scale

    def _repr_html_(self) -> str:
        """Jupyter's view: the certified box scale beside the refuted scale or the limit."""
        rows: list[tuple[str, object]] = [("status", self.status.value), ("tau_q (s)", tuple(self.tau_q)),
                                          ("tau_v_max (s)", self.tau_v_max), ("certified scale k", self.certified_scale)]
        if self.refuted_scale is not None:
            rows.append(("sampled unstable at k", self.refuted_scale))
        if self.limit is not None:
            rows.append((f"limit ({self.limit.kind.value})", self.limit.scale))
        return html_table(f"stability margin of {self.loop_name}", rows + [("LMI solves", self.n_solves)])

    def __repr__(self) -> str:
        upper = (f"refuted_scale={self.refuted_scale:.5g}" if self.refuted_scale is not None
                 else f"limit={self.limit.scale:.5g} ({self.limit.kind.value})" if self.limit else "no upper bound")
        return (f"MarginResult({self.loop_name!r}, tau_q={list(self.tau_q)}, tau_v_max={self.tau_v_max:g}, "
                f"certified_scale={self.certified_scale:.5g}, {upper}, status={self.status.value}, "
                f"{self.n_solves} solves, {self.wall_time:.1f} s)")

    def to_dict(self) -> dict:
        """JSON object of ``dobcert margin --json``."""
        w = self.witness
        return jsonable({
            "loop": self.loop_name, "method": self.method, "tau_q": list(self.tau_q), "tau_v_max": self.tau_v_max,
            "rtol": self.rtol, "certified_scale": self.certified_scale, "refuted_scale": self.refuted_scale,
            "ratio": self.ratio,
            "witness": None if w is None else {"tau_q": w.tau_q, "tau_v": w.tau_v, "plant": w.plant,
                                               "abscissa": w.abscissa, "scale": self.refuted_scale},
            "limit": None if self.limit is None else self.limit.to_dict(), "status": self.status.value,
            "steps": [dataclasses.asdict(s) for s in self.steps], "n_solves": self.n_solves,
            "wall_time": self.wall_time,
        })

    def plot(self, ax: Any = None) -> Any:
        """The evaluated scales (certified, not certified, sampled stable/unstable) and both bounds."""
        from dobcert.core.figures import new_axes

        fig, ax = new_axes(ax, figsize=(7, 2.6))
        style = {("certify", "certified"): ("o", "tab:green", 1.0), ("sample", "stable"): ("s", "tab:blue", 0.0),
                 ("sample", "unstable"): ("x", "tab:red", 0.0)}
        for st in self.steps:
            marker, color, y = style.get((st.kind, st.outcome), ("o", "0.6", 1.0))
            ax.plot([st.scale], [y], marker, color=color, markersize=7)
        ax.axvline(self.certified_scale, color="tab:green", label=f"certified k = {self.certified_scale:.4g}")
        if self.refuted_scale is not None:
            ax.axvline(self.refuted_scale, color="tab:red", label=f"sampled unstable k = {self.refuted_scale:.4g}")
        if self.limit is not None:
            ax.axvline(self.limit.scale, color="k", linestyle="--", label=f"{self.limit.kind.value}: k = {self.limit.scale:.4g}")
        ax.set_yticks([0, 1], ["sampled", "certify"])
        ax.set_ylim(-0.6, 1.6)
        ax.set_xlabel("box scale k")
        ax.set_title(f"{self.loop_name}: margin on tau_q in [{self.tau_q[0]:g}, {self.tau_q[1]:g}] s", fontsize=9)
        ax.legend(fontsize=7, loc="lower right")
        return fig


def _default_factory(loop: DOBLoop, method: str) -> CellCertifier:
    """The default certifier of a scaled loop; over a physical box, a partition of it into
    sub-boxes certified through their enclosures (:mod:`dobcert.certificates.partition`)."""
    if is_physical(loop.plant):
        from dobcert.certificates.partition import PartitionCertifier

        return PartitionCertifier(loop, method)
    return default_certifier(loop, method)


def scaled_loop(loop: DOBLoop, k: float) -> DOBLoop:
    """``loop`` with its plant box scaled by k about the centre (no actual plant).

    Raises
    ------
    ModelError
        If the scaled loop is not valid (e.g. g's lower end reaches 0).
    """
    return dataclasses.replace(loop, plant=loop.plant.scaled(float(k)), actual=None, name=f"{loop.name} (box x{k:.6g})")


def stability_margin(loop: DOBLoop, tau_q: tuple[float, float], method: str = "pdlf", rtol: float = 0.01, *,
                     tau_v_max: float | None = None, certifier_factory: Callable[[DOBLoop], CellCertifier] | None = None,
                     k_max: float = 64.0, max_solves: int = 30, n_tau_q: int = 9, n_tau_v: int = 12,
                     n_random: int = 16, seed: int = 0, progress: ProgressCallback | None = None) -> MarginResult:
    """The largest box scale k for which the cell ``tau_q`` is certified, and a sampled upper bound.

    Parameters
    ----------
    loop : DOBLoop
        Its plant box must have at least one uncertain parameter.
    tau_q : (a, b)
        The cell.
    method : {"pdlf", "common"}
        Lyapunov structure of the default certifier.
    rtol : float
        Both bounds are bisected until (hi − lo) ≤ rtol · hi.
    tau_v_max : float, optional
        τ̄_v (default the loop's).
    certifier_factory : callable, optional
        ``factory(scaled_loop) -> CellCertifier``; default
        :class:`~dobcert.certificates.certifier.Certifier` with ``method``.
    k_max : float
        Largest scale sampled when there is no structural limit.
    max_solves : int
        Budget of certifier calls.
    n_tau_q, n_tau_v, n_random, seed : int
        The sampled upper bound: geometric τ_q grid on the cell (ends included), τ_v grid
        (:func:`~dobcert.references.sampled.tau_v_grid`), random box points besides the
        vertices and the centre.
    progress : callable, optional
        ``progress(step)`` (:class:`~dobcert.core.progress.ProgressStep`) after each sampled
        scale, then after each LMI solve (of the budget ``max_solves``).

    Returns
    -------
    MarginResult

    Raises
    ------
    ModelError
        On a bad cell, rtol, budget or sample size (naming it), or a box without uncertain parameters.
    """
    t0 = time.perf_counter()
    a, b = check_cell("tau_q", tau_q)  # a point cell (a = b) is a cell
    rtol = check_rtol(rtol)
    k_max = check_positive("k_max", k_max)
    max_solves = check_count("max_solves", max_solves, 1)
    n_tau_q, n_tau_v = check_count("n_tau_q", n_tau_q, 2), check_count("n_tau_v", n_tau_v, 1)
    n_random = check_count("n_random", n_random, 0)
    tv = resolve_tau_v_max(loop, tau_v_max)
    if not loop.plant.parameters:
        raise ModelError("plant", "has no uncertain parameter; the margin (a scale of the box) is undefined")
    factory = certifier_factory or (lambda lp: _default_factory(lp, method))
    steps: list[MarginStep] = []
    tau_qs = np.geomspace(a, b, int(n_tau_q))

    # ---- the structural limit
    limit = MarginLimit(loop.plant.scale_limit(), LimitKind.G_POSITIVE,
                        "g's lower end over the scaled box reaches 0 (Assumption 1: 0 < g)")
    if is_physical(loop.plant):  # physical parameters: scaled about the nominal point
        limit = MarginLimit(limit.scale, LimitKind.DECLARED_BOUND, loop.plant.scale_limit_reason)
    if not math.isfinite(limit.scale):
        limit = MarginLimit(float(k_max), LimitKind.SEARCH_CAP, f"no instability sampled up to k_max = {k_max:g}")
    loops: dict[float, DOBLoop] = {}

    def scaled(k: float) -> DOBLoop | None:
        nonlocal limit
        if k not in loops:
            try:
                loops[k] = scaled_loop(loop, k)
            except ModelError as exc:
                if k < limit.scale:
                    limit = MarginLimit(k, LimitKind.MODEL_INVALID, str(exc))
                return None
        return loops[k]

    # ---- sampled upper bound: smallest k with an unstable sample
    def sample(k: float) -> Witness | None:
        lp = scaled(k)
        if lp is None:
            return None
        plants = [*plant_samples(lp, n_random, seed), lp.plant.center()]
        worst = max((worst_abscissa(lp, t, tau_v_max=tv, plants=plants, n_tau_v=n_tau_v) for t in tau_qs),
                    key=lambda w: w.abscissa)
        steps.append(MarginStep("sample", k, "unstable" if worst.abscissa >= 0 else "stable", worst.abscissa))
        report(progress, "sampled box scales", len(steps), info=f"k = {k:.4g} {steps[-1].outcome}")
        return worst if worst.abscissa >= 0 else None

    # Near a g limit the plant loses its input (g_lo -> 0) and the loop becomes marginal:
    # sampling stops a fixed relative LIMIT_GAP short of the limit (not rtol short, which
    # could hide an instability between the last sample and the limit).
    cap = limit.scale * (1 - LIMIT_GAP) if limit.kind is LimitKind.G_POSITIVE else limit.scale
    good_s, bad_s, witness = 0.0, None, None
    report(progress, "sampled box scales", 0)
    # k = 0 first: the box centre belongs to every scaled box, so if it is unstable no scale
    # can be certified, and the bisection below (which keeps 0 as its stable end) would
    # otherwise halve k towards 0 for ever
    centre = max((worst_abscissa(loop, t, tau_v_max=tv, plants=[loop.plant.center()], n_tau_v=n_tau_v) for t in tau_qs),
                 key=lambda w: w.abscissa)
    steps.append(MarginStep("sample", 0.0, "unstable" if centre.abscissa >= 0 else "stable", centre.abscissa))
    report(progress, "sampled box scales", len(steps), info=f"k = 0 (the box centre) {steps[-1].outcome}")
    if centre.abscissa >= 0:
        return MarginResult(loop_name=loop.name, method=method, tau_q=(a, b), tau_v_max=tv, rtol=rtol,
                            certified_scale=0.0, refuted_scale=0.0, witness=centre, limit=None,
                            status=MarginStatus.NOTHING_CERTIFIED, steps=tuple(steps), certificate=None, n_solves=0,
                            wall_time=time.perf_counter() - t0)
    k = min(1.0, cap)
    witnesses: dict[float, Witness] = {}

    def stable(scale: float) -> Answer | bool:   # an invalid scaled loop is a limit: the search stops there
        if scaled(scale) is None:
            return Answer.INCONCLUSIVE
        w = sample(scale)
        if w is not None:
            witnesses[scale] = w
        return w is None

    # Bracket: double k from 1 until a sample is unstable or the limit is reached, then halve
    # down to good_s = 0, the stable end (never asked).
    sampled = ScalarSearch(lo=good_s, hi=cap, rtol=rtol, step=Step.ARITHMETIC, factor=2.0, assume_holds=True,
                           narrow_inconclusive=False).run(stable, start=k)
    if sampled.fails is not None and sampled.fails_answer is Answer.FAILS:
        bad_s, witness = sampled.fails, witnesses[sampled.fails]
    hi_bound = bad_s if bad_s is not None else min(limit.scale, cap)

    # ---- certified lower bound: bisection on k below the sampled/structural bound
    cert, n_solves = None, 0

    def certify(k: float) -> bool:
        nonlocal cert, n_solves
        lp = scaled(k)
        if lp is None:
            return False
        status, c, note = ask_certifier(factory(lp), (a, b), tv)
        n_solves += 1
        steps.append(MarginStep("certify", k, status.value))
        report(progress, "LMI solves", n_solves, budget=max_solves, info=f"k = {k:.4g} {status.value}")
        if status is CellStatus.CERTIFIED:
            cert = c
            return True
        return False

    # Both ends are known (0 trivially, hi_bound refuted or a limit): probe k = 1, then halve.
    certified = ScalarSearch(lo=0.0, hi=hi_bound, rtol=rtol, step=Step.ARITHMETIC, assume_holds=True,
                             assume_fails=True, max_calls=max_solves).run(certify, start=1.0 if 1.0 < hi_bound else None)
    lo_c, budget_hit = certified.holds or 0.0, certified.stop is SearchStop.BUDGET   # 0 is assumed: never None
    if lo_c == 0.0:
        status = MarginStatus.NOTHING_CERTIFIED
    elif budget_hit:
        status = MarginStatus.BUDGET
    else:
        status = MarginStatus.BRACKETED if bad_s is not None else MarginStatus.LIMIT
    return MarginResult(loop_name=loop.name, method=method, tau_q=(a, b), tau_v_max=tv,
                        rtol=rtol, certified_scale=lo_c, refuted_scale=bad_s, witness=witness,
                        limit=None if bad_s is not None else limit, status=status, steps=tuple(steps),
                        certificate=cert, n_solves=n_solves, wall_time=time.perf_counter() - t0)
