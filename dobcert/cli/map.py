"""``dobcert map``: certified τ_q sets over a geometric grid of τ̄_v, on local processes or Dask.

``dobcert map [CONFIG] --tau-q-range A B --tau-v-range C D --rows N [--workers N |
--scheduler ADDR] [--json] [--plot FILE] [--checkpoint FILE]`` runs the main job at N
values of τ̄_v geometric over [C, D] (one independent job per row) and prints, per row,
the certified τ_q set beside the sampled stable set and Theorem 2's interval. Rows run on
``--workers`` local processes (default: one per core), or on the Dask cluster at
``--scheduler tcp://HOST:PORT`` (default: the ``DOBCERT_SCHEDULER`` environment
variable). With ``--checkpoint FILE`` each finished row is appended to FILE, and the same
command resumes from it after an interruption.

The executor flags are shared with ``dobcert sweep`` (:func:`add_executor_arguments`).

Examples
--------
>>> from dobcert.cli import main
>>> main(["map", "--rows", "0"])  # one line on stderr, naming the flag
2
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

from dobcert.cli.common import add_config_argument, load_loop, print_json
from dobcert.cli.progress import ProgressLine, ProgressStep
from dobcert.core.exceptions import ModelError
from dobcert.search.common import DEFAULT_MAX_CELLS, DEFAULT_RTOL

HELP = "certified tau_q sets over a grid of tau_v_max (the stability map), on local processes or Dask"


def add_executor_arguments(parser) -> None:
    """``--workers``, ``--scheduler``, ``--checkpoint``, ``--method``, ``--rtol``, ``--max-cells``."""
    parser.add_argument("--method", choices=("pdlf", "common"), default="pdlf", help="Lyapunov structure (default pdlf)")
    parser.add_argument("--rtol", type=float, default=DEFAULT_RTOL, metavar="R",
                        help=f"relative tolerance of the certified edges (default {DEFAULT_RTOL:g})")
    parser.add_argument("--max-cells", type=int, default=DEFAULT_MAX_CELLS, metavar="N",
                        help=f"budget of solved cells per job (default {DEFAULT_MAX_CELLS})")
    ex = parser.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, default=None, metavar="N",
                    help="local worker processes (default: the number of cores)")
    ex.add_argument("--scheduler", default=None, metavar="ADDR",
                    help="a running Dask scheduler, tcp://HOST:PORT (default: $DOBCERT_SCHEDULER); "
                         "needs the distributed extra")
    parser.add_argument("--checkpoint", default=None, metavar="FILE",
                        help="append each finished job to FILE (JSON lines); the same command resumes from it")
    parser.add_argument("--json", action="store_true", help="print JSON")


def check_executor_arguments(args) -> None:
    if not (args.rtol > 0 and args.rtol != float("inf")):
        raise ModelError("--rtol", f"must be a positive number, got {args.rtol:g}")
    if args.max_cells < 1:
        raise ModelError("--max-cells", f"must be at least 1, got {args.max_cells}")
    if args.workers is not None and args.workers < 1:
        raise ModelError("--workers", f"must be at least 1, got {args.workers}")


@contextlib.contextmanager
def sigterm_interrupts():
    """While the jobs run, SIGTERM interrupts like Ctrl-C: the executor's ``with`` block then
    terminates its workers (none outlives the run) and the checkpoint keeps every record
    already taken. Exit status 130 (interrupted)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def executor_from_args(args):
    from dobcert.batch.executors import make_executor

    return make_executor(workers=args.workers, scheduler=args.scheduler)


def jobs_progress(line: ProgressLine, total: int, what: str):
    """The job runner's ``progress(row)`` drawn on ``line``: rows done of ``total``, with the time left."""
    done = [0]
    line(ProgressStep(what, 0, total=total))

    def update(row) -> None:
        done[0] += 1
        line(ProgressStep(what, done[0], total=total, info=f"last {row.label} {row.status.value}"))
    return update


def fmt_intervals(intervals) -> str:
    return " ∪ ".join(f"[{a:.4g}, {b:.4g}]" for a, b in intervals) or "empty"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--tau-q-range", type=float, nargs=2, default=(0.01, 10.0), metavar=("A", "B"),
                        help="tau_q range of every row (default 0.01 10)")
    parser.add_argument("--tau-v-range", type=float, nargs=2, default=(0.001, 0.05), metavar=("C", "D"),
                        help="tau_v_max range, geometric (default 0.001 0.05)")
    parser.add_argument("--rows", type=int, default=6, metavar="N", help="number of tau_v_max values (default 6)")
    add_executor_arguments(parser)
    parser.add_argument("--plot", default=None, metavar="FILE",
                        help="draw the tau_q x tau_v_max plane (needs matplotlib: the plot extra)")


def _table(result):
    from rich.table import Table

    t = Table(title=f"{result.loop_name}: certified tau_q ({result.method}) over tau_v_max")
    for col in ("tau_v_max", "certified", "sampled stable", "analytic (Thm 2)", "cells", "time", "status"):
        t.add_column(col, justify="right" if col in ("tau_v_max", "time") else "left")
    for r in result.rows:
        counts = ", ".join(f"{n} {k}" for k, n in sorted(r.status_counts.items()))
        an = "empty" if r.analytic_interval is None else fmt_intervals([r.analytic_interval])
        status = r.status.value + (" (resumed)" if r.resumed else "") + (f": {r.note}" if r.note else "")
        t.add_row(f"{r.tau_v_max:.4g}", fmt_intervals(r.certified), fmt_intervals(r.sampled_stable), an, counts,
                  f"{r.elapsed:.1f} s", status)
    return t


def run(args) -> int:
    from rich.console import Console

    from dobcert.batch.maps import stability_map

    if args.rows < 1:
        raise ModelError("--rows", f"must be at least 1, got {args.rows}")
    check_executor_arguments(args)
    if args.plot:
        from dobcert.core.figures import require_matplotlib

        require_matplotlib()  # fail now, with one line, rather than after the solves
    loop = load_loop(args)
    with sigterm_interrupts(), executor_from_args(args) as ex, ProgressLine(args) as line:
        result = stability_map(loop, tuple(args.tau_q_range), tuple(args.tau_v_range), args.rows, method=args.method,
                               rtol=args.rtol, max_cells=args.max_cells, executor=ex, checkpoint=args.checkpoint,
                               progress=jobs_progress(line, args.rows, "map rows"))
    if args.plot:
        result.plot().savefig(args.plot, dpi=120)
    if args.json:
        print_json(result.to_dict())
    else:
        Console(width=160).print(_table(result))
        s = result.stats
        print(f"{len(result.rows)} rows in {result.wall_time:.1f} s on {result.workers} {result.executor} workers: "
              f"{s.ran} run, {s.resumed} from the checkpoint, {s.unresolved} unresolved"
              + (f", {s.rejected} checkpoint record(s) rejected and run again" if s.rejected else "")
              + (f"; plot written to {args.plot}" if args.plot else ""))
    return incomplete(result.stats)


def incomplete(stats) -> int:
    """Exit status 3, with one line on stderr, when some jobs are unresolved; else 0."""
    if not stats.unresolved:
        return 0
    print(f"dobcert: {stats.unresolved} job(s) unresolved (no record came back); they certify nothing. "
          "Run the same command with --checkpoint FILE to resume", file=sys.stderr)
    return 3
