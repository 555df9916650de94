"""``dobcert certify [CONFIG] --tau-q A B [--method common|pdlf] [--out FILE] [--json]``.

Solve the LMI program for one τ_q cell, verify the solution outside the solver and
print (or save) the certificate. Exit status 0 when the cell is certified, 1 when it is
not (infeasible or inconclusive: neither is a claim of instability), 2 on bad input.

Examples
--------
>>> from dobcert.cli import main
>>> main(["certify", "--tau-q", "0.1", "0.12"])  # doctest: +ELLIPSIS
status          certified
...
0
"""

from __future__ import annotations

import math

from dobcert.cli.common import add_cell_arguments, add_config_argument, check_output, load_loop, output_errors, print_json
from dobcert.core.exceptions import ModelError
from dobcert.lmi.partition import DEFAULT_MAX_BOXES

HELP = "certify one tau_q cell with an LMI, verified outside the solver"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    add_cell_arguments(parser)
    parser.add_argument("--max-boxes", type=int, default=DEFAULT_MAX_BOXES, metavar="N",
                        help="if one P does not certify the cell, split the plant box into at most N sub-boxes, "
                             f"one verified P each (default {DEFAULT_MAX_BOXES}; 1: off)")
    parser.add_argument("--exact", action="store_true", help="also re-check in exact rational arithmetic")
    parser.add_argument("--out", metavar="FILE", help="write the certificate (JSON) to FILE")
    parser.add_argument("--json", action="store_true", help="print the certificate as one JSON object")


def _margin_line(c) -> str:
    """One line per checked condition (shared with ``dobcert verify``)."""
    if c.name == "curvature":
        return f"margin {c.name:<10} {c.margin:.3e} (its deficit is charged to decay)"
    return f"margin {c.name:<10} {c.margin:.3e} (required > {c.required:.2e})"


def run(args) -> int:
    from dobcert.lmi.certificate import certify

    a, b = args.tau_q
    if not (math.isfinite(a) and math.isfinite(b) and 0 < a <= b):
        raise ModelError("--tau-q", f"need 0 < A <= B, got {a:g} {b:g}")
    if args.max_boxes < 1:
        raise ModelError("--max-boxes", f"must be at least 1, got {args.max_boxes}")
    check_output("--out", args.out)  # before the solve
    loop = load_loop(args)
    cert = certify(loop, (a, b), method=args.method, tau_v_max=args.tau_v_max, exact=args.exact)
    if cert.status.value != "certified" and args.max_boxes > 1:
        cert = _partition(loop, (a, b), args, cert)
    if args.out:
        with output_errors("--out", args.out):
            cert.to_json(args.out)
    if args.json:
        print_json(cert.to_dict())
    elif hasattr(cert, "n_boxes"):
        _print_partition(cert, args)
    else:
        print(f"status          {cert.status.value}")
        print(f"cell            tau_q in [{a:g}, {b:g}], tau_v in (0, {cert.tau_v_max:g}], "
              f"{len(loop.plant.vertices())} box vertices")
        print(f"method          {cert.method} ({cert.formulation}, curvature {cert.curvature})")
        print(f"solver          {cert.solver}: {cert.solver_status.value} in {len(cert.attempts)} attempt(s)")
        st = "n/a" if cert.solve_time is None else f"{cert.solve_time:.3g} s"
        print(f"times           compile {cert.compile_time:.3g} s, solve {st}, verify {cert.verify_time:.3g} s")
        if cert.verification is not None:
            for c in cert.verification.conditions:
                print(_margin_line(c))
        if args.out:
            print(f"written         {args.out}")
    return 0 if cert.status.value == "certified" else 1


def _partition(loop, cell, args, first):
    """Branch and bound over the plant box (:mod:`dobcert.lmi.partition`) after ``first`` failed."""
    from dobcert.lmi.certificate import CertifyOptions
    from dobcert.lmi.partition import PartitionCertifier

    pc = PartitionCertifier(loop, args.method, max_boxes=args.max_boxes, options=CertifyOptions(exact=args.exact))
    return pc.partition(cell, args.tau_v_max, first=first)


def _print_partition(cert, args) -> None:
    print(f"status          {cert.status.value} (box partition: {cert.n_boxes} sub-boxes, {cert.n_solves} solves)")
    print(f"cell            tau_q in [{cert.tau_q[0]:g}, {cert.tau_q[1]:g}], tau_v in (0, {cert.tau_v_max:g}]")
    for leaf in cert.leaves:
        box = ", ".join(f"{n} in [{lo:g}, {hi:g}]" for n, lo, hi in leaf.box)
        print(f"sub-box         {box}: {leaf.certificate.status.value}")
    if args.out:
        print(f"written         {args.out}")
