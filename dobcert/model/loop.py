"""The disturbance-observer loop: validated, immutable descriptions of the paper's class.

Implements the objects of Joo (2024), equations (1)–(9), as restored in
``docs/theory.md`` §1:

* :class:`PlantBox` (in :mod:`dobcert.model.plant`) — the uncertain plant (1)–(2) in normal form, with g and every
  entry of F1, F2, G a number or an interval (a box; Assumption 1);
* :class:`PlantPoint` (in :mod:`dobcert.model.plant`) — one plant inside the box;
* :class:`NominalModel` — the nominal model (4);
* :class:`Controller` — the outer-loop controller (5);
* :class:`QFilter` — the Q-filter shape of (7)–(8);
* :class:`Unmodeled` — the neglected dynamics (3) with the bound τ̄_v (Assumption 2);
* :class:`DOBLoop` — all of them together, checked for Assumption 3 and l − k ≥ ν.

Each class checks itself when built and raises :class:`~dobcert.core.exceptions.ModelError`
naming the field. Arrays are stored as read-only copies, so a loop never changes and
never shares memory with the caller's arguments.

Examples
--------
>>> from dobcert.model.loop import QFilter
>>> QFilter(a=(1.0, 2.0), c=(1.0,)).order, QFilter(a=(1.0, 2.0), c=(1.0,)).relative_degree
(2, 2)
>>> QFilter(a=(1.0, 2.0), c=(2.0,))
Traceback (most recent call last):
...
dobcert.core.exceptions.ModelError: qfilter.c: c[0] must equal a[0] (unity DC gain Q(0) = 1), got c[0] = 2 and a[0] = 1
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.serial import jsonable
from dobcert.core.text import format_number
from dobcert.core.validate import (  # noqa: F401
    DC_GAIN_RTOL,
    check_hurwitz,
    check_name,
    check_time_constant,
    companion_matrix,
    finite_array,
    spectral_abscissa,
)
from dobcert.model.affine import AffinePlantBox
from dobcert.model.normal_form import nominal_closed_loop
from dobcert.model.plant import PlantBox, PlantPoint, UncertainParameter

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
    "resolve_tau_v_max",
]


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
            object.__setattr__(self, key, finite_array(f"nominal.{key}", getattr(self, key), 1))
        nz = self.F1.size
        if self.G.size != nz:
            raise ModelError("nominal.G", f"must have the same length as nominal.F1 (n_bar-nu = {nz}), got {self.G.size}")
        object.__setattr__(self, "S", finite_array("nominal.S", self.S, 2, (nz, nz)))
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
        object.__setattr__(self, "A", finite_array("controller.A", self.A, 2, (h, h)))
        for key in ("B", "C", "E"):
            arr = finite_array(f"controller.{key}", getattr(self, key), 1)
            if arr.size != h:
                raise ModelError(f"controller.{key}", f"must have length h = {h} (the size of controller.A), got {arr.size}")
            object.__setattr__(self, key, arr)

    @property
    def h(self) -> int:
        return self.A.shape[0]


def _q_order_hint(q: "QFilter", nu: int) -> str:
    """Why Q is refused and what to write: relative degree l − k ≥ ν, so l ≥ k + ν, with a template."""
    need = q.k + nu
    binom = [float(math.comb(nu, i)) for i in range(nu)]   # (s + 1)^nu, ascending, leading 1 dropped
    tmpl = f"a = {binom}, c = [1.0] (Q = 1/(tau_q s + 1)^{nu})"
    keep = "" if q.k == 0 else f" (or keep your c, k = {q.k}, and give a {need} coefficients)"
    return (f"Q's relative degree l - k = {q.order} - {q.k} = {q.relative_degree} is below nu = {nu} (the plant's "
            f"relative degree); the loop needs a Q of order l >= k + nu = {need}, i.e. a with at least {need} "
            f"coefficients for c = {q.c.tolist()}: e.g. {tmpl}{keep}")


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
        a = finite_array("qfilter.a", self.a, 1)
        c = finite_array("qfilter.c", self.c, 1)
        if a.size < 1:
            raise ModelError("qfilter.a", "needs at least one coefficient (l >= 1)")
        if c.size < 1:
            raise ModelError("qfilter.c", "needs at least one coefficient (c_0)")
        if c.size > a.size:
            raise ModelError("qfilter.c", f"numerator degree k = {c.size - 1} must be below the order l = {a.size}")
        if not math.isclose(c[0], a[0], rel_tol=1e-12, abs_tol=0.0):
            raise ModelError("qfilter.c", f"c[0] must equal a[0] (unity DC gain Q(0) = 1), "
                                          f"got c[0] = {format_number(c[0])} and a[0] = {format_number(a[0])}")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "c", c)
        check_hurwitz("qfilter.a", companion_matrix(a), "the Q-filter denominator s^l + a_(l-1) s^(l-1) + ... + a_0")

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
        return companion_matrix(self.a / tau ** (l - np.arange(l)))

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
        object.__setattr__(self, "A", finite_array("unmodeled.A", A, 2, (m, m)))
        for key in ("B", "C"):
            arr = finite_array(f"unmodeled.{key}", getattr(self, key), 1)
            if arr.size != m:
                raise ModelError(f"unmodeled.{key}", f"must have length m = {m} (the size of unmodeled.A), got {arr.size}")
            object.__setattr__(self, key, arr)
        check_hurwitz("unmodeled.A", self.A, "A_v (Assumption 2)")
        dc = float(-self.C @ np.linalg.solve(self.A, self.B))
        if not math.isclose(dc, 1.0, rel_tol=DC_GAIN_RTOL, abs_tol=DC_GAIN_RTOL):
            raise ModelError("unmodeled", f"DC gain -C A^-1 B must be 1 (Assumption 2), got {dc:.6g}; "
                                          "fold the gain into the plant's g and rescale C")
        # the bound tau_v_bar: a number (not a bool or a string) within the model's time-constant limits
        object.__setattr__(self, "tau_max", check_time_constant("unmodeled.tau_max", self.tau_max))

    @property
    def m(self) -> int:
        return self.A.shape[0]


# --------------------------------------------------------------------------- the loop


@dataclass(frozen=True, eq=False)
class DOBLoop:
    """A disturbance-observer loop of the paper's class (1)–(9).

    Parameters
    ----------
    plant : PlantBox or AffinePlantBox
        A box of independent entries, or the exact affine family of a transfer function
        with interval coefficients (:mod:`dobcert.model.transfer`).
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

    plant: PlantBox | AffinePlantBox
    nominal: NominalModel
    controller: Controller
    qfilter: QFilter
    unmodeled: Unmodeled
    actual: PlantPoint | None = None
    name: str = "unnamed loop"
    source: str = "python"

    def __post_init__(self):
        check_name("name", self.name)  # one printable line, so it prints safely and to_toml loads back
        nu = self.plant.nu
        if self.nominal.nu != nu:
            raise ModelError("nominal.F2", f"must have length nu = {nu} (the plant's relative degree), got {self.nominal.nu}")
        if self.qfilter.relative_degree < nu:
            raise ModelError("qfilter", _q_order_hint(self.qfilter, nu))
        if self.actual is not None:
            for key, n in (("F1", self.plant.nz), ("F2", nu), ("G", self.plant.nz)):
                if getattr(self.actual, key).size != n:
                    raise ModelError(f"plant.actual.{key}", f"must have length {n}, got {getattr(self.actual, key).size}")
            bad = self.plant.contains(self.actual)
            if bad is not None:
                raise ModelError(f"plant.actual.{bad}",
                                 "the actual plant lies outside the plant box; widen the box or move the point")
        alpha = spectral_abscissa(nominal_closed_loop(self)[0])
        if not alpha < 0:  # the rounding-safe sign (dobcert.core.spectra)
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

    def to_dict(self) -> dict:
        """JSON-ready summary: dimensions, uncertain parameters, vertices, τ̄_v, nominal poles (4)+(5).

        The config file form (which :func:`dobcert.load` reads back) is
        :func:`dobcert.model.config.loop_to_dict`.
        """
        poles = np.linalg.eigvals(nominal_closed_loop(self)[0])
        return jsonable({
            "name": self.name, "source": self.source, "fingerprint": self.fingerprint(),
            "dimensions": {"nu": self.plant.nu, "n": self.plant.n, "n_bar": self.nominal.nz + self.plant.nu,
                           "h": self.controller.h, "l": self.qfilter.order, "k": self.qfilter.k,
                           "m": self.unmodeled.m, "states": self.n_states},
            "uncertain": [{"name": p.name, "lo": p.lo, "hi": p.hi} for p in self.plant.parameters],
            "vertices": len(self.plant.vertices()),
            "tau_v_max": self.tau_v_max,
            "nominal_poles": [[float(z.real), float(z.imag)] for z in sorted(poles, key=lambda z: (z.real, z.imag))],
            "actual": None if self.actual is None else self.actual.to_dict(),
        })

    def __repr__(self) -> str:
        unc = ", ".join(f"{p.name} in [{p.lo:g}, {p.hi:g}]" for p in self.plant.parameters) or "no uncertainty"
        return (f"DOBLoop({self.name!r}, nu={self.plant.nu}, {self.n_states} states, {unc}, "
                f"tau_v_max={self.tau_v_max:g}, source={self.source!r})")

    def to_toml(self) -> str:
        """The loop as TOML text in the config layout; :func:`dobcert.load` reads it back to the same loop.

        Examples
        --------
        >>> import dobcert
        >>> loop = dobcert.examples.paper()
        >>> dobcert.model.config.loads(loop.to_toml()).fingerprint() == loop.fingerprint()
        True
        """
        from dobcert.model.dump import dumps

        return dumps(self)

    def to_control(self, plant_point: Any = None, *, tau_q: float, tau_v: float | None = None) -> Any:
        """The closed loop at one plant as a ``control.StateSpace``, inputs (y_r, d), outputs (y, e).

        Forwards to :func:`dobcert.systems.control.to_control` (the systems layer builds
        the realization; this method is the python-control-style convenience, imported
        only when called).

        Examples
        --------
        >>> import dobcert
        >>> dobcert.examples.paper().to_control(tau_q=0.1).input_labels
        ['y_r', 'd']
        """
        from dobcert.systems.control import to_control

        return to_control(self, plant_point, tau_q=tau_q, tau_v=tau_v)

    def fingerprint(self) -> str:
        """SHA-256 of every matrix and bound of the loop (not of its name or source)."""
        h = hashlib.sha256()
        parts = [self.plant.nu, *self.plant.fingerprint_arrays(),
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


def resolve_tau_v_max(loop: DOBLoop, tau_v_max: float | None) -> float:
    """``tau_v_max`` as a float, or the loop's τ̄_v when None; ModelError unless a time constant
    within [MIN_TIME_CONSTANT, MAX_TIME_CONSTANT] (:mod:`dobcert.core.validate`)."""
    return check_time_constant("tau_v_max", loop.tau_v_max if tau_v_max is None else tau_v_max)
