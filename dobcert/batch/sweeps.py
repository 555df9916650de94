"""The design sweep: the main job over many candidate loops (a folder of configs), one row each.

Every loop is an independent :class:`~dobcert.batch.jobs.BisectJob` at its own τ̄_v, run
on an executor and re-checked on the client exactly like a map row
(:mod:`dobcert.batch.jobs`). A row reports the certified set, its *coverage* of the
sampled set (the fraction of the sampled stable set's log-length that is
certified; at most 1 when the answers are consistent, since sampling is a necessary
condition) and the time the job took.

Examples
--------
>>> import dobcert
>>> from dobcert.batch.executors import InlineExecutor
>>> s = sweep([dobcert.examples.paper()], (0.1, 0.2), rtol=0.5, executor=InlineExecutor())
>>> s.rows[0].certified, round(coverage(s.rows[0]), 3)
(((0.1, 0.2),), 1.0)
"""

from __future__ import annotations

import math
import os
import time
from collections import Counter
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Sequence

from dobcert.batch.executors import Executor
from dobcert.batch.jobs import BisectJob, JobRow, JobStatus, RunStats, execute
from dobcert.core.exceptions import ModelError
from dobcert.core.figures import new_axes
from dobcert.core.html import html_table
from dobcert.core.text import format_intervals
from dobcert.model.loop import DOBLoop
from dobcert.search.common import DEFAULT_MAX_CELLS, DEFAULT_RTOL, check_range

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["sweep", "SweepResult", "coverage"]


def _log_length(intervals: Sequence[tuple[float, float]]) -> float:
    return sum(math.log(b / a) for a, b in intervals)


def coverage(row: JobRow) -> float | None:
    """Log-length of the certified set over that of the sampled stable set (None if nothing sampled stable)."""
    total = _log_length(row.sampled_stable)
    return None if total <= 0 else _log_length(row.certified) / total


