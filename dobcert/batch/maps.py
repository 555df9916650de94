"""The stability map: certified τ_q sets over a geometric grid of τ̄_v (the picture behind Fig. 6).

Each row is the main job (:func:`dobcert.search.intervals.bisect`) at one τ̄_v, run as an
independent :class:`~dobcert.batch.jobs.BisectJob` on an executor
(:mod:`dobcert.batch.executors`: local processes, or a Dask cluster), re-checked on the
client (:func:`dobcert.batch.jobs.accept`) and, with a checkpoint, streamed to disk as it
finishes. Beside each certified set stand the sampled stable set (a necessary
condition) and Theorem 2's interval, as in the main job.

Certifying for (0, τ̄_v] with a larger τ̄_v is a stronger claim, so the certified sets
shrink as τ̄_v grows; on the paper example the lower end rises from 0.0122 at τ̄_v = 0.005
to 0.655 at 0.05, next to the sampled boundary (README, "Fig. 6").

Examples
--------
>>> import dobcert
>>> from dobcert.batch.executors import InlineExecutor
>>> m = stability_map(dobcert.examples.paper(), (0.1, 0.2), (0.005, 0.01), rows=2, rtol=0.5, executor=InlineExecutor())
>>> [r.certified for r in m.rows]
[((0.1, 0.2),), ((0.1, 0.2),)]
"""

from __future__ import annotations

import math
import os
import time
from collections import Counter
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from dobcert.batch.executors import Executor
from dobcert.batch.jobs import BisectJob, JobRow, JobStatus, RunStats, execute
from dobcert.core.exceptions import ModelError
from dobcert.core.figures import new_axes
from dobcert.core.html import html_table
from dobcert.core.text import format_intervals
from dobcert.lmi.status import CellStatus
from dobcert.model.loop import DOBLoop
from dobcert.search.common import DEFAULT_MAX_CELLS, DEFAULT_RTOL, check_range

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["stability_map", "MapResult", "map_jobs"]


def map_jobs(loop: DOBLoop, tau_q_range: tuple[float, float], tau_v_range: tuple[float, float], rows: int, *,
             method: str = "pdlf", rtol: float = DEFAULT_RTOL, max_cells: int = DEFAULT_MAX_CELLS) -> list[BisectJob]:
    """One job per τ̄_v, ``rows`` values geometric over ``tau_v_range`` (ends included)."""
    c, d = check_range("tau_v_range", tau_v_range)
    if isinstance(rows, bool) or not isinstance(rows, (int, np.integer)) or rows < 1:
        raise ModelError("rows", f"must be an integer >= 1, got {rows!r}")
    tvs = [c] if rows == 1 else [float(t) for t in np.geomspace(c, d, int(rows))]
    if rows > 1:
        tvs[0], tvs[-1] = c, d
    q = check_range("tau_q_range", tau_q_range)
    return [BisectJob(loop, q, tv, method, rtol, max_cells, label=f"{tv:.4g}") for tv in tvs]


