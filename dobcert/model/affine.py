"""An uncertain plant (1)–(2) whose normal-form data are affine in a box of parameters.

:class:`~dobcert.model.plant.PlantBox` lets every entry of g, F1, F2, G range over its own
interval. Here one parameter θ_j may move several entries at once:

    (g, F1, F2, G)(θ) = base + Σ_j θ_j · direction_j,      lo_j ≤ θ_j ≤ hi_j,

with S fixed. A transfer function whose denominator coefficients are intervals is such a
family exactly (:mod:`dobcert.model.transfer`), and so the descriptor form (27) stays
``M(θ) = M_0 + Σ θ_j M_j`` with θ the user's own coefficients: no overbounding.

:class:`AffinePlantBox` keeps the interface the rest of the package uses on a plant box:
``parameters`` (objects with ``.name, .lo, .hi``), ``vertices``, ``point_from_fraction``,
``center``, ``contains``, ``make_point``, ``theta`` and ``point_at``/``raw_at``, plus
``g``, ``F1``, ``F2``, ``G`` as ``(k, 2)`` interval hulls (exact, since the map is affine).

Examples
--------
>>> import numpy as np
>>> box = AffinePlantBox(nu=2, base=[0.0, 0.0, 0.0], names=("g", "f"), lo=(1.0, 2.0), hi=(4.0, 3.0),
...                      directions=[[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
>>> box.F2.tolist(), box.center().F2.tolist()
([[0.0, 0.0], [-3.0, -2.0]], [0.0, -2.5])
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.text import format_number
from dobcert.core.validate import check_hurwitz, finite_array
from dobcert.model.plant import PlantPoint, UncertainParameter, _checked_box, split_by_parameter

__all__ = ["AffinePlantBox", "KEYS"]

#: The normal-form fields, in the order of the stacked vector (g, F1, F2, G).
KEYS = ("g", "F1", "F2", "G")


def _split(vec: np.ndarray, nu: int, nz: int) -> dict:
    """Unstack ``[g, F1 (nz), F2 (nu), G (nz)]`` into a dict of arrays (copies)."""
    vec = np.asarray(vec, dtype=float)
    return {"g": vec[:1].copy(), "F1": vec[1:1 + nz].copy(), "F2": vec[1 + nz:1 + nz + nu].copy(),
            "G": vec[1 + nz + nu:].copy()}


def _stack(point: PlantPoint) -> np.ndarray:
    return np.concatenate([[point.g], point.F1, point.F2, point.G])


@dataclass(frozen=True, eq=False)
class AffinePlantBox:
    """The plant (1)–(2) with (g, F1, F2, G) affine in θ over the box lo ≤ θ ≤ hi.

    Parameters
    ----------
    nu : int
        Relative degree ν ≥ 1.
    base : array_like, length 1 + 2(n − ν) + ν
        (g, F1, F2, G) at θ = 0, stacked.
    directions : array_like, shape (p, 1 + 2(n − ν) + ν)
        Row j: how (g, F1, F2, G) move per unit of θ_j.
    names : sequence of str
        The θ_j, e.g. the transfer-function coefficients ``("num[0]", "den[1]")``.
    lo, hi : sequence of float
        The box; ``lo_j < hi_j`` (fixed coefficients belong in ``base``).
    S : array_like, shape (n − ν, n − ν)
        Fixed zero dynamics; Hurwitz (minimum phase).
    origin : object, optional
        What the family was built from (an :class:`~dobcert.model.transfer.UncertainTF`);
        the TOML writer uses it. It does not enter any computation.

    Raises
    ------
    ModelError
        On a dimension mismatch, lo ≥ hi, repeated names, directions that are linearly
        dependent (θ would not be identifiable from a plant point), g ≤ 0 somewhere in the
        box (Assumption 1), or S not Hurwitz.
    """

    nu: int
    base: np.ndarray
    directions: np.ndarray
    names: tuple
    lo: np.ndarray
    hi: np.ndarray
    S: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    origin: object = None

    def __post_init__(self) -> None:
        if isinstance(self.nu, bool) or not isinstance(self.nu, (int, np.integer)) or self.nu < 1:
            raise ModelError("plant.nu", f"relative degree must be an integer >= 1, got {self.nu!r}")
        object.__setattr__(self, "nu", int(self.nu))
        S = np.asarray(self.S, dtype=float)
        nz = S.shape[0] if S.size else 0
        S = finite_array("plant.S", self.S, 2, (nz, nz))
        object.__setattr__(self, "S", S)
        L = 1 + 2 * nz + self.nu
        object.__setattr__(self, "base", finite_array("plant.base", self.base, 1, (L,)))
        names = tuple(str(n) for n in self.names)
        if len(set(names)) != len(names):
            raise ModelError("plant.names", f"parameter names must be distinct, got {list(names)}")
        object.__setattr__(self, "names", names)
        p = len(names)
        D = finite_array("plant.directions", np.reshape(self.directions, (p, L)) if p else np.zeros((0, L)), 2, (p, L))
        object.__setattr__(self, "directions", D)
        for key in ("lo", "hi"):
            object.__setattr__(self, key, finite_array(f"plant.{key}", getattr(self, key), 1, (p,)))
        for j in range(p):
            if not self.lo[j] < self.hi[j]:
                raise ModelError(f"plant.{names[j]}", f"interval must have lo < hi, got [{format_number(self.lo[j])}, "
                                                      f"{format_number(self.hi[j])}]; put fixed values in the base")
        if p and np.linalg.matrix_rank(D) < p:
            raise ModelError("plant.directions", "must be linearly independent (each parameter must move the plant "
                                                 "in its own direction)")
        glo = self.g[0, 0]
        if glo <= 0:
            raise ModelError("plant.g", f"must be positive over the whole box (Assumption 1: 0 < g_lo), "
                                        f"but its lower end over the box is {format_number(glo)}")
        if nz:
            check_hurwitz("plant.S", S, "the zero dynamics S (minimum phase, Assumption 1)")

    def __repr__(self) -> str:
        box = ", ".join(f"{nm} in [{a:g}, {b:g}]" for nm, a, b in zip(self.names, self.lo, self.hi))
        return f"AffinePlantBox(nu={self.nu}, nz={self.nz}, {box or 'no uncertain parameters'})"

    # ---- sizes
    @property
    def nz(self) -> int:
        """Zero-dynamics order n − ν."""
        return self.S.shape[0]

    @property
    def n(self) -> int:
        """Plant order n = ν + dim z."""
        return self.nu + self.nz

    @property
    def parameters(self) -> tuple[UncertainParameter, ...]:
        """The θ_j (``field`` is ``"theta"``, ``index`` is j)."""
        return tuple(UncertainParameter(nm, "theta", j, float(a), float(b))
                     for j, (nm, a, b) in enumerate(zip(self.names, self.lo, self.hi)))

    def _hull(self, key: str) -> np.ndarray:
        c, r = (self.lo + self.hi) / 2, (self.hi - self.lo) / 2
        mid = _split(self.base + c @ self.directions, self.nu, self.nz)[key]
        rad = _split(r @ np.abs(self.directions), self.nu, self.nz)[key]
        out = np.stack([mid - rad, mid + rad], axis=1) if mid.size else np.zeros((0, 2))
        out.setflags(write=False)
        return out

    g = property(lambda self: self._hull("g"), doc="Interval hull of g over the box, shape (1, 2) (exact).")
    F1 = property(lambda self: self._hull("F1"), doc="Interval hull of F1 over the box, shape (n − ν, 2).")
    F2 = property(lambda self: self._hull("F2"), doc="Interval hull of F2 over the box, shape (ν, 2).")
    G = property(lambda self: self._hull("G"), doc="Interval hull of G over the box, shape (n − ν, 2).")

    # ---- points
    def raw_at(self, theta: Any) -> dict:
        """(g, F1, F2, G) at θ as arrays, unvalidated (θ may lie outside the box)."""
        theta = np.asarray(theta, dtype=float).reshape(-1)
        return _split(self.base + theta @ self.directions, self.nu, self.nz)

    def point_at(self, theta: Any) -> PlantPoint:
        """The plant point at θ."""
        v = self.raw_at(theta)
        return PlantPoint(g=float(v["g"][0]), F1=v["F1"], F2=v["F2"], G=v["G"])

    def point_from_fraction(self, frac: Mapping[str, float] | None = None) -> PlantPoint:
        """Plant at fractions in [0, 1] of each θ_j's range (missing → 0.5, the centre)."""
        frac = dict(frac or {})
        t = np.array([frac.pop(nm, 0.5) for nm in self.names], dtype=float)
        if frac:
            raise ModelError("plant", f"unknown uncertain parameter(s) {sorted(frac)}; known: {list(self.names)}")
        return self.point_at(self.lo + t * (self.hi - self.lo))

    def center(self) -> PlantPoint:
        """The box centre."""
        return self.point_from_fraction()

    def vertices(self) -> list[PlantPoint]:
        """All 2^p vertex plants, in binary order (as :meth:`PlantBox.vertices`)."""
        return [self.point_from_fraction(dict(zip(self.names, bits)))
                for bits in itertools.product((0.0, 1.0), repeat=len(self.names))]

    def _solve(self, point: PlantPoint) -> tuple[np.ndarray, float]:
        """θ with base + θ D closest to ``point``, and the relative residual."""
        v = _stack(point) - self.base
        if not len(self.names):
            return np.zeros(0), float(np.linalg.norm(v)) / max(1.0, float(np.linalg.norm(self.base)))
        theta = np.linalg.lstsq(self.directions.T, v, rcond=None)[0]
        res = float(np.linalg.norm(v - theta @ self.directions))
        return theta, res / max(1.0, float(np.linalg.norm(_stack(point))))

    def theta(self, point: PlantPoint) -> np.ndarray:
        """The θ of ``point`` (the θ of M(θ)); ModelError if the point is not in the family."""
        th, res = self._solve(point)
        if res > 1e-9:
            raise ModelError("plant", f"the point {point.to_dict()} is not in the affine family (relative residual "
                                      f"{res:.3g}); it cannot be written as base + sum theta_j direction_j")
        return th

    def contains(self, point: PlantPoint, rtol: float = 1e-12) -> str | None:
        """``None`` if ``point`` is in the family with θ in the box, else the offending name."""
        for key, n in (("F1", self.nz), ("F2", self.nu), ("G", self.nz)):
            if getattr(point, key).size != n:
                return key
        th, res = self._solve(point)
        if res > max(rtol, 1e-9):
            return "family"
        tol = rtol * np.maximum(1.0, np.maximum(np.abs(self.lo), np.abs(self.hi)))
        bad = np.nonzero((th < self.lo - tol) | (th > self.hi + tol))[0]
        return self.names[bad[0]] if bad.size else None

    def make_point(self, values: Mapping[str, object] | PlantPoint | None, default: PlantPoint | None = None) -> PlantPoint:
        """A plant point from a partial mapping of "g", "F1", "F2", "G", or of the parameter names.

        With parameter names (:attr:`names`, e.g. ``num[0]``, ``den[1]`` of a transfer
        function), the point is base + Σ θ_j direction_j with the given θ_j and the others
        at ``default``'s (or the centre's).

        Examples
        --------
        >>> box = AffinePlantBox(nu=2, base=[0.0, 0.0, 0.0], names=("k", "f"), lo=(1.0, 2.0), hi=(4.0, 3.0),
        ...                      directions=[[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        >>> p = box.make_point({"k": 4.0, "f": 2.0})
        >>> p.g, p.F2.tolist()
        (4.0, [0.0, -2.0])
        """
        if isinstance(values, PlantPoint):
            return values
        base = default or self.center()
        by_name, values = split_by_parameter(values or {}, self.names)
        if by_name:  # θ_j in the loop's own names (num[0], den[1], ...); the others stay at the default's
            if values:
                raise ModelError("plant", f"give a plant point either by the loop's parameters ({', '.join(self.names)}) "
                                          f"or by g, F1, F2, G, not both: got {sorted(by_name)} and {sorted(values)}")
            theta = self._solve(base)[0]
            for j, name in enumerate(self.names):
                theta[j] = by_name.get(name, theta[j])
            return self.point_at(theta)
        kw: dict[str, Any] = {k: values.get(k, getattr(base, k)) for k in KEYS}
        pt = PlantPoint(**kw)
        for key, n in (("F1", self.nz), ("F2", self.nu), ("G", self.nz)):
            if getattr(pt, key).size != n:
                raise ModelError(f"plant.{key}", f"must have length {n}, got {getattr(pt, key).size}")
        return pt

    # ---- scaling (the robust stability margin)
    def scaled(self, k: float) -> "AffinePlantBox":
        """The box scaled by ``k`` > 0 about its centre (same base and directions).

        A family built from a transfer function keeps one, scaled the same way
        (:meth:`dobcert.model.transfer.UncertainTF.scaled`), so the scaled loop still has
        a config form (a certificate embeds its loop as data)."""
        c, r = (self.lo + self.hi) / 2, (self.hi - self.lo) / 2
        origin = None
        if hasattr(self.origin, "scaled"):
            try:
                origin = self.origin.scaled(k)
            except ModelError:   # beyond an admissible scale: the box's own checks below name the field
                origin = None
        return AffinePlantBox(nu=self.nu, base=self.base, directions=self.directions, names=self.names,
                              lo=c - k * r, hi=c + k * r, S=self.S, origin=origin)

    def narrowed(self, box: Mapping[str, tuple[float, float]]) -> "AffinePlantBox":
        """The family with the θ_j named in ``box`` restricted to their (lo, hi): the same
        base and directions, so the same plants over the smaller parameter box.

        A family built from a transfer function keeps one (the coefficients narrowed,
        :meth:`dobcert.model.transfer.UncertainTF.narrowed`) so that the narrowed loop has a
        config form, and that transfer function must give back exactly this family (a
        certificate embeds its loop as data and is checked against the family it rebuilds).

        Raises
        ------
        ModelError
            If a name is not a θ_j, an interval is not inside its range with lo < hi, or
            the narrowed transfer function does not reproduce the family bit for bit.

        Examples
        --------
        >>> box = AffinePlantBox(nu=2, base=[0.0, 0.0, 0.0], names=("g", "f"), lo=(1.0, 2.0), hi=(4.0, 3.0),
        ...                      directions=[[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        >>> box.narrowed({"f": (2.0, 2.5)}).F2.tolist()
        [[0.0, 0.0], [-2.5, -2.0]]
        """
        _checked_box(self.parameters, box)
        lo, hi = self.lo.copy(), self.hi.copy()
        for name, (a, b) in box.items():
            j = self.names.index(name)
            lo[j], hi[j] = float(a), float(b)
        origin = None
        if hasattr(self.origin, "narrowed"):
            origin = self.origin.narrowed(box)
            back = origin.to_box()
            same = back.names == self.names and all(
                np.array_equal(x, y) for x, y in ((back.base, self.base), (back.directions, self.directions),
                                                  (back.S, self.S), (back.lo, lo), (back.hi, hi)))
            if not same:
                raise ModelError("box", f"the transfer function narrowed to {dict(box)} does not give back the same "
                                        "family exactly (rounding in its coefficients); split at another point")
        return AffinePlantBox(nu=self.nu, base=self.base, directions=self.directions, names=self.names, lo=lo, hi=hi,
                              S=self.S, origin=origin)

    def scale_limit(self) -> float:
        """Supremum of the scales k for which g stays positive over the scaled box (inf if always)."""
        c, r = (self.lo + self.hi) / 2, (self.hi - self.lo) / 2
        gc = float(self.base[0] + c @ self.directions[:, 0])
        spread = float(r @ np.abs(self.directions[:, 0]))
        return gc / spread if spread > 0 else float("inf")

    def fingerprint_arrays(self) -> tuple:
        """Every array that defines the family (for :meth:`DOBLoop.fingerprint`)."""
        return (self.g, self.F1, self.F2, self.G, self.S, self.base, self.directions, self.lo, self.hi)
