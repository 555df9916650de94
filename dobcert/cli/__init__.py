"""The ``dobcert`` command line.

Each subcommand lives in its own module of this package and exposes ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``.

``dobcert CONFIG`` with no subcommand runs the main job, ``dobcert bisect CONFIG``, when
CONFIG names a file (it exists, ends in ``.toml`` or contains a path separator). Any
other unknown first word is an unknown command: one line naming it and the closest
valid one, exit status 2.

Exit status: 0 success (for ``verify``: verified); 1 a negative mathematical answer
(``verify``: not verified); 2 bad input or usage (one line on stderr, never a
traceback); 3 incomplete (``map``, ``sweep``: some jobs unresolved); 130 interrupted.

Examples
--------
>>> main(["--version"])  # doctest: +ELLIPSIS
dobcert ...
0
>>> import contextlib, sys
>>> with contextlib.redirect_stderr(sys.stdout):
...     main(["certfy", "--tau-q", "0.1", "0.2"])
dobcert: error: unknown command 'certfy'; did you mean 'certify'? (see dobcert --help)
2
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import os
import sys

from dobcert.cli.suggest import SuggestingParser, with_suggestion
from dobcert.core.exceptions import DobcertError
from dobcert.core.log import version
from dobcert.core.text import safe as _safe

__all__ = ["main", "COMMANDS", "EXIT_CODES"]

#: subcommand -> module (in the order shown by --help)
COMMANDS = {
    "bisect": "dobcert.cli.bisect",
    "map": "dobcert.cli.map",
    "sweep": "dobcert.cli.sweep",
    "certify": "dobcert.cli.certify",
    "margin": "dobcert.cli.margin",
    "verify": "dobcert.cli.verify",
    "recovery": "dobcert.cli.recovery",
    "analytic": "dobcert.cli.analytic",
    "af": "dobcert.cli.af",
    "simulate": "dobcert.cli.simulate",
    "check": "dobcert.cli.check",
}

#: The exit-status contract, printed by ``dobcert --help``.
EXIT_CODES = {
    0: "success (verify: the certificate was re-checked and holds)",
    1: "a negative answer (verify: the certificate does not hold or does not cover the loop)",
    2: "bad input or usage: one line on stderr naming the file and field",
    3: "incomplete or internal error: map/sweep left jobs unresolved (rerun with --checkpoint to resume); "
       "verify hit an internal error (never a verdict)",
    130: "interrupted",
}


class _Parser(SuggestingParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2 (a mistyped flag gets the
    closest valid one, :mod:`dobcert.cli.suggest`)."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {with_suggestion(self, message)} (see --help)\n")


def _build() -> argparse.ArgumentParser:
    epilog = "exit status:\n" + "\n".join(f"  {code:<4} {text}" for code, text in EXIT_CODES.items())
    parser = _Parser(prog="dobcert", description="Certified robust stability of disturbance-observer loops "
                                                 "under unmodeled dynamics (Joo 2024).",
                     epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"dobcert {version()}")
    common = _Parser(add_help=False)  # same class as the subparsers (parents=[...] is typed by it)
    common.add_argument("-v", "--verbose", action="count", default=0,
                        help="log what the library does to stderr (-v: solver fallbacks and stops, -vv: every cell)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, modname in COMMANDS.items():
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP, epilog=epilog, parents=[common],
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _looks_like_config(word: str) -> bool:
    return word.endswith(".toml") or os.sep in word or "/" in word or os.path.exists(word)


def _unknown_command(word: str) -> int:
    close = difflib.get_close_matches(word, list(COMMANDS), n=1, cutoff=0.5)
    hint = f"; did you mean {close[0]!r}?" if close else f"; commands: {', '.join(COMMANDS)}"
    print(f"dobcert: error: unknown command {_safe(word)!r}{hint} (see dobcert --help)", file=sys.stderr)
    return 2


def _configure_logging(verbose: int) -> None:
    """Send the ``dobcert`` logger to stderr at INFO (-v) or DEBUG (-vv); silent otherwise."""
    if verbose:
        import logging

        from dobcert.core.log import get_logger

        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(name)s: %(levelname)s: %(message)s"))
        log = get_logger()
        log.addHandler(handler)
        log.setLevel(logging.DEBUG if verbose > 1 else logging.INFO)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (see :data:`EXIT_CODES`)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and not argv[0].startswith("-") and argv[0] not in COMMANDS:
        if not _looks_like_config(argv[0]):
            return _unknown_command(argv[0])
        argv = ["bisect", *argv]  # `dobcert CONFIG` is the main job
    parser = _build()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors
        return int(exc.code or 0)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    _configure_logging(args.verbose)
    try:
        return int(args._run(args) or 0)
    except DobcertError as exc:
        print(_safe(f"dobcert {args.command}: error: {exc}"), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"dobcert {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `dobcert bisect | head`: the reader left; not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
