""""Did you mean ...?" for mistyped flags, as ``dobcert`` already does for mistyped commands.

:class:`SuggestingParser` is an :class:`argparse.ArgumentParser` whose usage errors name
the closest valid flag of the command that was typed (:func:`difflib.get_close_matches`):
``dobcert bisect --tau-mn 0.1`` says ``unrecognized arguments: --tau-mn 0.1; did you mean
--tau-min?``. The exit status stays 2 (argparse's ``exit``), the message one line.

Examples
--------
>>> p = SuggestingParser(prog="demo")
>>> sub = p.add_subparsers(dest="command")
>>> _ = sub.add_parser("bisect").add_argument("--tau-min")
>>> _ = p.parse_known_args(["bisect", "--tau-mn", "0.1"])
>>> suggestion(p, "unrecognized arguments: --tau-mn 0.1")
'--tau-min'
"""

from __future__ import annotations

import argparse
import difflib
from typing import Sequence

__all__ = ["SuggestingParser", "suggestion", "with_suggestion"]

#: How close a typed flag must be to a valid one to be suggested (difflib's ratio).
CUTOFF = 0.6


def _subparsers(parser: argparse.ArgumentParser) -> dict:
    for action in parser._actions:  # argparse keeps subcommands as one action with .choices
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _options(parser: argparse.ArgumentParser) -> list[str]:
    return [s for action in parser._actions for s in action.option_strings if s.startswith("--")]


def _typed_flags(message: str) -> list[str]:
    """The unknown ``--flags`` of argparse's "unrecognized arguments: ..." message."""
    head, sep, rest = message.partition("unrecognized arguments:")
    if not sep:
        return []
    return [word.split("=", 1)[0] for word in rest.split() if word.startswith("--")]


def suggestion(parser: argparse.ArgumentParser, message: str) -> str | None:
    """The valid flag closest to the first unknown one in ``message``, if any is close enough.

    The candidates are the flags of the subcommand named in the arguments last parsed by
    ``parser`` (a :class:`SuggestingParser` remembers them), plus ``parser``'s own.
    """
    flags = _typed_flags(message)
    if not flags:
        return None
    candidates = _options(parser)
    subs = _subparsers(parser)
    for word in getattr(parser, "last_args", ()):
        if word in subs:
            candidates += _options(subs[word])
            break
    for flag in flags:
        close = difflib.get_close_matches(flag, sorted(set(candidates)), n=1, cutoff=CUTOFF)
        if close:
            return close[0]
    return None


def with_suggestion(parser: argparse.ArgumentParser, message: str) -> str:
    """``message`` with "; did you mean --flag?" appended when a valid flag is close."""
    close = suggestion(parser, message)
    return message if close is None else f"{message}; did you mean {close}?"


class SuggestingParser(argparse.ArgumentParser):
    """An ArgumentParser that remembers the arguments it parses and suggests the closest flag."""

    last_args: Sequence[str] = ()

    def parse_known_args(self, args=None, namespace=None):
        if args is not None:
            self.last_args = tuple(str(a) for a in args)
        return super().parse_known_args(args, namespace)
