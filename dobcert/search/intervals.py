"""The main job: certified τ_q intervals by cell refinement, and the dual question over τ̄_v.

A *cell* is a τ_q interval [a, b] at a given τ̄_v; a certifier (:class:`dobcert.search.common.CellCertifier`,
by default ``dobcert.certificates.certifier.Certifier``) answers for the whole cell × (0, τ̄_v] × box
with one of the three :class:`~dobcert.lmi.status.CellStatus` values (docs/design.md §2).

:func:`bisect` partitions the τ_q range into geometric cells, splits failing cells at their
geometric midpoints, refines the edges of the certified set to a relative tolerance and
merges adjacent certified cells into intervals, so every point of a reported interval lies
in a cell whose certificate was verified. It is organised like cvxpy's
``reductions/solvers/bisection.py``: a *bracket search* (split failing cells, coarse to
fine, until certified cells are found) is kept apart from the *edge bisection* (halve the
non-certified neighbour of a certified cell until it is narrower than ``rtol``).

Cells that are not solved get their own labels (:class:`NotSolved`), never a certificate
status: ``refuted`` — the cell contains a τ_q at which the sampled analysis found an
unstable closed loop (a witness, re-checked here from the descriptor form (27)); no
certificate can exist for it, so no SDP is spent on it — and ``unresolved`` — the cell
budget or the deadline stopped the run before the cell was solved.

The dual question, the largest τ̄_v for which one τ_q cell is certified, is
:func:`dobcert.search.tau_v.bisect_tau_v`.

Examples
--------
A driver-logic run with a test double that certifies exactly the cells inside [0.05, 10]:

>>> from types import SimpleNamespace
>>> from dobcert.lmi.status import CellStatus
>>> class Double:
...     method = "double"
...     def certify(self, tau_q, tau_v_max=None):
...         ok = 0.05 <= tau_q[0] and tau_q[1] <= 10.0
...         return SimpleNamespace(tau_q=tau_q, status=CellStatus.CERTIFIED if ok else CellStatus.INFEASIBLE)
>>> import dobcert
>>> r = bisect(dobcert.examples.paper(), (0.01, 10.0), certifier=Double(), compare=False)
>>> [(round(lo, 3), hi) for lo, hi in r.intervals]
[(0.05, 10.0)]
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, cast

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.log import get_logger
from dobcert.lmi.status import CellStatus
from dobcert.model.loop import DOBLoop
from dobcert.search.common import DEFAULT_MAX_CELLS, DEFAULT_RTOL, CellCertifier, ask, check_range, check_rtol, default_certifier
from dobcert.search.comparison import Comparison, Refuter, conservatism, reference_answers  # noqa: F401 (Comparison re-exported)
from dobcert.search.results import BisectionResult, Cell, NotSolved, _cell_dict, merge  # noqa: F401 (re-exported)

if TYPE_CHECKING:

    pass

__all__ = [
    "bisect", "BisectionResult", "BisectOptions", "Cell", "NotSolved", "Comparison",
    "DEFAULT_RTOL", "DEFAULT_MAX_CELLS",
]

_log = get_logger(__name__)



@dataclass(frozen=True)
class BisectOptions:
    """Knobs of :func:`bisect` (defaults tuned on the built-in examples; see docs).

    Parameters
    ----------
    cells_per_decade : float
        Coarse grid: ``ceil(cells_per_decade · log10(hi/lo))`` geometric cells.
    bracket_ratio : float
        The bracket search splits every failing cell that may hold stable τ_q until
        b/a ≤ ``bracket_ratio``; below that only neighbours of certified cells are split.
    search_ratio : float
        While no cell at all is certified, the bracket search goes on down to b/a ≤
        ``search_ratio`` before it gives up.
    finest_ratio : float
        After the bracket search, every cell that is not certified and may hold stable τ_q
        (by the sampled set, so only with ``compare=True`` and ``refute``) keeps being split,
        whether or not a neighbour is certified,
        down to b/a ≤ ``finest_ratio`` (default 1.1: a 10 % cell; below it only the edge
        bisection beside certified cells splits further, to ``rtol``). Cells it leaves
        inconclusive are listed in ``BisectionResult.unfinished``.
    partition_ratio : float
        A cell that fails and is no wider than b/a ≤ ``partition_ratio`` is handed to the
        box partitioner (``bisect(..., max_boxes=N)``, :mod:`dobcert.certificates.partition`).
    worst_case : bool
        Move the inner ends of the sampled set with the worst-case search
        (:func:`dobcert.references.worst_case.search_edges`) before the refuter and the
        ratios use it (default on).
    refute : bool
        Skip (label ``refuted``) cells holding a re-checked unstable sample. Needs the
        sampled set, which ``compare=True`` computes anyway.
    presplit : bool
        Learn the coarse width (default on). This needs every coarse cell wider than
        ``bracket_ratio`` (and than rtol), so that the bracket search's first round splits
        each failing one that may hold stable τ_q, whatever else is certified. The coarse
        pass then makes that first round's split at once, cell by cell. When a solved coarse
        cell fails and *both* its halves certify, the cells are too wide rather than in the
        wrong place, so the next coarse cells are solved as their two halves straight away,
        skipping a refusal each: a refused cell costs about two certified ones, because the
        certifier runs its whole plan first. If a half fails, the whole cell is solved
        too; if it certifies it is kept and the mode ends. With a budget that is not exhausted,
        the leaves that are not certified and the certified set are those of
        ``presplit=False`` (for a certifier whose answer depends on the cell only), except
        that a cell certified whole may appear as two certified halves. Where wide cells
        certify again further up, each then costs two solves instead of one. When
        ``max_cells`` or the deadline stops the run, the cells solved first differ: the
        coarse pass goes depth-first, one level, instead of breadth-first.
    quick : bool
        On a cell the search splits anyway when it fails (beside a certified cell, or wider
        than ``finest_ratio`` with the sampled set), ask the certifier for its quick plan: the
        first step only, no box partition (default on). Every cell the quick plan failed and
        the search left unsplit is solved again with the whole plan before the run ends, so
        the certified set is that of the whole plan on the cells that remain.
    n_random, n_tau_v, n_grid, seed : int
        Passed to :func:`dobcert.references.sampled.sampled_stability` (``None``: its defaults).
    """

    cells_per_decade: float = 2.0
    bracket_ratio: float = 2.0
    search_ratio: float = 1.25
    finest_ratio: float = 1.1
    partition_ratio: float = 1.1
    refute: bool = True
    worst_case: bool = True
    presplit: bool = True
    quick: bool = True
    n_random: int | None = None
    n_tau_v: int | None = None
    n_grid: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.cells_per_decade > 0 and math.isfinite(self.cells_per_decade)):
            raise ModelError("cells_per_decade", f"must be a positive number, got {self.cells_per_decade!r}")
        for key in ("bracket_ratio", "search_ratio", "finest_ratio", "partition_ratio"):
            v = getattr(self, key)
            if not (v > 1 and math.isfinite(v)):
                raise ModelError(key, f"must be a finite number above 1, got {v!r}")


def _coarse(lo: float, hi: float, per_decade: float) -> list[tuple[float, float]]:
    n = max(1, math.ceil(per_decade * math.log10(hi / lo) - 1e-9))
    edges = np.geomspace(lo, hi, n + 1)
    edges[0], edges[-1] = lo, hi
    return [(float(a), float(b)) for a, b in zip(edges[:-1], edges[1:])]


class _CellSearch:
    """The leaf partition and the two refinement phases of :func:`bisect`."""

    def __init__(self, certifier: CellCertifier, tau_v_max: float, rtol: float, options: BisectOptions,
                 refuter: Refuter | None, max_cells: int, deadline: float | None,
                 progress: Callable[[Cell, int], None] | None) -> None:
        self.certifier, self.tau_v_max, self.rtol, self.options = certifier, tau_v_max, rtol, options
        self.refuter, self.max_cells, self.deadline, self.progress = refuter, max_cells, deadline, progress
        self.leaves: list[Cell] = []
        self.n_solves, self.solve_time, self.compile_time, self.stop_reason = 0, 0.0, 0.0, "complete"
        #: cells answered by the quick plan that failed; :meth:`full_pass` re-solves those left as leaves
        self.quick_failed: set[tuple[float, float]] = set()

    # ---- one cell
    def _budget_left(self) -> bool:
        if self.stop_reason == "complete":
            if self.n_solves >= self.max_cells:
                self.stop_reason = "max_cells"
            elif self.deadline is not None and time.perf_counter() >= self.deadline:
                self.stop_reason = "deadline"
            if self.stop_reason != "complete":
                _log.warning("search stopped (%s) after %d solves; the cells left are unresolved", self.stop_reason,
                             self.n_solves)
        return self.stop_reason == "complete"

    def _splits_on_failure(self, a: float, b: float, beside: bool) -> bool:
        """Whether the search splits the cell [a, b] if it fails: wider than rtol, may hold
        stable τ_q, and either beside a certified cell (the edge bisection splits it) or,
        with the sampled set, wider than ``finest_ratio`` (the bracket search or the finish
        splits it). On such a cell the certifier's quick plan is enough: the rest of its plan
        would only decide whether to split (:meth:`full_pass` re-solves any that stay leaves)."""
        if b / a - 1.0 <= self.rtol or not self._may_be_stable(a, b):
            return False
        return beside or (self.refuter is not None and b / a > self.options.finest_ratio)

    def _evaluate(self, a: float, b: float, beside: bool = False, full: bool = False) -> Cell:
        w = None if self.refuter is None else self.refuter.witness(a, b)
        if w is not None:
            cell = Cell(a, b, NotSolved.REFUTED, witness=w)
            _log.debug("cell (%g, %g) refuted: unstable sample at tau_q=%g", a, b, w.tau_q)
        elif not self._budget_left():
            return Cell(a, b, NotSolved.UNRESOLVED)
        else:
            quick = self.options.quick and not full and self._splits_on_failure(a, b, beside)
            t0 = time.perf_counter()
            status, cert, note = ask(self.certifier, (a, b), self.tau_v_max, quick=quick)
            self.solve_time += time.perf_counter() - t0
            self.compile_time += float(getattr(cert, "compile_time", 0.0) or 0.0)
            self.n_solves += 1
            if quick and status is not CellStatus.CERTIFIED:
                self.quick_failed.add((a, b))
                note = note or "quick plan (its first step) only: the search splits this cell"
            cell = Cell(a, b, status, certificate=cert, note=note)
            _log.debug("cell (%g, %g): %s", a, b, getattr(status, "value", status))
        if self.progress is not None:
            self.progress(cell, self.n_solves)
        return cell

    def _split(self, i: int) -> None:
        """Replace leaf i by its two geometric halves, evaluating the one beside a certified cell first."""
        c = self.leaves[i]
        m = math.sqrt(c.lo * c.hi)
        left = i > 0 and self.leaves[i - 1].certified
        right = i + 1 < len(self.leaves) and self.leaves[i + 1].certified
        # the halves of a cell the quick plan failed get the whole plan: a quick plan that
        # fails everywhere then costs one solve per split, never a cascade of splits
        full = (c.lo, c.hi) in self.quick_failed
        if right:
            upper = self._evaluate(m, c.hi, beside=True, full=full)
            lower = self._evaluate(c.lo, m, beside=left or upper.certified, full=full)
        else:
            lower = self._evaluate(c.lo, m, beside=left, full=full)
            upper = self._evaluate(m, c.hi, beside=lower.certified, full=full)
        self.leaves[i:i + 1] = [lower, upper]

    # ---- which leaves still need work
    def _open(self, c: Cell) -> bool:
        """Not certified, solved or refuted, wider than rtol, and possibly holding stable τ_q."""
        return (not c.certified and c.status is not NotSolved.UNRESOLVED and c.ratio - 1.0 > self.rtol
                and self._may_be_stable(c.lo, c.hi))

    def _bracket_cells(self) -> list[int]:
        found = any(c.certified for c in self.leaves)
        limit = self.options.bracket_ratio if found else min(self.options.bracket_ratio, self.options.search_ratio)
        return [i for i, c in enumerate(self.leaves) if self._open(c) and c.ratio > limit]

    def _edge_cells(self) -> list[int]:
        return [i for i, c in enumerate(self.leaves) if self._open(c) and self._beside_certified(i)]

    # ---- the two phases
    def bracket(self, coarse: list[tuple[float, float]]) -> None:
        """Bracket search: solve the coarse cells, then split every open cell wider than
        ``bracket_ratio`` (``search_ratio`` while nothing is certified), coarse to fine, so
        that certified cells and their failing neighbours are found wherever the sampled
        set allows stability. With ``BisectOptions.presplit`` the coarse pass makes the
        first round's splits on the way (:meth:`_coarse_leaves`)."""
        self.leaves = self._coarse_leaves(coarse)
        while self._budget_left():
            todo = self._bracket_cells()
            if not todo:
                return
            for i in reversed(todo):  # right to left keeps the indices of the rest valid
                if not self._budget_left():
                    return
                self._split(i)

    def _may_be_stable(self, a: float, b: float) -> bool:
        return self.refuter is None or self.refuter.may_be_stable(a, b)

    def _early_split(self, coarse: list[tuple[float, float]]) -> bool:
        """Whether the bracket search's first round splits every failing coarse cell that
        may be stable, whatever is certified: all wider than ``bracket_ratio`` (the largest
        split limit) and than rtol. Decided for the grid, not per cell, so that rounding in
        the edges cannot make some cells eligible and others not."""
        return all(b / a > self.options.bracket_ratio and b / a - 1.0 > self.rtol for a, b in coarse)

    def _halves(self, a: float, b: float) -> list[Cell]:
        m = math.sqrt(a * b)
        full = (a, b) in self.quick_failed  # as in _split
        return [self._evaluate(a, m, full=full), self._evaluate(m, b, full=full)]

    def _presplit(self, a: float, b: float) -> tuple[list[Cell], bool]:
        """A coarse cell solved as its halves, and as a whole too if a half fails. Returns
        the leaves and whether the mode goes on."""
        halves = self._halves(a, b)
        if all(h.certified for h in halves):
            return halves, True
        if any(not h.certified and h.status is not NotSolved.UNRESOLVED for h in halves):
            whole = self._evaluate(a, b)
            if whole.certified:
                return [whole], False
        return halves, True

    def _coarse_leaves(self, coarse: list[tuple[float, float]]) -> list[Cell]:
        """The coarse cells, left to right; with ``BisectOptions.presplit``, the bracket
        search's first round made on the way, and the learned width."""
        if not (self.options.presplit and self._early_split(coarse)):
            return [self._evaluate(a, b) for a, b in coarse]
        leaves: list[Cell] = []
        presplit = False
        for a, b in coarse:
            # The whole cell's witness first, as presplit=False asks: the refuter's answers
            # depend on the witnesses it already knows, so a half could be solved instead.
            if (presplit and self._may_be_stable(a, b) and self._budget_left()
                    and (self.refuter is None or self.refuter.witness(a, b) is None)):
                cells, presplit = self._presplit(a, b)
                leaves += cells
                continue
            cell = self._evaluate(a, b)
            if self._open(cell) and self._budget_left():  # the first round's split, made now
                halves = self._halves(a, b)
                if cell.solved:
                    presplit = all(h.certified for h in halves)
                leaves += halves
            else:
                leaves.append(cell)
        return leaves

    def _beside_certified(self, i: int) -> bool:
        return (i > 0 and self.leaves[i - 1].certified) or (i + 1 < len(self.leaves) and self.leaves[i + 1].certified)

    def _finish_cells(self) -> list[int]:
        """Open cells wider than ``finest_ratio`` that no certified cell touches (those that
        one touches are the edge bisection's). Only with the sampled set (``compare=True``):
        without it every failing cell "may be stable" and this would split the whole range."""
        if self.refuter is None:
            return []
        return [i for i, c in enumerate(self.leaves)
                if self._open(c) and c.ratio > self.options.finest_ratio and not self._beside_certified(i)]

    def refine_edges(self) -> None:
        """Edge bisection: halve the widest non-certified neighbour of a certified cell
        until every such neighbour is narrower than ``rtol`` (or holds no stable sample).
        Between halvings, every open cell that no certified cell touches is split down to
        ``finest_ratio`` first, so a stable interval without a certified cell yet (or the
        far part of a halved neighbour) is not given up (issue 15, defect 1)."""
        while self._budget_left():
            far = self._finish_cells()
            if far:
                for i in reversed(far):
                    if not self._budget_left():
                        return
                    self._split(i)
                continue
            todo = self._edge_cells()
            if not todo:
                return
            self._split(max(todo, key=lambda i: self.leaves[i].ratio))

    def full_pass(self) -> bool:
        """Re-solve with the whole plan every leaf the quick plan failed that may still hold
        stable τ_q (the search did not split it, e.g. a neighbour's status changed);
        returns whether one of them is now certified (then the edges are refined again)."""
        found = False
        for i, c in enumerate(self.leaves):
            if (c.lo, c.hi) in self.quick_failed and c.solved and self._may_be_stable(c.lo, c.hi):
                if not self._budget_left():
                    break
                self.quick_failed.discard((c.lo, c.hi))
                self.leaves[i] = self._evaluate(c.lo, c.hi, full=True)
                found = found or self.leaves[i].certified
        return found

    def stranded(self) -> list[int]:
        """Solved, not certified cells that may hold stable τ_q and that no certified cell
        touches: stable samples the run leaves inconclusive (beyond the edge cells)."""
        return [i for i, c in enumerate(self.leaves)
                if c.solved and not c.certified and self.refuter is not None
                and self.refuter.may_be_stable(c.lo, c.hi) and not self._beside_certified(i)]

    def unfinished(self) -> tuple[Cell, ...]:
        work = set(self._bracket_cells()) | set(self._edge_cells()) | set(self._finish_cells()) | set(self.stranded())
        return tuple(c for i, c in enumerate(self.leaves) if i in work or c.status is NotSolved.UNRESOLVED)


