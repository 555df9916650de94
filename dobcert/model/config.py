"""TOML configuration files for a DOB loop.

The layout (a public contract; see README.md) mirrors the model: ``[plant]`` with
``nu, g, F1, F2, G, S`` (or a transfer function ``num, den``), optional ``[plant.actual]``,
``[nominal]``, ``[controller]`` (``A, B, C, E, D, H``, or C(s) as ``num, den``, or the PID
``kp, ki, kd, tf``: :mod:`dobcert.model.controller_tf`), ``[qfilter]`` (``a, c``) and ``[unmodeled]`` (``A, B, C, tau_max``).
Every error names the file and the key, e.g. ``loop.toml: plant.g: must be positive``.

**What is accepted** (checked before any model class is built, so nothing is coerced):

* a regular file of at most :data:`MAX_CONFIG_BYTES` bytes, strict UTF-8 (no FIFO, device,
  UTF-16 or binary file; :func:`dobcert.core.text.read_text`);
* numbers are TOML integers or floats, never strings, booleans or dates
  (``g = "14"`` is an error, not the interval [1, 4]); ``plant.nu`` is an integer;
* intervals are ``[lo, hi]`` of two numbers; matrices are lists of equally long rows;
* every number has magnitude at most :data:`MAX_MAGNITUDE` (10⁶), so that no command
  meets an overflow later (``H = 1e308`` is refused here, not by an SVD that fails to
  converge); ``unmodeled.tau_max`` is at least :data:`MIN_TAU_MAX`.

Examples
--------
>>> import dobcert
>>> from dobcert.model.config import loop_from_dict, loop_to_dict
>>> loop = dobcert.examples.paper()
>>> loop_from_dict(loop_to_dict(loop)).fingerprint() == loop.fingerprint()
True
"""

from __future__ import annotations

import datetime
import math
import tomllib
from pathlib import Path
from typing import Any, Mapping, TypeVar

import numpy as np

from dobcert.core.exceptions import ConfigError, ModelError
from dobcert.core.text import QUOTE_LIMIT, read_text, safe
from dobcert.core.validate import MAX_MAGNITUDE, MAX_NAME, MIN_TIME_CONSTANT
from dobcert.model.affine import AffinePlantBox
from dobcert.model.controller_tf import PID_KEYS, TF_KEYS, controller_from_table
from dobcert.model.dump import dumps, loop_to_dict
from dobcert.model.loop import Controller, DOBLoop, NominalModel, PlantBox, PlantPoint, QFilter, Unmodeled
from dobcert.model.physical_config import physical_parts
from dobcert.model.transfer import UncertainTF

__all__ = ["load", "loads", "loop_from_dict", "loop_to_dict", "dumps", "MAX_CONFIG_BYTES", "MAX_MAGNITUDE",
           "MIN_TAU_MAX"]

#: Largest config file read (bytes); a larger one is refused before it is read.
MAX_CONFIG_BYTES = 1 << 20
# MAX_MAGNITUDE, the largest magnitude of any number in a config (loop data beyond it is refused
# at load), lives in dobcert.core.validate with the other limits and is re-exported here.
#: Smallest accepted unmodeled.tau_max (below it every time scale of the loop underflows): the
#: model's :data:`~dobcert.core.validate.MIN_TIME_CONSTANT`, which also bounds it above.
MIN_TAU_MAX = MIN_TIME_CONSTANT

_T = TypeVar("_T")

_SECTIONS = {
    "": {"name", "parameters", "plant", "nominal", "controller", "qfilter", "unmodeled"},
    "plant": {"nu", "g", "F1", "F2", "G", "S", "actual"},
    "plant.actual": {"g", "F1", "F2", "G"},
    "nominal": {"g", "F1", "F2", "G", "S"},
    "controller": {"A", "B", "C", "D", "E", "H", "num", "den", "kp", "ki", "kd", "tf"},
    "qfilter": {"a", "c"},
    "unmodeled": {"A", "B", "C", "tau_max"},
}
_REQUIRED = {
    "": {"plant", "nominal", "controller", "qfilter", "unmodeled"},
    "plant": {"nu", "g", "F2"},
    "nominal": {"g", "F2"},
    "controller": {"D", "H"},
    "qfilter": {"a", "c"},
    "unmodeled": {"A", "B", "C", "tau_max"},
}


