"""How a plant in physical parameters is written: the two coefficient maps (issue 25).

A :class:`~dobcert.model.physical.PhysicalPlant` is the image N(Φ) of a physical box Φ
under a map φ ↦ (g, F1, F2, G)(φ) of the normal form (1)–(2). The map is given one of two
ways, each a frozen object that evaluates it exactly at a point and encloses its range
over a (small) box in exact rational interval arithmetic (docs/theory.md, §"Physical
parameters", (P1)–(P2)); :class:`~dobcert.model.physical.PhysicalPlant` does the grid,
the hull and the one outward rounding (P3):

* :class:`TransferExprs` — P(s) = num(s)/den(s) with coefficients that are expressions
  (``den = ["J", "b", 0.0]``): g = k/d_0 and (F1, F2) linear in d_i/d_0 through the exact
  division by the fixed monic numerator n̂ (the zeros, hence S and G, do not move);
* :class:`NormalFormExprs` — the normal form itself with entries that are expressions
  (``g = "1/J"``, ``F2 = [0, "-b/J"]``), each enclosed on its own; S is fixed numbers.

Both report errors naming the ``plant.*`` key and the fix.

Examples
--------
>>> from dobcert.model.expressions import Real
>>> J, b = Real("J", 0.8, 1.2), Real("b", 0.05, 0.2)
>>> tf = TransferExprs.build([1.0], [J, b, 0.0])
>>> nf = NormalFormExprs.build(2, 1 / J, F2=[0.0, -b / J])
>>> box = {"J": (0.8, 1.2), "b": (0.05, 0.2)}
>>> tf.naive(box)[2] == nf.naive(box)[2]     # F2[1] = -b/J, the same exact interval
True
>>> [float(x) for x in nf.exact({"J": 1.0, "b": 0.1})]
[1.0, 0.0, -0.1]
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Iterator, Sequence

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.text import format_number as _fmt
from dobcert.core.validate import check_hurwitz, companion_matrix, finite_array
from dobcert.model.expressions import Expr, Real, as_expr

__all__ = ["TransferExprs", "NormalFormExprs", "entry"]


def entry(key: str, v: Any) -> Expr:
    """One coefficient as an :class:`Expr` (a number, a Real or an Expr); ``key`` names it in errors."""
    if isinstance(v, (list, tuple)):
        raise ModelError(key, "an interval coefficient cannot be mixed with physical parameters; declare a "
                              "parameter (dobcert.Real, or a [parameters] entry) for it and write its name here")
    try:
        return as_expr(v)
    except ModelError as exc:
        raise ModelError(key, exc.reason) from None


def _enclose(key: str, e: Expr, box: dict) -> tuple:
    """``e.enclose(box)`` with an error (a divisor whose interval holds 0) naming ``key``."""
    try:
        return e.enclose(box)
    except ModelError as exc:
        raise ModelError(key, f"{exc.reason}; narrow the parameters or rewrite the expression") from None


def _value(key: str, e: Expr, point: dict) -> Fraction:
    try:
        return e.value(point)
    except ModelError as exc:
        raise ModelError(key, exc.reason) from None


def _text(e: Expr) -> Any:
    """The TOML value of one entry: a float when it is one exactly, else the expression's text."""
    if e.is_constant:
        v = e.value({})
        if Fraction(float(v)) == v:
            return float(v)
    return str(e)


