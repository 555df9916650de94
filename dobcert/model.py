"""The disturbance-observer loop: validated, immutable descriptions of the paper's class.

Implements the objects of Joo (2024), equations (1)–(9), as restored in
``shared/spec/equations.md``:

* :class:`PlantBox` — the uncertain plant (1)–(2) in normal form, with g and every
  entry of F1, F2, G a number or an interval (a box; Assumption 1);
* :class:`PlantPoint` — one plant inside the box;
* :class:`NominalModel` — the nominal model (4);
* :class:`Controller` — the outer-loop controller (5);
* :class:`QFilter` — the Q-filter shape of (7)–(8);
* :class:`Unmodeled` — the neglected dynamics (3) with the bound τ̄_v (Assumption 2);
* :class:`DOBLoop` — all of them together, checked for Assumption 3 and l − k ≥ ν.

Each class checks itself when built and raises :class:`~dobcert.exceptions.ModelError`
naming the field. Arrays are stored as read-only copies, so a loop never changes and
never shares memory with the caller's arguments.

Examples
--------
>>> from dobcert.model import QFilter
>>> QFilter(a=(1.0, 2.0), c=(1.0,)).order, QFilter(a=(1.0, 2.0), c=(1.0,)).relative_degree
(2, 2)
>>> QFilter(a=(1.0, 2.0), c=(2.0,))
Traceback (most recent call last):
...
dobcert.exceptions.ModelError: qfilter.c: c[0] must equal a[0] (unity DC gain Q(0) = 1), got c[0] = 2 and a[0] = 1
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .exceptions import ModelError

__all__ = [
    "PlantPoint",
    "PlantBox",
    "NominalModel",
    "Controller",
    "QFilter",
    "Unmodeled",
    "DOBLoop",
    "UncertainParameter",
    "spectral_abscissa",
]

#: Tolerance used to decide that a spectral abscissa is negative (Hurwitz checks).
HURWITZ_TOL = 1e-10
#: Relative tolerance on the DC gain −C_v A_v⁻¹ B_v = 1 (Assumption 2).
DC_GAIN_RTOL = 1e-9


def spectral_abscissa(a: np.ndarray) -> float:
    """Largest real part of the eigenvalues of ``a`` (−inf for an empty matrix).

    Examples
    --------
    >>> spectral_abscissa(np.array([[-1.0, 0.0], [0.0, -3.0]]))
    -1.0
    """
    a = np.asarray(a, dtype=float)
    if a.size == 0:
        return -math.inf
    return float(np.max(np.linalg.eigvals(a).real))


# --------------------------------------------------------------------------- helpers


def _finite_array(name: str, value, ndim: int, shape: tuple | None = None) -> np.ndarray:
    """Convert ``value`` to a read-only float array of ``ndim`` dimensions, or raise."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(name, f"must be numeric, got {value!r}") from exc
    if ndim == 2 and arr.size == 0:
        n = shape[0] if shape else 0
        arr = np.zeros((n, n if shape is None else shape[1]))
    if ndim == 1 and arr.size == 0:
        arr = np.zeros(0)
    if arr.ndim != ndim:
        kind = {0: "a number", 1: "a list of numbers", 2: "a list of rows"}[ndim]
        raise ModelError(name, f"must be {kind}, got an array of shape {arr.shape}")
    if shape is not None and arr.shape != tuple(shape):
        raise ModelError(name, f"must have shape {tuple(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ModelError(name, "contains NaN or inf; every entry must be finite")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


def _bounds(name: str, value) -> tuple[float, float]:
    """Parse a number or an interval ``[lo, hi]`` into ``(lo, hi)``."""
    if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
        lo = hi = float(value)
    else:
        try:
            seq = list(value)
        except TypeError as exc:
            raise ModelError(name, f"must be a number or an interval [lo, hi], got {value!r}") from exc
        if len(seq) != 2:
            raise ModelError(name, f"an interval must be [lo, hi] with two numbers, got {value!r}")
        try:
            lo, hi = float(seq[0]), float(seq[1])
        except (TypeError, ValueError) as exc:
            raise ModelError(name, f"interval ends must be numbers, got {value!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ModelError(name, f"must be finite, got [{lo}, {hi}]")
    if lo > hi:
        raise ModelError(name, f"interval lower end {lo:g} exceeds upper end {hi:g}; write [lo, hi] with lo <= hi")
    return lo, hi


def _bounds_vector(name: str, value) -> np.ndarray:
    """Parse a list whose entries are numbers or intervals into an ``(n, 2)`` array."""
    if value is None:
        value = []
    if isinstance(value, np.ndarray) and value.ndim == 2 and value.shape[1:] == (2,):
        rows = [_bounds(f"{name}[{i}]", tuple(r)) for i, r in enumerate(value)]
    else:
        try:
            seq = list(value)
        except TypeError as exc:
            raise ModelError(name, f"must be a list whose entries are numbers or [lo, hi], got {value!r}") from exc
        rows = [_bounds(f"{name}[{i}]", v) for i, v in enumerate(seq)]
    arr = np.array(rows, dtype=float).reshape(len(rows), 2)
    arr.setflags(write=False)
    return arr


def _check_hurwitz(name: str, a: np.ndarray, what: str) -> None:
    alpha = spectral_abscissa(a)
    if alpha >= -HURWITZ_TOL:
        raise ModelError(name, f"{what} must be Hurwitz (all eigenvalues in the open left half-plane); "
                               f"its spectral abscissa is {alpha:.6g}")


def _companion(coeffs: np.ndarray) -> np.ndarray:
    """Companion matrix with last row ``-coeffs`` (coeffs = a_0 … a_{l-1})."""
    n = len(coeffs)
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1, :] = -np.asarray(coeffs)
    return a


def _fmt(x: float) -> str:
    return f"{x:.6g}"


# --------------------------------------------------------------------------- plant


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
            raise ModelError("plant.g", f"must be positive (Assumption 1: 0 < g_lo <= g), got {_fmt(g)}")
        object.__setattr__(self, "g", g)
        for key in ("F1", "F2", "G"):
            object.__setattr__(self, key, _finite_array(f"plant.{key}", getattr(self, key), 1))
        if self.F1.shape != self.G.shape:
            raise ModelError("plant.G", f"must have the same length as F1 (n-nu = {self.F1.size}), got {self.G.size}")
        if self.F2.size < 1:
            raise ModelError("plant.F2", "must have length nu >= 1")

    def as_dict(self) -> dict:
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
    g: tuple
    F2: tuple
    F1: tuple = ()
    G: tuple = ()
    S: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def __post_init__(self):
        if isinstance(self.nu, bool) or not isinstance(self.nu, (int, np.integer)) or self.nu < 1:
            raise ModelError("plant.nu", f"relative degree must be an integer >= 1, got {self.nu!r}")
        object.__setattr__(self, "nu", int(self.nu))
        glo, ghi = _bounds("plant.g", self.g)
        if glo <= 0:
            raise ModelError("plant.g", f"must be positive (Assumption 1: 0 < g_lo), got lower end {_fmt(glo)}")
        g = np.array([[glo, ghi]])
        g.setflags(write=False)
        object.__setattr__(self, "g", g)
        for key in ("F1", "F2", "G"):
            object.__setattr__(self, key, _bounds_vector(f"plant.{key}", getattr(self, key)))
        if self.F2.shape[0] != self.nu:
            raise ModelError("plant.F2", f"must have length nu = {self.nu}, got {self.F2.shape[0]}")
        nz = self.F1.shape[0]
        if self.G.shape[0] != nz:
            raise ModelError("plant.G", f"must have length n-nu = {nz} (the length of F1), got {self.G.shape[0]}")
        S = _finite_array("plant.S", self.S, 2, (nz, nz))
        object.__setattr__(self, "S", S)
        if nz:
            _check_hurwitz("plant.S", S, "the zero dynamics S (minimum phase, Assumption 1)")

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

    def point_from_fraction(self, frac: Mapping[str, float] | None = None) -> PlantPoint:
        """Plant at fractions in [0, 1] of each uncertain range (missing → 0.5, the centre)."""
        frac = dict(frac or {})
        vals = {key: ((getattr(self, key)[:, 0] + getattr(self, key)[:, 1]) / 2).copy() for key in ("g", "F1", "F2", "G")}
        for p in self.parameters:
            t = frac.pop(p.name, 0.5)
            vals[p.field][p.index] = p.lo + t * (p.hi - p.lo)
        if frac:
            raise ModelError("plant", f"unknown uncertain parameter(s) {sorted(frac)}; known: {[p.name for p in self.parameters]}")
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
        """Build a plant point from a partial mapping of "g", "F1", "F2", "G".

        Missing keys take their value from ``default`` (or the box centre).
        """
        if isinstance(values, PlantPoint):
            return values
        base = default or self.center()
        values = dict(values or {})
        unknown = set(values) - {"g", "F1", "F2", "G"}
        if unknown:
            raise ModelError("plant", f"unknown key(s) {sorted(unknown)}; a plant point has g, F1, F2, G")
        pt = PlantPoint(g=values.get("g", base.g), F1=values.get("F1", base.F1),
                        F2=values.get("F2", base.F2), G=values.get("G", base.G))
        for key, n in (("F1", self.nz), ("F2", self.nu), ("G", self.nz)):
            if getattr(pt, key).size != n:
                raise ModelError(f"plant.{key}", f"must have length {n}, got {getattr(pt, key).size}")
        return pt


# --------------------------------------------------------------------------- nominal, controller, filter


@dataclass(frozen=True, eq=False)
class NominalModel:
    """Nominal model (4): g_n, F̄1, F̄2, Ḡ, S̄ (numbers only). n̄ may differ from n.

    Examples
    --------
    >>> NominalModel(g=1.0, F2=(0.0, -3.0)).nu
    2
    """

    g: float
    F2: np.ndarray
    F1: np.ndarray = field(default_factory=lambda: np.zeros(0))
    G: np.ndarray = field(default_factory=lambda: np.zeros(0))
    S: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def __post_init__(self):
        try:
            g = float(self.g)
        except (TypeError, ValueError) as exc:
            raise ModelError("nominal.g", f"must be a number, got {self.g!r}") from exc
        if not math.isfinite(g) or g <= 0:
            raise ModelError("nominal.g", f"must be a finite positive number, got {self.g!r}")
        object.__setattr__(self, "g", g)
        for key in ("F1", "F2", "G"):
            object.__setattr__(self, key, _finite_array(f"nominal.{key}", getattr(self, key), 1))
        nz = self.F1.size
        if self.G.size != nz:
            raise ModelError("nominal.G", f"must have the same length as nominal.F1 (n_bar-nu = {nz}), got {self.G.size}")
        object.__setattr__(self, "S", _finite_array("nominal.S", self.S, 2, (nz, nz)))
        if self.F2.size < 1:
            raise ModelError("nominal.F2", "must have length nu >= 1")

    @property
    def nu(self) -> int:
        return self.F2.size

    @property
    def nz(self) -> int:
        """Nominal zero-dynamics order n̄ − ν."""
        return self.F1.size


@dataclass(frozen=True, eq=False)
class Controller:
    """Outer-loop controller (5): η̇ = A η + B y_r − E y, u_r = C η + D y_r − H y.

    ``h = 0`` (A, B, C, E empty) is a static controller.

    Examples
    --------
    >>> Controller(D=3.0, H=3.0).h
    0
    """

    D: float
    H: float
    A: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    B: np.ndarray = field(default_factory=lambda: np.zeros(0))
    C: np.ndarray = field(default_factory=lambda: np.zeros(0))
    E: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self):
        for key in ("D", "H"):
            try:
                v = float(getattr(self, key))
            except (TypeError, ValueError) as exc:
                raise ModelError(f"controller.{key}", f"must be a number, got {getattr(self, key)!r}") from exc
            if not math.isfinite(v):
                raise ModelError(f"controller.{key}", "must be finite")
            object.__setattr__(self, key, v)
        A = np.asarray(self.A, dtype=float) if np.size(self.A) else None
        h = 0 if A is None else (A.shape[0] if A.ndim == 2 else -1)
        if h < 0:
            raise ModelError("controller.A", f"must be an h x h list of rows, got shape {np.shape(self.A)}")
        object.__setattr__(self, "A", _finite_array("controller.A", self.A, 2, (h, h)))
        for key in ("B", "C", "E"):
            arr = _finite_array(f"controller.{key}", getattr(self, key), 1)
            if arr.size != h:
                raise ModelError(f"controller.{key}", f"must have length h = {h} (the size of controller.A), got {arr.size}")
            object.__setattr__(self, key, arr)

    @property
    def h(self) -> int:
        return self.A.shape[0]


