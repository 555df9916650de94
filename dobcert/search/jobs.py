"""One main job per row or config, run anywhere, re-checked at home, streamed to a checkpoint.

A :class:`BisectJob` is one call of :func:`dobcert.search.intervals.bisect` (the main job)
on one loop at one τ̄_v. :func:`run_job` is what a worker executes: it keeps one
:class:`dobcert.lmi.certificate.Certifier` per (loop fingerprint, method) in its own
thread (so a worker compiles the program once, not once per job) and returns a plain
JSON-ready *record*: the bisection's ``to_dict()``, the certificates of its certified
cells, and where it ran.

A worker is not trusted. :func:`accept` turns a record into a :class:`JobRow` on the
client: every cell the record calls certified is re-verified with
:func:`dobcert.lmi.certificate.verify` against the client's own loop (the numpy check of
every vertex condition, docs/design.md "Certificates"), must cover the cell at the job's
τ̄_v with the job's method, and is otherwise demoted to ``inconclusive``. The certified
intervals are re-merged from the cells that passed. A checkpointed record goes through
the same check when a run resumes.

:func:`run_jobs` ties an executor, the check and a :class:`Checkpoint` together: records
are appended (flushed and fsynced) as each job finishes, a resumed run skips the jobs
whose key is in the file, and a job without a record (dead worker, lost scheduler) is
reported ``unresolved`` — never dropped, never certified.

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
from pathlib import Path
from typing import Callable, Sequence

from dobcert.core.exceptions import DobcertError, ModelError, VerificationError
from dobcert.core.serial import jsonable
from dobcert.lmi.status import CellStatus
from dobcert.model.loop import DOBLoop
from dobcert.search.common import DEFAULT_MAX_CELLS, DEFAULT_RTOL, check_range, check_rtol
from dobcert.search.comparison import Comparison, conservatism
from dobcert.search.executors import Executor, JobFailure
from dobcert.search.intervals import merge

__all__ = ["BisectJob", "JobRow", "JobStatus", "CellRecord", "run_job", "accept", "unresolved",
           "run_jobs", "execute", "RunStats", "Checkpoint", "CheckpointError", "CHECKPOINT_FORMAT"]

CHECKPOINT_FORMAT = "dobcert-checkpoint/1"
#: Certifiers kept per worker thread (a long-lived Dask worker may see many loops).
CACHE_SIZE = 8


class CheckpointError(DobcertError):
    """A checkpoint file belongs to another run, or is unreadable."""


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
class CellRecord:
    """One leaf cell as the client accepted it (``status`` is a CellStatus or NotSolved value)."""

    lo: float
    hi: float
    status: str
    witness_tau_q: float | None = None
    witness_tau_v: float | None = None
    note: str = ""

    @property
    def certified(self) -> bool:
        return self.status == CellStatus.CERTIFIED.value

    def to_dict(self) -> dict:
        d: dict[str, object] = {"tau_q": [self.lo, self.hi], "status": self.status}
        if self.witness_tau_q is not None:
            d["witness"] = {"tau_q": self.witness_tau_q, "tau_v": self.witness_tau_v}
        if self.note:
            d["note"] = self.note
        return d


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
    return jsonable({"key": job.key(), "result": res.to_dict(), "certificates": certs,
                     "worker": {"host": socket.gethostname(), "pid": os.getpid(), "built_certifier": built},
                     "elapsed": time.perf_counter() - t0, "cpu_time": time.process_time() - c0})


# --------------------------------------------------------------------------- client side


def _recheck(job: BisectJob, lo: float, hi: float, certs: list) -> str:
    """'' if a certificate among ``certs`` covers [lo, hi] and passes verify(); else why not."""
    from dobcert.lmi.verification import certificate_from_dict, verify

    why = "no certificate returned for the cell"
    for d in certs:
        try:
            a, b = (float(x) for x in d["tau_q"])
            if not (a <= lo and hi <= b):
                continue
            cert = certificate_from_dict(d)  # a cell certificate or a box partition of one
            if cert.method != job.method or cert.tau_v_max < job.tv:
                why = f"certificate is for method {cert.method}, tau_v_max {cert.tau_v_max:g}"
                continue
            report = verify(cert, job.loop.with_tau_v_max(job.tv))  # the loop the job certified: covered or not
        except (VerificationError, KeyError, TypeError, ValueError) as exc:
            why = f"certificate rejected: {exc}"
            continue
        if report.ok and cert.status is CellStatus.CERTIFIED:
            return ""
        why = "client re-check failed: " + "; ".join(report.reasons)[:200]
    return why


def unresolved(job: BisectJob, note: str) -> JobRow:
    """The row of a job that has no record: it certifies nothing."""
    return JobRow(key=job.key(), label=job.label, tau_v_max=job.tv, status=JobStatus.UNRESOLVED,
                  cells=(CellRecord(*job.tau_q_range, "unresolved"),), note=note)


def accept(job: BisectJob, record: dict, *, resumed: bool = False) -> JobRow:
    """Check a worker's (or the checkpoint's) record against ``job`` and the client's loop."""
    try:
        if record.get("key") != job.key():
            return unresolved(job, "record belongs to another job")
        res = record["result"]
        certs = list(record.get("certificates", []))
        cells, n_checked, n_demoted = [], 0, 0
        for c in res["cells"]:
            lo, hi = (float(x) for x in c["tau_q"])
            status, note = str(c["status"]), str(c.get("note", ""))
            if status == CellStatus.CERTIFIED.value:
                n_checked += 1
                why = _recheck(job, lo, hi, certs)
                if why:
                    status, note, n_demoted = CellStatus.INCONCLUSIVE.value, why, n_demoted + 1
            w = c.get("witness") or {}
            cells.append(CellRecord(lo, hi, status, w.get("tau_q"), w.get("tau_v"), note))
        sampled = tuple((float(a), float(b)) for a, b in (res.get("sampled_stable") or []))
        an = res.get("analytic") or {}
        iv = None if an.get("interval") is None else (float(an["interval"][0]), float(an["interval"][1]))
        certified = merge(sorted(cells, key=lambda c: c.lo))  # type: ignore[arg-type]  # duck-typed Cell
        comp = Comparison(iv, str(an.get("reason", "")), sampled, 0, 0.0, 0.0)
        w = record.get("worker", {})
        return JobRow(key=job.key(), label=job.label, tau_v_max=job.tv, status=JobStatus.DONE, certified=certified,
                      sampled_stable=sampled, analytic_interval=iv, analytic_reason=str(an.get("reason", "")),
                      cells=tuple(cells), ratios=conservatism(certified, comp), n_solves=int(res.get("n_solves", 0)),
                      elapsed=float(record.get("elapsed", 0.0)), cpu_time=float(record.get("cpu_time", 0.0)),
                      worker=f"{w.get('host', '?')}:{w.get('pid', '?')}",
                      n_rechecked=n_checked, n_demoted=n_demoted, resumed=resumed,
                      note="" if res.get("finished", True) else f"stopped on {res.get('stop_reason')}")
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        return unresolved(job, f"malformed record ({type(exc).__name__}: {exc})")


