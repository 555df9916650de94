"""Helpers shared by the subcommands: the CONFIG argument, checked number types, JSON output.

Numbers given on the command line are checked by argparse itself (:func:`positive_float`,
:func:`positive_int`), so a bad value is one line that names the flag
(``argument --tau-v-max: must be a finite positive number, got -1``) and exit status 2.

Examples
--------
>>> import argparse
>>> p = argparse.ArgumentParser(); add_config_argument(p)
>>> load_loop(p.parse_args([])).source
'builtin:paper'
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from dobcert.core.text import safe

__all__ = ["add_config_argument", "add_cell_arguments", "load_loop", "print_json", "positive_float",
           "positive_int"]


def positive_float(text: str) -> float:
    """argparse ``type``: a finite positive number (``1e-300`` passes; ``-1``, ``nan``, ``inf`` do not).

    Examples
    --------
    >>> positive_float("0.02")
    0.02
    >>> positive_float("nan")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be a finite positive number, got 'nan'
    """
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {safe(text, 40)!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"must be a finite positive number, got {safe(text, 40)!r}")
    return x


def positive_int(text: str) -> int:
    """argparse ``type``: a positive integer."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {safe(text, 40)!r}") from None
    if n <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {safe(text, 40)!r}")
    return n


def add_config_argument(parser) -> None:
    """Add the optional positional CONFIG (default: the built-in paper example)."""
    parser.add_argument("config", nargs="?", metavar="CONFIG",
                        help="TOML loop description (default: the built-in paper example)")


def add_cell_arguments(parser) -> None:
    """Add ``--tau-q A B`` (required), ``--method`` and ``--tau-v-max``: one cell of one loop."""
    parser.add_argument("--tau-q", nargs=2, type=positive_float, required=True, metavar=("A", "B"),
                        help="the cell [A, B] of Q-filter time constants, 0 < A <= B")
    parser.add_argument("--method", choices=("pdlf", "common"), default="pdlf",
                        help="Lyapunov structure: P affine in the box parameters (default) or one P")
    parser.add_argument("--tau-v-max", type=positive_float, default=None, metavar="T",
                        help="bound on tau_v (default: the loop's unmodeled.tau_max)")


def load_loop(args):
    """The loop named by ``args.config``, or the paper example."""
    from dobcert.model import examples  # here: `dobcert CMD --help` never loads numpy (tests/test_startup.py)
    from dobcert.model.config import load

    path = getattr(args, "config", None)
    return examples.paper() if path is None else load(path)


def print_json(obj, stream=None) -> None:
    """Print one JSON object."""
    from dobcert.core.serial import jsonable

    json.dump(jsonable(obj), stream or sys.stdout, indent=2)
    (stream or sys.stdout).write("\n")


def write_plot(draw, path: str) -> None:
    """Call ``draw(path)`` (which saves a figure there); a file that cannot be written is bad input (exit 2)."""
    from dobcert.core.exceptions import ModelError

    try:
        draw(path)
    except OSError as exc:
        raise ModelError("--plot", f"cannot write {path}: {exc.strerror or exc}") from exc