#: The kind of every value: number, integer, interval (number or [lo, hi]), a list of
#: numbers or intervals, a vector of numbers, or a matrix (list of equally long rows).
_KINDS = {
    "plant": {"nu": "int", "g": "interval", "F1": "intervals", "F2": "intervals", "G": "intervals",
              "S": "matrix"},
    "plant.actual": {"g": "number", "F1": "vector", "F2": "vector", "G": "vector"},
    "nominal": {"g": "number", "F1": "vector", "F2": "vector", "G": "vector", "S": "matrix"},
    "controller": {"A": "matrix", "B": "vector", "C": "vector", "E": "vector", "D": "number", "H": "number",
                   "num": "vector", "den": "vector", "kp": "number", "ki": "number", "kd": "number", "tf": "number"},
    "qfilter": {"a": "vector", "c": "vector"},
    "unmodeled": {"A": "matrix", "B": "vector", "C": "vector", "tau_max": "number"},
}


def _type_name(v: Any) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, str):
        return f"a string ({safe(repr(v), 40)})"
    if isinstance(v, (datetime.date, datetime.time, datetime.datetime)):
        return "a date or time"
    if isinstance(v, Mapping):
        return "a table"
    if isinstance(v, (list, tuple)):
        return "a list"
    return type(v).__name__


