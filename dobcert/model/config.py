"""TOML configuration files for a DOB loop.

The layout (a public contract; see README.md) mirrors the model: ``[plant]`` with
``nu, g, F1, F2, G, S``, optional ``[plant.actual]``, ``[nominal]``, ``[controller]``
(``A, B, C, E, D, H``), ``[qfilter]`` (``a, c``) and ``[unmodeled]`` (``A, B, C, tau_max``).
Every error names the file and the key, e.g. ``loop.toml: plant.g: must be positive``.

Examples
--------
>>> import dobcert
>>> from dobcert.model.config import loop_from_dict, loop_to_dict
>>> loop = dobcert.examples.paper()
>>> loop_from_dict(loop_to_dict(loop)).fingerprint() == loop.fingerprint()
True
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Iterable, Mapping, TypeVar

import numpy as np

from dobcert.core.exceptions import ConfigError, ModelError
from dobcert.model.loop import Controller, DOBLoop, NominalModel, PlantBox, PlantPoint, QFilter, Unmodeled

__all__ = ["load", "loads", "loop_from_dict", "loop_to_dict", "dumps"]

_T = TypeVar("_T")

_SECTIONS = {
    "": {"name", "plant", "nominal", "controller", "qfilter", "unmodeled"},
    "plant": {"nu", "g", "F1", "F2", "G", "S", "actual"},
    "plant.actual": {"g", "F1", "F2", "G"},
    "nominal": {"g", "F1", "F2", "G", "S"},
    "controller": {"A", "B", "C", "D", "E", "H"},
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


def _check_keys(section: str, table: Any) -> Mapping:
    label = section or "top level"
    if not isinstance(table, Mapping):
        raise ModelError(section or "config", f"must be a table, got {type(table).__name__}")
    unknown = set(table) - _SECTIONS[section]
    if unknown:
        key = sorted(unknown)[0]
        full = f"{section}.{key}" if section else key
        raise ModelError(full, f"unknown key in {label}; allowed keys are {sorted(_SECTIONS[section])}")
    missing = _REQUIRED.get(section, set()) - set(table)
    if missing:
        key = sorted(missing)[0]
        full = f"{section}.{key}" if section else key
        raise ModelError(full, f"required key is missing from {label}")
    return table


def _fixed(section: str, key: str, value: _T) -> _T:
    """Reject intervals where only numbers are allowed (nominal model)."""
    for i, v in enumerate(np.atleast_1d(np.asarray(value, dtype=object))):
        if isinstance(v, (list, tuple)):
            raise ModelError(f"{section}.{key}[{i}]", "must be a number (the nominal model has no intervals)")
    return value


def loop_from_dict(data: Mapping, source: str = "python") -> DOBLoop:
    """Build a :class:`~dobcert.model.loop.DOBLoop` from the config layout, as parsed TOML.

    Raises
    ------
    ModelError
        Naming the dotted key, e.g. ``plant.g``.
    """
    _check_keys("", data)
    p = _check_keys("plant", data["plant"])
    n = _check_keys("nominal", data["nominal"])
    c = _check_keys("controller", data["controller"])
    q = _check_keys("qfilter", data["qfilter"])
    u = _check_keys("unmodeled", data["unmodeled"])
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
    nominal = NominalModel(g=_fixed("nominal", "g", n["g"]), F1=_fixed("nominal", "F1", n.get("F1", [])),
                           F2=_fixed("nominal", "F2", n["F2"]), G=_fixed("nominal", "G", n.get("G", [])),
                           S=n.get("S", []))
    controller = Controller(D=c["D"], H=c["H"], A=c.get("A", []), B=c.get("B", []),
                            C=c.get("C", []), E=c.get("E", []))
    qfilter = QFilter(a=q["a"], c=q["c"])
    unmodeled = Unmodeled(A=u["A"], B=u["B"], C=u["C"], tau_max=u["tau_max"])
    name = data.get("name", "unnamed loop")
    if not isinstance(name, str):
        raise ModelError("name", f"must be a string, got {name!r}")
    return DOBLoop(plant=plant, nominal=nominal, controller=controller, qfilter=qfilter,
                   unmodeled=unmodeled, actual=actual, name=name, source=source)


def loads(text: str, path: str = "<string>") -> DOBLoop:
    """Parse TOML text into a loop; errors name ``path`` and the key.

    Raises
    ------
    ConfigError
        On a TOML syntax error or any invalid key.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(path, "toml", f"not valid TOML: {exc}") from exc
    try:
        return loop_from_dict(data, source=str(path))
    except ConfigError:
        raise
    except ModelError as exc:
        raise ConfigError(path, exc.field, exc.reason) from exc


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
        If the file cannot be read or any key is invalid (the message names file and key).

    Examples
    --------
    >>> import dobcert
    >>> from dobcert.model.examples import paper_config_path
    >>> dobcert.load(paper_config_path()).name
    'paper example'
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(str(path), "file", f"cannot read: {exc.strerror or exc}") from exc
    return loads(text, str(path))


def _bounds_out(arr: np.ndarray) -> list:
    return [float(lo) if lo == hi else [float(lo), float(hi)] for lo, hi in arr]


def loop_to_dict(loop: DOBLoop) -> dict:
    """The config layout of ``loop`` (inverse of :func:`loop_from_dict`)."""
    pl, nb, ct, qf, um = loop.plant, loop.nominal, loop.controller, loop.qfilter, loop.unmodeled
    g = _bounds_out(pl.g)[0]
    out: dict[str, Any] = {
        "name": loop.name,
        "plant": {"nu": pl.nu, "g": g, "F1": _bounds_out(pl.F1), "F2": _bounds_out(pl.F2),
                  "G": _bounds_out(pl.G), "S": pl.S.tolist()},
        "nominal": {"g": nb.g, "F1": nb.F1.tolist(), "F2": nb.F2.tolist(), "G": nb.G.tolist(), "S": nb.S.tolist()},
        "controller": {"A": ct.A.tolist(), "B": ct.B.tolist(), "C": ct.C.tolist(), "E": ct.E.tolist(),
                       "D": ct.D, "H": ct.H},
        "qfilter": {"a": qf.a.tolist(), "c": qf.c.tolist()},
        "unmodeled": {"A": um.A.tolist(), "B": um.B.tolist(), "C": um.C.tolist(), "tau_max": um.tau_max},
    }
    if loop.actual is not None:
        out["plant"]["actual"] = loop.actual.to_dict()
    return out


def _toml_value(v: str | float | np.integer | np.floating | Iterable[Any]) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def dumps(loop: DOBLoop) -> str:
    """TOML text for ``loop`` in the config layout (round-trips through :func:`loads`)."""
    d = loop_to_dict(loop)
    lines = [f"name = {_toml_value(d['name'])}"]
    for section in ("plant", "nominal", "controller", "qfilter", "unmodeled"):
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
