"""JSON-ready values: numpy scalars and arrays to Python, non-finite floats to strings.

Every result's ``to_dict()`` passes through :func:`jsonable`, so the CLI's ``--json`` only
calls ``to_dict()`` and prints it.

Examples
--------
>>> import numpy as np
>>> jsonable({"x": np.float64(1.5), "v": np.arange(2), "big": float("inf")})
{'x': 1.5, 'v': [0, 1], 'big': 'inf'}
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["jsonable"]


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
