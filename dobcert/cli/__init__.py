"""The ``dobcert`` command line.

Each subcommand lives in its own module of this package and exposes ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. Errors that dobcert raises on
purpose (bad config, bad argument) print one line and exit with status 2.

``dobcert CONFIG`` with no subcommand runs the main job, ``dobcert bisect CONFIG``.

Examples
--------
>>> main(["--version"])  # doctest: +ELLIPSIS
dobcert ...
0
"""

from __future__ import annotations

import argparse
import importlib
import sys

from dobcert.core.exceptions import DobcertError

__all__ = ["main", "COMMANDS"]

#: subcommand -> module (in the order shown by --help)
COMMANDS = {
    "bisect": "dobcert.cli.bisect",
    "certify": "dobcert.cli.certify",
    "verify": "dobcert.cli.verify",
    "analytic": "dobcert.cli.analytic",
    "af": "dobcert.cli.af",
    "simulate": "dobcert.cli.simulate",
    "check": "dobcert.cli.check",
}


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _build() -> argparse.ArgumentParser:
    from dobcert import __version__

    parser = _Parser(prog="dobcert", description="Certified robust stability of disturbance-observer loops "
                                                 "under unmodeled dynamics (Joo 2024).")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, modname in COMMANDS.items():
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name != modname:
                raise
            p = sub.add_parser(name, help="(not implemented yet)")
            p.add_argument("config", nargs="?", metavar="CONFIG")
            p.add_argument("rest", nargs=argparse.REMAINDER)
            p.set_defaults(_run=lambda args, n=name: _not_implemented(n, args))
            continue
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    parser._version = __version__
    return parser


def _not_implemented(name: str, args) -> int:
    from dobcert.cli.common import load_loop

    if args.config is not None and not args.config.startswith("-"):
        load_loop(args)  # a bad config still fails with one line and status 2
    print(f"dobcert {name}: not implemented yet", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _build()
    if argv and not argv[0].startswith("-") and argv[0] not in COMMANDS:
        argv = ["bisect", *argv]  # `dobcert CONFIG` is the main job
    args = parser.parse_args(argv)
    if args.version:
        print(f"dobcert {parser._version}")
        return 0
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    try:
        return int(args._run(args) or 0)
    except DobcertError as exc:
        print(f"dobcert {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"dobcert {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `dobcert bisect | head`: the reader left; not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
