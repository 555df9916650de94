"""Where independent jobs run: local processes by default, a Dask cluster when given one.

The map and the sweep (:mod:`dobcert.search.maps`, :mod:`dobcert.search.sweeps`) hand a
list of independent jobs to an :class:`Executor` and take the results as they finish.
Two implementations, both thin wrappers over a well-kept engine (no home-made pool or
wire protocol), and :class:`InlineExecutor` (in this process, for doctests):

* :class:`LocalExecutor` — :class:`concurrent.futures.ProcessPoolExecutor` with ``workers``
  processes (default: the number of cores). It needs nothing beyond the standard library.
* :class:`DaskExecutor` — a ``dask.distributed`` :class:`~distributed.Client` connected to a
  running scheduler (``tcp://HOST:PORT``); jobs are ``client.submit(..., retries=R)``
  futures collected with :func:`distributed.as_completed`. A worker that dies mid-job has
  its job rescheduled by the scheduler (up to ``distributed.scheduler.allowed-failures``
  times, then ``KilledWorker``); an exception inside a job is retried ``retries`` times.
  Needs the ``distributed`` extra.

Whatever happens to a job, the executor yields exactly one answer for it: the job's
return value, or a :class:`JobFailure` naming why there is none (a dead worker, a lost
scheduler, a broken pool, an exception). A failure is never a result; the caller reports
the job ``unresolved``.

Per-worker state (one compiled program per loop and method, not one per job) is kept by
the job function itself in its process (:func:`dobcert.search.jobs.run_job`); this works
unchanged in pool processes and in Dask worker processes.

Examples
--------
>>> with LocalExecutor(workers=1) as ex:
...     sorted((i, r) for i, r in ex.run(abs, [-2, 3]))
[(0, 2), (1, 3)]
"""

from __future__ import annotations

import os
import uuid
from dataclasses import dataclass
from typing import Callable, Iterator, Protocol, Sequence, runtime_checkable

from dobcert.core.exceptions import DobcertError, ModelError
from dobcert.search.scheduler import SchedulerUnavailable, parse_address, probe

__all__ = ["Executor", "JobFailure", "InlineExecutor", "LocalExecutor", "DaskExecutor", "make_executor", "MissingDistributed",
           "SchedulerUnavailable", "SCHEDULER_ENV", "DEFAULT_RETRIES", "CONNECT_TIMEOUT", "WORKERS_TIMEOUT"]

#: Environment variable naming a Dask scheduler (used when ``--scheduler`` is not given).
SCHEDULER_ENV = "DOBCERT_SCHEDULER"
#: Retries of a job whose function raised on a Dask worker (a dead worker is rescheduled anyway).
DEFAULT_RETRIES = 2
#: Seconds a terminated local worker gets to exit before it is killed.
KILL_AFTER = 5.0
#: Seconds to reach the scheduler (TCP connection, its greeting, the client's handshake).
CONNECT_TIMEOUT = 10.0
#: Seconds to wait, once connected, for the first worker to join the scheduler.
WORKERS_TIMEOUT = 30.0


class MissingDistributed(DobcertError, ImportError):
    """``dask.distributed`` is not installed (``pip install 'dobcert[distributed]'``)."""


@dataclass(frozen=True)
class JobFailure:
    """No result for a job: ``reason`` is one line (exception type and message)."""

    reason: str


@runtime_checkable
class Executor(Protocol):
    """Run independent jobs and yield ``(index, result_or_JobFailure)`` as each finishes.

    ``workers`` is the number of processes that run jobs; ``kind`` is ``"local"`` or
    ``"dask"``. Executors are context managers; :meth:`close` releases their processes or
    connection.
    """

    kind: str

    @property
    def workers(self) -> int: ...

    def run(self, fn: Callable, jobs: Sequence) -> Iterator[tuple[int, object]]: ...

    def close(self) -> None: ...


def _why(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}"[:300]


