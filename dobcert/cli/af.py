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

from dobcert.cli.common import add_config_argument, load_loop, print_json, stdout_console

HELP = "Lemma 1: the exact set of g for which A_f is Hurwitz, and whether the g-box lies inside it"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from dobcert.references.lemma1 import af_symbolic  # sympy: only when the command runs
    from dobcert.report.reference_tables import af_table

    loop = load_loop(args)
    af = af_symbolic(loop)
    if args.json:
        print_json(af.to_dict())
        return 0
    stdout_console().print(af_table(af, loop.name))
    return 0
