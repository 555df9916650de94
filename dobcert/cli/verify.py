"""``dobcert verify FILE [--config CONFIG] [--exact] [--json]``: re-check a saved certificate.

A stability certificate (``dobcert certify --out``) or a recovery certificate
(``dobcert recovery --out``, its bounded-real-lemma LMI at every vertex), told apart by
the file's ``format``.

Rebuilds every vertex condition from the certificate's P and the loop (numpy only).
The loop is the certificate's recorded source (a built-in example or config path)
unless ``--config`` names one. Exit status 0 when verified, 1 when not, 2 on bad
input (unreadable file, or a certificate made for another loop).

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

from dobcert.cli.certify import _margin_line
from dobcert.cli.common import print_json

HELP = "re-check a saved certificate outside the solver (exit 0 verified, 1 not, 2 bad input)"


def add_arguments(parser) -> None:
    parser.add_argument("file", metavar="FILE", help="certificate written by `dobcert certify --out` or `dobcert recovery --out`")
    parser.add_argument("--config", metavar="CONFIG", default=None,
                        help="TOML loop description (default: the certificate's recorded source)")
    parser.add_argument("--exact", action="store_true", help="also re-check in exact rational arithmetic")
    parser.add_argument("--json", action="store_true", help="print the verification report as JSON")


def run(args) -> int:
    from dobcert.lmi.recovery_certificate import RecoveryCertificate
    from dobcert.lmi.verification import read_certificate, verify
    from dobcert.model.config import load

    cert = read_certificate(args.file)
    loop = load(args.config) if args.config else None
    report = verify(cert, loop, exact=args.exact)
    if args.json:
        print_json(report.to_dict())
    else:
        print(f"verified        {'yes' if report.ok else 'no'}")
        print(f"cell            tau_q in [{cert.tau_q[0]:g}, {cert.tau_q[1]:g}], tau_v_max {cert.tau_v_max:g}, "
              f"method {cert.method}, source {cert.source}")
        if isinstance(cert, RecoveryCertificate):
            print("gains           " + ", ".join(f"{k} {g:.6g}" for k, g in cert.gains.items()) + f" ({cert.norm})")
        for c in report.conditions:
            print(_margin_line(c))
        if report.exact is not None:
            print(f"exact           {'passed' if report.exact else 'FAILED'}")
        for r in report.reasons:
            print(f"reason          {r}")
    return 0 if report.ok else 1
