"""Helpers shared by the subcommands: the CONFIG argument, checked number types, JSON output,
and the executor flags, progress bar and exit status of ``dobcert map`` and ``dobcert sweep``.

Numbers given on the command line are checked by argparse itself (:func:`positive_float`,
:func:`positive_int`), so a bad value is one line that names the flag
(``argument --tau-v-max: must be a finite positive number, got -1``) and exit status 2.

Examples
--------
>>> import argparse
>>> p = argparse.ArgumentParser(); add_config_argument(p)
>>> load_loop(p.parse_args([])).source
'builtin:paper'
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
import threading

from dobcert.core.exceptions import ModelError
from dobcert.core.files import output_problem
from dobcert.core.limits import MAX_TIME_CONSTANT, MIN_RTOL, MIN_TIME_CONSTANT
from dobcert.core.text import safe

__all__ = ["add_config_argument", "add_cell_arguments", "add_method_argument", "load_loop", "print_json", "positive_float",
           "positive_int", "time_constant", "relative_tolerance", "count", "check_output", "output_errors",
           "MAX_ROWS", "MAX_WORKERS", "MAX_SAMPLES", "MAX_CELLS",
           "add_executor_arguments", "check_executor_arguments", "executor_from_args", "jobs_progress",
           "incomplete", "sigterm_interrupts", "stdout_console"]

#: Caps of the size flags: each unit is a solve or a process, so a larger value is a typo
#: (``--rows 1000000000`` would queue a billion jobs), refused before any allocation.
MAX_ROWS = 10_000
#: ``--workers``: local processes.
MAX_WORKERS = 256
#: ``recovery --samples``: random box points of the sampled lower bound.
MAX_SAMPLES = 100_000
#: ``recovery --sweep --cells``: one BRL solve pair each.
MAX_CELLS = 10_000


def positive_float(text: str) -> float:
    """argparse ``type``: a finite positive number (``1e-300`` passes; ``-1``, ``nan``, ``inf`` do not).

    Examples
    --------
    >>> positive_float("0.02")
    0.02
    >>> positive_float("nan")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be a finite positive number, got 'nan'
    """
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {safe(text, 40)!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"must be a finite positive number, got {safe(text, 40)!r}")
    return x


def positive_int(text: str) -> int:
    """argparse ``type``: a positive integer."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {safe(text, 40)!r}") from None
    if n <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {safe(text, 40)!r}")
    return n


def time_constant(text: str) -> float:
    """argparse ``type``: a time constant within the model's limits (:data:`MIN_TIME_CONSTANT`,
    :data:`MAX_TIME_CONSTANT` of :mod:`dobcert.core.limits`).

    >>> time_constant("1e300")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must lie in [1e-12, 1e+06] (the time constants the model can mean), got '1e300'
    """
    x = positive_float(text)
    if not MIN_TIME_CONSTANT <= x <= MAX_TIME_CONSTANT:
        raise argparse.ArgumentTypeError(f"must lie in [{MIN_TIME_CONSTANT:g}, {MAX_TIME_CONSTANT:g}] "
                                         f"(the time constants the model can mean), got {safe(text, 40)!r}")
    return x


def relative_tolerance(text: str) -> float:
    """argparse ``type``: a relative tolerance of at least :data:`~dobcert.core.limits.MIN_RTOL`."""
    x = positive_float(text)
    if x < MIN_RTOL:
        raise argparse.ArgumentTypeError(f"must be at least {MIN_RTOL:g} (finer than the float grid can bisect), "
                                         f"got {safe(text, 40)!r}")
    return x


def count(low: int, high: int):
    """argparse ``type`` factory: an integer in [low, high] (the flag's cap in the message).

    >>> count(1, 10_000)("1000000000")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be an integer from 1 to 10000, got '1000000000'
    """
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer from {low} to {high}, got {safe(text, 40)!r}") from None
        if not low <= n <= high:
            raise argparse.ArgumentTypeError(f"must be an integer from {low} to {high}, got {safe(text, 40)!r}")
        return n
    parse.__name__ = "integer"  # argparse names the type in its own messages
    return parse


def check_output(flag: str, path, *, figure: bool = False) -> None:
    """Refuse, before the work starts, an output path that cannot receive a file
    (:func:`dobcert.core.files.output_problem`), naming the flag; with ``figure``, also
    check that matplotlib is installed and knows the file's format."""
    if path is None:
        return
    if figure:
        from dobcert.core.figures import require_matplotlib

        require_matplotlib()
        from matplotlib.backend_bases import FigureCanvasBase

        ext = os.path.splitext(os.fspath(path))[1][1:].lower()
        known = FigureCanvasBase.get_supported_filetypes()
        if ext and ext not in known:
            raise ModelError(flag, f"cannot write {safe(path, 200)}: unknown figure format {safe(ext, 20)!r}; "
                                   f"use one of {', '.join(sorted(known))}")
    why = output_problem(path)
    if why is not None:
        raise ModelError(flag, f"cannot write {safe(path, 200)}: {why}")


