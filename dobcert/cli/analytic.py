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

from dobcert.cli.common import add_config_argument, load_loop, positive_float, print_json

HELP = "Theorem 2: the paper's analytic tau_q interval (gammas, delta, tau_lo, tau_hi) or why it is empty"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--tau-v-max", type=positive_float, default=None, metavar="X",
                        help="bound on tau_v (default: the loop's tau_max)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from rich.table import Table

    from dobcert.references.theorem2 import analytic_bounds, tau_v_threshold  # scipy: only when the command runs

    loop = load_loop(args)
    b = analytic_bounds(loop, tau_v_max=args.tau_v_max)
    threshold = tau_v_threshold(loop)
    if args.json:
        d = b.to_dict()
        d["tau_v_max_nonempty_below"] = threshold
        print_json(d)
        return 0
    where = f"robust over {len(b.points)} box points" if b.robust else "at one plant"
    table = Table(title=f"{loop.name}: Theorem 2 at tau_v_max = {b.tau_v_max:g} ({where})")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("note")
    for i in range(1, 13):
        note = "corrected form (docs/theory.md)" if i == 9 else ("from signal bound" if i in (6, 12) else "")
        table.add_row(f"gamma{i}", f"{b.gammas[i]:.6g}", note)
    dlo, dhi = b.delta_range
    table.add_row("delta range", f"[{dlo:.6g}, {dhi:.6g}]", "EMPTY" if dlo > dhi else "")
    table.add_row("delta", f"{b.delta:.6g}", "maximises tau_hi/tau_lo" if dlo <= dhi else "range empty")
    table.add_row("1/(16 gamma11)", f"{b.gamma11_bound:.6g}", "ok" if b.tau_v_max <= b.gamma11_bound else "< tau_v_max")
    for side, terms, active, extreme in (("tau_lo", b.tau_lo_terms, b.tau_lo_active, "max"),
                                         ("tau_hi", b.tau_hi_terms, b.tau_hi_active, "min")):
        tie = ", tied" if len(active) > 1 else ""
        for name, v in terms.items():
            table.add_row(f"{side}: {name}", f"{v:.6g}", f"active ({extreme}{tie})" if name in active else "")
    iv = "empty" if b.interval is None else f"({b.interval[0]:.6g}, {b.interval[1]:.6g})"
    table.add_row("interval", iv, "")
    table.add_row("non-empty below tau_v_max", f"{threshold:.6g}", "")
    table.caption = f"reason: {b.reason}"
    table.caption_justify = "left"
    _console().print(table)
    return 0


def _console():
    """stdout console; 110 columns when not a terminal (rich's default there is 80)."""
    import sys

    from rich.console import Console

    return Console(soft_wrap=False, width=None if sys.stdout.isatty() else 110)
