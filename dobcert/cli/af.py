"""``dobcert af [CONFIG] [--json]``: Lemma 1's exact set of g for which A_f is Hurwitz.

Prints the exact intervals of g > 0 for which p_a and p_b are Hurwitz (Lemma 1), the
Hurwitz determinants they come from, and whether the loop's g-box lies inside them
(Theorem 1's condition). ``--json`` prints one object with keys ``g_intervals`` (``"inf"``
for an unbounded end) and ``box_inside``, plus ``g_box``, ``g_n``, ``critical_points``
and ``minors``.

Examples
--------
>>> from dobcert.cli import main
>>> main(["af", "--json"])  # doctest: +ELLIPSIS
{
  "g_intervals": [
    [
      0.0,
      "inf"
    ]
  ],
  "box_inside": true,
...
0
"""

from __future__ import annotations

from dobcert.cli.common import add_config_argument, load_loop, print_json

HELP = "Lemma 1: the exact set of g for which A_f is Hurwitz, and whether the g-box lies inside it"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _fmt_interval(lo: float, hi: float) -> str:
    return f"({lo:.10g}, {hi:.10g})"


def run(args) -> int:
    from rich.table import Table

    from dobcert.references.lemma1 import af_exact  # sympy: only when the command runs

    loop = load_loop(args)
    af = af_exact(loop)
    if args.json:
        print_json(af.to_dict())
        return 0
    table = Table(title=f"{loop.name}: Lemma 1, g > 0 with A_f Hurwitz (exact)")
    table.add_column("quantity")
    table.add_column("value", overflow="fold")
    sets = ", ".join(_fmt_interval(lo, hi) for lo, hi in af.g_intervals) or "empty"
    table.add_row("g intervals", sets)
    for i, m in enumerate(af.minors, 1):
        table.add_row(f"Hurwitz det. Delta_{i}(g)", m)
    table.add_row("critical points", ", ".join(f"{c:.10g}" for c in af.critical_points) or "none")
    table.add_row("g-box", f"[{af.g_box[0]:g}, {af.g_box[1]:g}]  (g_n = {af.g_n:g})")
    table.add_row("box inside (Theorem 1)", "yes" if af.box_inside else "NO")
    _console().print(table)
    return 0


def _console():
    """stdout console; 110 columns when not a terminal (rich's default there is 80)."""
    import sys

    from rich.console import Console

    return Console(soft_wrap=False, width=None if sys.stdout.isatty() else 110)
