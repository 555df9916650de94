"""The ``[parameters]`` table of a config: a plant in physical parameters (issue 25).

Layout (README, "Physical parameters")::

    [parameters]
    J = [0.8, 1.2]                                  # an interval
    b = {interval = [0.05, 0.2], min = 0.0}        # with a declared bound (and optionally nominal = ...)

    [plant]
    num = [1.0]
    den = ["J", "b", 0.0]                           # numbers or expressions in the parameters

    [nominal]                                       # as today (g, F2, ...) or a point of the parameters:
    J = 1.0
    b = 0.1

or the same plant in the normal form (1)–(2), each entry of g, F1, F2, G a number or an
expression, S numbers (the zeros do not move)::

    [plant]
    nu = 2
    g = "1/J"
    F2 = [0.0, "-b/J"]

A nominal point also sets the parameters' nominal values (the centre ``dobcert margin``
scales the box about), unless a parameter declares its own. ``[plant.actual]`` may be a
point of the parameters too. Expressions are read by
:func:`~dobcert.model.expressions.parse_expression` (never ``eval``); every error names the key.

Examples
--------
>>> plant, nominal, actual = physical_parts({"J": [0.8, 1.2], "b": [0.05, 0.2]},
...                                         {"num": [1.0], "den": ["J", "b", 0.0]}, {"J": 1.0, "b": 0.1},
...                                         lambda key, v: float(v))
>>> [p.name for p in plant.parameters], nominal.g, nominal.F2.tolist(), actual
(['J', 'b'], 1.0, [0.0, -0.1], None)
>>> plant.center().to_dict()["J"]   # the nominal point is the centre the margin scales about
1.0
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

from dobcert.core.exceptions import ModelError
from dobcert.model.expressions import Real, parse_expression
from dobcert.model.loop import NominalModel
from dobcert.model.physical import PhysicalPlant

__all__ = ["physical_parts", "parameters_from_table"]

_PARAM_KEYS = {"interval", "nominal", "min", "max"}
_NOMINAL_FIELDS = {"g", "F1", "F2", "G", "S"}
_TF_KEYS = {"num", "den"}
_NF_KEYS = {"nu", "g", "F1", "F2", "G", "S"}


def parameters_from_table(table: Any, number: Callable[[str, Any], float]) -> dict[str, Real]:
    """The declared parameters of a ``[parameters]`` table (name → :class:`Real`).

    ``number(key, value)`` reads one number (the config's strict reader)."""
    if not isinstance(table, Mapping) or not table:
        raise ModelError("parameters", "must be a table of named intervals, e.g. J = [0.8, 1.2]")
    out = {}
    for name, v in table.items():
        key = f"parameters.{name}"
        if not str(name).isidentifier():
            raise ModelError(key, "a parameter name must be an identifier (letters, digits, _), e.g. J or b_motor")
        extra: dict = {}
        if isinstance(v, Mapping):
            unknown = set(v) - _PARAM_KEYS
            if unknown:
                raise ModelError(f"{key}.{sorted(unknown)[0]}", f"unknown key; allowed keys are {sorted(_PARAM_KEYS)}")
            if "interval" not in v:
                raise ModelError(f"{key}.interval", "required key is missing (the interval [lo, hi])")
            extra = {k: number(f"{key}.{k}", v[k]) for k in ("nominal", "min", "max") if k in v}
            v = v["interval"]
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise ModelError(key, "must be an interval [lo, hi] of two numbers, or a table "
                                  "{interval = [lo, hi], nominal = x, min = m, max = M}")
        out[name] = Real(name, number(f"{key}[0]", v[0]), number(f"{key}[1]", v[1]), **extra)
    return out


def _entries(key: str, v: Any, params: Mapping[str, Real], number: Callable[[str, Any], float],
             scalar: bool = False) -> list:
    """Numbers and expressions; ``scalar``: ``v`` is the one-element list of a scalar entry (keyed without [0])."""
    if not isinstance(v, (list, tuple)):
        raise ModelError(key, "must be a list of entries (numbers or expressions in the parameters)")
    out: list = []
    for i, x in enumerate(v):
        at = key if scalar else f"{key}[{i}]"
        if isinstance(x, str):
            out.append(parse_expression(x, params, at))
        elif isinstance(x, (list, tuple)):
            raise ModelError(at, "an interval cannot be mixed with [parameters]; declare a parameter for it and "
                                 "write its name here")
        else:
            out.append(number(at, x))
    return out


def _point(section: str, table: Any, params: Mapping[str, Real], number) -> dict[str, float]:
    unknown = set(table) - set(params)
    if unknown:
        raise ModelError(f"{section}.{sorted(unknown)[0]}", f"unknown parameter; a point of the parameters names "
                                                            f"{', '.join(params)} (or give g, F2, ... as usual)")
    return {k: number(f"{section}.{k}", v) for k, v in table.items()}


def _form(plant: Mapping, params: Mapping[str, Real], number: Callable[[str, Any], float]):
    """The plant's constructor: num/den (a transfer function) or nu, g, F1, F2, G, S (the normal form)."""
    tf, nf = set(plant) & _TF_KEYS, set(plant) & _NF_KEYS
    unknown = set(plant) - _TF_KEYS - _NF_KEYS - {"actual"}
    if unknown:
        raise ModelError(f"plant.{sorted(unknown)[0]}", "unknown key; with [parameters], the plant is num, den (a "
                                                        "transfer function) or nu, g, F1, F2, G, S (the normal form)")
    if tf and nf:
        raise ModelError(f"plant.{sorted(nf)[0]}", "the normal-form keys nu, g, F1, F2, G, S cannot be mixed with num, "
                                                   "den (a transfer function); give the plant one way")
    if tf or not nf:
        for k in ("num", "den"):
            if k not in plant:
                raise ModelError(f"plant.{k}", "required key is missing from plant (a transfer-function plant needs "
                                               "both num and den)")
        num = _entries("plant.num", plant["num"], params, number)
        den = _entries("plant.den", plant["den"], params, number)
        return lambda: PhysicalPlant.from_coefficients(num, den)
    for k in ("nu", "g", "F2"):
        if k not in plant:
            raise ModelError(f"plant.{k}", "required key is missing from plant (a normal-form plant needs nu, g and F2)")
    nu = plant["nu"]
    if isinstance(nu, bool) or not isinstance(nu, int):
        raise ModelError("plant.nu", f"must be an integer, got {type(nu).__name__}")
    g = _entries("plant.g", [plant["g"]], params, number, scalar=True)[0]
    vec = {k: _entries(f"plant.{k}", plant.get(k, []), params, number) for k in ("F1", "F2", "G")}
    S = _matrix("plant.S", plant.get("S", []), number)
    return lambda: PhysicalPlant.from_normal_form(nu, g, S=S, **vec)


def _matrix(key: str, v: Any, number: Callable[[str, Any], float]) -> list:
    if not isinstance(v, (list, tuple)) or not all(isinstance(r, (list, tuple)) for r in v):
        raise ModelError(key, "must be a matrix: a list of equally long rows of numbers")
    out = []
    for i, r in enumerate(v):
        for j, x in enumerate(r):
            if isinstance(x, str):
                raise ModelError(f"{key}[{i}][{j}]", "the zero dynamics S must be numbers: zeros that depend on the "
                                                     "parameters are not supported (g, F1, F2, G may depend on them); "
                                                     "write S with numbers")
        out.append([number(f"{key}[{i}][{j}]", x) for j, x in enumerate(r)])
    return out


def physical_parts(ptable: Any, plant: Any, nominal: Any, number: Callable[[str, Any], float]):
    """(PhysicalPlant, NominalModel or None, actual plant or None) of a config with ``[parameters]``.

    The nominal model is None when ``[nominal]`` is given in the normal form (g, F2, ...);
    the caller reads it as usual.

    Raises
    ------
    ModelError
        Naming the key: a plant that is neither num/den nor the normal form, an interval
        entry, an expression in S, an expression that does not parse or
        names an undeclared parameter, a declared parameter the plant does not use, a
        nominal point outside the box, ...
    """
    params = parameters_from_table(ptable, number)
    if not isinstance(plant, Mapping):
        raise ModelError("plant", "must be a table")
    if not isinstance(nominal, Mapping):
        raise ModelError("nominal", "must be a table")
    form = _form(plant, params, number)
    point = None
    if set(nominal) & set(params) or not set(nominal) & _NOMINAL_FIELDS:
        point = _point("nominal", nominal, params, number)
        missing = sorted(set(params) - set(point))
        if missing:
            raise ModelError(f"nominal.{missing[0]}", "a nominal point of the parameters gives every parameter")
        for name, x in point.items():
            p = params[name]
            if not p.lo <= x <= p.hi:
                raise ModelError(f"nominal.{name}", f"{x:g} lies outside the parameter's interval [{p.lo:g}, {p.hi:g}]")
            if (p.lo + p.hi) / 2 == p.nominal:  # no nominal of its own declared: take the point's
                params[name] = p.with_interval(p.lo, p.hi, x)
    phys = form()
    unused = sorted(set(params) - {p.name for p in phys.parameters})
    if unused:
        raise ModelError(f"parameters.{unused[0]}", "is declared but the plant does not use it; remove it or use it")
    phys = phys._with(list(params.values()))  # in the table's order
    nom = None
    if point is not None:
        pt = phys.point(point)
        nom = NominalModel(g=pt.g, F1=pt.F1, F2=pt.F2, G=pt.G, S=phys.S)
    actual = None
    if "actual" in plant:
        a = plant["actual"]
        if not isinstance(a, Mapping):
            raise ModelError("plant.actual", "must be a table")
        actual = phys.point(_point("plant.actual", a, params, number))
        if phys.contains(actual) is not None:
            raise ModelError("plant.actual", "the actual plant's parameters lie outside their intervals")
    return phys, nom, actual
