"""``dobcert recovery [CONFIG] --tau-q A B [--json] [--plot FILE] [--sweep] [--out FILE]``.

Certify H∞ bounds γ_d, γ_r on the recovery error e = y − y_n = T_d ḋ + T_r ẏ_r for every
plant in the box, τ_v ∈ (0, τ̄_v] and τ_q ∈ [A, B] (``docs/recovery.md``), checked outside
the solver, beside the sampled lower bound max |T(jω)|. With ``--sweep``, [A, B] is a range:
``--cells`` geometric cells across it are certified, the simulated tail error of Figs. 2–3
(divided by sup|ḋ| = 0.5) is measured at each, and the log-log slopes are reported.
Exit status 0 when every cell is certified, 1 when not, 2 on bad input.

Examples
--------
>>> from dobcert.cli import main
>>> main(["recovery", "--tau-q", "0.1", "0.105", "--samples", "0", "--channels", "recovery"])  # doctest: +ELLIPSIS
status          certified
...
0
"""

from __future__ import annotations

import math

from dobcert.cli.common import (
    MAX_CELLS,
    MAX_SAMPLES,
    add_config_argument,
    add_method_argument,
    check_output,
    count,
    load_loop,
    output_errors,
    positive_float,
    print_json,
    time_constant,
)
from dobcert.cli.progress import ProgressLine
from dobcert.core.exceptions import ModelError

#: ``--channels`` names the channel sets a complete recovery certificate may carry
#: (:data:`dobcert.certificates.recovery_certificate.COMPLETE`); written out here so that
#: ``dobcert recovery --help`` loads no numpy.
CHANNEL_SETS = {"all": ("d_dot", "yr_dot", "n_y", "n_u"), "recovery": ("d_dot", "yr_dot")}

#: Most sub-boxes per noise channel (``--refine``).
MAX_REFINE = 256

HELP = "certify H-infinity bounds on the recovery error y - y_n per unit rate of d and y_r"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--tau-q", nargs=2, type=time_constant, required=True, metavar=("A", "B"),
                        help="the cell [A, B] (with --sweep: the range swept), 0 < A <= B")
    add_method_argument(parser)
    parser.add_argument("--tau-v-max", type=time_constant, default=None, metavar="T",
                        help="bound on tau_v (default: the loop's unmodeled.tau_max)")
    parser.add_argument("--channels", choices=tuple(CHANNEL_SETS), default="all",
                        help="all: d_dot, yr_dot and the noise gains n_y, n_u (default); recovery: d_dot and yr_dot "
                             "alone (half the solves; the file is of the older two-channel kind, which verifies)")
    parser.add_argument("--refine", type=count(1, MAX_REFINE), default=1, metavar="N",
                        help="certify the noise gains n_y, n_u over a cover of the plant box x cell of up to N sub-boxes "
                             "each, refining the sub-box of the largest gain (default 1: one solve, the whole box; "
                             "docs/recovery.md section 10)")
    parser.add_argument("--target", type=_ratio, default=1.10, metavar="R",
                        help="with --refine: stop when the largest sub-box gain is within R x its sampled lower bound "
                             "(default 1.10)")
    parser.add_argument("--sweep", action="store_true", help="certify geometric cells across [A, B] and fit slopes")
    parser.add_argument("--cells", type=count(2, MAX_CELLS), default=6, metavar="N",
                        help=f"cells of the sweep, 2 to {MAX_CELLS} (default 6)")
    parser.add_argument("--samples", type=count(0, MAX_SAMPLES), default=4, metavar="N",
                        help=f"random box points of the sampled lower bound, besides the vertices, at most {MAX_SAMPLES} "
                             "(default 4)")
    parser.add_argument("--out", metavar="FILE", help="write the recovery certificate (JSON) to FILE (one cell)")
    parser.add_argument("--plot", metavar="FILE", help="save a figure (needs the 'plot' extra: matplotlib)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _plant_line(loop) -> list[str]:
    """For a plant in physical parameters: the box the gains are certified over (its enclosure)."""
    from dobcert.model.physical import enclosure_text, is_physical

    if not is_physical(loop.plant):
        return []
    return [f"plant set       certified over {enclosure_text(loop.plant)}; sampled at points of the physical box"]


def _ratio(text: str) -> float:
    """argparse ``type`` of ``--target``: a finite number above 1 (through :func:`positive_float`)."""
    import argparse

    v = positive_float(text)
    if not v > 1:
        raise argparse.ArgumentTypeError(f"must be a number above 1, got {text!r}")
    return v


def run(args) -> int:
    from dobcert.core.figures import save
    from dobcert.report.recovery_tables import cell_lines, sweep_lines
    from dobcert.search.recovery import recovery_gains, recovery_sweep

    a, b = args.tau_q
    if not (math.isfinite(a) and math.isfinite(b) and 0 < a <= b):
        raise ModelError("--tau-q", f"need 0 < A <= B, got {a:g} {b:g}")
    if args.sweep and a == b:
        raise ModelError("--sweep", "needs a range A < B")
    if args.sweep and args.refine > 1:
        raise ModelError("--refine", "refines one cell; drop --sweep or --refine")
    if args.sweep and args.out:
        raise ModelError("--out", "writes one cell's certificate; drop --sweep or --out")
    check_output("--plot", args.plot, figure=True)  # fail before solving, with one line
    check_output("--out", args.out)
    loop = load_loop(args)
    if args.sweep:
        with ProgressLine(args) as line:
            sw = recovery_sweep(loop, (a, b), n=args.cells, method=args.method, tau_v_max=args.tau_v_max,
                                n_random=args.samples, progress=line, channels=CHANNEL_SETS[args.channels])
        ok = all(r.status.value == "certified" for r in sw.results)
        if args.plot:
            with output_errors("--plot", args.plot):
                save(sw.plot(), args.plot, dpi=100)
        if args.json:
            print_json(sw.to_dict())
            return 0 if ok else 1
        print("\n".join([*_plant_line(loop), *sweep_lines(sw)]))
        if args.plot:
            print(f"figure written to {args.plot}")
        return 0 if ok else 1
    refine = None
    if args.refine > 1:
        from dobcert.certificates.gain_cover import RefineOptions

        refine = RefineOptions(max_boxes=args.refine, target=args.target, n_random=min(args.samples, 2))
    with ProgressLine(args) as line:
        r = recovery_gains(loop, (a, b), args.method, tau_v_max=args.tau_v_max, n_random=args.samples, progress=line,
                          channels=CHANNEL_SETS[args.channels], refine=refine)
    if args.out:
        with output_errors("--out", args.out):
            r.certificate.to_json(args.out)
    if args.plot:
        with output_errors("--plot", args.plot):
            save(r.plot(loop=loop), args.plot, dpi=100)
    if args.json:
        print_json(r.to_dict())
    else:
        lines = cell_lines(r)
        print("\n".join([*lines[:2], *_plant_line(loop), *lines[2:]]))
        if args.out:
            print(f"written         {args.out}")
        if args.plot:
            print(f"figure written to {args.plot}")
    return 0 if r.status.value == "certified" else 1