def _divide(a: list, b: list) -> tuple[list, list]:
    """Quotient and remainder of a / b, b monic, ascending coefficients, exact (Fractions)."""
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
class TransferExprs:
    """num(s)/den(s), coefficients :class:`Expr` (highest power first); the numerator is
    k·n̂(s) with n̂ fixed: every numerator entry a number, or a single entry (a gain).

    Raises
    ------
    ModelError
        Naming ``plant.num``/``plant.den``: zeros that vary, a non-minimum-phase zero, a
        relative degree below 1.
    """

    num: tuple
    den: tuple
    n_asc: tuple = field(init=False, repr=False)

    @classmethod
    def build(cls, num: Sequence, den: Sequence) -> "TransferExprs":
        return cls(num=tuple(entry(f"plant.num[{i}]", v) for i, v in enumerate(num)),
                   den=tuple(entry(f"plant.den[{i}]", v) for i, v in enumerate(den)))

    def __post_init__(self) -> None:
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
        object.__setattr__(self, "n_asc", tuple(n_asc))
        object.__setattr__(self, "_k", num[0])
        object.__setattr__(self, "_den", tuple(den))
        object.__setattr__(self, "_keys", (f"plant.num[{koff}]", f"plant.den[{doff}]"))
        object.__setattr__(self, "_nu", nu)
        if self.nz:
            zeros = np.roots([float(c) for c in n_asc[::-1]])
            bad_z = [z for z in zeros if z.real >= -1e-10]
            if bad_z:
                raise ModelError("plant.num", f"non-minimum-phase zero at s = {max(bad_z, key=lambda w: w.real):.6g}: "
                                              "the zeros must lie in the open left half-plane (S Hurwitz, Assumption 1)")
            check_hurwitz("plant.num", self.S, "the zero dynamics S (minimum phase, Assumption 1)")

    # ---- the shape
    @property
    def nu(self) -> int:
        return self._nu  # type: ignore[attr-defined]

    @property
    def nz(self) -> int:
        return len(self.n_asc) - 1

    @property
    def S(self) -> np.ndarray:
        return companion_matrix(np.array([float(c) for c in self.n_asc[:-1]])) if self.nz else np.zeros((0, 0))

    def entries(self) -> Iterator[tuple[str, Expr]]:
        """(key, expression) of every coefficient (for the check of declared names)."""
        for key, es in (("plant.num", self.num), ("plant.den", self.den)):
            for i, e in enumerate(es):
                yield f"{key}[{i}]", e

    def text(self) -> str:
        """The expressions' text, as fingerprints and the coverage check compare it."""
        return ";".join([",".join(str(e) for e in self.num), ",".join(str(e) for e in self.den)])

    def to_config(self) -> dict:
        """``{"num": ..., "den": ...}`` in the TOML layout (expressions as strings)."""
        return {"num": [_text(e) for e in self.num], "den": [_text(e) for e in self.den]}

    # ---- the map
    def _linear(self, d_asc: list, constant: bool = True) -> tuple[list, list]:
        """(F1, F2) = (−remainder, −quotient[:ν]) of d / n̂ (the coordinates of :mod:`dobcert.model.transfer`)."""
        q, r = _divide(d_asc, list(self.n_asc))
        q = q + [Fraction(0)] * max(self.nu + 1 - len(q), 0)
        return [-x for x in r], [-x for x in q[:self.nu]]

    def _G(self) -> list:
        return [Fraction(int(i == self.nz - 1)) for i in range(self.nz)]

    def exact(self, v: dict) -> list:
        """[g, F1..., F2..., G...] at the point ``v`` (name → number), exact Fractions."""
        den = self._den  # type: ignore[attr-defined]
        d0 = den[0].value(v)
        if d0 == 0:
            raise ModelError(self._keys[1], f"the leading denominator coefficient is 0 at {v}")  # type: ignore[attr-defined]
        g = _value(self._keys[0], self._k, v) / d0  # type: ignore[attr-defined]
        d_asc = [_value(f"plant.den[{i}]", e, v) / d0 for i, e in enumerate(den[1:], 1)][::-1] + [Fraction(1)]
        F1, F2 = self._linear(d_asc)
        return [g, *F1, *F2, *self._G()]

    def naive(self, box: dict) -> list:
        """[g, F1..., F2..., G...] as rational intervals containing their ranges over ``box`` ((P1)-(P2))."""
        num_key, den_key = self._keys  # type: ignore[attr-defined]
        den = self._den  # type: ignore[attr-defined]
        d0 = _enclose(den_key, den[0], box)
        if d0[0] <= 0 <= d0[1]:
            raise ModelError(den_key, f"the leading denominator coefficient {den[0]} ranges over "
                                      f"[{_fmt(float(d0[0]))}, {_fmt(float(d0[1]))}] on the box, which contains 0; "
                                      "narrow the parameters so that its sign is fixed")
        g = _enclose(num_key, Expr("/", (self._k, den[0])), box)  # type: ignore[attr-defined]
        if not g[0] > 0:
            raise ModelError(num_key, f"the high-frequency gain g = num/den leading coefficients must be positive over "
                                      f"the box (Assumption 1), but it ranges over [{_fmt(float(g[0]))}, "
                                      f"{_fmt(float(g[1]))}]; flip the sign of the plant's input")
        a = [_enclose(f"plant.den[{i}]", Expr("/", (e, den[0])), box) for i, e in enumerate(den[1:], 1)][::-1]
        # the map is linear in the ascending normalised denominator: sum each coefficient's exact range
        const = [Fraction(0)] * len(a) + [Fraction(1)]
        F1c, F2c = self._linear(const)
        lo1, hi1, lo2, hi2 = list(F1c), list(F1c), list(F2c), list(F2c)
        for i, (x, y) in enumerate(a):
            e = [Fraction(0)] * (len(a) + 1)
            e[i] = Fraction(1)
            F1e, F2e = self._linear(e)
            for lo_, hi_, dv in ((lo1, hi1, F1e), (lo2, hi2, F2e)):
                for j, c in enumerate(dv):
                    lo_[j] += min(c * x, c * y)
                    hi_[j] += max(c * x, c * y)
        return [g, *zip(lo1, hi1), *zip(lo2, hi2), *((c, c) for c in self._G())]

    def check_cells(self, box: dict, cells: list) -> None:
        """The leading denominator coefficient must keep one sign over the cells of ``box``."""
        lead, den_key = self._den[0], self._keys[1]  # type: ignore[attr-defined]
        signs = {(lo > 0) - (hi < 0) for lo, hi in (_enclose(den_key, lead, c) for c in cells)}
        if len(signs) > 1 or 0 in signs:
            d0 = _enclose(den_key, lead, box)
            raise ModelError(den_key, f"the leading denominator coefficient {lead} ranges over "
                                      f"[{_fmt(float(d0[0]))}, {_fmt(float(d0[1]))}] on the box, which contains 0; "
                                      "narrow the parameters so that its sign is fixed")


