"""One main job per row or config, run anywhere, re-checked at home, streamed to a checkpoint.

A :class:`BisectJob` is one call of :func:`dobcert.search.intervals.bisect` (the main job)
on one loop at one τ̄_v. :func:`run_job` is what a worker executes: it keeps one
:class:`dobcert.certificates.certifier.Certifier` per (loop fingerprint, method) in its own
thread (so a worker compiles the program once, not once per job) and returns a plain
JSON-ready *record*: the bisection's ``to_dict()``, the certificates of its certified
cells, and where it ran.

A worker is not trusted, nor is a checkpoint file. :func:`accept` turns a record into a
:class:`JobRow` on the client after :func:`dobcert.batch.records.review`: the record
must be bound to the job (key, version, options) and well formed (cells that partition
the range, known labels, ordered intervals inside it); every cell it calls certified is
re-verified with :func:`dobcert.certificates.certifier.verify` against the client's own loop
(the numpy check of every vertex condition, docs/design.md "Certificates"), every
refuted cell's witness is recomputed, and a cell that fails is demoted to
``inconclusive``; Theorem 2's interval is recomputed. The certified intervals are
re-merged from the cells that passed.

:func:`run_jobs` ties an executor, the review and a :class:`Checkpoint`
(:mod:`dobcert.batch.checkpoints`) together: what the client accepted is appended
(written and fsynced) as each job finishes; a resumed run takes a job's record only if it
passes the strict review (no demotion, the sampled set recomputed and equal) and runs
the job again otherwise; a job without a record (dead worker, lost scheduler) is
reported ``unresolved``: never dropped, never certified.

Examples
--------
>>> import dobcert
>>> job = BisectJob(dobcert.examples.paper(), (0.1, 0.2), tau_v_max=0.01, rtol=0.5)
>>> row = accept(job, run_job(job))
>>> row.status.value, row.certified, row.n_rechecked
('done', ((0.1, 0.2),), 1)
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import threading
import time
from collections import Counter, OrderedDict
from dataclasses import dataclass, field
from enum import Enum
from typing import Callable, Sequence

from dobcert.batch.checkpoints import CHECKPOINT_FORMAT, Checkpoint, CheckpointError
from dobcert.batch.executors import Executor, JobFailure
from dobcert.batch.records import CellRecord, RecordRejected, Reviewed, review
from dobcert.core.exceptions import ModelError
from dobcert.core.log import get_logger, version
from dobcert.core.serial import jsonable
from dobcert.model.loop import DOBLoop
from dobcert.search.common import DEFAULT_MAX_CELLS, DEFAULT_RTOL, check_range, check_rtol
from dobcert.search.comparison import Comparison, conservatism
from dobcert.search.intervals import merge

__all__ = ["BisectJob", "JobRow", "JobStatus", "CellRecord", "run_job", "accept", "unresolved",
           "run_jobs", "execute", "RunStats", "Checkpoint", "CheckpointError", "CHECKPOINT_FORMAT"]

#: Certifiers kept per worker thread (a long-lived Dask worker may see many loops).
CACHE_SIZE = 8

_log = get_logger(__name__)


class JobStatus(str, Enum):
    """Whether a job's record came back (``done``) or not (``unresolved``)."""

    DONE = "done"
    UNRESOLVED = "unresolved"


