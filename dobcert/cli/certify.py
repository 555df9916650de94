"""``dobcert certify [CONFIG] --tau-q A B [--method common|pdlf] [--out FILE] [--json]``.

Solve the LMI program for one τ_q cell, verify the solution outside the solver and
print (or save) the certificate. Before solving, the cell is sampled (box vertices,
random box points, the actual plant, τ_v up to τ̄_v) as the bisection's refuter does: if
a sampled plant in the cell is unstable (re-checked beyond eigenvalue rounding), no
certificate can exist, nothing is solved, and the answer is ``refuted`` with that
witness (``--no-refute`` solves anyway).

Exit status (README's table): 0 when the cell is certified; 1 a negative answer: refuted
(a witness shows the cell is not robustly stable), or infeasible or inconclusive (the LMI
found no certificate: neither is a claim of instability); 2 on bad input.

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

from dobcert.certificates.partition import DEFAULT_MAX_BOXES
from dobcert.cli.common import add_cell_arguments, add_config_argument, check_output, load_loop, output_errors, print_json
from dobcert.cli.progress import ProgressLine
from dobcert.core.exceptions import ModelError
from dobcert.core.text import format_number

HELP = "certify one tau_q cell with an LMI, verified outside the solver"


def add_arguments(parser) -> None:
    add_config_argument(parser)
    add_cell_arguments(parser)
    parser.add_argument("--max-boxes", type=int, default=DEFAULT_MAX_BOXES, metavar="N",
                        help="if one P does not certify the cell, split the plant box into at most N sub-boxes, "
                             f"one verified P each (default {DEFAULT_MAX_BOXES}; 1: off)")
    parser.add_argument("--rational", "--exact", dest="rational", action="store_true",
                        help="also re-check in exact rational arithmetic (--exact: the older name)")
    parser.add_argument("--out", metavar="FILE", help="write the certificate (JSON) to FILE")
    parser.add_argument("--json", action="store_true", help="print the certificate as one JSON object")
    parser.add_argument("--no-refute", action="store_true",
                        help="solve even when a sampled plant in the cell is unstable (no certificate can exist then)")


def _refuted(loop, cell, args, witness) -> int:
    """The answer for a cell with a re-checked unstable sample: exit 1, nothing solved, no file written."""
    from dobcert.report.answers import refuted_lines

    tv = args.tau_v_max if args.tau_v_max is not None else loop.tau_v_max
    if args.json:
        print_json({"status": "refuted", "tau_q": list(cell), "tau_v_max": tv, "method": args.method,
                    "source": loop.source, "loop": loop.name, "fingerprint": loop.fingerprint(),
                    "witness": witness.to_dict(), "n_solves": 0, "certificate_written": None})
    else:
        print("\n".join(refuted_lines(witness, cell, tv, args.config, args.tau_v_max)))
        if args.out:
            print(f"not written     {args.out} (no certificate exists for a refuted cell)")
    return 1


def run(args) -> int:
    from dobcert.certificates.certifier import certify
    from dobcert.report.answers import condition_lines, method_line

    a, b = args.tau_q
    if not (math.isfinite(a) and math.isfinite(b) and 0 < a <= b):
        raise ModelError("--tau-q", f"need 0 < A <= B, got {a:g} {b:g}")
    if args.max_boxes < 1:
        raise ModelError("--max-boxes", f"must be at least 1, got {args.max_boxes}")
    check_output("--out", args.out)  # before the solve
    from dobcert.model.physical import is_physical

    loop = load_loop(args)
    with ProgressLine(args) as line:
        if not args.no_refute:
            from dobcert.search.comparison import refute_cell

            line.stage("sampling the cell for an unstable plant")
            witness = refute_cell(loop, (a, b), args.tau_v_max)
            if witness is not None:
                return _refuted(loop, (a, b), args, witness)
        if is_physical(loop.plant):  # physical parameters: always a cover of the physical box (one file)
            line.stage("solving the LMI over the enclosures of the physical box")
            cert = _partition(loop, (a, b), args, None, line)
        else:
            line.stage("solving the LMI for the whole box")
            cert = certify(loop, (a, b), method=args.method, tau_v_max=args.tau_v_max, rational=args.rational)
            if cert.status.value != "certified" and args.max_boxes > 1:
                cert = _partition(loop, (a, b), args, cert, line)
    if args.out:
        with output_errors("--out", args.out):
            cert.to_json(args.out)
    if args.json:
        print_json(cert.to_dict())
    elif hasattr(cert, "n_boxes"):
        _print_partition(cert, args)
    else:
        print(f"status          {cert.status.value}")
        print(f"cell            tau_q in [{a:g}, {b:g}] s, tau_v in (0, {cert.tau_v_max:g}] s, "
              f"{len(loop.plant.vertices())} box vertices")
        print(method_line(cert.method, cert.formulation, cert.curvature, args.verbose))
        print(f"solver          {cert.solver}: {cert.solver_status.value} in {len(cert.attempts)} attempt(s)")
        st = "n/a" if cert.solve_time is None else f"{cert.solve_time:.3g} s"
        print(f"times           compile {cert.compile_time:.3g} s, solve {st}, verify {cert.verify_time:.3g} s")
        if cert.verification is not None:
            print("\n".join(condition_lines(cert.verification.conditions, args.verbose)))
        if args.out:
            print(f"written         {args.out}")
    return 0 if cert.status.value == "certified" else 1


def _partition(loop, cell, args, first, progress):
    """Branch and bound over the plant box (:mod:`dobcert.certificates.partition`) after ``first`` failed."""
    from dobcert.certificates.certifier import CertifyOptions
    from dobcert.certificates.partition import PartitionCertifier

    pc = PartitionCertifier(loop, args.method, max_boxes=args.max_boxes, options=CertifyOptions(rational=args.rational))
    return pc.partition(cell, args.tau_v_max, first=first, progress=progress)


def _print_partition(cert, args) -> None:
    print(f"status          {cert.status.value} (box partition: {cert.n_boxes} sub-boxes, {cert.n_solves} solves)")
    print(f"cell            tau_q in [{cert.tau_q[0]:g}, {cert.tau_q[1]:g}] s, tau_v in (0, {cert.tau_v_max:g}] s")
    for leaf in cert.leaves:
        box = ", ".join(f"{n} in [{format_number(lo)}, {format_number(hi)}]" for n, lo, hi in leaf.box)
        print(f"sub-box         {box}: {leaf.certificate.status.value}")
    if args.out:
        print(f"written         {args.out}")