@dataclass(frozen=True)
class MapResult:
    """Rows of certified τ_q sets over τ̄_v; :meth:`to_dict` is ``dobcert map --json``.

    ``rows`` are :class:`~dobcert.batch.jobs.JobRow` objects in increasing τ̄_v, one per
    requested τ̄_v whatever happened to its job (an ``unresolved`` row certifies nothing).
    ``workers`` is the executor's worker count, ``executor`` its kind.
    """

    loop_name: str
    method: str
    tau_q_range: tuple[float, float]
    tau_v_range: tuple[float, float]
    rtol: float
    rows: tuple[JobRow, ...]
    wall_time: float
    workers: int
    executor: str
    stats: RunStats

    def to_dict(self) -> dict:
        """Keys: ``loop``, ``method``, ``tau_q_range``, ``tau_v_range``, ``rtol``, ``rows`` (each
        {``tau_v_max``, ``certified``, ``sampled_stable``, ``analytic``: {``interval``,
        ``reason``}, ``status_counts``, ``status``, ...}), ``wall_time``, ``workers``,
        ``executor``, ``ran``, ``resumed``, ``unresolved``, ``rejected`` (checkpoint records
        that failed the client's review, whose rows were run again)."""
        return {"loop": self.loop_name, "method": self.method, "tau_q_range": list(self.tau_q_range),
                "tau_v_range": list(self.tau_v_range), "rtol": self.rtol, "rows": [r.to_dict() for r in self.rows],
                "wall_time": self.wall_time, "workers": self.workers, "executor": self.executor,
                "ran": self.stats.ran, "resumed": self.stats.resumed, "unresolved": self.stats.unresolved,
                "rejected": self.stats.rejected, "built_certifiers": self.stats.built_certifiers}

    def _repr_html_(self) -> str:
        """Jupyter's view: the certified tau_q set at each tau_v_max."""
        rows: list[tuple[str, object]] = [("method", self.method), ("tau_q range (s)", self.tau_q_range)]
        rows += [(f"tau_v_max = {r.tau_v_max:.4g} s", f"certified {format_intervals(r.certified)}; "
                                                     f"sampled stable {format_intervals(r.sampled_stable)}; {r.status.value}")
                 for r in self.rows]
        return html_table(f"stability map of {self.loop_name}", rows)

    def __repr__(self) -> str:
        counts = dict(Counter(r.status.value for r in self.rows))
        return (f"MapResult({self.loop_name!r}, method={self.method}, rows={len(self.rows)}, "
                f"tau_v_max=[{self.tau_v_range[0]:g}, {self.tau_v_range[1]:g}], jobs={counts}, "
                f"wall_time={self.wall_time:.1f}, workers={self.workers} {self.executor})")

    def plot(self, ax: Axes | None = None) -> Figure:
        """Draw the τ_q × τ̄_v plane on log axes; returns the matplotlib Figure.

        Certified cells are filled green; infeasible or inconclusive cells are hatched grey;
        unresolved cells (and rows) are pale yellow; refuted cells are pale red, with their
        unstable sampled witness as a red ×; the sampled stability boundary (the ends of the sampled stable
        set inside the range) is a blue line; Theorem 2's interval, where it exists, orange.
        """
        fig, ax = new_axes(ax, figsize=(10.0, 5.0))
        from matplotlib.patches import Patch, Rectangle

        tvs = np.array([r.tau_v_max for r in self.rows])
        edges = _band_edges(tvs)
        lo_q, hi_q = self.tau_q_range
        style: dict[str, dict[str, Any]] = {CellStatus.CERTIFIED.value: dict(facecolor="tab:green", edgecolor="none", alpha=0.8),
                 CellStatus.INFEASIBLE.value: dict(facecolor="0.85", edgecolor="0.5", hatch="///", linewidth=0),
                 CellStatus.INCONCLUSIVE.value: dict(facecolor="0.85", edgecolor="0.5", hatch="///", linewidth=0),
                 "refuted": dict(facecolor="mistyrose", edgecolor="none"),
                 "unresolved": dict(facecolor="khaki", edgecolor="none", alpha=0.7)}
        wx, wy = [], []
        for k, r in enumerate(self.rows):
            y0, y1 = edges[k], edges[k + 1]
            for c in r.cells:
                if c.status in style:
                    ax.add_patch(Rectangle((c.lo, y0), c.hi - c.lo, y1 - y0, **style[c.status]))
                if c.witness_tau_q is not None:
                    wx.append(c.witness_tau_q)
                    wy.append(r.tau_v_max)
            if r.analytic_interval is not None:
                a, b = r.analytic_interval
                ax.plot([a, b], [r.tau_v_max] * 2, color="tab:orange", linewidth=3)
        if wx:
            ax.plot(wx, wy, "x", color="tab:red", markersize=6, label="refuted: unstable sampled witness")
        done = [r for r in self.rows if r.status is JobStatus.DONE and r.sampled_stable]
        lower = [(r.sampled_stable[0][0], r.tau_v_max) for r in done if r.sampled_stable[0][0] > lo_q * 1.0001]
        upper = [(r.sampled_stable[-1][1], r.tau_v_max) for r in done if r.sampled_stable[-1][1] < hi_q / 1.0001]
        for pts, label in ((lower, "sampled boundary (necessary)"), (upper, None)):
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "-o", color="tab:blue", markersize=3, label=label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(lo_q, hi_q)
        ax.set_ylim(edges[0], edges[-1])
        ax.set_xlabel(r"$\tau_q$ (s)")
        ax.set_ylabel(r"$\bar\tau_v$ (s)")
        handles = [Patch(facecolor="tab:green", alpha=0.8, label=f"certified ({self.method})"),
                   Patch(facecolor="mistyrose", label="refuted (a sampled point is unstable)"),
                   Patch(facecolor="0.85", edgecolor="0.5", hatch="///", label="infeasible / inconclusive"),
                   Patch(facecolor="khaki", alpha=0.7, label="unresolved")]
        if all(r.analytic_interval is None for r in self.rows):
            handles.append(Patch(facecolor="none", edgecolor="none", label="Theorem 2: empty at every row"))
        got, labels = ax.get_legend_handles_labels()
        ax.legend(handles=handles + got, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
        ax.set_title(f"{self.loop_name}: certified $\\tau_q$ over $\\bar\\tau_v$ ({len(self.rows)} rows)")
        ax.grid(True, which="major", alpha=0.3)
        return fig


def _band_edges(tvs: np.ndarray) -> np.ndarray:
    """Row bands on a log axis: geometric midpoints, half a step beyond the ends."""
    if len(tvs) == 1:
        return np.array([tvs[0] / math.sqrt(2), tvs[0] * math.sqrt(2)])
    mids = np.sqrt(tvs[:-1] * tvs[1:])
    return np.concatenate([[tvs[0] ** 2 / mids[0]], mids, [tvs[-1] ** 2 / mids[-1]]])


def stability_map(loop: DOBLoop, tau_q_range: tuple[float, float] = (0.01, 10.0),
                  tau_v_range: tuple[float, float] = (0.001, 0.05), rows: int = 6, *,
                  method: str = "pdlf", rtol: float = DEFAULT_RTOL, max_cells: int = DEFAULT_MAX_CELLS,
                  executor: Executor | None = None, checkpoint: str | os.PathLike[str] | None = None,
                  progress: Callable[[JobRow], None] | None = None) -> MapResult:
    """Certified τ_q sets for ``rows`` values of τ̄_v geometric over ``tau_v_range``.

    Parameters
    ----------
    loop : DOBLoop
    tau_q_range, tau_v_range : (float, float)
    rows : int
    method, rtol, max_cells
        As in :func:`dobcert.search.intervals.bisect`, per row.
    executor : Executor, optional
        Where the rows run; default a :class:`LocalExecutor` with one process per core
        (closed on return).
    checkpoint : str or Path, optional
        JSON-lines file: finished rows are appended as they come back, and a run with the
        same arguments resumes from it (:class:`~dobcert.batch.jobs.Checkpoint`).
    progress : callable, optional
        ``progress(row)`` as each row is accepted.

    Returns
    -------
    MapResult

    Raises
    ------
    ModelError
        On a bad range or row count. ``CheckpointError`` for a checkpoint of another run.
    """
    t0 = time.perf_counter()
    tau_q_range = check_range("tau_q_range", tau_q_range)
    jobs = map_jobs(loop, tau_q_range, tau_v_range, rows, method=method, rtol=rtol, max_cells=max_cells)
    out, stats, workers, kind = execute(jobs, "map", executor, checkpoint, progress)
    return MapResult(loop.name, method, tau_q_range, check_range("tau_v_range", tau_v_range), float(rtol), out,
                     time.perf_counter() - t0, workers, kind, stats)
