"""What the plan costs on this loop: measured solve costs, the choices they drive, the wall-clock budget.

The :class:`~dobcert.certificates.certifier.Certifier` records every solve it makes in a
:class:`CostTable` (program kind, solver, wall time, iterations, whether its point passed
the check) and asks it, cell by cell:

* :meth:`CostTable.solver_order`: which conic solver runs first on a program kind — the
  one with the lowest measured wall time per interior-point iteration (the iteration counts
  of both solvers are alike, 15–40, while their cost per iteration differs by up to 10× with
  the block structure: benchmarks/README.md, section 5). A solver not yet measured on the
  kind is tried once first, on the next cell, capped at :data:`EXPLORE_FACTOR` times the
  measured one's typical solve, so that one measurement costs at most that much.
* :meth:`CostTable.stage_due`: whether a cheaper, more conservative program (the box
  program before the vertex programs, a common P before pdlf) is worth a try first: when
  its success rate ``s`` over the last :data:`WINDOW` tries and the measured costs give
  ``cost(cheap) < s · cost(next)``, else every :data:`RETRY_EVERY` skipped cells, so that
  the measurement follows the cells as they change.
* :meth:`CostTable.step_due`: a fallback step (not the first of a cell's plan) that
  settled nothing — no verified point, no proof of infeasibility — on its last
  :data:`FALLBACK_WINDOW` tries on this loop is skipped, and tried again every :data:`RETRY_EVERY`
  cells: a refused cell then costs its first solves, not the whole chain of fallbacks.
* :meth:`CostTable.step_cap`: a solve of a program and solver that have certified before
  is stopped after :data:`STEP_FACTOR` times the longest certified solve (plus
  :data:`STEP_FLOOR` seconds): the refusals that ran 20 times longer than any success
  are cut, and the plan goes on to its next step.

Every choice is a function of the recorded measurements only (tests inject a table), and
none of them certifies anything: whatever produced a point, a cell is certified only by
:func:`dobcert.lmi.check.check_solution`.

:class:`Budget` is a wall-clock budget (``bisect --deadline``): the time limit of each
solve is what is left of it minus a reserve of :data:`RESERVE_FRACTION` of the whole, kept
for the check of the last point and the report, so that the run ends within the deadline.

Examples
--------
>>> t = CostTable()
>>> t.record("common", "CLARABEL", wall=2.0, iterations=20, certified=True)
>>> t.solver_order("common", ("CLARABEL", "CVXOPT"))   # CVXOPT is measured next (2 s >= EXPLORE_FROM)
('CVXOPT', 'CLARABEL')
>>> t.record("common", "CVXOPT", wall=3.0, iterations=20, certified=True)
>>> t.solver_order("common", ("CLARABEL", "CVXOPT"))   # 0.1 s against 0.15 s per iteration
('CLARABEL', 'CVXOPT')
>>> b = Budget.after(100.0, now=0.0)
>>> b.solve_stop(now=10.0)   # 100 s from 0, 5 s kept back
95.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

__all__ = ["Measurement", "CostTable", "Budget", "KINDS", "WINDOW", "RETRY_EVERY", "EXPLORE_FACTOR", "STEP_FACTOR",
           "STEP_FLOOR", "RESERVE_FRACTION", "EXPLORE_FROM", "FALLBACK_WINDOW"]

#: The built-in program kinds, cheapest and most conservative first (a registered structure adds its name).
KINDS = ("box", "common", "pdlf")
#: Success rates are read over this many of a kind's latest tries.
WINDOW = 6
#: A fallback step that settled none of its last this many tries is skipped.
FALLBACK_WINDOW = 3
#: A skipped cheap stage is tried again after this many skipped cells.
RETRY_EVERY = 8
#: Another solver is measured on a kind only where the measured one's typical solve takes this many seconds.
EXPLORE_FROM = 1.0
#: A solver's first solve on a kind is stopped after this many times the measured solver's typical solve.
EXPLORE_FACTOR = 3.0
#: A solve of a kind and solver that certified before is stopped after this many times its longest certified solve ...
STEP_FACTOR = 5.0
#: ... plus this many seconds (a floor for cells that certify in milliseconds).
STEP_FLOOR = 10.0
#: The share of a wall-clock budget kept back from the solves, for the last check and the report.
RESERVE_FRACTION = 0.05


@dataclass(frozen=True)
class Measurement:
    """One solve: program kind, solver label, wall seconds, iterations, and whether its point passed the check."""

    kind: str
    solver: str
    wall: float
    iterations: int
    certified: bool
    formulation: str = ""
    settled: bool = False  # certified, or the solver proved the program infeasible

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or not self.kind:
            raise ValueError(f"kind must name a program ('box' or a structure's name), got {self.kind!r}")
        if not (math.isfinite(self.wall) and self.wall >= 0):
            raise ValueError(f"wall must be a non-negative number of seconds, got {self.wall!r}")
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, int) or self.iterations < 0:
            raise ValueError(f"iterations must be a non-negative whole number, got {self.iterations!r}")

    @property
    def per_iteration(self) -> float:
        return self.wall / max(self.iterations, 1)


@dataclass
class CostTable:
    """The measured solves of one certifier (mutable: the certifier appends as it goes).

    Examples
    --------
    >>> t = CostTable()
    >>> t.stage_due("box", "common")        # nothing measured yet: try it
    True
    >>> for _ in range(3):
    ...     t.record("box", "CLARABEL", 1.0, 10, certified=False)
    ...     t.record("common", "CLARABEL", 2.0, 20, certified=True)
    >>> t.stage_due("box", "common")        # s = 1/5 (Laplace), 1.0 > 0.2 * 2.0: skip
    False
    """

    measurements: list = field(default_factory=list)
    skipped: dict = field(default_factory=dict)

    def record(self, kind: str, solver: str, wall: float, iterations: int | None, certified: bool,
               formulation: str = "", infeasible: bool = False) -> None:
        """Append one solve (``infeasible``: the solver proved the program infeasible)."""
        self.measurements.append(Measurement(kind, str(solver), float(wall), int(iterations or 0), bool(certified),
                                             str(formulation), bool(certified or infeasible)))

    def step_due(self, kind: str, solver: str, formulation: str) -> bool:
        """Whether a fallback step runs on the next cell (module docstring)."""
        last = [m for m in self._of(kind, solver) if m.formulation == formulation][-FALLBACK_WINDOW:]
        return self._due((kind, solver, formulation), len(last) < FALLBACK_WINDOW or any(m.settled for m in last))

    def _due(self, key, worth: bool) -> bool:
        """``worth``, or else True once every RETRY_EVERY + 1 calls for ``key`` (the retry that re-measures)."""
        self.skipped[key] = 0 if worth else self.skipped.get(key, 0) + 1
        if self.skipped[key] > RETRY_EVERY:
            self.skipped[key] = 0
        return self.skipped[key] == 0

    def _of(self, kind: str, solver: str | None = None) -> list:
        return [m for m in self.measurements if m.kind == kind and (solver is None or m.solver == solver)]

    def per_iteration(self, kind: str, solver: str) -> float | None:
        """The median wall seconds per iteration of ``solver`` on ``kind``; ``None``: not measured."""
        ms = self._of(kind, solver)
        return _median([m.per_iteration for m in ms]) if ms else None

    def cost(self, kind: str) -> float | None:
        """The typical wall seconds of one solve of ``kind`` (median over its certified solves,
        else over all of them); ``None``: never solved."""
        ms = self._of(kind)
        good = [m.wall for m in ms if m.certified]
        return _median(good or [m.wall for m in ms]) if ms else None

    def success_rate(self, kind: str) -> float:
        """(certified + 1) / (tries + 2) over the last :data:`WINDOW` tries of ``kind``."""
        last = self._of(kind)[-WINDOW:]
        return (sum(m.certified for m in last) + 1.0) / (len(last) + 2.0)

    def solver_order(self, kind: str, solvers: Sequence[str]) -> tuple:
        """``solvers`` reordered for ``kind``: one not yet measured first (to measure it) when
        another is and its solves take :data:`EXPLORE_FROM` seconds or more; the measured
        ones by wall time per iteration, ties in the given order; the others after them."""
        solvers = tuple(solvers)
        known = {s: c for s in solvers if (c := self.per_iteration(kind, s)) is not None}
        measured = tuple(sorted(known, key=lambda s: known[s]))
        if not measured:
            return solvers
        fresh = tuple(s for s in solvers if s not in known)
        if fresh and self._typical(kind) >= EXPLORE_FROM:
            return fresh[:1] + measured + fresh[1:]
        return measured + fresh

    def _typical(self, kind: str) -> float:
        return _median([m.wall for m in self._of(kind)])

    def exploring(self, kind: str, solver: str) -> bool:
        """Whether a solve of ``solver`` on ``kind`` would be its first while another solver's was measured."""
        return not self._of(kind, solver) and bool(self._of(kind))

    def step_cap(self, kind: str, solver: str) -> float | None:
        """Seconds a solve of ``solver`` on ``kind`` may take (see the module docstring); ``None``: no cap yet."""
        if self.exploring(kind, solver):
            return EXPLORE_FACTOR * max(self._typical(kind), STEP_FLOOR / EXPLORE_FACTOR)
        good = [m.wall for m in self._of(kind, solver) if m.certified]
        return STEP_FACTOR * max(good) + STEP_FLOOR if good else None

    def stage_due(self, kind: str, then: str) -> bool:
        """Whether the cheaper ``kind`` runs before ``then`` on the next cell (module docstring)."""
        cheap, rest = self.cost(kind), self.cost(then)
        return self._due(kind, cheap is None or rest is None or cheap < self.success_rate(kind) * rest)