# --------------------------------------------------------------------------- checkpoint


class Checkpoint:
    """JSON lines: a header naming the run, then one record per finished job.

    The run is identified by the SHA-256 of its command and its job keys, so resuming with
    other flags, another config or another τ_q range is refused (:class:`CheckpointError`).
    A last line cut off by an interrupted write is dropped.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.jsonl"
    >>> ck = Checkpoint(path, "map", ["k1", "k2"]); ck.load()
    {}
    >>> ck.append({"key": "k1", "x": 1}); sorted(Checkpoint(path, "map", ["k1", "k2"]).load())
    ['k1']
    >>> Checkpoint(path, "map", ["k1"]).load()
    Traceback (most recent call last):
    ...
    dobcert.search.jobs.CheckpointError: ... was written for another run ...
    """

    def __init__(self, path, command: str, keys: Sequence[str]):
        self.path = Path(path)
        self.command = command
        self.run_id = hashlib.sha256(json.dumps([command, sorted(keys)]).encode()).hexdigest()
        self._keys = set(keys)

    def _header(self) -> dict:
        return {"format": CHECKPOINT_FORMAT, "command": self.command, "run": self.run_id, "jobs": len(self._keys)}

    def load(self) -> dict:
        """Records by key (empty for a new file, which gets the header)."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            self._write_line(self._header())
            return {}
        try:
            raw = self.path.read_bytes()
        except OSError as exc:
            raise CheckpointError(f"{self.path}: cannot read the checkpoint ({exc})") from exc
        complete = raw[: raw.rfind(b"\n") + 1]
        if len(complete) != len(raw):  # an interrupted write: keep whole lines only
            with open(self.path, "r+b") as fh:
                fh.truncate(len(complete))
        lines = complete.decode("utf-8", "replace").splitlines()
        try:
            header = json.loads(lines[0]) if lines else {}
        except json.JSONDecodeError:
            header = {}
        if header.get("format") != CHECKPOINT_FORMAT:
            raise CheckpointError(f"{self.path}: not a dobcert checkpoint; choose another --checkpoint file")
        if header.get("run") != self.run_id:
            raise CheckpointError(f"{self.path}: was written for another run ({header.get('command')}, "
                                  f"{header.get('jobs')} jobs); use the same command to resume, or another file")
        records = {}
        for n, line in enumerate(lines[1:], start=2):
            try:
                rec = json.loads(line)
            except json.JSONDecodeError as exc:
                raise CheckpointError(f"{self.path}: line {n} is not JSON ({exc.msg})") from exc
            if isinstance(rec, dict) and rec.get("key") in self._keys:
                records[rec["key"]] = rec
        return records

    def _write_line(self, obj: dict) -> None:
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(jsonable(obj), separators=(",", ":")) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def append(self, record: dict) -> None:
        """Append one record, flushed and fsynced before returning."""
        self._write_line(record)


@dataclass(frozen=True)
class RunStats:
    """How a run went: jobs run now, taken from the checkpoint, and left unresolved."""

    ran: int
    resumed: int
    unresolved: int
    built_certifiers: int


def run_jobs(jobs: Sequence[BisectJob], executor: Executor, *, checkpoint: Checkpoint | None = None,
             progress: Callable[[JobRow], None] | None = None) -> tuple[tuple[JobRow, ...], RunStats]:
    """Every job's row, in job order: from the checkpoint, or run on ``executor`` now."""
    records = checkpoint.load() if checkpoint is not None else {}
    rows: dict[int, JobRow] = {}
    todo = []
    for i, job in enumerate(jobs):
        rec = records.get(job.key())
        if rec is None:
            todo.append(i)
        else:
            rows[i] = accept(job, rec, resumed=True)
            if progress is not None:
                progress(rows[i])
    built, got = 0, 0
    if todo:
        for j, out in executor.run(run_job, [jobs[i] for i in todo]):
            i = todo[j]
            if isinstance(out, JobFailure):
                rows[i] = unresolved(jobs[i], out.reason)
            elif not isinstance(out, dict):
                rows[i] = unresolved(jobs[i], f"the worker returned a {type(out).__name__}, not a record")
            else:
                got += 1
                if checkpoint is not None:
                    checkpoint.append(out)
                built += bool(out.get("worker", {}).get("built_certifier"))
                rows[i] = accept(jobs[i], out)
            if progress is not None:
                progress(rows[i])
    for i in todo:  # an executor that stopped early still leaves one row per job
        rows.setdefault(i, unresolved(jobs[i], "the executor returned no answer"))
    stats = RunStats(ran=got, resumed=len(jobs) - len(todo),
                     unresolved=sum(r.status is JobStatus.UNRESOLVED for r in rows.values()), built_certifiers=built)
    return tuple(rows[i] for i in range(len(jobs))), stats


def execute(jobs: Sequence[BisectJob], command: str, executor: Executor | None = None, checkpoint=None,
            progress: Callable[[JobRow], None] | None = None):
    """:func:`run_jobs` with the checkpoint file named by path and a default executor.

    ``executor=None`` runs a :class:`~dobcert.search.executors.LocalExecutor` with one process
    per core and closes it on return. Returns ``(rows, stats, workers, executor_kind)``.
    """
    from dobcert.search.executors import LocalExecutor

    ck = None if checkpoint is None else Checkpoint(checkpoint, command, [j.key() for j in jobs])
    own = executor is None
    ex = LocalExecutor() if executor is None else executor
    try:
        rows, stats = run_jobs(jobs, ex, checkpoint=ck, progress=progress)
        return rows, stats, int(ex.workers), ex.kind
    finally:
        if own:
            ex.close()