@dataclass(frozen=True, eq=False)
class QFilter:
    """Q-filter shape of (7)–(8): Q(s) = (c_k (τs)^k + … + c_0) / ((τs)^l + a_{l-1}(τs)^{l-1} + … + a_0).

    Parameters
    ----------
    a : sequence of float
        a_0 … a_{l−1}; s^l + a_{l−1}s^{l−1} + … + a_0 must be Hurwitz.
    c : sequence of float
        c_0 … c_k with c_0 = a_0 (Q(0) = 1) and k < l.
    """

    a: np.ndarray
    c: np.ndarray

    def __post_init__(self):
        a = _finite_array("qfilter.a", self.a, 1)
        c = _finite_array("qfilter.c", self.c, 1)
        if a.size < 1:
            raise ModelError("qfilter.a", "needs at least one coefficient (l >= 1)")
        if c.size < 1:
            raise ModelError("qfilter.c", "needs at least one coefficient (c_0)")
        if c.size > a.size:
            raise ModelError("qfilter.c", f"numerator degree k = {c.size - 1} must be below the order l = {a.size}")
        if not math.isclose(c[0], a[0], rel_tol=1e-12, abs_tol=0.0):
            raise ModelError("qfilter.c", f"c[0] must equal a[0] (unity DC gain Q(0) = 1), got c[0] = {_fmt(c[0])} and a[0] = {_fmt(a[0])}")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "c", c)
        _check_hurwitz("qfilter.a", _companion(a), "the Q-filter denominator s^l + a_(l-1) s^(l-1) + ... + a_0")

    @property
    def order(self) -> int:
        """l."""
        return self.a.size

    @property
    def k(self) -> int:
        """Numerator degree k."""
        return self.c.size - 1

    @property
    def relative_degree(self) -> int:
        """l − k."""
        return self.order - self.k

    def A(self, tau: float = 1.0) -> np.ndarray:
        """A_q(τ) of (7): companion matrix with last row −a_i / τ^(l−i)."""
        l = self.order
        return _companion(self.a / tau ** (l - np.arange(l)))

    def B(self) -> np.ndarray:
        """B_q = e_l (a column)."""
        b = np.zeros((self.order, 1))
        b[-1, 0] = 1.0
        return b

    def C(self, tau: float = 1.0) -> np.ndarray:
        """C_q(τ) of (7): row [c_0/τ^l, …, c_k/τ^(l−k), 0, …, 0]."""
        l = self.order
        row = np.zeros((1, l))
        row[0, : self.c.size] = self.c / tau ** (l - np.arange(self.c.size))
        return row


