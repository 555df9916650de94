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
import math
import sys

import numpy as np

from dobcert.model import examples
from dobcert.model.config import load

__all__ = ["add_config_argument", "load_loop", "print_json", "jsonable"]


def add_config_argument(parser) -> None:
    """Add the optional positional CONFIG (default: the built-in paper example)."""
    parser.add_argument("config", nargs="?", metavar="CONFIG",
                        help="TOML loop description (default: the built-in paper example)")


def load_loop(args):
    """The loop named by ``args.config``, or the paper example."""
    path = getattr(args, "config", None)
    return examples.paper() if path is None else load(path)


def jsonable(obj):
    """Convert numpy scalars/arrays and non-finite floats to JSON-safe values (inf → "inf")."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        if math.isnan(x):
            return None
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return x
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def print_json(obj, stream=None) -> None:
    """Print one JSON object."""
    json.dump(jsonable(obj), stream or sys.stdout, indent=2)
    (stream or sys.stdout).write("\n")
