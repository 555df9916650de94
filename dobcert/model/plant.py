"""The uncertain plant (1)–(2): a box of parameters and its points (Assumption 1).

* :class:`PlantBox` — normal form with g and every entry of F1, F2, G a number or an
  interval; its vertices are the vertex systems;
* :class:`PlantPoint` — one plant of the box;
* :class:`UncertainParameter` — one uncertain scalar (a θ_j of M(θ), (27)).

Examples
--------
>>> box = PlantBox(nu=2, g=(1.0, 4.0), F2=(0.0, (-3.0, -2.0)))
>>> box.center().g
2.5
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.text import format_number
from dobcert.core.validate import check_hurwitz, check_number, finite_array, parse_bounds, parse_bounds_vector
from dobcert.model.expressions import is_expression

__all__ = ["PlantPoint", "PlantBox", "UncertainParameter", "split_by_parameter"]

#: The normal-form fields of a plant point.
FIELDS = ("g", "F1", "F2", "G")


def split_by_parameter(values: Mapping[str, object], names) -> tuple[dict[str, float], dict[str, Any]]:
    """Split a plant mapping into values of named parameters (θ_j) and normal-form fields.

    A plant point may be given in the names the loop was built with (``num[0]``,
    ``den[1]`` for a transfer function, ``F2[1]`` for a box entry; what ``dobcert check``
    lists) or by g, F1, F2, G. Returns ``(by_name, fields)``; the named values are checked
    finite numbers.

    Raises
    ------
    ModelError
        On a key that is neither, naming both kinds of key the loop accepts.

    Examples
    --------
    >>> split_by_parameter({"num[0]": 1.25, "g": 2.0}, ("num[0]", "den[1]"))
    ({'num[0]': 1.25}, {'g': 2.0})
    """
    names = tuple(names)
    by_name, fields = {}, {}
    for key, value in values.items():
        if key in FIELDS:
            fields[key] = value
        elif key in names:
            x = check_number(f"plant.{key}", value)
            if not math.isfinite(x):
                raise ModelError(f"plant.{key}", f"must be a finite number, got {value!r}")
            by_name[key] = x
        else:
            extra = [n for n in names if n not in FIELDS]
            also = f", or the loop's parameters {', '.join(extra)}" if extra else ""
            raise ModelError("plant", f"unknown key(s) {sorted(set(values) - set(FIELDS) - set(names))}; "
                                      f"a plant point has g, F1, F2, G{also}")
    return by_name, fields


@dataclass(frozen=True, eq=False)
class PlantPoint:
    """One plant of the class (1)–(2): g, F1, F2, G (S is fixed by the box).

    Parameters
    ----------
    g : float
        High-frequency gain, ``g > 0``.
    F1 : array_like, shape (n-ν,)
    F2 : array_like, shape (ν,)
    G : array_like, shape (n-ν,)

    Raises
    ------
    ModelError
        If g ≤ 0, an entry is not finite, or F1 and G differ in length.

    Examples
    --------
    >>> PlantPoint(g=4.0, F1=(), F2=(0.0, -2.0), G=()).F2
    array([ 0., -2.])
    """

    g: float
    F1: np.ndarray
    F2: np.ndarray
    G: np.ndarray

    def __post_init__(self):
        try:
            g = float(self.g)
        except (TypeError, ValueError) as exc:
            raise ModelError("plant.g", f"must be a number, got {self.g!r}") from exc
        if not math.isfinite(g):
            raise ModelError("plant.g", "must be finite")
        if g <= 0:
            raise ModelError("plant.g", f"must be positive (Assumption 1: 0 < g_lo <= g), got {format_number(g)}")
        object.__setattr__(self, "g", g)
        for key in ("F1", "F2", "G"):
            object.__setattr__(self, key, finite_array(f"plant.{key}", getattr(self, key), 1))
        if self.F1.shape != self.G.shape:
            raise ModelError("plant.G", f"must have the same length as F1 (n-nu = {self.F1.size}), got {self.G.size}")
        if self.F2.size < 1:
            raise ModelError("plant.F2", "must have length nu >= 1")

    def to_dict(self) -> dict:
        """Plain-Python form, for JSON."""
        return {"g": self.g, "F1": self.F1.tolist(), "F2": self.F2.tolist(), "G": self.G.tolist()}


@dataclass(frozen=True)
class UncertainParameter:
    """One uncertain scalar of the box: ``field[index]`` ranges over ``[lo, hi]``."""

    name: str
    field: str
    index: int
    lo: float
    hi: float


def _checked_box(parameters, box: Mapping[str, tuple[float, float]]) -> dict:
    """The parameters by name, after checking that ``box`` names only them, each with an
    interval lo < hi inside its range (ModelError naming ``box.NAME`` otherwise)."""
    pars = {p.name: p for p in parameters}
    unknown = set(box) - set(pars)
    if unknown:
        raise ModelError("box", f"unknown uncertain parameter(s) {sorted(unknown)}; known: {sorted(pars)}")
    for name, (lo, hi) in box.items():
        p = pars[name]
        if not (p.lo <= lo < hi <= p.hi):
            raise ModelError(f"box.{name}", f"must be an interval inside [{p.lo:g}, {p.hi:g}], got [{lo:g}, {hi:g}]")
    return pars


@dataclass(frozen=True, eq=False)
class PlantBox:
    """The uncertain plant (1)–(2) as a box of parameters (Assumption 1).

    Parameters
    ----------
    nu : int
        Relative degree ν ≥ 1.
    g : float or (lo, hi)
        High-frequency gain, or its interval; ``lo > 0``.
    F1, G : sequence, length n − ν
        Entries are numbers or intervals ``(lo, hi)``.
    F2 : sequence, length ν
        Entries are numbers or intervals.
    S : array_like, shape (n − ν, n − ν)
        Fixed zero dynamics; must be Hurwitz (minimum phase).

    Raises
    ------
    ModelError
        On a dimension mismatch, ``lo > hi``, ``g_lo <= 0``, NaN/inf, or S not Hurwitz.

    Examples
    --------
    >>> box = PlantBox(nu=2, g=(1.0, 4.0), F2=(0.0, (-3.0, -2.0)))
    >>> [p.name for p in box.parameters]
    ['g', 'F2[1]']
    >>> len(box.vertices())
    4
    """

    nu: int
    g: np.ndarray  # stored as (1, 2) [lo, hi]; F1, F2, G as (k, 2) arrays (built from the inputs above)
    F2: np.ndarray
    F1: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    G: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    S: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def __post_init__(self):
        if isinstance(self.nu, bool) or not isinstance(self.nu, (int, np.integer)) or self.nu < 1:
            raise ModelError("plant.nu", f"relative degree must be an integer >= 1, got {self.nu!r}")
        object.__setattr__(self, "nu", int(self.nu))
        for key in ("g", "F1", "F2", "G"):
            v = getattr(self, key)
            for i, x in enumerate([v] if key == "g" or not isinstance(v, (list, tuple)) else v):
                if is_expression(x):
                    raise ModelError("plant.g" if key == "g" else f"plant.{key}[{i}]", "is an expression in physical "
                                     "parameters: build the plant with dobcert.PhysicalPlant.from_normal_form(nu, g, "
                                     "F1, F2, G, S), which certifies over the physical box")
        glo, ghi = parse_bounds("plant.g", self.g)
        if glo <= 0:
            raise ModelError("plant.g", f"must be positive (Assumption 1: 0 < g_lo), got lower end {format_number(glo)}")
        g = np.array([[glo, ghi]])
        g.setflags(write=False)
        object.__setattr__(self, "g", g)
        for key in ("F1", "F2", "G"):
            object.__setattr__(self, key, parse_bounds_vector(f"plant.{key}", getattr(self, key)))
        if self.F2.shape[0] != self.nu:
            raise ModelError("plant.F2", f"must have length nu = {self.nu}, got {self.F2.shape[0]}")
        nz = self.F1.shape[0]
        if self.G.shape[0] != nz:
            raise ModelError("plant.G", f"must have length n-nu = {nz} (the length of F1), got {self.G.shape[0]}")
        S = finite_array("plant.S", self.S, 2, (nz, nz))
        object.__setattr__(self, "S", S)
        if nz:
            check_hurwitz("plant.S", S, "the zero dynamics S (minimum phase, Assumption 1)")

    # ---- derived sizes
    @property
    def n(self) -> int:
        """Plant order n = ν + dim z."""
        return self.nu + self.F1.shape[0]

    @property
    def nz(self) -> int:
        """Zero-dynamics order n − ν."""
        return self.F1.shape[0]

    @property
    def parameters(self) -> tuple[UncertainParameter, ...]:
        """The uncertain scalars (entries with lo < hi), in the order g, F1, F2, G."""
        out = []
        for key in ("g", "F1", "F2", "G"):
            arr = getattr(self, key)
            for i, (lo, hi) in enumerate(arr):
                if lo < hi:
                    name = "g" if key == "g" else f"{key}[{i}]"
                    out.append(UncertainParameter(name, key, i, float(lo), float(hi)))
        return tuple(out)

    def raw_at(self, theta) -> dict:
        """(g, F1, F2, G) as arrays with the uncertain entries set to θ, unvalidated.

        θ may lie outside the box (the descriptor form evaluates θ = 0 and θ = e_j).
        """
        theta = np.asarray(theta, dtype=float).reshape(-1)
        vals = {key: ((getattr(self, key)[:, 0] + getattr(self, key)[:, 1]) / 2).copy() for key in ("g", "F1", "F2", "G")}
        for p, t in zip(self.parameters, theta):
            vals[p.field][p.index] = t
        return vals

    def point_at(self, theta) -> PlantPoint:
        """The plant point whose uncertain entries are θ (inverse of :meth:`theta`)."""
        v = self.raw_at(theta)
        return PlantPoint(g=float(v["g"][0]), F1=v["F1"], F2=v["F2"], G=v["G"])

    def scaled(self, k: float) -> "PlantBox":
        """The box scaled by ``k`` > 0 about its centre: each interval becomes [c − k r, c + k r]."""
        def scale(arr):
            c, r = (arr[:, 0] + arr[:, 1]) / 2, (arr[:, 1] - arr[:, 0]) / 2
            return [(float(a), float(b)) for a, b in zip(c - k * r, c + k * r)]
        return PlantBox(nu=self.nu, g=scale(self.g)[0], F1=scale(self.F1), F2=scale(self.F2), G=scale(self.G), S=self.S)

    def narrowed(self, box: Mapping[str, tuple[float, float]]) -> "PlantBox":
        """The box with the uncertain entries named in ``box`` narrowed to their (lo, hi).

        Raises
        ------
        ModelError
            If a name is not an uncertain parameter or an interval is not inside its range
            with lo < hi.

        Examples
        --------
        >>> PlantBox(nu=2, g=(1.0, 4.0), F2=(0.0, (-3.0, -2.0))).narrowed({"g": (1.0, 2.5)}).g.tolist()
        [[1.0, 2.5]]
        """
        pars = _checked_box(self.parameters, box)
        fields = {key: [(float(lo), float(hi)) if lo < hi else float(lo) for lo, hi in getattr(self, key)]
                  for key in ("g", "F1", "F2", "G")}
        for name, (lo, hi) in box.items():
            fields[pars[name].field][pars[name].index] = (float(lo), float(hi))
        return PlantBox(nu=self.nu, g=fields["g"][0], F1=fields["F1"], F2=fields["F2"], G=fields["G"],  # type: ignore[arg-type]
                        S=self.S)

    def scale_limit(self) -> float:
        """Supremum of the scales k for which g stays positive over :meth:`scaled` (inf if g is fixed)."""
        lo, hi = (float(v) for v in self.g[0])
        return (lo + hi) / (hi - lo) if hi > lo else float("inf")

    def fingerprint_arrays(self) -> tuple:
        """Every array that defines the box (for :meth:`DOBLoop.fingerprint`)."""
        return (self.g, self.F1, self.F2, self.G, self.S)

    def point_from_fraction(self, frac: Mapping[str, float] | None = None) -> PlantPoint:
        """Plant at fractions in [0, 1] of each uncertain range (missing → 0.5, the centre)."""
        frac = dict(frac or {})
        vals = {key: ((getattr(self, key)[:, 0] + getattr(self, key)[:, 1]) / 2).copy() for key in ("g", "F1", "F2", "G")}
        for p in self.parameters:
            t = frac.pop(p.name, 0.5)
            vals[p.field][p.index] = p.lo + t * (p.hi - p.lo)
        if frac:
            raise ModelError("plant", f"unknown uncertain parameter(s) {sorted(frac)}; "
                                      f"known: {[p.name for p in self.parameters]}")
        return PlantPoint(g=float(vals["g"][0]), F1=vals["F1"], F2=vals["F2"], G=vals["G"])

    def center(self) -> PlantPoint:
        """The box centre."""
        return self.point_from_fraction()

    def vertices(self) -> list[PlantPoint]:
        """All 2^p vertex plants (p = number of uncertain scalars), in binary order."""
        names = [p.name for p in self.parameters]
        return [self.point_from_fraction(dict(zip(names, bits)))
                for bits in itertools.product((0.0, 1.0), repeat=len(names))]

    def theta(self, point: PlantPoint) -> np.ndarray:
        """Values of the uncertain parameters at ``point`` (the θ of M(θ))."""
        vals = {"g": np.array([point.g]), "F1": point.F1, "F2": point.F2, "G": point.G}
        return np.array([vals[p.field][p.index] for p in self.parameters])

    def contains(self, point: PlantPoint, rtol: float = 1e-12) -> str | None:
        """Return ``None`` if ``point`` lies in the box, else the first offending field name."""
        vals = {"g": np.array([point.g]), "F1": point.F1, "F2": point.F2, "G": point.G}
        for key in ("g", "F1", "F2", "G"):
            b = getattr(self, key)
            v = vals[key]
            if v.shape[0] != b.shape[0]:
                return key
            tol = rtol * np.maximum(1.0, np.abs(b).max(axis=1))
            bad = np.nonzero((v < b[:, 0] - tol) | (v > b[:, 1] + tol))[0]
            if bad.size:
                return key if key == "g" else f"{key}[{bad[0]}]"
        return None

    def make_point(self, values: Mapping[str, object] | PlantPoint | None, default: PlantPoint | None = None) -> PlantPoint:
        """Build a plant point from a partial mapping of "g", "F1", "F2", "G", or of parameter names.

        Missing keys take their value from ``default`` (or the box centre). A parameter
        name (``F2[1]``, as :attr:`parameters` lists it) sets that one entry.

        Examples
        --------
        >>> box = PlantBox(nu=2, g=(1.0, 4.0), F2=(0.0, (-3.0, -2.0)))
        >>> box.make_point({"g": 4.0, "F2[1]": -2.0}).F2.tolist()
        [0.0, -2.0]
        """
        if isinstance(values, PlantPoint):
            return values
        base = default or self.center()
        # unchecked field entries: PlantPoint validates each one; entries such as F2[1] set one element
        by_name, values = split_by_parameter(values or {}, [p.name for p in self.parameters])
        named: dict[str, np.ndarray] = {}
        for p in self.parameters:
            if p.name in by_name:
                if p.field in values:
                    raise ModelError("plant", f"both {p.field} and {p.name} given; give one of them")
                arr = named.setdefault(p.field, np.array(getattr(base, p.field), dtype=float).reshape(-1))
                arr[p.index] = by_name[p.name]
        values.update(named)
        pt = PlantPoint(g=values.get("g", base.g), F1=values.get("F1", base.F1),
                        F2=values.get("F2", base.F2), G=values.get("G", base.G))
        for key, n in (("F1", self.nz), ("F2", self.nu), ("G", self.nz)):
            if getattr(pt, key).size != n:
                raise ModelError(f"plant.{key}", f"must have length {n}, got {getattr(pt, key).size}")
        return pt
