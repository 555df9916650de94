"""``dobcert sweep``: the main job over many configs (candidate designs), one row per config.

``dobcert sweep CONFIG... [--tau-q-range A B] [--workers N | --scheduler ADDR]
[--checkpoint FILE] [--json] [--plot FILE]`` certifies each loop at its own τ̄_v (one independent job per
config, on local processes or a Dask cluster, as ``dobcert map``). It prints one row per
config: the certified set, its coverage of the sampled stable set (log-length ratio) and
the job's time; ``--json`` prints one JSON object per line, one per config. ``--plot``
draws one row per config: the certified set over the sampled stable set on a log τ_q axis.

Examples
--------
>>> from dobcert.cli import main
>>> main(["sweep", "no-such-file.toml"])  # one line on stderr, naming the file
2
"""

from __future__ import annotations

import json
import sys

from dobcert.cli.common import (
    add_executor_arguments,
    check_executor_arguments,
    check_output,
    executor_from_args,
    incomplete,
    jobs_progress,
    output_errors,
    sigterm_interrupts,
    time_constant,
)
from dobcert.cli.progress import ProgressLine
from dobcert.core.serial import jsonable

HELP = "the main job over many configs (one row per config), on local processes or Dask"


def add_arguments(parser) -> None:
    parser.add_argument("configs", nargs="+", metavar="CONFIG", help="TOML loop descriptions")
    parser.add_argument("--tau-q-range", type=time_constant, nargs=2, default=(0.01, 10.0), metavar=("A", "B"),
                        help="tau_q range (default 0.01 10)")
    add_executor_arguments(parser)
    parser.add_argument("--plot", default=None, metavar="FILE",
                        help="draw the certified vs the sampled tau_q set of each config (needs the plot extra)")


def run(args) -> int:
    from rich.console import Console

    from dobcert.batch.sweeps import sweep
    from dobcert.model.config import load
    from dobcert.report.batch_tables import batch_summary, sweep_table

    check_executor_arguments(args)
    check_output("--plot", args.plot, figure=True)  # fail now, with one line, rather than after the solves
    loops = [load(path) for path in args.configs]  # a bad file is one line and exit 2, before any work
    with sigterm_interrupts(), executor_from_args(args) as ex, ProgressLine(args) as line:
        result = sweep(loops, tuple(args.tau_q_range), labels=list(args.configs), method=args.method, rtol=args.rtol,
                       max_cells=args.max_cells, executor=ex, checkpoint=args.checkpoint,
                       progress=jobs_progress(line, len(loops), "configs"))
    if args.plot:
        from dobcert.core.figures import save

        with output_errors("--plot", args.plot):
            save(result.plot(), args.plot, dpi=120)
    if args.json:
        for d in result.row_dicts():
            sys.stdout.write(json.dumps(jsonable(d)) + "\n")
        return incomplete(result.stats)
    Console(width=160).print(sweep_table(result))
    print(batch_summary(result, "configs", args.plot))
    return incomplete(result.stats)
