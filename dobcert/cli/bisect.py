"""``dobcert bisect``: the main job — certified τ_q intervals beside the analytic bound and
the sampled boundary.

``dobcert bisect [CONFIG] [--method common|pdlf|both] [--tau-min X] [--tau-max Y] [--rtol R]
[--json] [--plot FILE]`` certifies τ_q cells over [X, Y] (default [0.01, 10]) to relative
tolerance R (default 0.01) with the parameter-dependent Lyapunov method (default ``pdlf``,
the less conservative; ``both`` also runs ``common``). Without CONFIG it runs the built-in
paper example. ``dobcert bisect --over tau-v --tau-q A B [CONFIG]`` answers the dual
question: the largest τ̄_v for which the cell [A, B] is certified.

A progress line goes to stderr while cells are solved (only on a terminal, never with
``--json``): cells solved of ``--max-cells``, certified so far, elapsed time. Bad input is
one line on stderr and exit status 2.

Examples
--------
>>> from dobcert.cli import main
>>> main(["bisect", "--tau-min", "1", "--tau-max", "0.5"])  # one line on stderr, naming the flag
2
"""

from __future__ import annotations

import time

from dobcert.certificates.partition import DEFAULT_MAX_BOXES
from dobcert.cli.common import add_config_argument, add_method_argument, check_output, load_loop, output_errors, print_json
from dobcert.cli.progress import ProgressLine, ProgressStep
from dobcert.core.exceptions import ModelError
from dobcert.search.common import DEFAULT_MAX_CELLS, DEFAULT_RTOL

HELP = "certified tau_q intervals (LMI cells) beside Theorem 2's interval and the sampled set"

#: Default τ_q range of the CLI (includes [0.01, 10] for the paper example).
DEFAULT_RANGE = (0.01, 10.0)

def add_arguments(parser) -> None:
    add_config_argument(parser)
    add_method_argument(parser, extra=(("both", "common and pdlf, compared"),))
    parser.add_argument("--tau-min", type=float, default=DEFAULT_RANGE[0], metavar="X",
                        help=f"lower end of the tau_q range (default {DEFAULT_RANGE[0]:g})")
    parser.add_argument("--tau-max", type=float, default=DEFAULT_RANGE[1], metavar="Y",
                        help=f"upper end of the tau_q range (default {DEFAULT_RANGE[1]:g})")
    parser.add_argument("--rtol", type=float, default=DEFAULT_RTOL, metavar="R",
                        help=f"relative tolerance of the certified edges (default {DEFAULT_RTOL:g})")
    parser.add_argument("--tau-v-max", type=float, default=None, metavar="T",
                        help="bound on tau_v (default: the loop's tau_max)")
    parser.add_argument("--max-cells", type=int, default=DEFAULT_MAX_CELLS, metavar="N",
                        help=f"budget of solved cells per method (default {DEFAULT_MAX_CELLS})")
    parser.add_argument("--deadline", type=float, default=None, metavar="S",
                        help="wall-clock budget in seconds per method (default: none)")
    parser.add_argument("--max-boxes", type=int, default=DEFAULT_MAX_BOXES, metavar="N",
                        help="split the plant box of a failing cell into at most N sub-boxes, one verified P "
                             f"each (default {DEFAULT_MAX_BOXES}; 1: off)")
    parser.add_argument("--over", choices=("tau-q", "tau-v"), default="tau-q",
                        help="tau-q: certified tau_q intervals (default); tau-v: largest tau_v_max for --tau-q A B")
    parser.add_argument("--tau-q", type=float, nargs=2, default=None, metavar=("A", "B"),
                        help="the tau_q cell of --over tau-v")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", default=None, metavar="FILE",
                        help="draw the intervals on a log tau_q axis (needs matplotlib: the plot extra)")


def _positive(flag: str, value) -> None:
    if value is not None and not (value > 0 and value != float("inf")):
        raise ModelError(flag, f"must be a positive number, got {value:g}")