@dataclass(frozen=True)
class SweepResult:
    """One row per loop, in the order given; :meth:`to_dict` holds them all."""

    method: str
    tau_q_range: tuple[float, float]
    rtol: float
    rows: tuple[JobRow, ...]
    wall_time: float
    workers: int
    executor: str
    stats: RunStats

    def row_dicts(self) -> list[dict]:
        """One JSON object per row (the lines of ``dobcert sweep --json``)."""
        return [{**r.to_dict(), "config": r.label, "coverage": coverage(r)} for r in self.rows]

    def to_dict(self) -> dict:
        return {"method": self.method, "tau_q_range": list(self.tau_q_range), "rtol": self.rtol,
                "rows": self.row_dicts(), "wall_time": self.wall_time, "workers": self.workers,
                "executor": self.executor, "ran": self.stats.ran, "resumed": self.stats.resumed,
                "unresolved": self.stats.unresolved, "rejected": self.stats.rejected}

    def _repr_html_(self) -> str:
        """Jupyter's view: one row per config (certified set, sampled stable set, coverage, status)."""
        rows: list[tuple[str, object]] = [("method", self.method), ("tau_q range (s)", self.tau_q_range)]
        for r in self.rows:
            cov = coverage(r)
            rows.append((f"{r.label} (τ̄_v = {r.tau_v_max:g} s)",
                         f"certified {format_intervals(r.certified)}; sampled stable {format_intervals(r.sampled_stable)}; "
                         f"coverage {'–' if cov is None else f'{cov:.3f}'}; {r.status.value}"))
        return html_table(f"sweep of {len(self.rows)} configs", rows)

    def plot(self, ax: Axes | None = None) -> Figure:
        """One row per config on a log τ_q axis (s): the sampled stable set (a necessary
        condition, pale blue) under the certified set (green), Theorem 2's interval (orange
        line) and refuted cells' unstable witnesses (red ×); returns the matplotlib Figure."""
        fig, ax = new_axes(ax, figsize=(9.0, 1.2 + 0.55 * len(self.rows)))
        from matplotlib.patches import Patch

        for k, r in enumerate(self.rows):
            y = len(self.rows) - 1 - k   # the first config on top
            for a, b in r.sampled_stable:
                ax.barh(y, b - a, left=a, height=0.7, color="lightsteelblue", edgecolor="none")
            for a, b in r.certified:
                ax.barh(y, b - a, left=a, height=0.4, color="tab:green", edgecolor="none")
            if r.analytic_interval is not None:
                ax.plot(list(r.analytic_interval), [y - 0.3] * 2, color="tab:orange", lw=2.5)
            wx = [c.witness_tau_q for c in r.cells if c.witness_tau_q is not None]
            ax.plot(wx, [y] * len(wx), "x", color="tab:red", markersize=6)
            if r.status is not JobStatus.DONE:
                ax.text(self.tau_q_range[0], y, f"  {r.status.value}", va="center", fontsize=8, color="0.3")
        ax.set_xscale("log")
        ax.set_xlim(*self.tau_q_range)
        ax.set_ylim(-0.6, len(self.rows) - 0.4)
        ax.set_yticks(range(len(self.rows)))
        ax.set_yticklabels([f"{r.label}\nτ̄_v = {r.tau_v_max:g} s" for r in reversed(self.rows)], fontsize=8)
        ax.set_xlabel("τ_q (s)")
        handles = [Patch(color="lightsteelblue", label="sampled stable (necessary)"),
                   Patch(color="tab:green", label=f"certified ({self.method})")]
        if any(r.analytic_interval is not None for r in self.rows):
            handles.append(Patch(color="tab:orange", label="Theorem 2 interval"))
        if any(c.witness_tau_q is not None for r in self.rows for c in r.cells):
            handles.append(Patch(color="tab:red", label="× refuted: unstable sampled witness"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
        ax.set_title(f"sweep: certified τ_q per config ({len(self.rows)} configs)", fontsize=10)
        ax.grid(True, axis="x", which="major", alpha=0.3)
        return fig

    def __repr__(self) -> str:
        counts = dict(Counter(r.status.value for r in self.rows))
        n_cert = sum(bool(r.certified) for r in self.rows)
        return (f"SweepResult(loops={len(self.rows)}, method={self.method}, jobs={counts}, "
                f"certified_somewhere={n_cert}, wall_time={self.wall_time:.1f}, workers={self.workers} {self.executor})")


def sweep(loops: Sequence[DOBLoop], tau_q_range: tuple[float, float] = (0.01, 10.0), *,
          labels: Sequence[str] | None = None, method: str = "pdlf", rtol: float = DEFAULT_RTOL,
          max_cells: int = DEFAULT_MAX_CELLS, executor: Executor | None = None,
          checkpoint: str | os.PathLike[str] | None = None,
          progress: Callable[[JobRow], None] | None = None) -> SweepResult:
    """The main job on every loop of ``loops`` (each at its own τ̄_v).

    Parameters
    ----------
    loops : sequence of DOBLoop
    tau_q_range : (float, float)
    labels : sequence of str, optional
        Row names (default: ``loop.source``).
    method, rtol, max_cells, executor, checkpoint, progress
        As in :func:`dobcert.batch.maps.stability_map`.

    Returns
    -------
    SweepResult
    """
    t0 = time.perf_counter()
    loops = list(loops)
    if not loops:
        raise ModelError("loops", "needs at least one loop")
    labels = [lp.source for lp in loops] if labels is None else list(labels)
    if len(labels) != len(loops):
        raise ModelError("labels", f"needs one label per loop, got {len(labels)} for {len(loops)}")
    tau_q_range = check_range("tau_q_range", tau_q_range)
    jobs = [BisectJob(lp, tau_q_range, None, method, rtol, max_cells, label=lab) for lp, lab in zip(loops, labels)]
    out, stats, workers, kind = execute(jobs, "sweep", executor, checkpoint, progress)
    return SweepResult(method, tau_q_range, float(rtol), out, time.perf_counter() - t0, workers,
                       kind, stats)
