"""``dobcert margin [CONFIG] --tau-q A B [--method common|pdlf] [--rtol R] [--json] [--plot FILE]``.

The robust stability margin of one τ_q cell: the largest scale k of the plant box (about
its centre) for which the cell is certified for every 0 < τ_v ≤ τ̄_v, beside the smallest
k at which a sampled box point is unstable (with the witness), or the structural limit
(g's lower end reaching 0) when no instability comes first. Exit status 0 when some
scale was certified, 1 when none was, 2 on bad input.

Examples
--------
>>> import argparse
>>> p = argparse.ArgumentParser(); add_arguments(p)
>>> p.parse_args(["--tau-q", "0.06", "0.08"]).rtol
0.01
"""

from __future__ import annotations

from dobcert.cli.common import (
    add_cell_arguments,
    add_config_argument,
    check_output,
    load_loop,
    output_errors,
    print_json,
    relative_tolerance,
)
from dobcert.cli.progress import ProgressLine

HELP = "robust stability margin: how far the plant box may grow with the cell still certified"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    add_cell_arguments(parser)
    parser.add_argument("--rtol", type=relative_tolerance, default=0.01,
                        help="relative tolerance on both scale bounds (default 0.01)")
    parser.add_argument("--max-solves", type=int, default=30, help="budget of LMI solves (default 30)")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.add_argument("--plot", metavar="FILE", help="draw the evaluated scales to FILE (needs the plot extra)")


def _point(plant: dict) -> str:
    """``g=4.9975, F2=[0, -1.6675]``: the witness plant at 6 significant digits."""
    def fmt(v):
        return f"{v:.6g}" if isinstance(v, float) else "[" + ", ".join(f"{x:.6g}" for x in v) + "]"
    return ", ".join(f"{k}={fmt(v)}" for k, v in plant.items() if not (isinstance(v, list) and not v))


def run(args) -> int:
    from dobcert.search.margin import MarginStatus, stability_margin

    check_output("--plot", args.plot, figure=True)  # before the solves
    loop = load_loop(args)
    with ProgressLine(args) as line:
        r = stability_margin(loop, tuple(args.tau_q), method=args.method, rtol=args.rtol, tau_v_max=args.tau_v_max,
                             max_solves=args.max_solves, progress=line)
    if args.plot:
        from dobcert.core.figures import save

        with output_errors("--plot", args.plot):
            save(r.plot(), args.plot)
    if args.json:
        print_json(r.to_dict())
    else:
        a, b = r.tau_q
        print(f"cell            tau_q in [{a:g}, {b:g}] s, tau_v in (0, {r.tau_v_max:g}] s, method {r.method}")
        print(f"certified       box scale k = {r.certified_scale:.6g} (every scale up to it holds a verified certificate)"
              if r.status is not MarginStatus.NOTHING_CERTIFIED else "certified       no scale was certified")
        if r.refuted_scale is not None and (w := r.witness) is not None:
            ratio = "" if r.ratio is None else f" (ratio {r.ratio:.4f})"  # none when nothing is certified
            where = " (the box centre itself)" if r.refuted_scale == 0 else ""
            print(f"sampled         unstable at k = {r.refuted_scale:.6g}{ratio}: tau_q = {w.tau_q:.6g} s, "
                  f"tau_v = {w.tau_v:.6g} s, plant {_point(w.plant)}{where}, abscissa {w.abscissa:+.4g} 1/s")
        if r.limit is not None:
            print(f"limit           k = {r.limit.scale:.6g}: {r.limit.kind.value} ({r.limit.reason})")
        print(f"status          {r.status.value}; {r.n_solves} LMI solves, {r.wall_time:.1f} s")
        if args.plot:
            print(f"written         {args.plot}")
    return 1 if r.status is MarginStatus.NOTHING_CERTIFIED else 0