def _validate(args) -> None:
    _positive("--tau-min", args.tau_min)
    _positive("--tau-max", args.tau_max)
    if args.tau_min >= args.tau_max:
        raise ModelError("--tau-min", f"must be below --tau-max, got {args.tau_min:g} >= {args.tau_max:g}")
    _positive("--rtol", args.rtol)
    _positive("--tau-v-max", args.tau_v_max)
    _positive("--deadline", args.deadline)
    if args.max_cells < 1:
        raise ModelError("--max-cells", f"must be at least 1, got {args.max_cells}")
    if args.max_boxes < 1:
        raise ModelError("--max-boxes", f"must be at least 1, got {args.max_boxes}")
    if args.over == "tau-v":
        if args.tau_q is None:
            raise ModelError("--tau-q", "--over tau-v needs the cell: --tau-q A B")
        a, b = args.tau_q
        if not (0 < a < b and b != float("inf")):
            raise ModelError("--tau-q", f"needs 0 < A < B, got {a:g} {b:g}")
        if args.plot:
            raise ModelError("--plot", "draws tau_q intervals; it does not apply to --over tau-v")
    elif args.tau_q is not None:
        raise ModelError("--tau-q", "applies only to --over tau-v")
    check_output("--plot", args.plot, figure=True)  # fail now, with one line, rather than after the solves


def _cells(line, method: str, max_cells: int):
    """bisect's ``progress(cell, n)`` drawn on ``line``: cells solved of the budget, certified so far."""
    line.stage(f"{method}: sampling spectra")
    counts = {"certified": 0}

    def update(cell, n):
        counts["certified"] += cell.certified
        line(ProgressStep(f"{method} cells solved", n, budget=max_cells,
                          info=f"{counts['certified']} certified, last [{cell.lo:.4g}, {cell.hi:.4g}] s "
                               f"{cell.status.value}"))
    return update


def _tau_v(line, method: str):
    from dobcert.search.tau_v import DEFAULT_MAX_SOLVES

    line.stage(f"{method}: tau_v_max search")

    def update(ev, n):
        line(ProgressStep(f"{method} tau_v_max solves", n, budget=DEFAULT_MAX_SOLVES,
                          info=f"last {ev.tau_v_max:.4g} s {ev.status.value}"))
    return update


def _methods(args) -> list[str]:
    from dobcert.lmi.structures import COMMON, PDLF

    return [COMMON.name, PDLF.name] if args.method == "both" else [args.method]  # both: the two built-ins


def _run_tau_q(args, loop) -> int:
    from dobcert.report import answers
    from dobcert.report import tables as reports
    from dobcert.search.intervals import bisect

    t0 = time.perf_counter()
    results = []
    with ProgressLine(args) as bar:
        for m in _methods(args):
            results.append(bisect(loop, (args.tau_min, args.tau_max), method=m, rtol=args.rtol,
                                  tau_v_max=args.tau_v_max, max_cells=args.max_cells, deadline=args.deadline,
                                  progress=_cells(bar, m, args.max_cells), max_boxes=args.max_boxes))
    wall = time.perf_counter() - t0
    if args.plot:
        from dobcert.search.plots import plot_intervals

        with output_errors("--plot", args.plot):
            plot_intervals(results, args.plot)
    if args.json:
        print_json(results[0].to_dict() if len(results) == 1 else reports.both_dict(results, wall))
    else:
        reports.print_table(reports.bisection_table(results))
        for r in results:
            if not r.finished:
                print(f"{r.method}: stopped on {r.stop_reason}; {len(r.unfinished)} cells unfinished "
                      "(raise --max-cells or --deadline)")
            if r.stranded:
                print(f"{r.method}: {len(r.stranded)} cells with stable samples left inconclusive: "
                      + ", ".join(f"[{c.lo:.4g}, {c.hi:.4g}]" for c in r.stranded[:6])
                      + (" ..." if len(r.stranded) > 6 else "") + " (raise --max-boxes or --max-cells)")
        for r in results:  # what an empty answer found, and what to ask next
            for line in answers.bisect_next(r, args.config, args.tau_v_max):
                print(line)
        print(f"wall time {wall:.2f} s" + (f"; plot written to {args.plot}" if args.plot else ""))
    return 0


def _run_tau_v(args, loop) -> int:
    from dobcert.report import tables as reports
    from dobcert.search.tau_v import bisect_tau_v

    if args.tau_v_max is not None:
        loop = loop.with_tau_v_max(args.tau_v_max)
    results = []
    with ProgressLine(args) as bar:
        for m in _methods(args):
            results.append(bisect_tau_v(loop, tuple(args.tau_q), method=m, rtol=args.rtol, progress=_tau_v(bar, m)))
    if args.json:
        print_json(results[0].to_dict() if len(results) == 1 else
                   {"method": "both", "runs": {r.method: r.to_dict() for r in results}})
    else:
        for r in results:
            reports.print_table(reports.tau_v_table(r))
            print(reports.tau_v_summary(r))
    return 0


def run(args) -> int:
    _validate(args)
    loop = load_loop(args)
    return _run_tau_v(args, loop) if args.over == "tau-v" else _run_tau_q(args, loop)