@dataclass(frozen=True)
class BisectJob:
    """The main job on ``loop`` at τ̄_v = ``tau_v_max`` (``None``: the loop's own).

    ``label`` names the job in tables (a config path, a τ̄_v) and is not part of its key.
    """

    loop: DOBLoop
    tau_q_range: tuple[float, float]
    tau_v_max: float | None = None
    method: str = "pdlf"
    rtol: float = DEFAULT_RTOL
    max_cells: int = DEFAULT_MAX_CELLS
    label: str = ""

    def __post_init__(self):
        object.__setattr__(self, "tau_q_range", check_range("tau_q_range", self.tau_q_range))
        object.__setattr__(self, "rtol", check_rtol(self.rtol))
        if self.tau_v_max is not None and not (float(self.tau_v_max) > 0 and float(self.tau_v_max) < float("inf")):
            raise ModelError("tau_v_max", f"must be a positive number, got {self.tau_v_max!r}")
        if isinstance(self.max_cells, bool) or not isinstance(self.max_cells, int) or self.max_cells < 1:
            raise ModelError("max_cells", f"must be an integer >= 1, got {self.max_cells!r}")

    @property
    def tv(self) -> float:
        """The τ̄_v the job certifies for."""
        return float(self.loop.tau_v_max if self.tau_v_max is None else self.tau_v_max)

    def key(self) -> str:
        """SHA-256 of the loop fingerprint, the method and every parameter of the job."""
        body = {"fingerprint": self.loop.fingerprint(), "method": self.method, "tau_q_range": list(self.tau_q_range),
                "tau_v_max": repr(self.tv), "rtol": repr(self.rtol), "max_cells": self.max_cells}
        return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class JobRow:
    """The client's answer for one job: certified intervals re-merged from re-verified cells.

    ``n_rechecked`` certificates were verified on the client; ``n_demoted`` of the cells
    the worker called certified failed that check and count as inconclusive. ``resumed``
    says the record came from the checkpoint. An ``unresolved`` row certifies nothing.
    """

    key: str
    label: str
    tau_v_max: float
    status: JobStatus
    certified: tuple[tuple[float, float], ...] = ()
    sampled_stable: tuple[tuple[float, float], ...] = ()
    analytic_interval: tuple[float, float] | None = None
    analytic_reason: str = ""
    cells: tuple[CellRecord, ...] = field(default=(), repr=False)
    ratios: dict = field(default_factory=dict)
    n_solves: int = 0
    elapsed: float = 0.0
    cpu_time: float = 0.0
    worker: str = ""
    n_rechecked: int = 0
    n_demoted: int = 0
    resumed: bool = False
    note: str = ""

    @property
    def status_counts(self) -> dict:
        return dict(Counter(c.status for c in self.cells))

    def __repr__(self) -> str:
        certified = " U ".join(f"[{a:.4g}, {b:.4g}]" for a, b in self.certified) or "empty"
        return (f"JobRow({self.label!r}, tau_v_max={self.tau_v_max:.4g}, status={self.status.value}, "
                f"certified={certified}, cells={self.status_counts}, rechecked={self.n_rechecked}, "
                f"demoted={self.n_demoted}{', resumed' if self.resumed else ''})")

    def to_dict(self) -> dict:
        return jsonable({
            "label": self.label, "tau_v_max": self.tau_v_max, "status": self.status.value,
            "certified": [list(iv) for iv in self.certified],
            "sampled_stable": [list(iv) for iv in self.sampled_stable],
            "analytic": {"interval": None if self.analytic_interval is None else list(self.analytic_interval),
                         "reason": self.analytic_reason},
            "status_counts": self.status_counts, "ratios": dict(self.ratios), "n_solves": self.n_solves,
            "elapsed": self.elapsed, "cpu_time": self.cpu_time, "worker": self.worker, "rechecked": self.n_rechecked,
            "demoted": self.n_demoted, "resumed": self.resumed, "note": self.note,
            "cells": [c.to_dict() for c in self.cells], "key": self.key})


# --------------------------------------------------------------------------- worker side

_local = threading.local()


def _certifier(loop: DOBLoop, method: str):
    """This thread's Certifier for (loop, method), built on first use; returns (certifier, built)."""
    from dobcert.search.common import default_certifier

    cache = getattr(_local, "certifiers", None)
    if cache is None:
        cache = _local.certifiers = OrderedDict()
    key = (loop.fingerprint(), method)
    if key in cache:
        cache.move_to_end(key)
        return cache[key], False
    cache[key] = default_certifier(loop, method)
    while len(cache) > CACHE_SIZE:
        cache.popitem(last=False)
    return cache[key], True


def run_job(job: BisectJob) -> dict:
    """Run one job (on a worker) and return its JSON-ready record."""
    from dobcert.search.intervals import bisect

    t0, c0 = time.perf_counter(), time.process_time()
    certifier, built = _certifier(job.loop, job.method)
    res = bisect(job.loop.with_tau_v_max(job.tv), job.tau_q_range, job.method, job.rtol,
                 certifier=certifier, max_cells=job.max_cells)
    certs = [c.certificate.to_dict() for c in res.cells  # type: ignore[attr-defined]
             if c.certified and c.certificate is not None]
    return jsonable({"key": job.key(), "version": version(), "result": res.to_dict(), "certificates": certs,
                     "worker": {"host": socket.gethostname(), "pid": os.getpid(), "built_certifier": built},
                     "elapsed": time.perf_counter() - t0, "cpu_time": time.process_time() - c0})


# --------------------------------------------------------------------------- client side


def unresolved(job: BisectJob, note: str) -> JobRow:
    """The row of a job that has no record: it certifies nothing."""
    return JobRow(key=job.key(), label=job.label, tau_v_max=job.tv, status=JobStatus.UNRESOLVED,
                  cells=(CellRecord(*job.tau_q_range, "unresolved"),), note=note)


def _row(job: BisectJob, r: Reviewed, *, resumed: bool, note: str = "") -> JobRow:
    certified = merge(r.cells)  # type: ignore[arg-type]  # duck-typed Cell: the cells are sorted and contiguous
    comp = Comparison(r.analytic_interval, r.analytic_reason, r.sampled_stable, 0, 0.0, 0.0)
    return JobRow(key=job.key(), label=job.label, tau_v_max=job.tv, status=JobStatus.DONE, certified=certified,
                  sampled_stable=r.sampled_stable, analytic_interval=r.analytic_interval,
                  analytic_reason=r.analytic_reason, cells=r.cells, ratios=conservatism(certified, comp),
                  n_solves=r.n_solves, elapsed=r.elapsed, cpu_time=r.cpu_time, worker=r.worker,
                  n_rechecked=r.n_rechecked, n_demoted=r.n_demoted, resumed=resumed,
                  note="; ".join(x for x in (r.stop_note, note) if x))


