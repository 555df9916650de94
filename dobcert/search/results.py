"""What the τ_q search returns: cells, their labels, the merged intervals.

:class:`Cell` is one τ_q cell with its answer (a :class:`~dobcert.lmi.status.CellStatus`
from a certifier, or a :class:`NotSolved` label the search gave it), :func:`merge` joins
adjacent certified cells into intervals, and :class:`BisectionResult` is the answer of
:func:`dobcert.search.intervals.bisect`.

Examples
--------
>>> from dobcert.lmi.status import CellStatus
>>> merge([Cell(1, 2, CellStatus.CERTIFIED), Cell(2, 4, CellStatus.CERTIFIED), Cell(4, 8, NotSolved.REFUTED)])
((1, 4),)
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Sequence

from dobcert.core.html import html_table
from dobcert.core.text import format_intervals
from dobcert.lmi.status import CellStatus
from dobcert.search.comparison import Comparison, interval_ratios

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from dobcert.references.sampled import Witness

__all__ = ["NotSolved", "Cell", "BisectionResult", "merge"]


class NotSolved(str, Enum):
    """Label of a cell that was not solved (distinct from the three certificate statuses)."""

    REFUTED = "refuted"        #: contains a τ_q with a re-checked unstable sampled witness
    UNRESOLVED = "unresolved"  #: budget or deadline reached before it was solved

    def __str__(self) -> str:  # pragma: no cover - trivial
        return self.value


@dataclass(frozen=True)
class Cell:
    """One leaf of the τ_q partition.

    ``status`` is a :class:`CellStatus` when the cell itself was solved (``certificate``
    holds the certifier's answer), or a :class:`NotSolved` label (``witness`` holds the
    unstable sample of a refuted cell). ``note`` records a solver failure message.
    """

    lo: float
    hi: float
    status: CellStatus | NotSolved
    certificate: object = field(default=None, repr=False)  # its P arrays would flood the repr
    witness: Witness | None = None
    note: str = ""

    @property
    def tau_q(self) -> tuple[float, float]:
        return (self.lo, self.hi)

    @property
    def ratio(self) -> float:
        """Relative width b/a."""
        return self.hi / self.lo

    @property
    def certified(self) -> bool:
        return self.status is CellStatus.CERTIFIED

    @property
    def solved(self) -> bool:
        return isinstance(self.status, CellStatus)


@dataclass(frozen=True)
class BisectionResult:
    """Outcome of :func:`bisect`; :meth:`to_dict` gives its JSON form.

    ``intervals`` are the certified τ_q intervals (merged certified cells); ``cells`` the leaf
    partition of the range; ``unfinished`` the cells the run would still have solved or
    split when it stopped (``stop_reason`` is ``"complete"``, ``"max_cells"`` or ``"deadline"``),
    and every cell left inconclusive although it may hold sampled-stable τ_q; ``stranded``
    are those of them that no certified cell touches (not edge cells: stable samples the
    run could not certify down to ``finest_ratio``).
    Times are wall-clock seconds: ``wall_time`` the whole call, ``certify_time`` inside the
    certifier (including the compilation on first use, reported as ``compile_time``), the
    rest mostly the comparison (``comparison.sampled_time``, ``analytic_time``).
    ``ratios`` holds the conservatism figures of :func:`conservatism`.
    """

    loop_name: str
    method: str
    tau_q_range: tuple[float, float]
    tau_v_max: float
    rtol: float
    intervals: tuple[tuple[float, float], ...]
    cells: tuple[Cell, ...]
    unfinished: tuple[Cell, ...]
    stop_reason: str
    n_solves: int
    wall_time: float
    compile_time: float
    certify_time: float
    comparison: Comparison | None = None
    ratios: dict = field(default_factory=dict)
    stranded: tuple = ()

    @property
    def finished(self) -> bool:
        return self.stop_reason == "complete"

    def _repr_html_(self) -> str:
        """Jupyter's view: the certified set and how the run ended."""
        counts = Counter(c.status.value for c in self.cells)
        return html_table(f"bisection of {self.loop_name}", [
            ("certified tau_q (s)", format_intervals(self.intervals)), ("method", self.method),
            ("tau_q range (s)", self.tau_q_range), ("tau_v_max (s)", self.tau_v_max),
            ("cells", ", ".join(f"{k} {v}" for k, v in counts.items())), ("LMI solves", self.n_solves),
            ("stop", self.stop_reason), ("wall time (s)", self.wall_time)])

    def __repr__(self) -> str:
        counts = Counter(c.status.value for c in self.cells)
        return (f"BisectionResult({self.loop_name!r}, method={self.method!r}, certified={format_intervals(self.intervals)}, "
                f"tau_v_max={self.tau_v_max:g}, cells={dict(counts)}, solves={self.n_solves}, stop={self.stop_reason!r})")

    def plot(self, ax: Axes | None = None) -> Figure:
        """The certified intervals beside the references on a log τ_q axis; returns the Figure."""
        from dobcert.search.plots import plot_intervals

        return plot_intervals(self, ax=ax)

    def to_dict(self) -> dict:
        """The JSON object of ``dobcert bisect --json`` for one method.

        Keys: ``loop``, ``method``, ``tau_q_range``, ``tau_v_max``, ``rtol``, ``certified``
        (list of [lo, hi]), ``sampled_stable`` (list of [lo, hi], or null without comparison:
        the seeded samples' set after the worst-case search; ``sampled_seeded`` before it, and
        ``worst_case`` one entry per moved end with its witness, all necessary conditions),
        ``analytic`` ({``interval``: [lo, hi] or null, ``reason``}, or null), ``ratios`` (of the
        widest certified interval), ``interval_ratios`` (one {``interval``, ``lower``, ``upper``}
        per certified interval, empty for an empty set),
        ``cells`` (the leaf partition, {``tau_q``, ``status``} with ``witness`` for refuted
        cells), ``status_counts``, ``unfinished``, ``stop_reason``, ``finished``, ``n_solves``,
        ``n_spectra`` and ``wall_time`` / ``timing`` (seconds).
        """
        result = self
        comp = result.comparison
        return {
            "loop": result.loop_name,
            "method": result.method,
            "tau_q_range": list(result.tau_q_range),
            "tau_v_max": result.tau_v_max,
            "rtol": result.rtol,
            "certified": [list(iv) for iv in result.intervals],
            "sampled_stable": None if comp is None else [list(iv) for iv in comp.sampled_stable],
            "sampled_seeded": None if comp is None else [list(iv) for iv in comp.sampled_seeded],
            "worst_case": None if comp is None else [m.to_dict() for m in comp.worst_case],
            "analytic": None if comp is None else {
                "interval": None if comp.analytic_interval is None else list(comp.analytic_interval),
                "reason": comp.analytic_reason},
            "ratios": dict(result.ratios),
            "interval_ratios": [{"interval": list(iv), "lower": lo, "upper": hi}
                                for iv, (lo, hi) in zip(result.intervals, interval_ratios(result.intervals, comp))],
            "cells": [_cell_dict(c) for c in result.cells],
            "status_counts": dict(Counter(c.status.value for c in result.cells)),
            "unfinished": [_cell_dict(c) for c in result.unfinished],
            "stranded": [_cell_dict(c) for c in result.stranded],
            "n_partitioned": sum(1 for c in result.cells if c.certified and hasattr(c.certificate, "n_boxes")),
            # sub-box solves of the partitions the leaves hold, certified or not (issue 23's "partition solves")
            "n_partition_solves": sum(int(getattr(c.certificate, "n_solves", 0)) for c in result.cells
                                      if hasattr(c.certificate, "n_boxes")),
            "stop_reason": result.stop_reason,
            "finished": result.finished,
            "n_solves": result.n_solves,
            "n_spectra": None if comp is None else comp.n_spectra,
            "wall_time": result.wall_time,
            "timing": {"certify": result.certify_time, "compile": result.compile_time,
                       "sampled": None if comp is None else comp.sampled_time,
                       "analytic": None if comp is None else comp.analytic_time},
        }


# --------------------------------------------------------------------------- helpers


def _cell_dict(cell: Cell) -> dict:
    d = {"tau_q": [cell.lo, cell.hi], "status": cell.status.value}
    if cell.witness is not None:
        w = cell.witness
        d["witness"] = {"tau_q": w.tau_q, "tau_v": w.tau_v, "plant": dict(w.plant) if w.plant else w.plant,
                        "abscissa": getattr(w, "abscissa", None)}
    if cell.note:
        d["note"] = cell.note
    return d


def merge(cells: Sequence[Cell]) -> tuple[tuple[float, float], ...]:
    """Merge adjacent certified leaves into intervals (leaves are sorted and contiguous).

    Examples
    --------
    >>> c = [Cell(1, 2, CellStatus.CERTIFIED), Cell(2, 4, CellStatus.CERTIFIED), Cell(4, 8, NotSolved.REFUTED)]
    >>> merge(c)
    ((1, 4),)
    """
    out: list[list[float]] = []
    for c in cells:
        if not c.certified:
            continue
        if out and out[-1][1] == c.lo:
            out[-1][1] = c.hi
        else:
            out.append([c.lo, c.hi])
    return tuple((lo, hi) for lo, hi in out)