@dataclass(frozen=True, eq=False)
class NormalFormExprs:
    """The normal form (1)–(2) with entries :class:`Expr`: g, F1 and G (length n − ν), F2
    (length ν), each a number or an expression in the parameters; S fixed (numbers).

    Raises
    ------
    ModelError
        Naming ``plant.nu``, ``plant.F1``/``F2``/``G`` (lengths) or ``plant.S`` (not
        numbers, not square, not Hurwitz).
    """

    nu: int
    g: Expr
    F1: tuple = ()
    F2: tuple = ()
    G: tuple = ()
    S: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @classmethod
    def build(cls, nu: int, g: Any, F1: Sequence = (), F2: Sequence = (), G: Sequence = (),
              S: Any = ()) -> "NormalFormExprs":
        """From numbers, :class:`~dobcert.model.expressions.Real` and :class:`Expr` entries."""
        vec = {k: tuple(entry(f"plant.{k}[{i}]", v) for i, v in enumerate(_seq(f"plant.{k}", x)))
               for k, x in (("F1", F1), ("F2", F2), ("G", G))}
        return cls(nu=nu, g=entry("plant.g", g), S=S, **vec)

    def __post_init__(self) -> None:
        if isinstance(self.nu, bool) or not isinstance(self.nu, (int, np.integer)) or self.nu < 1:
            raise ModelError("plant.nu", f"relative degree must be an integer >= 1, got {self.nu!r}")
        object.__setattr__(self, "nu", int(self.nu))
        S = self.S
        if _has_expression(S):
            raise ModelError("plant.S", "the zero dynamics S must be numbers: zeros that depend on the "
                                        "parameters are not supported (g, F1, F2, G may depend on them); write S "
                                        "with numbers")
        S = finite_array("plant.S", S, 2)
        nz = S.shape[0]
        if S.shape != (nz, nz):
            raise ModelError("plant.S", f"must be a square matrix, got shape {S.shape}")
        S.setflags(write=False)
        object.__setattr__(self, "S", S)
        if len(self.F2) != self.nu:
            raise ModelError("plant.F2", f"must have length nu = {self.nu}, got {len(self.F2)}")
        for k in ("F1", "G"):
            if len(getattr(self, k)) != nz:
                raise ModelError(f"plant.{k}", f"must have length n-nu = {nz} (the size of S), got {len(getattr(self, k))}")
        if nz:
            check_hurwitz("plant.S", S, "the zero dynamics S (minimum phase, Assumption 1)")

    @property
    def nz(self) -> int:
        return self.S.shape[0]

    def _all(self) -> list[tuple[str, Expr]]:
        return [("plant.g", self.g), *((f"plant.{k}[{i}]", e) for k in ("F1", "F2", "G")
                                      for i, e in enumerate(getattr(self, k)))]

    def entries(self) -> Iterator[tuple[str, Expr]]:
        """(key, expression) of every entry, in the order g, F1, F2, G."""
        yield from self._all()

    def text(self) -> str:
        """The entries' text, as fingerprints and the coverage check compare it (S is in the enclosure)."""
        return "normal;" + ";".join(f"{k}={e}" for k, e in self._all())

    def to_config(self) -> dict:
        """``{"nu": ..., "g": ..., "F1": ..., "F2": ..., "G": ..., "S": ...}`` (expressions as strings)."""
        return {"nu": self.nu, "g": _text(self.g), **{k: [_text(e) for e in getattr(self, k)] for k in ("F1", "F2", "G")},
                "S": self.S.tolist()}

    def exact(self, v: dict) -> list:
        """[g, F1..., F2..., G...] at the point ``v`` (name → number), exact Fractions."""
        return [_value(k, e, v) for k, e in self._all()]

    def naive(self, box: dict) -> list:
        """Each entry's rational interval over ``box`` by (P1); g must be positive on it (Assumption 1)."""
        out = [_enclose(k, e, box) for k, e in self._all()]
        if not out[0][0] > 0:
            raise ModelError("plant.g", f"must be positive over the box (Assumption 1), but {self.g} ranges over "
                                        f"[{_fmt(float(out[0][0]))}, {_fmt(float(out[0][1]))}]; flip the sign of the "
                                        "plant's input or narrow the parameters")
        return out

    def check_cells(self, box: dict, cells: list) -> None:
        """Nothing to check beyond each cell's enclosure (:meth:`naive`)."""


def _has_expression(v: Any) -> bool:
    if isinstance(v, (Expr, Real, str)):
        return True
    return isinstance(v, (list, tuple)) and any(_has_expression(x) for x in v)


def _seq(key: str, v: Any) -> list:
    if isinstance(v, (str, bytes)) or not isinstance(v, (list, tuple, np.ndarray)):
        raise ModelError(key, f"must be a list of entries (numbers or expressions), got {type(v).__name__}")
    return list(v)
