"""``dobcert check [CONFIG] [--json]``: validate a loop and summarise it.

Examples
--------
>>> from dobcert.cli import main
>>> main(["check"])  # doctest: +ELLIPSIS
loop            paper example (builtin:paper)
...
0
"""

from __future__ import annotations

from dobcert.cli.common import add_config_argument, load_loop, print_json

HELP = "validate a loop description and summarise its dimensions, box and nominal poles"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from dobcert.model.physical import is_physical

    loop = load_loop(args)
    s = loop.to_dict()
    if args.json:
        print_json(s)
        return 0
    d = s["dimensions"]
    print(f"loop            {s['name']} ({s['source']})")
    print(f"dimensions      nu={d['nu']} n={d['n']} n_bar={d['n_bar']} h={d['h']} l={d['l']} k={d['k']} "
          f"m={d['m']}  ({d['states']} closed-loop states)")
    unc = ", ".join(f"{p['name']} in [{p['lo']:g}, {p['hi']:g}]" for p in s["uncertain"]) or "none"
    print(f"uncertain       {unc}  ({s['vertices']} vertices)")
    if is_physical(loop.plant):  # physical parameters: the normal-form box that encloses their image
        enc = ", ".join(f"{p.name} in [{p.lo:.6g}, {p.hi:.6g}]" for p in loop.plant.enclosure().parameters)
        print(f"enclosure       {enc}  (normal form, rigorous; certificates split the physical box)")
    print(f"tau_v_max       {s['tau_v_max']:g} s")
    poles = ", ".join(f"{re:.4g}{im:+.4g}j" if im else f"{re:.4g}" for re, im in s["nominal_poles"])
    print(f"nominal poles   {poles}")
    print("status          valid: Assumptions 1-3 hold, l - k >= nu")
    return 0
