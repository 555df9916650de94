"""``dobcert design [CONFIG] --tau-q-range A B [--disturbance-rate D] [--noise N] [--max-error E]
[--max-input U] [--json] [--plot FILE]``.

Which τ_q to pick: on geometric cells covering [A, B], the robust stability status and the
certified H∞ gains γ_d, γ_r, γ_n→y, γ_n→u beside their sampled lower bounds, the certified
bounds RMS(e) ≤ γ_d D + γ_n→y N and RMS(u_n) ≤ γ_n→u N (``docs/recovery.md`` §9), the τ_q
set meeting the limits and the cell with the least certified error bound. The cells run
on local processes (``--workers``) or a Dask cluster (``--scheduler``). Exit status 0 when a
τ_q is chosen, 1 when none meets the limits, 2 on bad input.
"""

from __future__ import annotations

import math

from dobcert.cli.common import (
    MAX_CELLS,
    MAX_SAMPLES,
    MAX_WORKERS,
    add_config_argument,
    add_method_argument,
    check_output,
    count,
    executor_from_args,
    load_loop,
    output_errors,
    positive_float,
    print_json,
    sigterm_interrupts,
    time_constant,
)
from dobcert.core.exceptions import ModelError

HELP = "which tau_q: certified disturbance-recovery and noise gains per cell, and the tau_q meeting the limits"


def _level(text: str) -> float:
    return 0.0 if text.strip() in ("0", "0.0") else positive_float(text)


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--tau-q-range", nargs=2, type=time_constant, required=True, metavar=("A", "B"),
                        help="the tau_q range the cells are spread across, 0 < A < B")
    parser.add_argument("--cells", type=count(1, MAX_CELLS), default=12, metavar="N",
                        help=f"geometric cells across the range, 1 to {MAX_CELLS} (default 12)")
    parser.add_argument("--width", type=positive_float, default=0.05, metavar="W",
                        help="relative width of a cell (default 0.05; (B/A)^(1/N) - 1 covers the range)")
    parser.add_argument("--disturbance-rate", type=_level, default=1.0, metavar="D",
                        help="RMS of the disturbance's rate of change d' (default 1)")
    parser.add_argument("--noise", type=_level, default=0.0, metavar="N", help="RMS of the measurement noise (default 0)")
    parser.add_argument("--max-error", type=positive_float, default=math.inf, metavar="E",
                        help="limit on the certified RMS output-error bound (default none)")
    parser.add_argument("--max-input", type=positive_float, default=math.inf, metavar="U",
                        help="limit on the certified RMS noise-induced input bound (default none)")
    add_method_argument(parser)
    parser.add_argument("--tau-v-max", type=time_constant, default=None, metavar="T",
                        help="bound on tau_v (default: the loop's unmodeled.tau_max)")
    parser.add_argument("--samples", type=count(0, MAX_SAMPLES), default=2, metavar="N",
                        help="random box points of the sampled lower bounds and the refutation (default 2)")
    ex = parser.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=count(1, MAX_WORKERS), default=None, metavar="N",
                    help=f"local worker processes, at most {MAX_WORKERS} (default: the number of cores)")
    ex.add_argument("--scheduler", default=None, metavar="ADDR",
                    help="a running Dask scheduler, tcp://HOST:PORT (default: $DOBCERT_SCHEDULER)")
    parser.add_argument("--plot", metavar="FILE", help="save the trade-off figure (needs matplotlib)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from dobcert.batch.design import design
    from dobcert.core.figures import save
    from dobcert.report.recovery_tables import design_lines

    a, b = args.tau_q_range
    if not (math.isfinite(a) and math.isfinite(b) and 0 < a < b):
        raise ModelError("--tau-q-range", f"need 0 < A < B, got {a:g} {b:g}")
    check_output("--plot", args.plot, figure=True)
    loop = load_loop(args)
    with sigterm_interrupts(), executor_from_args(args) as ex:
        r = design(loop, (a, b), cells=args.cells, width=args.width, disturbance_rate=args.disturbance_rate, noise=args.noise,
                   max_error=args.max_error, max_input=args.max_input, method=args.method,
                   tau_v_max=args.tau_v_max, n_random=args.samples, executor=ex)
    if args.plot:
        with output_errors("--plot", args.plot):
            save(r.plot(), args.plot, dpi=100)
    if args.json:
        print_json(r.to_dict())
        return 0 if r.chosen_tau_q else 1
    print("\n".join(design_lines(r)))
    if args.plot:
        print(f"figure written to {args.plot}")
    return 0 if r.chosen_tau_q else 1
