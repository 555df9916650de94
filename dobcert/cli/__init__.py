"""The ``dobcert`` command line.

Each subcommand lives in its own module of this package and exposes ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. :data:`REGISTRY` names the module and
repeats its one-line help, so that ``dobcert --help`` and ``--version`` import no command
module and ``dobcert CMD ...`` imports CMD's module only (benchmarks/startup.py measures
it; tests/cli/test_startup.py checks it). A command module imports what only ``run``
needs (sympy, scipy, cvxpy, rich, matplotlib, dask) inside ``run``.

``dobcert CONFIG`` with no subcommand runs the main job, ``dobcert bisect CONFIG``, when
CONFIG names a file (it exists, ends in ``.toml`` or contains a path separator). Any
other unknown first word is an unknown command: one line naming it and the closest
valid one, exit status 2.

Exit status: 0 success (for ``verify``: verified); 1 a negative mathematical answer
(``verify``: not verified); 2 bad input or usage (one line on stderr, never a
traceback); 3 incomplete (``map``, ``sweep``: some jobs unresolved) or an internal error
of any command (one line on stderr; ``-v`` adds the traceback), never a verdict; 130
interrupted.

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
from dataclasses import dataclass
from types import ModuleType

from dobcert.cli.suggest import SuggestingParser, with_suggestion
from dobcert.core.exceptions import DobcertError
from dobcert.core.text import safe as _safe

__all__ = ["main", "COMMANDS", "REGISTRY", "Command", "EXIT_CODES", "INTERNAL_ERROR"]

#: Exit status of an internal error (a bug): distinct from 1, a negative answer.
INTERNAL_ERROR = 3


@dataclass(frozen=True)
class Command:
    """A subcommand: its module (imported only when the command runs) and its one-line help.

    ``help`` repeats the module's ``HELP`` so that ``dobcert --help`` lists every command
    without importing any of them (tests/cli/test_startup.py checks that the two agree).
    """

    module: str
    help: str

    def __post_init__(self) -> None:
        if not self.module.startswith("dobcert.cli.") or not self.help or "\n" in self.help:
            raise ValueError(f"a command is a dobcert.cli module and a one-line help, got {self!r}")

    def load(self) -> ModuleType:
        """The command's module (``HELP``, ``add_arguments(parser)``, ``run(args) -> int``)."""
        return importlib.import_module(self.module)


#: subcommand -> Command, in the order shown by --help
REGISTRY = {
    "bisect": Command("dobcert.cli.bisect",
                      "certified tau_q intervals (LMI cells) beside Theorem 2's interval and the sampled set"),
    "map": Command("dobcert.cli.map",
                   "certified tau_q sets over a grid of tau_v_max (the stability map), on local processes or Dask"),
    "sweep": Command("dobcert.cli.sweep",
                     "the main job over many configs (one row per config), on local processes or Dask"),
    "certify": Command("dobcert.cli.certify", "certify one tau_q cell with an LMI, verified outside the solver"),
    "margin": Command("dobcert.cli.margin",
                      "robust stability margin: how far the plant box may grow with the cell still certified"),
    "verify": Command("dobcert.cli.verify",
                      "re-check a saved certificate outside the solver (exit 0 verified, 1 not, 2 bad input)"),
    "recovery": Command("dobcert.cli.recovery",
                        "certify H-infinity bounds on the recovery error y - y_n per unit rate of d and y_r"),
    "analytic": Command("dobcert.cli.analytic",
                        "Theorem 2: the paper's analytic tau_q interval (gammas, delta, tau_lo, tau_hi) or why it is empty"),
    "af": Command("dobcert.cli.af",
                  "Lemma 1: the exact set of g for which A_f is Hurwitz, and whether the g-box lies inside it"),
    "loopshape": Command("dobcert.cli.loopshape",
                         "classical margins, Bode plots and sensitivities S, T at the plant input, with and without the DOB"),
    "simulate": Command("dobcert.cli.simulate",
                        "simulate the DOB loop against the nominal loop and the loop without DOB (Figs. 2-6)"),
    "check": Command("dobcert.cli.check",
                     "validate a loop description and summarise its dimensions, box and nominal poles"),
}

#: subcommand -> module (in the order shown by --help)
COMMANDS = {name: command.module for name, command in REGISTRY.items()}

#: The exit-status contract, printed by ``dobcert --help``.
EXIT_CODES = {
    0: "success (verify: the certificate was re-checked and holds)",
    1: "a negative answer (verify: the certificate does not hold or does not cover the loop)",
    2: "bad input or usage: one line on stderr naming the file and field",
    3: "incomplete or internal error: map/sweep left jobs unresolved (rerun with --checkpoint to resume); "
       "any command hit an internal error (a bug; never a verdict)",
    130: "interrupted",
}


class _Parser(SuggestingParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2 (a mistyped flag gets the
    closest valid one, :mod:`dobcert.cli.suggest`)."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {with_suggestion(self, message)} (see --help)\n")


class _Version(argparse.Action):
    """``--version``: reads the package metadata only when asked (importlib.metadata is not free)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show program's version number and exit"):  # noqa: A002 - argparse API
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from dobcert.core.log import version

        print(f"dobcert {version()}")
        parser.exit()


def _build(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``command``'s module is imported (every command is listed with its help)."""
    epilog = "exit status:\n" + "\n".join(f"  {code:<4} {text}" for code, text in EXIT_CODES.items())
    parser = _Parser(prog="dobcert", description="Certified robust stability of disturbance-observer loops "
                                                 "under unmodeled dynamics (Joo 2024).",
                     epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action=_Version)
    common = _Parser(add_help=False)  # same class as the subparsers (parents=[...] is typed by it)
    common.add_argument("-v", "--verbose", action="count", default=0,
                        help="log what the library does to stderr (-v: solver fallbacks and stops, -vv: every cell)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, cmd in REGISTRY.items():
        p = sub.add_parser(name, help=cmd.help, description=cmd.help, epilog=epilog, parents=[common],
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        if name == command:
            mod = cmd.load()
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
    parser = _build(argv[0] if argv and argv[0] in COMMANDS else None)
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
    except DobcertError as exc:  # bad input: 2; an error that carries its own status (a scheduler out of reach: 3)
        print(_safe(f"dobcert {args.command}: error: {exc}"), file=sys.stderr)
        return int(getattr(exc, "exit_status", 2))
    except KeyboardInterrupt:
        print(f"dobcert {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `dobcert bisect | head`: the reader left; not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:  # a bug of ours: exit 3, never 1 (a negative answer) nor a bare traceback
        if args.verbose:
            import traceback

            traceback.print_exc(file=sys.stderr)
        print(_safe(f"dobcert {args.command}: internal error ({type(exc).__name__}: {exc}); this is not a verdict, "
                    "please report it (rerun with -v for the traceback)", 400), file=sys.stderr)
        return INTERNAL_ERROR