def _median(xs: Sequence[float]) -> float:
    s = sorted(xs)
    k = len(s) // 2
    return s[k] if len(s) % 2 else 0.5 * (s[k - 1] + s[k])


@dataclass(frozen=True)
class Budget:
    """A wall-clock budget of ``total`` seconds ending at ``stop_at`` (:func:`time.perf_counter` readings).

    ``Budget()`` has no limit.
    """

    stop_at: float | None = None
    total: float | None = None

    def __post_init__(self) -> None:
        if (self.stop_at is None) != (self.total is None):
            raise ValueError("stop_at and total are given together or not at all")
        if self.total is not None and not (math.isfinite(self.total) and self.total > 0):
            raise ValueError(f"total must be a positive number of seconds, got {self.total!r}")
        if self.stop_at is not None and not math.isfinite(self.stop_at):
            raise ValueError(f"stop_at must be finite, got {self.stop_at!r}")

    @classmethod
    def after(cls, seconds: float, now: float) -> "Budget":
        """The budget of ``seconds`` from ``now``."""
        return cls(float(now) + float(seconds), float(seconds))

    @property
    def limited(self) -> bool:
        return self.stop_at is not None

    def solve_stop(self, now: float, cap: float | None = None) -> float | None:
        """When a solve started at ``now`` must end: the budget's end less its reserve
        (:data:`RESERVE_FRACTION` of the whole), and ``now + cap`` if that is sooner; ``None``: no limit."""
        ends = [] if cap is None else [float(now) + float(cap)]
        if self.stop_at is not None and self.total is not None:
            ends.append(self.stop_at - RESERVE_FRACTION * self.total)
        return min(ends) if ends else None

    def exhausted(self, now: float) -> bool:
        """Nothing is left for a solve (past the end less the reserve)."""
        stop = self.solve_stop(now)
        return stop is not None and now >= stop