@dataclass(frozen=True, eq=False)
class Unmodeled:
    """Neglected dynamics (3): τ_v v̇ = A v + B u_v, u = C v, with 0 < τ_v ≤ τ̄_v (Assumption 2).

    Raises
    ------
    ModelError
        If A is not Hurwitz, −C A⁻¹ B ≠ 1, dimensions differ, or ``tau_max <= 0``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    tau_max: float

    def __post_init__(self):
        A = np.asarray(self.A, dtype=float)
        if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < 1:
            raise ModelError("unmodeled.A", f"must be a square m x m list of rows with m >= 1, got shape {A.shape}")
        m = A.shape[0]
        object.__setattr__(self, "A", _finite_array("unmodeled.A", A, 2, (m, m)))
        for key in ("B", "C"):
            arr = _finite_array(f"unmodeled.{key}", getattr(self, key), 1)
            if arr.size != m:
                raise ModelError(f"unmodeled.{key}", f"must have length m = {m} (the size of unmodeled.A), got {arr.size}")
            object.__setattr__(self, key, arr)
        _check_hurwitz("unmodeled.A", self.A, "A_v (Assumption 2)")
        dc = float(-self.C @ np.linalg.solve(self.A, self.B))
        if not math.isclose(dc, 1.0, rel_tol=DC_GAIN_RTOL, abs_tol=DC_GAIN_RTOL):
            raise ModelError("unmodeled", f"DC gain -C A^-1 B must be 1 (Assumption 2), got {dc:.6g}; "
                                          "fold the gain into the plant's g and rescale C")
        try:
            t = float(self.tau_max)
        except (TypeError, ValueError) as exc:
            raise ModelError("unmodeled.tau_max", f"must be a number, got {self.tau_max!r}") from exc
        if not math.isfinite(t) or t <= 0:
            raise ModelError("unmodeled.tau_max", f"the bound tau_v_bar must be a finite positive number, got {self.tau_max!r}")
        object.__setattr__(self, "tau_max", t)

    @property
    def m(self) -> int:
        return self.A.shape[0]


# --------------------------------------------------------------------------- the loop


@dataclass(frozen=True, eq=False)
class DOBLoop:
    """A disturbance-observer loop of the paper's class (1)–(9).

    Parameters
    ----------
    plant : PlantBox
    nominal : NominalModel
    controller : Controller
    qfilter : QFilter
    unmodeled : Unmodeled
    actual : PlantPoint, optional
        One plant inside the box (used by simulation and as the default plant point).
    name : str
    source : str
        Where the loop came from (a config path or ``"builtin:paper"``); recorded in certificates.

    Raises
    ------
    ModelError
        On ν mismatches between plant and nominal, l − k < ν, an actual plant outside the
        box, or a nominal closed loop (4)+(5) that is not exponentially stable (Assumption 3).

    Examples
    --------
    >>> import dobcert
    >>> loop = dobcert.examples.paper()
    >>> loop.n_states, [p.name for p in loop.plant.parameters]
    (8, ['g', 'F2[1]'])
    """

    plant: PlantBox
    nominal: NominalModel
    controller: Controller
    qfilter: QFilter
    unmodeled: Unmodeled
    actual: PlantPoint | None = None
    name: str = "unnamed loop"
    source: str = "python"

    def __post_init__(self):
        nu = self.plant.nu
        if self.nominal.nu != nu:
            raise ModelError("nominal.F2", f"must have length nu = {nu} (the plant's relative degree), got {self.nominal.nu}")
        if self.qfilter.relative_degree < nu:
            raise ModelError("qfilter", f"relative degree l - k = {self.qfilter.relative_degree} must be at least nu = {nu}; "
                                        "lengthen a or shorten c")
        if self.actual is not None:
            for key, n in (("F1", self.plant.nz), ("F2", nu), ("G", self.plant.nz)):
                if getattr(self.actual, key).size != n:
                    raise ModelError(f"plant.actual.{key}", f"must have length {n}, got {getattr(self.actual, key).size}")
            bad = self.plant.contains(self.actual)
            if bad is not None:
                raise ModelError(f"plant.actual.{bad}", "the actual plant lies outside the plant box; widen the box or move the point")
        from .assembly import nominal_closed_loop  # local import: assembly depends on this module

        alpha = spectral_abscissa(nominal_closed_loop(self)[0])
        if alpha >= -HURWITZ_TOL:
            raise ModelError("controller", f"the nominal closed loop (4)+(5) must be exponentially stable (Assumption 3); "
                                           f"its spectral abscissa is {alpha:.6g}. Redesign the controller for the nominal model")

    # ---- sizes
    @property
    def tau_v_max(self) -> float:
        """τ̄_v."""
        return self.unmodeled.tau_max

    @property
    def n_slow(self) -> int:
        """dim X = h + n + (n̄ − ν)."""
        return self.controller.h + self.plant.n + self.nominal.nz

    @property
    def n_states(self) -> int:
        """Closed-loop order h + n + (n̄ − ν) + 2l + m."""
        return self.n_slow + 2 * self.qfilter.order + self.unmodeled.m

    # ---- plants
    def default_point(self) -> PlantPoint:
        """The actual plant if given, else the box centre."""
        return self.actual if self.actual is not None else self.plant.center()

    def point(self, plant: Mapping[str, object] | PlantPoint | None = None) -> PlantPoint:
        """Plant point from a partial mapping; missing keys come from :meth:`default_point`."""
        return self.plant.make_point(plant, self.default_point())

    def with_tau_v_max(self, tau_max: float) -> "DOBLoop":
        """Copy with another τ̄_v."""
        u = self.unmodeled
        return _replace(self, unmodeled=Unmodeled(A=u.A, B=u.B, C=u.C, tau_max=tau_max))

    def fingerprint(self) -> str:
        """SHA-256 of every matrix and bound of the loop (not of its name or source)."""
        h = hashlib.sha256()
        parts = [self.plant.nu, self.plant.g, self.plant.F1, self.plant.F2, self.plant.G, self.plant.S,
                 self.nominal.g, self.nominal.F1, self.nominal.F2, self.nominal.G, self.nominal.S,
                 self.controller.A, self.controller.B, self.controller.C, self.controller.E,
                 self.controller.D, self.controller.H, self.qfilter.a, self.qfilter.c,
                 self.unmodeled.A, self.unmodeled.B, self.unmodeled.C, self.unmodeled.tau_max]
        for p in parts:
            arr = np.ascontiguousarray(np.asarray(p, dtype=float))
            h.update(str(arr.shape).encode())
            h.update(arr.tobytes())
        return h.hexdigest()


def _replace(obj, **changes):
    import dataclasses

    return dataclasses.replace(obj, **changes)


def as_points(loop: DOBLoop, plants: Sequence | None) -> list[PlantPoint]:
    """Normalise ``None`` / a mapping / a sequence of mappings into plant points."""
    if plants is None:
        return [loop.default_point()]
    if isinstance(plants, (Mapping, PlantPoint)):
        return [loop.point(plants)]
    return [loop.point(p) for p in plants]