def accept(job: BisectJob, record: dict, *, resumed: bool = False) -> JobRow:
    """Check a worker's (or the checkpoint's) record against ``job`` and the client's loop.

    The record is reviewed (:func:`dobcert.batch.records.review`): cells the client cannot
    confirm are demoted; a record that is not bound to the job or not well formed gives an
    ``unresolved`` row naming why.
    """
    try:
        return _row(job, review(job, record), resumed=resumed)
    except RecordRejected as exc:
        return unresolved(job, f"record rejected: {exc}")


def _resume(job: BisectJob, records: list[dict]) -> tuple[JobRow | None, str]:
    """The row of the newest checkpoint record of ``job`` that passes the strict review, or why none did."""
    why = ""
    for rec in reversed(records):
        try:
            return _row(job, review(job, rec, strict=True), resumed=True), ""
        except RecordRejected as exc:
            why = str(exc)
    return None, why


@dataclass(frozen=True)
class RunStats:
    """How a run went: jobs run now, taken from the checkpoint, and left unresolved.

    ``rejected`` counts jobs whose checkpoint records all failed the client's strict review
    (:func:`dobcert.batch.records.review`); they were run again, not shown.
    """

    ran: int
    resumed: int
    unresolved: int
    built_certifiers: int
    rejected: int = 0


def run_jobs(jobs: Sequence[BisectJob], executor: Executor, *, checkpoint: Checkpoint | None = None,
             progress: Callable[[JobRow], None] | None = None) -> tuple[tuple[JobRow, ...], RunStats]:
    """Every job's row, in job order: from the checkpoint, or run on ``executor`` now.

    A checkpoint record is used only if it passes the strict review; otherwise its job is
    run again (``RunStats.rejected``) and the new row says why. A fresh record is reviewed,
    and what the client accepted (demoted cells relabelled) is appended to the checkpoint
    before the next answer is taken; a rejected one is not appended, so a resumed run
    retries its job.
    """
    records = {} if checkpoint is None else checkpoint.opened().records
    rows: dict[int, JobRow] = {}
    todo, why_rerun = [], {}
    for i, job in enumerate(jobs):
        row, why = _resume(job, records.get(job.key(), []))
        if row is None:
            todo.append(i)
            if why:
                why_rerun[i] = f"re-run: the checkpoint record was rejected ({why})"[:300]
                _log.warning("job %s: %s", job.label, why_rerun[i])
        else:
            rows[i] = row
            if progress is not None:
                progress(row)
    built, got = 0, 0
    if todo:
        for j, out in executor.run(run_job, [jobs[i] for i in todo]):
            i = todo[j]
            if isinstance(out, JobFailure):
                rows[i] = unresolved(jobs[i], out.reason)
            else:
                try:
                    reviewed = review(jobs[i], out)
                except RecordRejected as exc:
                    rows[i] = unresolved(jobs[i], f"the worker's record was rejected: {exc}")
                else:
                    got += 1
                    if checkpoint is not None:
                        checkpoint.append(reviewed.record)
                    built += reviewed.record.get("worker", {}).get("built_certifier") is True
                    rows[i] = _row(jobs[i], reviewed, resumed=False, note=why_rerun.get(i, ""))
            if progress is not None:
                progress(rows[i])
    for i in todo:  # an executor that stopped early still leaves one row per job
        rows.setdefault(i, unresolved(jobs[i], "the executor returned no answer"))
    stats = RunStats(ran=got, resumed=len(jobs) - len(todo),
                     unresolved=sum(r.status is JobStatus.UNRESOLVED for r in rows.values()), built_certifiers=built,
                     rejected=len(why_rerun))
    return tuple(rows[i] for i in range(len(jobs))), stats


def execute(jobs: Sequence[BisectJob], command: str, executor: Executor | None = None, checkpoint=None,
            progress: Callable[[JobRow], None] | None = None):
    """:func:`run_jobs` with the checkpoint file named by path and a default executor.

    ``executor=None`` runs a :class:`~dobcert.batch.executors.LocalExecutor` with one process
    per core and closes it on return. Returns ``(rows, stats, workers, executor_kind)``.
    """
    from dobcert.batch.executors import LocalExecutor

    ck = None if checkpoint is None else Checkpoint(checkpoint, command, [j.key() for j in jobs]).open()
    try:
        if executor is not None:
            rows, stats = run_jobs(jobs, executor, checkpoint=ck, progress=progress)
            return rows, stats, int(executor.workers), executor.kind
        with LocalExecutor() as ex:  # an interruption terminates its processes
            rows, stats = run_jobs(jobs, ex, checkpoint=ck, progress=progress)
            return rows, stats, int(ex.workers), ex.kind
    finally:
        if ck is not None:
            ck.close()