def bisect(loop: DOBLoop, tau_q_range: tuple[float, float] = (0.01, 10.0), method: str = "pdlf",
           rtol: float = DEFAULT_RTOL, *, tau_v_max: float | None = None, certifier: CellCertifier | None = None,
           max_cells: int = DEFAULT_MAX_CELLS, deadline: float | None = None,
           progress: Callable[[Cell, int], None] | None = None, compare: bool = True,
           options: BisectOptions | None = None, max_boxes: int | None = None) -> BisectionResult:
    """Certified τ_q intervals over a range, beside Theorem 2's interval and the sampled set.

    Parameters
    ----------
    loop : DOBLoop
    tau_q_range : (float, float)
        ``(lo, hi)`` with ``0 < lo < hi``; default ``(0.01, 10)`` (the CLI's default).
    method : str
        Lyapunov structure of the default certifier, ``"pdlf"`` (parameter-dependent P(θ),
        the less conservative) or ``"common"``. Ignored when ``certifier`` is given.
    rtol : float
        Relative tolerance of the edges: a failing neighbour of a certified cell is split
        until its b/a − 1 ≤ rtol. Default 0.01.
    tau_v_max : float, optional
        τ̄_v (default: the loop's). The cells are certified for every 0 < τ_v ≤ τ̄_v.
    certifier : CellCertifier, optional
        Injected certifier; default ``dobcert.certificates.certifier.Certifier(loop, method)``, built
        once so that every cell re-solves one compiled program.
    max_cells : int
        Budget of solved cells (default 300).
    deadline : float, optional
        Wall-clock budget in seconds from the call. Budget or deadline stop the run; the
        result lists the unfinished cells and ``stop_reason``.
    progress : callable, optional
        ``progress(cell, n_solves)`` after each evaluated cell.
    compare : bool
        Compute Theorem 2's interval and the sampled stable set (and use the latter
        to skip refuted cells, see ``options.refute``).
    options : BisectOptions, optional
    max_boxes : int, optional
        Box partition budget of the default certifier: a cell no wider than
        ``options.partition_ratio`` that one P(θ) does not certify is branched over the plant
        box into at most this many sub-boxes, each with its own verified P
        (:class:`dobcert.certificates.partition.PartitionCertifier`). Default
        :data:`~dobcert.certificates.partition.DEFAULT_MAX_BOXES`; 1 switches it off.

    Returns
    -------
    BisectionResult

    Raises
    ------
    ModelError
        On a bad range, tolerance, budget or τ̄_v (naming the argument).
    VerificationError
        If the certifier answers for a cell other than the one asked.

    Examples
    --------
    A driver-logic run with a test double that certifies cells inside [0.1, 1]:

    >>> import dobcert
    >>> from types import SimpleNamespace
    >>> from dobcert.lmi.status import CellStatus
    >>> class Double:
    ...     method = "double"
    ...     def certify(self, tau_q, tau_v_max=None):
    ...         ok = 0.1 <= tau_q[0] and tau_q[1] <= 1.0
    ...         return SimpleNamespace(tau_q=tau_q, status=CellStatus.CERTIFIED if ok else CellStatus.INFEASIBLE)
    >>> r = bisect(dobcert.examples.paper(), (0.05, 0.5), certifier=Double(), compare=False)
    >>> r.intervals, r.stop_reason
    (((0.1, 0.5),), 'complete')
    """
    t_start = time.perf_counter()
    lo, hi = check_range("tau_q_range", tau_q_range)
    rtol = check_rtol(rtol)
    if isinstance(max_cells, bool) or not isinstance(max_cells, (int, np.integer)) or max_cells < 1:
        raise ModelError("max_cells", f"must be an integer >= 1, got {max_cells!r}")
    if deadline is not None and not (deadline > 0):
        raise ModelError("deadline", f"must be a positive number of seconds, got {deadline!r}")
    options = options or BisectOptions()
    if tau_v_max is not None:
        loop = loop.with_tau_v_max(tau_v_max)
    comparison, refuter = None, None
    if compare:
        comparison, sampled = reference_answers(loop, (lo, hi), options)
        if options.refute:
            refuter = Refuter(loop, loop.tau_v_max, comparison.sampled_stable, getattr(sampled, "witnesses", ()),
                               float(getattr(sampled, "rtol", 1e-3)))
    t0 = time.perf_counter()
    if certifier is None:
        from dobcert.certificates.partition import DEFAULT_MAX_BOXES, PartitionCertifier

        boxes = DEFAULT_MAX_BOXES if max_boxes is None else max_boxes
        from dobcert.certificates.certifier import Certifier

        base = cast(Certifier, default_certifier(loop, method))
        from dobcert.certificates.screen import WorstPlantScreen

        # the screen's worst plants from the refuter's own worst-case search (built once per run)
        screen = True if refuter is None else WorstPlantScreen(loop, method, base.options, find=refuter.probe)
        certifier = base if boxes == 1 else PartitionCertifier(loop, method, max_boxes=boxes, root=base,
                                                               partition_ratio=options.partition_ratio, screen=screen)
    build_time = time.perf_counter() - t0
    from dobcert.lmi.budget import Budget

    budget = Budget() if deadline is None else Budget(t_start + float(deadline), float(deadline))
    # the search stops asking where the certifier's solves stop (the deadline less its reserve),
    # so that no cell is answered "inconclusive" unsolved: the cells left are "unresolved"
    search = _CellSearch(certifier, loop.tau_v_max, rtol, options, refuter, int(max_cells),
                         budget.solve_stop(t_start), progress)
    limit = getattr(certifier, "set_budget", None) if budget.limited else None
    if limit is not None:  # every solve ends before the deadline (dobcert.lmi.budget)
        limit(budget)
    try:
        search.bracket(_coarse(lo, hi, options.cells_per_decade))
        search.refine_edges()
        while search.full_pass():
            search.refine_edges()
    finally:
        if limit is not None:
            limit(Budget())
    intervals = merge(search.leaves)
    return BisectionResult(
        loop_name=loop.name, method=str(getattr(certifier, "method", method)), tau_q_range=(lo, hi),
        tau_v_max=loop.tau_v_max, rtol=rtol, intervals=intervals, cells=tuple(search.leaves),
        unfinished=search.unfinished(), stranded=tuple(search.leaves[i] for i in search.stranded()),
        stop_reason=search.stop_reason, n_solves=search.n_solves,
        wall_time=time.perf_counter() - t_start, compile_time=build_time + search.compile_time,
        certify_time=search.solve_time,
        comparison=comparison, ratios=conservatism(intervals, comparison))
