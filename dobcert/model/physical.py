"""A plant whose coefficients are expressions in physical parameters.

For 1/(J s² + b s) with J ∈ [0.8, 1.2], b ∈ [0.05, 0.2] the normal form (1)–(2) is
g = 1/J, F2 = [0, −b/J]: rational in (J, b), so the image of the physical box in the
coefficient space is curved, and the coefficient box [1/1.2, 1/0.8] × [−0.25, −0.04]
holds plants that do not exist. :class:`PhysicalPlant` keeps the physical box:

* its ``parameters`` are the physical ones (J, b), its ``vertices``, ``center`` and
  sampled points are images of physical points (:class:`PhysicalPoint`, which carries
  its J and b), and ``narrowed``/``scaled`` act on the physical box;
* :meth:`PhysicalPlant.enclosure` is a normal-form :class:`~dobcert.model.plant.PlantBox`
  that contains the image of the physical box, computed rigorously: exact interval
  arithmetic in rationals over the expression trees (:mod:`dobcert.model.expressions`)
  on each cell of a grid of the box, through the map of the plant's form
  (:mod:`dobcert.model.physical_forms`: num/den, linear in the normalised denominator,
  or normal-form entries written as expressions), the hull over the cells, then one
  outward rounding to floats (docs/theory.md, §"Physical parameters", (P1)–(P3)).

The LMI machinery never sees the curved set: it certifies enclosures
(:func:`coefficient_loop`), and the box partition splits the *physical* box, so the
union of the enclosures of the leaves covers the image and shrinks towards it as the
leaves shrink (:mod:`dobcert.certificates.partition`).

The zeros do not vary (S is fixed): a numerator k·n(s) with every entry a number, or a
single entry (a gain) that may be an expression; in the normal form, S of numbers.

Examples
--------
>>> from dobcert.model.expressions import Real
>>> J, b = Real("J", 0.8, 1.2), Real("b", 0.05, 0.2)
>>> p = PhysicalPlant.from_coefficients([1.0], [J, b, 0.0])
>>> [q.name for q in p.parameters], p.nu
(['J', 'b'], 2)
>>> p.enclosure().g.tolist(), p.enclosure().F2.tolist()
([[0.8333333333333333, 1.25]], [[-0.0, 0.0], [-0.25, -0.041666666666666664]])
>>> p.make_point({"J": 1.0, "b": 0.1}).F2.tolist()
[-0.0, -0.1]
>>> q = PhysicalPlant.from_normal_form(nu=2, g=1 / J, F2=[0.0, -b / J])   # the same plant, in normal form
>>> q.enclosure().g.tolist() == p.enclosure().g.tolist(), q.make_point({"J": 1.0, "b": 0.1}).F2.tolist()
(True, [0.0, -0.1])
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Mapping, Sequence, TypeGuard

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.model.expressions import Real, outward
from dobcert.model.physical_forms import NormalFormExprs, TransferExprs
from dobcert.model.plant import PlantBox, PlantPoint, UncertainParameter

__all__ = ["PhysicalPlant", "PhysicalPoint", "coefficient_loop", "is_physical", "enclosure_text"]

#: Most cells of the grid on which an enclosure is evaluated (docs/theory.md (P2)): N^p <= this.
ENCLOSURE_CELLS = 81
#: Relative tolerance with which a normal-form entry given beside physical values must agree with them.
AGREE_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class PhysicalPoint(PlantPoint):
    """A plant point that is the image of a physical point; ``values`` are its (name, value) pairs."""

    values: tuple = ()

    def to_dict(self) -> dict:
        """The physical values first, then g, F1, F2, G (for JSON and witnesses)."""
        return {**dict(self.values), **super().to_dict()}


def is_physical(plant: Any) -> TypeGuard["PhysicalPlant"]:
    """Is ``plant`` a :class:`PhysicalPlant`? (The one test of the plant's kind for physical
    parameters; a type guard, so the checker knows the plant's methods after it.)"""
    return isinstance(plant, PhysicalPlant)


def enclosure_text(plant: "PhysicalPlant") -> str:
    """One line saying which normal-form box stands for the physical box (for outputs computed over it).

    Examples
    --------
    >>> from dobcert.model.expressions import Real
    >>> enclosure_text(PhysicalPlant.from_coefficients([1.0], [Real("J", 0.8, 1.2), Real("b", 0.05, 0.2), 0.0]))
    'g in [0.833333, 1.25], F2[1] in [-0.25, -0.0416667] (the rigorous enclosure of J in [0.8, 1.2], b in [0.05, 0.2])'
    """
    enc = ", ".join(f"{p.name} in [{p.lo:.6g}, {p.hi:.6g}]" for p in plant.enclosure().parameters)
    box = ", ".join(f"{p.name} in [{p.lo:.6g}, {p.hi:.6g}]" for p in plant.declared)
    return f"{enc or 'no uncertain entry'} (the rigorous enclosure of {box})"


def coefficient_loop(loop):
    """``loop`` with a physical plant replaced by its normal-form enclosure (else ``loop`` itself).

    The enclosure contains every plant of the physical box (:meth:`PhysicalPlant.enclosure`),
    so a certificate for the returned loop covers the physical loop. This is the one way
    the layers above the model see a physical plant in normal-form coordinates: every
    function that builds the descriptor form (27), its θ box or vertex data from a loop
    calls it first (:func:`dobcert.systems.descriptor.descriptor`,
    :func:`dobcert.systems.error.error_system`, :meth:`dobcert.lmi.structure.LoopData.from_loop`,
    the certifier, the samplers' θ maps); the physical names stay on the loop itself."""
    if not is_physical(loop.plant):
        return loop
    box = loop.plant.enclosure()
    actual = loop.actual if loop.actual is not None and box.contains(loop.actual, rtol=0.0) is None else None
    return dataclasses.replace(loop, plant=box, actual=actual)


@dataclass(frozen=True, eq=False)
class PhysicalPlant:
    """The plant whose coefficients are expressions in physical parameters, over their box.

    Build it with :meth:`from_coefficients` (num/den of numbers, :class:`~dobcert.model.expressions.Real`
    and :class:`~dobcert.model.expressions.Expr`; also ``UncertainTF(num, den).to_box()``
    with such entries) or :meth:`from_normal_form` (g, F1, F2, G of such entries, S fixed).

    Parameters
    ----------
    form : TransferExprs or NormalFormExprs
        The map from the parameters to the normal form (:mod:`dobcert.model.physical_forms`).
    declared : tuple of Real
        The physical parameters with their current intervals (the physical box).

    Raises
    ------
    ModelError
        Naming the ``plant.*`` entry: zeros that vary, a non-minimum-phase zero, a relative
        degree below 1, a leading denominator coefficient or a divisor whose enclosure
        contains 0, a gain g that is not positive over the box; ``parameters.NAME`` for a
        parameter used but not declared.
    """

    form: TransferExprs | NormalFormExprs
    declared: tuple
    _enclosure: PlantBox = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.form, (TransferExprs, NormalFormExprs)):
            raise ModelError("plant", f"form must be TransferExprs or NormalFormExprs, got {type(self.form).__name__}")
        names = [p.name for p in self.declared]
        if len(set(names)) != len(names):
            raise ModelError("parameters", f"parameter names must be distinct, got {names}")
        for key, e in self.form.entries():
            for used in e.names():
                if used not in names:
                    raise ModelError(key, f"uses the parameter {used!r}, which is not declared "
                                          f"(declared: {', '.join(names) or 'none'})")
        object.__setattr__(self, "_enclosure", self._enclose(self.box_exact()))

    # ---- construction
    @classmethod
    def _collect(cls, form, parameters: Sequence[Real]) -> "PhysicalPlant":
        found: dict[str, Real] = {p.name: p for p in parameters}
        for _, e in form.entries():
            for p in e.parameters():
                found.setdefault(p.name, p)
        return cls(form=form, declared=tuple(found.values()))

    @classmethod
    def from_coefficients(cls, num: Sequence, den: Sequence, parameters: Sequence[Real] = ()) -> "PhysicalPlant":
        """From coefficient lists of numbers, Reals and Exprs (highest power first); the
        parameters are those the entries use, plus ``parameters`` (e.g. narrowed ones)."""
        return cls._collect(TransferExprs.build(num, den), parameters)

    @classmethod
    def from_normal_form(cls, nu: int, g: Any, F1: Sequence = (), F2: Sequence = (), G: Sequence = (), S: Any = (),
                         parameters: Sequence[Real] = ()) -> "PhysicalPlant":
        """From the normal form (1)–(2) with entries numbers, Reals or Exprs (S numbers).

        Examples
        --------
        >>> from dobcert.model.expressions import Real
        >>> J, b = Real("J", 0.8, 1.2), Real("b", 0.05, 0.2)
        >>> p = PhysicalPlant.from_normal_form(nu=2, g=1 / J, F2=[0.0, -b / J])
        >>> p.enclosure().F2.tolist() == PhysicalPlant.from_coefficients([1.0], [J, b, 0.0]).enclosure().F2.tolist()
        True
        """
        return cls._collect(NormalFormExprs.build(nu, g, F1, F2, G, S), parameters)

    # ---- the box
    def box_exact(self) -> dict:
        """The physical box as name → (Fraction lo, Fraction hi)."""
        return {p.name: (Fraction(p.lo), Fraction(p.hi)) for p in self.declared}

    @property
    def parameters(self) -> tuple[UncertainParameter, ...]:
        """The physical parameters (``field`` is ``"physical"``, ``index`` their position)."""
        return tuple(UncertainParameter(p.name, "physical", j, p.lo, p.hi) for j, p in enumerate(self.declared))

    @property
    def nu(self) -> int:
        return self.form.nu

    @property
    def nz(self) -> int:
        return self.form.nz

    @property
    def n(self) -> int:
        return self.nu + self.nz

    @property
    def S(self) -> np.ndarray:
        return self.form.S

    g = property(lambda self: self._enclosure.g, doc="g's interval in the enclosure (contains g over the box).")
    F1 = property(lambda self: self._enclosure.F1, doc="F1's intervals in the enclosure.")
    F2 = property(lambda self: self._enclosure.F2, doc="F2's intervals in the enclosure.")
    G = property(lambda self: self._enclosure.G, doc="G's intervals in the enclosure.")

    def __repr__(self) -> str:
        box = ", ".join(f"{p.name} in [{p.lo:g}, {p.hi:g}]" for p in self.declared)
        shown = ", ".join(f"{k}={v}" for k, v in self.form.to_config().items() if k != "S")
        return f"PhysicalPlant({shown}, {box})"

    # ---- the enclosure
    def _enclose(self, box: dict) -> PlantBox:
        """A PlantBox containing the image of ``box`` (module docstring; docs/theory.md (P1)–(P3)):
        the hull of the (P1)-(P2) enclosures of the N^p congruent cells of ``box``
        (N^p <= :data:`ENCLOSURE_CELLS`; each point of the box lies in a cell), rounded outward."""
        names = list(box)
        n = max(1, int(ENCLOSURE_CELLS ** (1.0 / len(names)) + 1e-9)) if names else 1
        edges = {k: [box[k][0] + (box[k][1] - box[k][0]) * Fraction(i, n) for i in range(n + 1)] for k in names}
        cells = [{k: (edges[k][i], edges[k][i + 1]) for k, i in zip(names, idx)}
                 for idx in itertools.product(range(n), repeat=len(names))]
        self.form.check_cells(box, cells)
        hull: list = []
        for cell in cells:
            ivs = self.form.naive(cell)
            hull = ivs if not hull else [(min(a, c), max(b, d)) for (a, b), (c, d) in zip(hull, ivs)]

        def rnd(ivs: list) -> list:
            return [a if a == b else (a, b) for a, b in (outward(iv) for iv in ivs)]

        nz, nu = self.nz, self.nu
        ge = outward(hull[0])
        return PlantBox(nu=nu, g=ge if ge[0] < ge[1] else ge[0], F1=rnd(hull[1:1 + nz]),  # type: ignore[arg-type]
                        F2=rnd(hull[1 + nz:1 + nz + nu]), G=rnd(hull[1 + nz + nu:]), S=self.S)  # type: ignore[arg-type]

    def enclosure(self, box: Mapping[str, tuple[float, float]] | None = None) -> PlantBox:
        """A normal-form box containing every plant of the physical box (or of ``box``, a
        sub-box given as name → (lo, hi)), rigorously (docs/theory.md (P1)–(P3))."""
        if box is None:
            return self._enclosure
        return self._enclose({n: (Fraction(lo), Fraction(hi)) for n, (lo, hi) in box.items()})

    # ---- points
    def values_of(self, values: Mapping[str, Any] | None = None) -> dict[str, float]:
        """A full physical point: ``values`` (checked names) completed by the nominal values."""
        values = dict(values or {})
        names = {p.name for p in self.declared}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ModelError("plant", f"unknown parameter(s) {unknown}; the plant's parameters are {sorted(names)}")
        return {p.name: float(values.get(p.name, p.nominal)) for p in self.declared}

    def point(self, values: Mapping[str, Any] | None = None) -> PhysicalPoint:
        """The exact image of a physical point (missing names at their nominal values), rounded once."""
        v = self.values_of(values)
        nz, nu = self.nz, self.nu
        x = [float(c) for c in self.form.exact(v)]
        return PhysicalPoint(g=x[0], F1=np.array(x[1:1 + nz]), F2=np.array(x[1 + nz:1 + nz + nu]),
                             G=np.array(x[1 + nz + nu:]), values=tuple(v.items()))

    def point_from_fraction(self, frac: Mapping[str, float] | None = None) -> PhysicalPoint:
        """The plant at fractions in [0, 1] of each parameter's range (missing → the nominal value)."""
        frac = dict(frac or {})
        unknown = sorted(set(frac) - {p.name for p in self.declared})
        if unknown:
            raise ModelError("plant", f"unknown parameter(s) {unknown}; known: {[p.name for p in self.declared]}")
        return self.point({p.name: p.lo + frac[p.name] * (p.hi - p.lo) for p in self.declared if p.name in frac})

    def center(self) -> PhysicalPoint:
        """The plant at the nominal point of the physical box (the centre the margin scales about)."""
        return self.point()

    def vertices(self) -> list[PhysicalPoint]:
        """The images of the 2^p vertices of the physical box, in binary order."""
        names = [p.name for p in self.declared]
        return [self.point_from_fraction(dict(zip(names, bits)))
                for bits in itertools.product((0.0, 1.0), repeat=len(names))]

    def edge_points(self, per_edge: int = 1) -> list[PhysicalPoint]:
        """``per_edge`` evenly spaced interior points on each edge of the physical box."""
        names, out = [p.name for p in self.declared], []
        ts = [(i + 1) / (per_edge + 1) for i in range(per_edge)]
        for j in range(len(names)):
            others = [n for i, n in enumerate(names) if i != j]
            for bits in itertools.product((0.0, 1.0), repeat=len(others)):
                for t in ts:
                    out.append(self.point_from_fraction({**dict(zip(others, bits)), names[j]: t}))
        return out

    def theta(self, point: PlantPoint) -> np.ndarray:
        """The physical values of ``point`` (a :class:`PhysicalPoint`), in parameter order."""
        if not isinstance(point, PhysicalPoint):
            raise ModelError("plant", "this plant point carries no physical values; give it by the parameters "
                                      f"{', '.join(p.name for p in self.declared)}")
        v = dict(point.values)
        return np.array([v[p.name] for p in self.declared])

    def contains(self, point: PlantPoint, rtol: float = 1e-12) -> str | None:
        """None if ``point`` is the image of a point of the physical box (else the first name outside, or ``family``)."""
        if not isinstance(point, PhysicalPoint):
            return "family"
        v = dict(point.values)
        for p in self.declared:
            x = v.get(p.name)
            tol = rtol * max(1.0, abs(p.lo), abs(p.hi))
            if x is None or not p.lo - tol <= x <= p.hi + tol:
                return p.name
        return None

    def make_point(self, values: Mapping[str, object] | PlantPoint | None, default: PlantPoint | None = None) -> PlantPoint:
        """A plant point from physical values (``{"J": 1.0, "b": 0.1}``; missing ones from ``default``
        or the nominal point), or from g, F1, F2, G alone (a point of the enclosure, not
        necessarily of the physical family). Given both, the normal-form entries must
        agree with the physical values (as a witness's ``plant`` does)."""
        if isinstance(values, PlantPoint):
            return values
        values = dict(values or {})
        names = {p.name for p in self.declared}
        phys = {k: v for k, v in values.items() if k in names}
        rest = {k: v for k, v in values.items() if k not in names}
        unknown = sorted(set(rest) - {"g", "F1", "F2", "G"})
        if unknown:
            raise ModelError("plant", f"unknown key(s) {unknown}; a plant point has the parameters "
                                      f"{', '.join(p.name for p in self.declared)} (or g, F1, F2, G)")
        if not phys and rest:
            base = default or self.center()
            return self._enclosure.make_point(rest, PlantPoint(g=base.g, F1=base.F1, F2=base.F2, G=base.G))
        start = dict(default.values) if isinstance(default, PhysicalPoint) else {}
        for k, v in phys.items():
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
                raise ModelError(f"plant.{k}", f"must be a finite number, got {v!r}")
        pt = self.point({**start, **{k: float(v) for k, v in phys.items()}})  # type: ignore[arg-type]
        for k, v in rest.items():
            want, got = np.atleast_1d(np.asarray(v, dtype=float)), np.atleast_1d(getattr(pt, k))
            if want.shape != got.shape or not np.allclose(want, got, rtol=AGREE_RTOL, atol=AGREE_RTOL):
                raise ModelError(f"plant.{k}", f"{want.tolist()} disagrees with the physical values given "
                                               f"(which give {got.tolist()}); give one or the other")
        return pt

    # ---- sub-boxes and scaling
    def _with(self, declared: Sequence[Real]) -> "PhysicalPlant":
        return PhysicalPlant(form=self.form, declared=tuple(declared))

    def narrowed(self, box: Mapping[str, tuple[float, float]]) -> "PhysicalPlant":
        """The plant over the physical sub-box ``box`` (name → (lo, hi), inside the current box)."""
        pars = {p.name: p for p in self.declared}
        for name, (lo, hi) in box.items():
            if name not in pars:
                raise ModelError("box", f"unknown parameter {name!r}; known: {sorted(pars)}")
            p = pars[name]
            if not (p.lo <= lo < hi <= p.hi):
                raise ModelError(f"box.{name}", f"must be an interval inside [{p.lo:g}, {p.hi:g}], got [{lo:g}, {hi:g}]")
        return self._with([p.with_interval(*box[p.name]) if p.name in box else p for p in self.declared])

    def scaled(self, k: float) -> "PhysicalPlant":
        """The physical box scaled by ``k`` about its nominal point: [n − k(n − lo), n + k(hi − n)].

        Raises ModelError when a declared min/max would be crossed (the parameter's check)."""
        k = float(k)
        return self._with([p.with_interval(p.nominal - k * (p.nominal - p.lo), p.nominal + k * (p.hi - p.nominal),
                                           p.nominal) for p in self.declared])

    def scale_limit(self) -> float:
        """Supremum of the scales at which no declared min/max is crossed (inf if none is declared)."""
        out = float("inf")
        for p in self.declared:
            if p.min is not None and p.nominal > p.lo:
                out = min(out, (p.nominal - p.min) / (p.nominal - p.lo))
            if p.max is not None and p.hi > p.nominal:
                out = min(out, (p.max - p.nominal) / (p.hi - p.nominal))
        return out

    @property
    def scale_limit_reason(self) -> str:
        """Which declared bound :meth:`scale_limit` is (e.g. ``b reaches its declared min 0``)."""
        k, out = self.scale_limit(), "no declared bound"
        for p in self.declared:
            if p.min is not None and p.nominal > p.lo and (p.nominal - p.min) / (p.nominal - p.lo) == k:
                return f"{p.name} reaches its declared min {p.min:g}, parameters.{p.name}"
            if p.max is not None and p.hi > p.nominal and (p.max - p.nominal) / (p.hi - p.nominal) == k:
                return f"{p.name} reaches its declared max {p.max:g}, parameters.{p.name}"
        return out

    def split_index(self, allowed: Sequence[int]) -> int:
        """The parameter whose halving shrinks the enclosure most (the largest of the two
        halves' enclosures, widths relative to this box's enclosure, summed)."""
        base = self._enclosure
        widths = [np.maximum(getattr(base, k)[:, 1] - getattr(base, k)[:, 0], 1e-300) for k in ("g", "F1", "F2", "G")]

        def size(pb: PlantBox) -> float:
            return float(sum(np.sum((getattr(pb, k)[:, 1] - getattr(pb, k)[:, 0]) / w)
                             for k, w in zip(("g", "F1", "F2", "G"), widths)))

        def score(j: int) -> float:
            p = self.declared[j]
            m = (p.lo + p.hi) / 2
            box = {q.name: (q.lo, q.hi) for q in self.declared}
            halves = [{**box, p.name: (p.lo, m)}, {**box, p.name: (m, p.hi)}]
            return max(size(self.enclosure(h)) for h in halves)

        return min(allowed, key=lambda j: (score(j), j))

    def fingerprint_arrays(self) -> tuple:
        """Every array that defines the plant: the enclosure, the physical box and the expressions' text."""
        text = ";".join([self.form.text(), ",".join(p.name for p in self.declared)]).encode()
        box = np.array([[p.lo, p.hi, p.nominal, np.nan if p.min is None else p.min, np.nan if p.max is None else p.max]
                        for p in self.declared])
        e = self._enclosure
        return (e.g, e.F1, e.F2, e.G, e.S, np.nan_to_num(box, nan=-1e308), np.frombuffer(text, dtype=np.uint8))

    def to_config(self) -> dict:
        """``{"parameters": ..., "num": ..., "den": ...}`` (or the normal-form keys) in the TOML layout."""
        return {"parameters": {p.name: p.to_config() for p in self.declared}, **self.form.to_config()}