class _Closing:
    """``with executor:`` closes it on the way out, and :meth:`terminate` s it on an exception
    (an interruption, SIGTERM turned into one by the CLI): no worker outlives the run."""

    def close(self) -> None:
        pass

    def terminate(self) -> None:
        """Stop at once, abandoning running jobs (their records were never taken, nothing is lost)."""
        self.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is None:
            self.close()
        else:
            self.terminate()


class InlineExecutor(_Closing):
    """Jobs one after another in this process (doctests, debugging: tracebacks stay local).

    An exception in a job is yielded as a :class:`JobFailure`, as the other executors do.
    """

    kind = "inline"
    workers = 1

    def run(self, fn: Callable, jobs: Sequence) -> Iterator[tuple[int, object]]:
        for i, job in enumerate(jobs):
            try:
                out = fn(job)
            except Exception as exc:
                out = JobFailure(_why(exc))
            yield i, out

    def close(self) -> None:
        pass

    def __repr__(self) -> str:
        return "InlineExecutor()"


class LocalExecutor(_Closing):
    """``workers`` local processes (:class:`concurrent.futures.ProcessPoolExecutor`).

    Processes are started with ``spawn`` (clean interpreters: no inherited solver threads
    or locks) on first use and kept for the executor's lifetime, so a worker's compiled
    programs serve every job it gets. If a process dies, the pool is broken and every job
    not yet finished is yielded as a :class:`JobFailure`.
    """

    kind = "local"

    def __init__(self, workers: int | None = None):
        if workers is None:
            workers = os.cpu_count() or 1
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ModelError("workers", f"must be an integer >= 1, got {workers!r}")
        self._workers = workers
        self._pool = None

    @property
    def workers(self) -> int:
        return self._workers

    def _get_pool(self):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=self._workers, mp_context=multiprocessing.get_context("spawn"))
        return self._pool

    def run(self, fn: Callable, jobs: Sequence) -> Iterator[tuple[int, object]]:
        from concurrent.futures import as_completed

        pool = self._get_pool()
        futures = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
        try:
            for fut in as_completed(futures):
                exc = fut.exception()
                yield futures[fut], (JobFailure(_why(exc)) if exc is not None else fut.result())
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        """Terminate the worker processes (SIGTERM, then SIGKILL after ``KILL_AFTER`` s) and drop the pool."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())  # the pool's own process handles
        for p in procs:
            p.terminate()
        for p in procs:
            p.join(KILL_AFTER)
            if p.is_alive():
                p.kill()
                p.join(KILL_AFTER)
        pool.shutdown(wait=False, cancel_futures=True)

    def __repr__(self) -> str:
        return f"LocalExecutor(workers={self._workers})"


class DaskExecutor(_Closing):
    """Jobs on a running ``dask.distributed`` scheduler at ``address`` (``tcp://HOST:PORT``).

    Parameters
    ----------
    address : str
        The scheduler's address (``dask scheduler`` prints it).
    retries : int
        ``Client.submit(..., retries=)``: how often a job that raised is re-run.
    timeout : float, optional
        Seconds to reach the scheduler: the probe (:func:`dobcert.search.scheduler.probe`)
        and the client's handshake each get this long (default :data:`CONNECT_TIMEOUT`).
    result_timeout : float
        Seconds to wait for a finished job's result to arrive (then it is a failure).
    workers_timeout : float, optional
        Seconds to wait, once connected, for a first worker (default :data:`WORKERS_TIMEOUT`).
    where : str
        Where the address came from, named in errors (``--scheduler``, ``$DOBCERT_SCHEDULER``).

    Raises
    ------
    ModelError
        ``address`` is not ``tcp://HOST:PORT`` (:func:`dobcert.search.scheduler.parse_address`).
    SchedulerUnavailable
        No Dask scheduler greets there within ``timeout``, its handshake fails, or no
        worker joins within ``workers_timeout`` (the CLI's exit status 3).

    Start workers with one thread each (``dask worker ADDR --nthreads 1``): the solver is
    not thread-safe, and the job keeps one compiled program per worker thread.
    """

    kind = "dask"

    def __init__(self, address: str, *, retries: int = DEFAULT_RETRIES, timeout: float | None = None,
                 result_timeout: float = 300.0, workers_timeout: float | None = None, where: str = "--scheduler"):
        self.address, self.where = parse_address(address, where), where  # bad text: one line, before any import
        try:
            from distributed import Client
        except ImportError as exc:
            raise MissingDistributed(f"{where} needs dask.distributed, which is not installed; "
                                     "install the distributed extra: pip install 'dobcert[distributed]'") from exc
        timeout = CONNECT_TIMEOUT if timeout is None else float(timeout)
        workers_timeout = WORKERS_TIMEOUT if workers_timeout is None else float(workers_timeout)
        self.retries, self.result_timeout = int(retries), float(result_timeout)
        probe(self.address, timeout)  # a Dask scheduler greets first; anything else is refused here
        try:
            self.client = Client(self.address, timeout=timeout, set_as_default=False)
        except Exception as exc:  # whatever the other end did to the handshake (bad frames, a reset, a timeout)
            raise SchedulerUnavailable(f"scheduler {self.address}: the Dask handshake failed ({_why(exc)[:120]}); "
                                       f"tried: TCP connect, greeting, handshake within {timeout:g} s") from None
        try:
            self.client.wait_for_workers(1, timeout=workers_timeout)
        except Exception as exc:  # TimeoutError, or the scheduler went away while we waited
            self.close()
            raise SchedulerUnavailable(
                f"scheduler {self.address}: connected, but no worker joined within {workers_timeout:g} s "
                f"(tried: connect, handshake, then wait for one worker: {type(exc).__name__}); "
                f"start workers with: dask worker {self.address} --nthreads 1") from None

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def run(self, fn: Callable, jobs: Sequence) -> Iterator[tuple[int, object]]:
        from distributed import as_completed

        run_id = uuid.uuid4().hex[:8]
        futures = {}
        for i, job in enumerate(jobs):
            fut = self.client.submit(fn, job, key=f"dobcert-{run_id}-{i}", pure=False, retries=self.retries)
            futures[fut.key] = (i, fut)
        try:
            for fut in as_completed([f for _, f in futures.values()], loop=self.client.loop, raise_errors=False):
                try:
                    # the value; or what the job raised (after its retries); or why the future was
                    # cancelled (a lost scheduler: "scheduler-connection-lost"); or a KilledWorker
                    out = fut.result(timeout=self.result_timeout)
                except Exception as exc:
                    out = JobFailure(_why(exc))
                yield futures[fut.key][0], out
        finally:
            try:  # a lost scheduler has already cancelled them; do not wait for it
                self.client.cancel([f for _, f in futures.values()])
            except Exception:  # the connection is gone; nothing is left to cancel
                pass

    def close(self) -> None:
        try:
            self.client.close(timeout=10)
        except Exception:  # closing a client whose scheduler is gone
            pass

    def __repr__(self) -> str:
        return f"DaskExecutor({self.address!r}, retries={self.retries})"


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """The executor the CLI flags ask for.

    ``scheduler`` selects :class:`DaskExecutor`. With neither argument, the
    ``DOBCERT_SCHEDULER`` environment variable does; otherwise :class:`LocalExecutor` runs
    ``workers`` processes (default: the number of cores). An explicit ``workers`` wins over
    the environment variable.

    Raises
    ------
    ModelError
        When both ``workers`` and ``scheduler`` are given (a cluster has its own workers).
    MissingDistributed
        When a scheduler is given and ``dask.distributed`` is not installed.
    SchedulerUnavailable
        When the scheduler cannot be used (:class:`DaskExecutor`).

    Examples
    --------
    >>> make_executor(workers=2)
    LocalExecutor(workers=2)
    """
    where = "--scheduler"
    if scheduler is not None and workers is not None:
        raise ModelError("--workers", "sets the local worker count; a Dask cluster (--scheduler) has its own workers")
    if scheduler is None and workers is None:
        scheduler, where = os.environ.get(SCHEDULER_ENV, ""), f"${SCHEDULER_ENV}"
    if scheduler is not None and (scheduler.strip() or where == "--scheduler"):
        return DaskExecutor(scheduler, where=where)
    return LocalExecutor(workers)
