"""The design sweep: the main job over many candidate loops (a folder of configs), one row each.

Every loop is an independent :class:`~dobcert.search.jobs.BisectJob` at its own τ̄_v, run
on an executor and re-checked on the client exactly like a map row
(:mod:`dobcert.search.jobs`). A row reports the certified set, its *coverage* of the
sampled exact set (the fraction of the sampled stable set's log-length that is
certified; at most 1 when the answers are consistent, since sampling is a necessary
condition) and the time the job took.

Examples
--------
>>> import dobcert
>>> from dobcert.search.executors import InlineExecutor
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
from typing import Callable, Sequence

from dobcert.core.exceptions import ModelError
from dobcert.model.loop import DOBLoop
from dobcert.search.common import DEFAULT_MAX_CELLS, DEFAULT_RTOL, check_range
from dobcert.search.executors import Executor
from dobcert.search.jobs import BisectJob, JobRow, RunStats, execute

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
        As in :func:`dobcert.search.maps.stability_map`.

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
