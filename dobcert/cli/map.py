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

from dobcert.cli.common import (
    MAX_ROWS,
    add_config_argument,
    add_executor_arguments,
    check_executor_arguments,
    check_output,
    count,
    executor_from_args,
    incomplete,
    jobs_progress,
    load_loop,
    output_errors,
    print_json,
    sigterm_interrupts,
    time_constant,
)
from dobcert.cli.progress import ProgressLine

HELP = "certified tau_q sets over a grid of tau_v_max (the stability map), on local processes or Dask"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--tau-q-range", type=time_constant, nargs=2, default=(0.01, 10.0), metavar=("A", "B"),
                        help="tau_q range of every row (default 0.01 10)")
    parser.add_argument("--tau-v-range", type=time_constant, nargs=2, default=(0.001, 0.05), metavar=("C", "D"),
                        help="tau_v_max range, geometric (default 0.001 0.05)")
    parser.add_argument("--rows", type=count(1, MAX_ROWS), default=6, metavar="N",
                        help=f"number of tau_v_max values, at most {MAX_ROWS} (default 6)")
    add_executor_arguments(parser)
    parser.add_argument("--plot", default=None, metavar="FILE",
                        help="draw the tau_q x tau_v_max plane (needs matplotlib: the plot extra)")


def run(args) -> int:
    from rich.console import Console

    from dobcert.batch.maps import stability_map
    from dobcert.report.batch_tables import batch_summary, map_table

    check_executor_arguments(args)
    check_output("--plot", args.plot, figure=True)  # fail now, with one line, rather than after the solves
    loop = load_loop(args)
    with sigterm_interrupts(), executor_from_args(args) as ex, ProgressLine(args) as line:
        result = stability_map(loop, tuple(args.tau_q_range), tuple(args.tau_v_range), args.rows, method=args.method,
                               rtol=args.rtol, max_cells=args.max_cells, executor=ex, checkpoint=args.checkpoint,
                               progress=jobs_progress(line, args.rows, "map rows"))
    if args.plot:
        from dobcert.core.figures import save

        with output_errors("--plot", args.plot):
            save(result.plot(), args.plot, dpi=120)
    if args.json:
        print_json(result.to_dict())
    else:
        Console(width=160).print(map_table(result))
        print(batch_summary(result, "rows", args.plot))
    return incomplete(result.stats)
