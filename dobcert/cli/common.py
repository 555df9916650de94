"""Helpers shared by the subcommands: the CONFIG argument and JSON output.

Examples
--------
>>> import argparse
>>> p = argparse.ArgumentParser(); add_config_argument(p)
>>> load_loop(p.parse_args([])).source
'builtin:paper'
"""

from __future__ import annotations

import json
import sys

from dobcert.core.serial import jsonable
from dobcert.model import examples
from dobcert.model.config import load

__all__ = ["add_config_argument", "add_cell_arguments", "load_loop", "print_json"]


def add_config_argument(parser) -> None:
    """Add the optional positional CONFIG (default: the built-in paper example)."""
    parser.add_argument("config", nargs="?", metavar="CONFIG",
                        help="TOML loop description (default: the built-in paper example)")


def add_cell_arguments(parser) -> None:
    """Add ``--tau-q A B`` (required), ``--method`` and ``--tau-v-max``: one cell of one loop."""
    parser.add_argument("--tau-q", nargs=2, type=float, required=True, metavar=("A", "B"),
                        help="the cell [A, B] of Q-filter time constants")
    parser.add_argument("--method", choices=("pdlf", "common"), default="pdlf",
                        help="Lyapunov structure: P affine in the box parameters (default) or one P")
    parser.add_argument("--tau-v-max", type=float, default=None, metavar="T",
                        help="bound on tau_v (default: the loop's unmodeled.tau_max)")


def load_loop(args):
    """The loop named by ``args.config``, or the paper example."""
    path = getattr(args, "config", None)
    return examples.paper() if path is None else load(path)


def print_json(obj, stream=None) -> None:
    """Print one JSON object."""
    json.dump(jsonable(obj), stream or sys.stdout, indent=2)
    (stream or sys.stdout).write("\n")
