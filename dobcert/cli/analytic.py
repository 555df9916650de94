"""``dobcert analytic [CONFIG] [--tau-v-max X] [--json]``: Theorem 2's analytic τ_q interval.

Prints γ1 … γ12 (γ9 as corrected in docs/theory.md §4), the δ range and the
chosen δ, the τ_lo and τ_hi terms, and the interval, or the conditions that emptied it.
Without CONFIG it uses the built-in paper example; by default it is robust over the
plant box (vertices and a 5-point grid per uncertain parameter) at the loop's τ̄_v.
It also reports the τ̄_v below which the interval is non-empty.

``--json`` prints one object with keys ``gammas`` (keyed "1" … "12"), ``delta``,
``interval`` (``[lo, hi]`` or ``null``) and ``reason``, plus the diagnostics of
:meth:`dobcert.references.theorem2.AnalyticBounds.as_dict` and ``tau_v_max_nonempty_below``.

Examples
--------
>>> from dobcert.cli import main
>>> main(["analytic", "--tau-v-max", "-1"])  # one line on stderr, naming the flag
2
"""

from __future__ import annotations

from dobcert.cli.common import add_config_argument, load_loop, positive_float, print_json, stdout_console

HELP = "Theorem 2: the paper's analytic tau_q interval (gammas, delta, tau_lo, tau_hi) or why it is empty"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--tau-v-max", type=positive_float, default=None, metavar="X",
                        help="bound on tau_v (default: the loop's tau_max)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from dobcert.references.theorem2 import analytic_bounds, tau_v_threshold  # scipy: only when the command runs
    from dobcert.report.reference_tables import analytic_table

    loop = load_loop(args)
    b = analytic_bounds(loop, tau_v_max=args.tau_v_max)
    threshold = tau_v_threshold(loop)
    if args.json:
        d = b.to_dict()
        d["tau_v_max_nonempty_below"] = threshold
        print_json(d)
        return 0
    stdout_console().print(analytic_table(b, threshold, loop.name))
    return 0
