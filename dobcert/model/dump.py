"""Writing a DOB loop in the TOML config layout (the inverse of :mod:`dobcert.model.config`).

Kept apart from the reader so that :meth:`DOBLoop.to_toml <dobcert.model.loop.DOBLoop.to_toml>`
can use it without an import cycle (the reader builds loops, the writer only reads them).
A plant built from an :class:`~dobcert.model.transfer.UncertainTF` is written as its
transfer function (``[plant] num = ..., den = ...``); a normal-form box as ``nu, g, F1, F2, G, S``.

Examples
--------
>>> import dobcert
>>> print(dumps(dobcert.examples.paper()).splitlines()[4])
g = [1.0, 4.0]
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.validate import MAX_MAGNITUDE
from dobcert.model.physical import is_physical

__all__ = ["loop_to_dict", "dumps"]


def _bounds_out(arr: np.ndarray) -> list:
    return [float(lo) if lo == hi else [float(lo), float(hi)] for lo, hi in arr]


def _plant_to_dict(pl) -> dict:
    if is_physical(pl):   # [parameters] (written apart) and num/den or g, F1, F2, G as expressions
        return {k: v for k, v in pl.to_config().items() if k != "parameters"}
    if hasattr(pl, "directions"):   # an AffinePlantBox: only its transfer function has a config form
        origin = getattr(pl, "origin", None)
        if origin is None or not hasattr(origin, "to_config"):
            raise ModelError("plant", "an affine plant family has a config form only when it was built from a "
                                      "transfer function (UncertainTF)")
        return origin.to_config()
    return {"nu": pl.nu, "g": _bounds_out(pl.g)[0], "F1": _bounds_out(pl.F1), "F2": _bounds_out(pl.F2),
            "G": _bounds_out(pl.G), "S": pl.S.tolist()}


def loop_to_dict(loop) -> dict:
    """The config layout of ``loop`` (a DOBLoop; inverse of :func:`~dobcert.model.config.loop_from_dict`)."""
    pl, nb, ct, qf, um = loop.plant, loop.nominal, loop.controller, loop.qfilter, loop.unmodeled
    out = {
        "name": loop.name,
        "plant": _plant_to_dict(pl),
        "nominal": {"g": nb.g, "F1": nb.F1.tolist(), "F2": nb.F2.tolist(), "G": nb.G.tolist(), "S": nb.S.tolist()},
        "controller": {"A": ct.A.tolist(), "B": ct.B.tolist(), "C": ct.C.tolist(), "E": ct.E.tolist(),
                       "D": ct.D, "H": ct.H},
        "qfilter": {"a": qf.a.tolist(), "c": qf.c.tolist()},
        "unmodeled": {"A": um.A.tolist(), "B": um.B.tolist(), "C": um.C.tolist(), "tau_max": um.tau_max},
    }
    if is_physical(pl):
        out = {"name": loop.name, "parameters": pl.to_config()["parameters"], **{k: v for k, v in out.items() if k != "name"}}
    if loop.actual is not None:
        out["plant"]["actual"] = dict(loop.actual.values) if is_physical(pl) else loop.actual.to_dict()
    return out


def _toml_value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def _check_magnitudes(key: str, v: Any) -> None:
    """Refuse a number the config reader would refuse (|x| > MAX_MAGNITUDE), naming the key."""
    if isinstance(v, dict):
        for k, x in v.items():
            _check_magnitudes(f"{key}.{k}" if key else k, x)
    elif isinstance(v, (list, tuple)):
        for x in v:
            _check_magnitudes(key, x)
    elif isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and abs(float(v)) > MAX_MAGNITUDE:
        raise ModelError(key, f"magnitude {abs(float(v)):.3g} exceeds {MAX_MAGNITUDE:g}, the limit of a config file; "
                              "this loop has no TOML form (rescale its units)")


def dumps(loop) -> str:
    """TOML text for ``loop`` in the config layout (round-trips through :func:`~dobcert.model.config.loads`).

    Raises
    ------
    ModelError
        Naming the key, if a number exceeds the config's magnitude limit (the text would not
        load back), or if the plant family has no config form.
    """
    d = loop_to_dict(loop)
    _check_magnitudes("", d)
    lines = [f"name = {_toml_value(d['name'])}"]
    for section in ("parameters", "plant", "nominal", "controller", "qfilter", "unmodeled"):
        if section not in d:
            continue
        lines.append(f"\n[{section}]")
        actual = None
        for k, v in d[section].items():
            if k == "actual":
                actual = v
                continue
            lines.append(f"{k} = {_toml_value(v)}")
        if actual is not None:
            lines.append("\n[plant.actual]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in actual.items()]
    return "\n".join(lines) + "\n"
