"""A plant whose transfer-function coefficients are expressions in physical parameters.

For 1/(J s² + b s) with J ∈ [0.8, 1.2], b ∈ [0.05, 0.2] the normal form (1)–(2) is
g = 1/J, F2 = [0, −b/J]: rational in (J, b), so the image of the physical box in the
coefficient space is curved, and the coefficient box [1/1.2, 1/0.8] × [−0.25, −0.04]
holds plants that do not exist. :class:`PhysicalPlant` keeps the physical box:

* its ``parameters`` are the physical ones (J, b), its ``vertices``, ``center`` and
  sampled points are images of physical points (:class:`PhysicalPoint`, which carries
  its J and b), and ``narrowed``/``scaled`` act on the physical box;
* :meth:`PhysicalPlant.enclosure` is a normal-form :class:`~dobcert.model.plant.PlantBox`
  that contains the image of the physical box, computed rigorously: exact interval
  arithmetic in rationals over the expression trees (:mod:`dobcert.model.expressions`),
  then a map that is linear in the normalised denominator (polynomial division by the
  fixed numerator, exact), then one outward rounding to floats (docs/theory.md,
  §"Physical parameters", (P1)–(P3)).

The LMI machinery never sees the curved set: it certifies enclosures
(:func:`coefficient_loop`), and the box partition splits the *physical* box, so the
union of the enclosures of the leaves covers the image and shrinks towards it as the
leaves shrink (:mod:`dobcert.certificates.partition`).

The numerator is k·n(s) with n fixed (the zeros do not vary, S is fixed): either every
numerator entry is a number, or the numerator is a single entry (a gain) that may be an
expression.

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
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Mapping, Sequence

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.text import format_number as _fmt
from dobcert.core.validate import check_hurwitz, companion_matrix
from dobcert.model.expressions import Expr, Real, as_expr, outward
from dobcert.model.plant import PlantBox, PlantPoint, UncertainParameter

__all__ = ["PhysicalPlant", "PhysicalPoint", "coefficient_loop", "is_physical"]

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


def is_physical(plant: Any) -> bool:
    """Is ``plant`` a :class:`PhysicalPlant`?"""
    return isinstance(plant, PhysicalPlant)


def coefficient_loop(loop):
    """``loop`` with a physical plant replaced by its normal-form enclosure (else ``loop`` itself).

    The enclosure contains every plant of the physical box (:meth:`PhysicalPlant.enclosure`),
    so a certificate for the returned loop covers the physical loop."""
    if not is_physical(loop.plant):
        return loop
    box = loop.plant.enclosure()
    actual = loop.actual if loop.actual is not None and box.contains(loop.actual, rtol=0.0) is None else None
    return dataclasses.replace(loop, plant=box, actual=actual)


def _divide(a: list, b: list) -> tuple[list, list]:
    """Quotient and remainder of a / b, b monic, ascending coefficients, exact (Fractions or intervals' ends)."""
    a = list(a)
    m = len(b) - 1
    nq = max(len(a) - m, 0)
    q = [Fraction(0)] * nq
    for k in range(nq - 1, -1, -1):
        q[k] = a[k + m]
        for i in range(m + 1):
            a[k + i] -= q[k] * b[i]
    r = (a[:m] + [Fraction(0)] * m)[:m]
    return q, r


def _strip(key: str, entries: list) -> tuple[list, int]:
    k = 0
    while k < len(entries) and entries[k].op == "const" and entries[k].args[0] == 0:
        k += 1
    if k == len(entries):
        raise ModelError(key, "must have a nonzero coefficient")
    return entries[k:], k


@dataclass(frozen=True, eq=False)
class PhysicalPlant:
    """The plant num(s)/den(s) whose coefficients are expressions in physical parameters.

    Build it with :meth:`from_coefficients` (from numbers, :class:`~dobcert.model.expressions.Real`
    and :class:`~dobcert.model.expressions.Expr`), or as ``UncertainTF(num, den).to_box()``
    with such entries.

    Parameters
    ----------
    num, den : tuple of Expr
        Coefficients, highest power first.
    declared : tuple of Real
        The physical parameters with their current intervals (the physical box).

    Raises
    ------
    ModelError
        Naming ``plant.num``/``plant.den``: zeros that vary, a non-minimum-phase zero, a
        relative degree below 1, a leading denominator coefficient whose enclosure
        contains 0, a gain g that is not positive over the box; ``parameters.NAME`` for
        a parameter used but not declared.
    """

    num: tuple
    den: tuple
    declared: tuple
    _enclosure: PlantBox = field(init=False, repr=False)
    _n_asc: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        names = [p.name for p in self.declared]
        if len(set(names)) != len(names):
            raise ModelError("parameters", f"parameter names must be distinct, got {names}")
        for key, entries in (("plant.num", self.num), ("plant.den", self.den)):
            for i, e in enumerate(entries):
                for used in e.names():
                    if used not in names:
                        raise ModelError(f"{key}[{i}]", f"uses the parameter {used!r}, which is not declared "
                                                        f"(declared: {', '.join(names) or 'none'})")
        num, koff = _strip("plant.num", list(self.num))
        den, doff = _strip("plant.den", list(self.den))
        if len(num) > 1 and not all(e.is_constant for e in num):
            bad = next(i for i, e in enumerate(num) if not e.is_constant)
            raise ModelError(f"plant.num[{koff + bad}]", "the zeros must be fixed: give the numerator as numbers, or "
                                                         "as a single entry (a gain, which may be an expression)")
        nu = len(den) - len(num)
        if nu < 1:
            raise ModelError("plant.num", f"the plant must be strictly proper (relative degree nu >= 1); numerator "
                                          f"degree {len(num) - 1} >= denominator degree {len(den) - 1}")
        n_asc = [Fraction(1)]
        if len(num) > 1:  # every entry a number: n = num / num[0], monic, ascending
            lead = num[0].value({})
            n_asc = [e.value({}) / lead for e in num][::-1]
        object.__setattr__(self, "_n_asc", tuple(n_asc))
        object.__setattr__(self, "_k", num[0])
        object.__setattr__(self, "_den_stripped", tuple(den))
        object.__setattr__(self, "_nu", nu)
        nz = len(n_asc) - 1
        if nz:
            zeros = np.roots([float(c) for c in n_asc[::-1]])
            bad_z = [z for z in zeros if z.real >= -1e-10]
            if bad_z:
                raise ModelError("plant.num", f"non-minimum-phase zero at s = {max(bad_z, key=lambda w: w.real):.6g}: "
                                              "the zeros must lie in the open left half-plane (S Hurwitz, Assumption 1)")
        object.__setattr__(self, "_enclosure", self._enclose(self.box_exact(), f"plant.den[{doff}]", f"plant.num[{koff}]"))

    # ---- construction
    @classmethod
    def from_coefficients(cls, num: Sequence, den: Sequence, parameters: Sequence[Real] = ()) -> "PhysicalPlant":
        """From coefficient lists of numbers, Reals and Exprs (highest power first); the
        parameters are those the entries use, plus ``parameters`` (e.g. narrowed ones)."""
        ex_num = tuple(_entry("plant.num", i, v) for i, v in enumerate(num))
        ex_den = tuple(_entry("plant.den", i, v) for i, v in enumerate(den))
        found: dict[str, Real] = {p.name: p for p in parameters}
        for e in (*ex_num, *ex_den):
            for p in e.parameters():
                found.setdefault(p.name, p)
        return cls(num=ex_num, den=ex_den, declared=tuple(found.values()))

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
        return self._nu  # type: ignore[attr-defined]

    @property
    def nz(self) -> int:
        return len(self._n_asc) - 1

    @property
    def n(self) -> int:
        return self.nu + self.nz

    @property
    def S(self) -> np.ndarray:
        return self._enclosure.S

    g = property(lambda self: self._enclosure.g, doc="g's interval in the enclosure (contains g over the box).")
    F1 = property(lambda self: self._enclosure.F1, doc="F1's intervals in the enclosure.")
    F2 = property(lambda self: self._enclosure.F2, doc="F2's intervals in the enclosure.")
    G = property(lambda self: self._enclosure.G, doc="G's intervals in the enclosure.")

    def __repr__(self) -> str:
        box = ", ".join(f"{p.name} in [{p.lo:g}, {p.hi:g}]" for p in self.declared)
        return f"PhysicalPlant(num={[str(e) for e in self.num]}, den={[str(e) for e in self.den]}, {box})"

    # ---- the normal form, exactly and over boxes
    def _normal_form(self, k, d_asc: list) -> tuple:
        """(g, F1, F2, G) from the gain k and the normalised denominator (ascending, monic);
        entries are Fractions, or (lo, hi) pairs of Fractions when the inputs are intervals."""
        nz, n_asc = self.nz, list(self._n_asc)
        if isinstance(k, tuple):  # intervals: the map is linear in d_asc, so sum each coefficient's exact range
            const = [Fraction(0)] * len(d_asc)
            const[-1] = Fraction(1)
            F1c, F2c = self._linear(const, n_asc)
            lo1, hi1, lo2, hi2 = list(F1c), list(F1c), list(F2c), list(F2c)
            for i, (a, b) in enumerate(d_asc[:-1]):
                e = [Fraction(0)] * len(d_asc)
                e[i] = Fraction(1)
                F1e, F2e = self._linear(e, n_asc, constant=False)
                for lo_, hi_, dv in ((lo1, hi1, F1e), (lo2, hi2, F2e)):
                    for j, c in enumerate(dv):
                        lo_[j] += min(c * a, c * b)
                        hi_[j] += max(c * a, c * b)
            return k, list(zip(lo1, hi1)), list(zip(lo2, hi2)), [Fraction(int(i == nz - 1)) for i in range(nz)]
        F1, F2 = self._linear(d_asc, n_asc)
        return k, F1, F2, [Fraction(int(i == nz - 1)) for i in range(nz)]

    def _linear(self, d_asc: list, n_asc: list, constant: bool = True) -> tuple[list, list]:
        """(F1, F2) = (−remainder, −quotient[:ν]) of d / n (the coordinates of :mod:`dobcert.model.transfer`)."""
        q, r = _divide(d_asc, n_asc)
        q = q + [Fraction(0)] * max(self.nu + 1 - len(q), 0)
        return [-x for x in r], [-x for x in q[:self.nu]]

    def _naive(self, box: dict, den_key: str, num_key: str) -> list:
        """[g, F1..., F2...] as rational intervals over ``box`` by (P1)-(P2), one evaluation."""
        den = self._den_stripped  # type: ignore[attr-defined]
        d0 = den[0].enclose(box)
        if d0[0] <= 0 <= d0[1]:
            raise ModelError(den_key, f"the leading denominator coefficient {den[0]} ranges over "
                                      f"[{_fmt(float(d0[0]))}, {_fmt(float(d0[1]))}] on the box, which contains 0; "
                                      "narrow the parameters so that its sign is fixed")
        g = Expr("/", (self._k, den[0])).enclose(box)  # type: ignore[attr-defined]
        if not g[0] > 0:
            raise ModelError(num_key, f"the high-frequency gain g = num/den leading coefficients must be positive over "
                                      f"the box (Assumption 1), but it ranges over [{_fmt(float(g[0]))}, "
                                      f"{_fmt(float(g[1]))}]; flip the sign of the plant's input")
        a = [Expr("/", (e, den[0])).enclose(box) for e in den[1:]][::-1]  # ascending, without the leading 1
        gi, F1, F2, _ = self._normal_form(g, a + [(Fraction(1), Fraction(1))])
        return [gi, *F1, *F2]

    def _enclose(self, box: dict, den_key: str = "plant.den", num_key: str = "plant.num") -> PlantBox:
        """A PlantBox containing the image of ``box`` (module docstring; docs/theory.md (P1)–(P3)):
        the hull of the (P1)-(P2) enclosures of the N^p congruent cells of ``box``
        (N^p <= :data:`ENCLOSURE_CELLS`; each point of the box lies in a cell), rounded outward."""
        names = list(box)
        n = max(1, int(ENCLOSURE_CELLS ** (1.0 / len(names)) + 1e-9)) if names else 1
        edges = {k: [box[k][0] + (box[k][1] - box[k][0]) * Fraction(i, n) for i in range(n + 1)] for k in names}
        cells = [{k: (edges[k][i], edges[k][i + 1]) for k, i in zip(names, idx)}
                 for idx in itertools.product(range(n), repeat=len(names))]
        lead = self._den_stripped[0]  # type: ignore[attr-defined]
        signs = {(lo > 0) - (hi < 0) for lo, hi in (lead.enclose(c) for c in cells)}
        if len(signs) > 1 or 0 in signs:  # the sign of the leading coefficient is not fixed on the box
            self._naive(box, den_key, num_key)
            d0 = lead.enclose(box)
            raise ModelError(den_key, f"the leading denominator coefficient {lead} ranges over "
                                      f"[{_fmt(float(d0[0]))}, {_fmt(float(d0[1]))}] on the box, which contains 0; "
                                      "narrow the parameters so that its sign is fixed")
        hull: list = []
        for cell in cells:
            ivs = self._naive(cell, den_key, num_key)
            hull = ivs if not hull else [(min(a, c), max(b, d)) for (a, b), (c, d) in zip(hull, ivs)]
        nz = self.nz
        G = [float(int(i == nz - 1)) for i in range(nz)]

        def rnd(ivs: list) -> list:
            return [a if a == b else (a, b) for a, b in (outward(iv) for iv in ivs)]

        S = companion_matrix(np.array([float(c) for c in self._n_asc[:-1]])) if self.nz else np.zeros((0, 0))
        if self.nz:
            check_hurwitz("plant.num", S, "the zero dynamics S (minimum phase, Assumption 1)")
        ge = outward(hull[0])
        return PlantBox(nu=self.nu, g=ge if ge[0] < ge[1] else ge[0], F1=rnd(hull[1:1 + nz]),  # type: ignore[arg-type]
                        F2=rnd(hull[1 + nz:]), G=np.array(G), S=S)  # type: ignore[arg-type]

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
        den = self._den_stripped  # type: ignore[attr-defined]
        d0 = den[0].value(v)
        if d0 == 0:
            raise ModelError("plant.den", f"the leading denominator coefficient is 0 at {v}")
        g = self._k.value(v) / d0  # type: ignore[attr-defined]
        d_asc = [e.value(v) / d0 for e in den[1:]][::-1] + [Fraction(1)]
        g, F1, F2, G = self._normal_form(g, d_asc)
        return PhysicalPoint(g=float(g), F1=np.array([float(x) for x in F1]), F2=np.array([float(x) for x in F2]),
                             G=np.array([float(x) for x in G]), values=tuple(v.items()))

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
        return PhysicalPlant(num=self.num, den=self.den, declared=tuple(declared))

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
        text = ";".join([",".join(str(e) for e in self.num), ",".join(str(e) for e in self.den),
                         ",".join(p.name for p in self.declared)]).encode()
        box = np.array([[p.lo, p.hi, p.nominal, np.nan if p.min is None else p.min, np.nan if p.max is None else p.max]
                        for p in self.declared])
        e = self._enclosure
        return (e.g, e.F1, e.F2, e.G, e.S, np.nan_to_num(box, nan=-1e308), np.frombuffer(text, dtype=np.uint8))

    def to_config(self) -> dict:
        """``{"parameters": ..., "num": ..., "den": ...}`` in the TOML layout (expressions as strings)."""
        out = lambda es: [float(e.value({})) if e.is_constant and Fraction(float(e.value({}))) == e.value({})
                          else str(e) for e in es]
        return {"parameters": {p.name: p.to_config() for p in self.declared}, "num": out(self.num), "den": out(self.den)}


def _entry(key: str, i: int, v: Any) -> Expr:
    if isinstance(v, (list, tuple)):
        raise ModelError(f"{key}[{i}]", "an interval coefficient cannot be mixed with physical parameters; declare a "
                                        "parameter (dobcert.Real) for it")
    return as_expr(v)
