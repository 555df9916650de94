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
from typing import Any, Mapping, TypeVar

import numpy as np

from dobcert.core.exceptions import ConfigError, ModelError
from dobcert.model.affine import AffinePlantBox
from dobcert.model.dump import dumps, loop_to_dict
from dobcert.model.loop import Controller, DOBLoop, NominalModel, PlantBox, PlantPoint, QFilter, Unmodeled
from dobcert.model.transfer import UncertainTF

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


_TF_PLANT = {"num", "den"}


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
    p = _check_tf_plant(data["plant"]) if _is_tf_plant(data["plant"]) else _check_keys("plant", data["plant"])
    n = _check_keys("nominal", data["nominal"])
    c = _check_keys("controller", data["controller"])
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