def _number(key: str, v: Any) -> float:
    """A TOML integer or float of magnitude at most MAX_MAGNITUDE; nothing is coerced."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        hint = "; write it without quotes" if isinstance(v, str) else ""
        raise ModelError(key, f"must be a number, got {_type_name(v)}{hint}")
    if isinstance(v, (int, np.integer)) and abs(int(v)) > MAX_MAGNITUDE:
        raise ModelError(key, f"integer {safe(v, 30)} exceeds {MAX_MAGNITUDE:g} in magnitude (the limit for "
                              "loop data); rescale the loop")
    x = float(v)
    if not math.isfinite(x):
        raise ModelError(key, "must be finite (nan and inf are not loop data)")
    if abs(x) > MAX_MAGNITUDE:
        raise ModelError(key, f"magnitude {abs(x):.3g} exceeds {MAX_MAGNITUDE:g} (the limit for loop data); "
                              "rescale the loop")
    return x


def _list(key: str, v: Any) -> list:
    if not isinstance(v, (list, tuple)):
        raise ModelError(key, f"must be a list, got {_type_name(v)}")
    return list(v)


def _interval(key: str, v: Any) -> float | list[float]:
    if isinstance(v, (list, tuple)):
        if len(v) != 2:
            raise ModelError(key, f"an interval is [lo, hi] with two numbers, got a list of {len(v)}")
        return [_number(f"{key}[0]", v[0]), _number(f"{key}[1]", v[1])]
    return _number(key, v)


def _matrix(key: str, v: Any) -> list:
    rows = _list(key, v)
    out = [[_number(f"{key}[{i}][{j}]", x) for j, x in enumerate(_list(f"{key}[{i}]", r))]
           for i, r in enumerate(rows)]
    if any(len(r) != len(out[0]) for r in out):
        raise ModelError(key, f"ragged matrix: rows of lengths {[len(r) for r in out][:10]}; every row needs "
                              "the same length")
    return out


def _strict(section: str, table: Mapping) -> dict:
    """The table with every value checked against :data:`_KINDS` (no coercion)."""
    out = {}
    for k, v in table.items():
        key = f"{section}.{k}"
        kind = _KINDS[section].get(k)
        if kind is None:  # a sub-table (plant.actual), checked on its own
            out[k] = v
        elif kind == "int":
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise ModelError(key, f"must be an integer, got {_type_name(v)}")
            out[k] = int(_number(key, v))
        elif kind == "number":
            out[k] = _number(key, v)
        elif kind == "interval":
            out[k] = _interval(key, v)
        elif kind == "intervals":
            out[k] = [_interval(f"{key}[{i}]", x) for i, x in enumerate(_list(key, v))]
        elif kind == "vector":
            out[k] = [_number(f"{key}[{i}]", x) for i, x in enumerate(_list(key, v))]
        else:
            out[k] = _matrix(key, v)
    return out


def _check_keys(section: str, table: Any, required: bool = True) -> Mapping:
    label = section or "top level"
    if not isinstance(table, Mapping):
        raise ModelError(section or "config", f"must be a table, got {_type_name(table)}")
    unknown = set(table) - _SECTIONS[section]
    if unknown:
        key = safe(sorted(str(k) for k in unknown)[0], QUOTE_LIMIT)
        full = f"{section}.{key}" if section else key
        raise ModelError(full, f"unknown key in {label}; allowed keys are {sorted(_SECTIONS[section])}")
    missing = _REQUIRED.get(section, set()) - set(table) if required else set()
    if missing:
        key = sorted(missing)[0]
        full = f"{section}.{key}" if section else key
        raise ModelError(full, f"required key is missing from {label}")
    return _strict(section, table) if section else table


_TF_PLANT = {"num", "den"}
_SS_CONTROLLER = {"A", "B", "C", "D", "E", "H"}


def _controller(table: Any) -> Controller:
    """``[controller]`` in state space (5), or as C(s) = num/den or a PID (:mod:`dobcert.model.controller_tf`)."""
    short = set(table) & (TF_KEYS | PID_KEYS) if isinstance(table, Mapping) else set()
    if not short:
        c = _check_keys("controller", table)
        return Controller(D=c["D"], H=c["H"], A=c.get("A", []), B=c.get("B", []), C=c.get("C", []), E=c.get("E", []))
    mixed = set(table) & _SS_CONTROLLER
    if mixed:
        raise ModelError(f"controller.{sorted(mixed)[0]}", f"the state-space keys A, B, C, E, D, H cannot be mixed with "
                                                            f"{', '.join(sorted(short))}; give the controller one way")
    return controller_from_table(_check_keys("controller", table, required=False))


def _is_tf_plant(table: Any) -> bool:
    """A ``[plant]`` table given as a transfer function (``num``, ``den``) instead of the normal form."""
    return isinstance(table, Mapping) and bool(_TF_PLANT & set(table))


def _check_tf_plant(table: Mapping) -> Mapping:
    """Keys of a transfer-function ``[plant]``: ``num``, ``den`` and an optional ``actual``."""
    unknown = set(table) - _TF_PLANT - {"actual"}
    if unknown:
        raise ModelError(f"plant.{sorted(unknown)[0]}", "a transfer-function plant (num, den) takes only num, den and "
                                                        "actual; the normal-form keys nu, g, F1, F2, G, S cannot be mixed in")
    missing = _TF_PLANT - set(table)
    if missing:
        raise ModelError(f"plant.{sorted(missing)[0]}", "required key is missing from plant (a transfer-function "
                                                        "plant needs both num and den)")
    return table


def _expressions_need_parameters(table: Any) -> None:
    """A string entry in ``[plant]`` (num, den, g, F1, F2, G) without ``[parameters]``: say what it needs."""
    if not isinstance(table, Mapping):
        return
    for key in ("num", "den", "g", "F1", "F2", "G"):
        v = table.get(key)
        for i, x in enumerate(v if isinstance(v, list) else [v]):
            if isinstance(x, str) and not _is_number_text(x):   # "14" is a quoted number: _number says so
                at = f"plant.{key}" if key == "g" else f"plant.{key}[{i}]"
                raise ModelError(at, f"the expression {safe(repr(x), 40)} needs a [parameters] table declaring its "
                                     "names (e.g. J = [0.8, 1.2])")


def _is_number_text(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _fixed(section: str, key: str, value: _T) -> _T:
    """Reject intervals where only numbers are allowed (nominal model)."""
    for i, v in enumerate(np.atleast_1d(np.asarray(value, dtype=object))):
        if isinstance(v, (list, tuple)):
            raise ModelError(f"{section}.{key}[{i}]", "must be a number (the nominal model has no intervals)")
    return value


def _nominal(n: Mapping) -> NominalModel:
    """``[nominal]`` in the normal form (numbers only)."""
    return NominalModel(g=_fixed("nominal", "g", n["g"]), F1=_fixed("nominal", "F1", n.get("F1", [])),
                        F2=_fixed("nominal", "F2", n["F2"]), G=_fixed("nominal", "G", n.get("G", [])),
                        S=n.get("S", []))


def loop_from_dict(data: Mapping, source: str = "python") -> DOBLoop:
    """Build a :class:`~dobcert.model.loop.DOBLoop` from the config layout, as parsed TOML.

    Raises
    ------
    ModelError
        Naming the dotted key, e.g. ``plant.g``.
    """
    _check_keys("", data)
    if "parameters" in data:  # a plant in physical parameters (dobcert.model.physical_config)
        return _physical_loop(data, data["plant"], _controller(data["controller"]), _check_keys("qfilter", data["qfilter"]),
                              _check_keys("unmodeled", data["unmodeled"]), source)
    _expressions_need_parameters(data["plant"])
    p = _check_tf_plant(data["plant"]) if _is_tf_plant(data["plant"]) else _check_keys("plant", data["plant"])
    n = _check_keys("nominal", data["nominal"])
    controller = _controller(data["controller"])
    q = _check_keys("qfilter", data["qfilter"])
    u = _check_keys("unmodeled", data["unmodeled"])
    plant: PlantBox | AffinePlantBox
    if _is_tf_plant(p):
        plant = UncertainTF(num=p["num"], den=p["den"]).to_box()
    else:
        plant = PlantBox(nu=p["nu"], g=p["g"], F1=p.get("F1", []), F2=p["F2"], G=p.get("G", []), S=p.get("S", []))
    actual = None
    if "actual" in p:
        a = _check_keys("plant.actual", p["actual"])
        centre = plant.center()
        try:
            actual = PlantPoint(g=a.get("g", centre.g), F1=a.get("F1", centre.F1),
                                F2=a.get("F2", centre.F2), G=a.get("G", centre.G))
        except ModelError as exc:
            raise ModelError("plant.actual." + exc.field.split(".", 1)[-1], exc.reason) from exc
    nominal = _nominal(n)
    return _assemble(data, plant, nominal, controller, q, u, actual, source)


def _assemble(data: Mapping, plant: Any, nominal: NominalModel, controller: Controller, q: Mapping, u: Mapping,
              actual: Any, source: str) -> DOBLoop:
    """The loop from its checked parts (the Q-filter, unmodeled dynamics and name read here)."""
    qfilter = QFilter(a=q["a"], c=q["c"])
    if u["tau_max"] < MIN_TAU_MAX:
        raise ModelError("unmodeled.tau_max", f"must be a positive number of at least {MIN_TAU_MAX:g}, got {u['tau_max']:g}")
    unmodeled = Unmodeled(A=u["A"], B=u["B"], C=u["C"], tau_max=u["tau_max"])
    name = data.get("name", "unnamed loop")
    if not isinstance(name, str):
        raise ModelError("name", f"must be a string, got {_type_name(name)}")
    name = safe(name, MAX_NAME)  # printed in titles: one line, no terminal escapes (what DOBLoop accepts)
    return DOBLoop(plant=plant, nominal=nominal, controller=controller, qfilter=qfilter,
                   unmodeled=unmodeled, actual=actual, name=name, source=source)


def _physical_loop(data: Mapping, p: Mapping, controller: Controller, q: Mapping, u: Mapping, source: str) -> DOBLoop:
    """A loop whose ``[plant]`` num/den are expressions in ``[parameters]`` (:mod:`dobcert.model.physical_config`)."""
    plant, nominal, actual = physical_parts(data["parameters"], p, data["nominal"], _number)
    if nominal is None:
        nominal = _nominal(_check_keys("nominal", data["nominal"]))
    return _assemble(data, plant, nominal, controller, q, u, actual, source)


def loads(text: str, path: str = "<string>") -> DOBLoop:
    """Parse TOML text into a loop; errors name ``path`` and the key.

    Raises
    ------
    ConfigError
        On a TOML syntax error or any invalid key.
    """
    path = safe(path, QUOTE_LIMIT)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(path, "toml", f"not valid TOML: {safe(exc, QUOTE_LIMIT)}") from exc
    except RecursionError as exc:  # arrays nested thousands deep
        raise ConfigError(path, "toml", "arrays or tables nested too deeply to be a loop description") from exc
    try:
        return loop_from_dict(data, source=str(path))
    except ConfigError:
        raise
    except ModelError as exc:
        raise ConfigError(path, safe(exc.field, QUOTE_LIMIT), safe(exc.reason, 2 * QUOTE_LIMIT)) from exc


def load(path: str | Path) -> DOBLoop:
    """Read a loop from a TOML config file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    DOBLoop

    Raises
    ------
    ConfigError
        If the file cannot be read, is not a regular UTF-8 file of at most
        :data:`MAX_CONFIG_BYTES` bytes, or any key is invalid (the message names file and key).

    Examples
    --------
    >>> import dobcert
    >>> from dobcert.model.examples import paper_config_path
    >>> dobcert.load(paper_config_path()).name
    'paper example'
    """
    text = read_text(path, limit=MAX_CONFIG_BYTES, what="config")
    return loads(text, str(path))
