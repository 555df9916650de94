"""``dobcert verify FILE [--config CONFIG] [--rational] [--json]``: re-check a saved certificate.

A stability certificate (``dobcert certify --out``), a box partition of one, or a
recovery certificate (``dobcert recovery --out``, its bounded-real-lemma LMI at every
vertex), told apart by the file's ``format``.

Rebuilds every vertex condition from the certificate's P and the loop the certificate
embeds (numpy only; no path named inside the file is ever opened). With ``--config``,
also checks that the certificate covers that loop: the same fixed data, a plant box
inside the certificate's, and ``unmodeled.tau_max`` no larger than its τ̄_v.

Exit status: 0 verified; 1 not verified, or not covering the ``--config`` loop; 2 bad
input (an unreadable or malformed file, one line naming the file and the field); 3 an
internal error, which is never a verdict.

Examples
--------
>>> import tempfile, os, dobcert
>>> from dobcert.cli import main
>>> path = os.path.join(tempfile.mkdtemp(), "c.json")
>>> _ = dobcert.certify(dobcert.examples.paper(), (0.1, 0.12)).to_json(path)
>>> main(["verify", path])  # doctest: +ELLIPSIS
verified        yes
...
0
"""

from __future__ import annotations

import sys

from dobcert.cli.common import print_json
from dobcert.core.exceptions import DobcertError, VerificationError
from dobcert.core.text import safe

HELP = "re-check a saved certificate outside the solver (exit 0 verified, 1 not, 2 bad input)"

#: Exit status of an internal error in ``verify``: distinct from 1 ("not verified").
INTERNAL_ERROR = 3


def add_arguments(parser) -> None:
    parser.add_argument("file", metavar="FILE", help="certificate written by `dobcert certify --out` or `dobcert recovery --out`")
    parser.add_argument("--config", metavar="CONFIG", default=None,
                        help="TOML loop the certificate must cover (default: the loop embedded in the certificate)")
    parser.add_argument("--rational", "--exact", dest="rational", action="store_true",
                        help="also re-check in exact rational arithmetic (--exact: the older name)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object: the report (ok, reasons, conditions), cell, tau_v_max, method, fingerprint")


def _result(args, cert, report) -> dict:
    # the report's own keys (ok, reasons, conditions, ...) stay at the top level, as before
    return {**report.to_dict(), "file": args.file, "tau_q": list(cert.tau_q), "tau_v_max": cert.tau_v_max,
            "method": cert.method, "fingerprint": cert.fingerprint, "config": args.config}


def run(args) -> int:
    from dobcert.certificates.recovery_certificate import RecoveryCertificate
    from dobcert.certificates.verify import read_certificate, verify
    from dobcert.model.config import load

    name = safe(args.file, 200)
    try:
        cert = read_certificate(args.file)  # a cell, a box partition or a recovery certificate (its "format" key)
        loop = load(args.config) if args.config else None
        report = verify(cert, loop, rational=args.rational)
    except VerificationError as exc:
        msg = str(exc)
        raise VerificationError(msg if msg.startswith(name) else f"{name}: {msg}") from exc
    except DobcertError:
        raise
    except Exception as exc:  # a bug of ours, or input we failed to classify: never a verdict
        print(safe(f"dobcert verify: internal error on {name} ({type(exc).__name__}: {exc}); "
                   "this is not a verdict, please report it", 400), file=sys.stderr)
        return INTERNAL_ERROR
    if args.json:
        print_json(_result(args, cert, report))
    else:
        print(f"verified        {'yes' if report.ok else 'no'}")
        print(safe(f"cell            tau_q in [{cert.tau_q[0]:g}, {cert.tau_q[1]:g}] s, tau_v_max {cert.tau_v_max:g} s, "
                   f"method {cert.method}, loop {cert.fingerprint[:16]}"))
        if hasattr(report, "n_boxes"):
            print(f"sub-boxes       {report.n_boxes} (exact cover of the box checked; worst leaf margins below)")
        if isinstance(cert, RecoveryCertificate):
            print("gains           " + ", ".join(f"{k} {g:.6g}" for k, g in cert.gains.items()) + f" ({cert.norm})")
        from dobcert.report.answers import condition_lines

        for line in condition_lines(report.conditions, args.verbose):
            print(line)
        if report.exact is not None:
            print(f"exact           {'passed' if report.exact else 'FAILED'}")
        for r in report.reasons:
            print(safe(f"reason          {r}"))
    return 0 if report.ok else 1