@contextlib.contextmanager
def output_errors(flag: str, path):
    """Turn an OSError while writing ``path`` into one line naming the flag (the file is
    written whole or not at all, :func:`dobcert.core.files.write_atomic`)."""
    try:
        yield
    except OSError as exc:
        raise ModelError(flag, f"cannot write {safe(path, 200)}: {exc.strerror or exc}") from exc


def add_config_argument(parser) -> None:
    """Add the optional positional CONFIG (default: the built-in paper example)."""
    parser.add_argument("config", nargs="?", metavar="CONFIG",
                        help="TOML loop description (default: the built-in paper example)")


def add_method_argument(parser, *, extra: tuple[tuple[str, str], ...] = ()) -> None:
    """Add ``--method``: the registered Lyapunov structures (:func:`dobcert.lmi.structures.structure_names`,
    each described in the help by its own ``description``), then ``extra`` (name, meaning)
    pairs such as bisect's ``both``. The registry is imported here, when the parser is built:
    it loads numpy and the model, never cvxpy or a solver (tests/cli/test_startup.py)."""
    from dobcert.lmi.structures import PDLF, get_structure, structure_names

    names = structure_names()
    words = [f"{n} ({getattr(get_structure(n), 'description', '') or n})" for n in names]
    words += [f"{n} ({meaning})" for n, meaning in extra]
    parser.add_argument("--method", choices=(*names, *(n for n, _ in extra)), default=PDLF.name,
                        help=f"Lyapunov structure, default {PDLF.name}: " + "; ".join(words))


def add_cell_arguments(parser) -> None:
    """Add ``--tau-q A B`` (required), ``--method`` and ``--tau-v-max``: one cell of one loop."""
    parser.add_argument("--tau-q", nargs=2, type=time_constant, required=True, metavar=("A", "B"),
                        help="the cell [A, B] of Q-filter time constants, 0 < A <= B (A = B: a point)")
    add_method_argument(parser)
    parser.add_argument("--tau-v-max", type=time_constant, default=None, metavar="T",
                        help="bound on tau_v (default: the loop's unmodeled.tau_max)")


def load_loop(args):
    """The loop named by ``args.config``, or the paper example."""
    from dobcert.model import examples  # here: `dobcert CMD --help` never loads numpy (tests/cli/test_startup.py)
    from dobcert.model.config import load

    path = getattr(args, "config", None)
    return examples.paper() if path is None else load(path)


def stdout_console():
    """A rich console on stdout, 110 columns when not a terminal (rich's default there is 80)."""
    from rich.console import Console

    return Console(soft_wrap=False, width=None if sys.stdout.isatty() else 110)


def print_json(obj, stream=None) -> None:
    """Print one JSON object."""
    from dobcert.core.serial import jsonable

    json.dump(jsonable(obj), stream or sys.stdout, indent=2)
    (stream or sys.stdout).write("\n")


# --------------------------------------------------------------------------- map and sweep


def add_executor_arguments(parser) -> None:
    """``--workers``, ``--scheduler``, ``--checkpoint``, ``--method``, ``--rtol``, ``--max-cells``."""
    from dobcert.search.common import DEFAULT_MAX_CELLS, DEFAULT_RTOL  # here: only map and sweep load it

    add_method_argument(parser)
    parser.add_argument("--rtol", type=relative_tolerance, default=DEFAULT_RTOL, metavar="R",
                        help=f"relative tolerance of the certified edges (default {DEFAULT_RTOL:g})")
    parser.add_argument("--max-cells", type=int, default=DEFAULT_MAX_CELLS, metavar="N",
                        help=f"budget of solved cells per job (default {DEFAULT_MAX_CELLS})")
    ex = parser.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=count(1, MAX_WORKERS), default=None, metavar="N",
                    help=f"local worker processes, at most {MAX_WORKERS} (default: the number of cores)")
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


def jobs_progress(line, total: int, what: str):
    """The job runner's ``progress(row)`` drawn on ``line`` (a :class:`dobcert.cli.progress.ProgressLine`):
    rows done of ``total``, with the time left."""
    from dobcert.core.progress import ProgressStep

    done = [0]
    line(ProgressStep(what, 0, total=total))

    def update(row) -> None:
        done[0] += 1
        line(ProgressStep(what, done[0], total=total, info=f"last {row.label} {row.status.value}"))
    return update


def incomplete(stats) -> int:
    """Exit status 3, with one line on stderr, when some jobs are unresolved; else 0."""
    if not stats.unresolved:
        return 0
    print(f"dobcert: {stats.unresolved} job(s) unresolved (no record came back); they certify nothing. "
          "Run the same command with --checkpoint FILE to resume", file=sys.stderr)
    return 3
