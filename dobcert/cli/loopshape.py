"""``dobcert loopshape [CONFIG] [--tau-q X] [--tau-v X] [--plot FILE] [--json]``.

Breaks the loop at the plant input u (docs/theory.md §1.1) with and without the DOB, for
the design plant (the actual plant, else the box centre) and the worst sampled plant (the
sample whose closed loop with the DOB has the largest spectral abscissa), and prints the
classical margins of each loop transfer L: gain margin (dB) and phase crossover (rad/s),
phase margin (degrees) and gain crossover (rad/s), and the peaks of |S| = |1/(1+L)| and
|T| = |L/(1+L)| with their frequencies. ``--plot`` draws Bode magnitude and phase of L
and |S|, |T|. Exit status 0, or 1 when the design plant's closed loop with the DOB is
unstable (its margins then describe no stable loop).

Examples
--------
>>> from dobcert.cli import main
>>> main(["loopshape", "--tau-q", "0.1"])  # doctest: +ELLIPSIS
loop shape of paper example at the plant input, tau_q = 0.1 s, tau_v = 0.02 s
...
0
"""

from __future__ import annotations

import math

from dobcert.cli.common import add_config_argument, check_output, load_loop, output_errors, positive_float, print_json

HELP = "classical margins, Bode plots and sensitivities S, T at the plant input, with and without the DOB"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--tau-q", type=positive_float, default=0.1, metavar="X",
                        help="Q-filter time constant in seconds (default 0.1)")
    parser.add_argument("--tau-v", type=positive_float, default=None, metavar="X",
                        help="actuator time constant in seconds (default: the loop's tau_max)")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.add_argument("--plot", metavar="FILE", help="draw Bode plots of L and |S|, |T| to FILE (needs the plot extra)")


def _num(x: float, fmt: str = ".4g") -> str:
    return "none" if math.isinf(x) else format(x, fmt)


def run(args) -> int:
    from dobcert.core.text import format_plant
    from dobcert.references.loopshape import loopshape

    check_output("--plot", args.plot, figure=True)  # before the work: a missing directory is one line
    loop = load_loop(args)
    r = loopshape(loop, args.tau_q, args.tau_v)
    if args.plot:
        with output_errors("--plot", args.plot):
            r.plot(args.plot)
    if args.json:
        print_json(r.to_dict())
    else:
        print(f"loop shape of {loop.name} at the plant input, tau_q = {r.tau_q:g} s, tau_v = {r.tau_v:g} s")
        print(f"{r.design_label:<20} {format_plant(r.design_plant.to_dict())}")
        print(f"{'worst sampled plant':<20} {format_plant(r.worst_plant.to_dict())} (largest closed-loop abscissa "
              f"with the DOB, {r.worst_abscissa:+.4g} 1/s, of {r.n_samples} samples)")
        head = ("loop", "closed loop", "gain margin", "at (rad/s)", "phase margin", "at (rad/s)",
                "peak |S|", "at (rad/s)", "peak |T|", "at (rad/s)")
        widths = (34, 11, 11, 10, 12, 10, 9, 10, 9, 10)
        print("  ".join(f"{h:<{w}}" for h, w in zip(head, widths)))
        for m in r.margins:
            gm = "inf" if math.isinf(m.gain_margin_db) else f"{m.gain_margin_db:.4g} dB"
            cells = (m.label, "stable" if m.stable else "UNSTABLE", gm, _num(m.phase_crossover),
                     "inf" if math.isinf(m.phase_margin_deg) else f"{m.phase_margin_deg:.4g} deg",
                     _num(m.gain_crossover), f"{m.peak_s:.4g}", f"{m.peak_s_freq:.4g}", f"{m.peak_t:.4g}",
                     f"{m.peak_t_freq:.4g}")
            print("  ".join(f"{c:<{w}}" for c, w in zip(cells, widths)).rstrip())
        if any(not m.stable for m in r.margins):
            print("an UNSTABLE closed loop has no stability margin: its numbers only describe the curves")
        if args.plot:
            print(f"written              {args.plot}")
    return 0 if r.margins[0].stable else 1
