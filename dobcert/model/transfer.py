"""Transfer functions with interval coefficients, and their exact normal form (1)–(2).

A SISO plant ``y = g · n(s)/d(s) · u`` with n monic of degree n − ν and d monic of degree
n has the normal form (1)–(2) in the coordinates chosen here:

* divide d by n: ``d = q·n + r`` with q monic of degree ν and deg r < n − ν;
* ``F2 = −(q_0, …, q_{ν−1})`` (the chain of integrators sees s^ν − F2(s) = q(s));
* ``S`` is the companion matrix of n (last row −n_0 … −n_{n−ν−1}), ``G = e_{n−ν}``, so
  (sI − S)⁻¹ G = (1, s, …, s^{n−ν−1})ᵀ / n(s), and ``F1 = −(r_0, …, r_{n−ν−1})``.

Then s^ν − F2(s) − F1 (sI − S)⁻¹ G = q + r/n = d/n, which is the plant. Polynomial
division is linear in the dividend, so once the numerator's zeros are fixed, F1 and F2
are *linear* in d's coefficients and g is linear in the numerator's gain: a box of
interval coefficients maps exactly onto an
:class:`~dobcert.model.affine.AffinePlantBox` whose θ are the user's own coefficients.

Examples
--------
>>> box = UncertainTF(num=[[1, 4]], den=[1, [2, 3], 0]).to_box()   # g/(s^2 + f s)
>>> [p.name for p in box.parameters], box.F2.tolist()
(['num[0]', 'den[1]'], [[0.0, 0.0], [-3.0, -2.0]])
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.text import format_number as _fmt
from dobcert.core.validate import companion_matrix, parse_bounds_vector
from dobcert.model.affine import AffinePlantBox

__all__ = ["UncertainTF", "normal_form", "divide"]


def divide(a_asc: np.ndarray, b_asc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quotient and remainder of a / b for a monic b (ascending coefficients; linear in a)."""
    a = np.array(a_asc, dtype=float)
    m = len(b_asc) - 1
    nq = max(len(a) - m, 0)
    q = np.zeros(nq)
    for k in range(nq - 1, -1, -1):
        q[k] = a[k + m]
        a[k:k + m + 1] -= q[k] * np.asarray(b_asc, dtype=float)
    return q, a[:m] if len(a) >= m else np.concatenate([a, np.zeros(m - len(a))])


def _linear_part(d_asc: np.ndarray, n_asc: np.ndarray, nu: int) -> tuple[np.ndarray, np.ndarray]:
    """(F1, F2) of the normal form for a denominator d (ascending, any degree ≤ n), linear in d."""
    q, r = divide(d_asc, n_asc)
    q = np.concatenate([q, np.zeros(max(nu + 1 - len(q), 0))])
    return -r, -q[:nu]


def normal_form(num: Any, den: Any) -> dict:
    """The normal form (1)–(2) of a fixed transfer function num/den (highest power first).

    Returns ``{"nu", "g", "F1", "F2", "G", "S"}`` in the coordinates of the module
    docstring. Raises ModelError (naming ``plant.num``/``plant.den``) as :class:`UncertainTF`.

    Examples
    --------
    >>> nf = normal_form([2.0, 2.0], [1.0, 3.0, 2.0, 0.0])   # 2(s + 1)/(s^3 + 3 s^2 + 2 s)
    >>> nf["nu"], nf["g"], nf["F1"].tolist(), nf["F2"].tolist(), nf["S"].tolist()
    (2, 2.0, [-0.0], [-0.0, -2.0], [[-1.0]])
    """
    box = UncertainTF(num=num, den=den).to_box()
    pt = box.center()
    return {"nu": box.nu, "g": pt.g, "F1": pt.F1, "F2": pt.F2, "G": pt.G, "S": box.S}


def _strip(name: str, arr: np.ndarray) -> tuple[np.ndarray, int]:
    """Drop leading coefficients that are exactly 0; return the rest and the offset."""
    k = 0
    while k < len(arr) and arr[k, 0] == 0.0 and arr[k, 1] == 0.0:
        k += 1
    if k == len(arr):
        raise ModelError(name, "must have a nonzero coefficient")
    return arr[k:], k


def _exact_multiple(n: float, a: float, field: str) -> float:
    """fl(n·a) if dividing it by a gives back n exactly, else ModelError naming ``field``.

    The exact n·a is the centre of the set of x with fl(x / a) = n, so if its nearest
    float fl(n·a) is not in that set, no float is (then split at another a)."""
    x = n * a
    if x / a != n:
        raise ModelError(field, f"{_fmt(n)} * {_fmt(a)} has no float that divided by {_fmt(a)} gives back the zero "
                                f"polynomial's coefficient {_fmt(n)} exactly; split at another point")
    return float(x)


@dataclass(frozen=True, eq=False)
class UncertainTF:
    """A SISO transfer function whose coefficients may be intervals: num(s)/den(s).

    Parameters
    ----------
    num, den : sequence
        Coefficients, highest power first (as python-control's ``tf``); each a number or
        an interval ``[lo, hi]``. The numerator is ``k · n(s)`` with n monic and fixed (the
        zeros do not vary): either every entry is a number, or every entry is the same
        interval multiple of a fixed number, ``num[i] = n_i · [k_lo, k_hi]`` (0 allowed).
        The leading denominator coefficient must be a nonzero number.

    Raises
    ------
    ModelError
        Naming ``plant.num`` or ``plant.den``: an improper or biproper function (relative
        degree ν ≥ 1 is needed), a relative degree that varies over the box (the leading
        numerator interval contains 0, or the leading denominator coefficient is an
        interval containing 0), zeros that vary, a non-minimum-phase zero (S must be
        Hurwitz, Assumption 1), or a high-frequency gain g = k/den_0 that is not positive
        over the box.

    Examples
    --------
    >>> UncertainTF(num=[[1, 4]], den=[1, [2, 3], 0]).nu
    2
    >>> UncertainTF(num=[1, -1], den=[1, 2, 3])
    Traceback (most recent call last):
    ...
    dobcert.core.exceptions.ModelError: plant.num: non-minimum-phase zero at s = 1: the zeros must lie in the open ...
    """

    num: Any   # given as a sequence; stored as an (n, 2) array of [lo, hi]
    den: Any
    _num_off: int = field(init=False, repr=False)
    _den_off: int = field(init=False, repr=False)
    _monic: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        num, self_k = _strip("plant.num", parse_bounds_vector("plant.num", self.num))
        den, self_d = _strip("plant.den", parse_bounds_vector("plant.den", self.den))
        object.__setattr__(self, "num", parse_bounds_vector("plant.num", self.num))
        object.__setattr__(self, "den", parse_bounds_vector("plant.den", self.den))
        object.__setattr__(self, "_num_off", self_k)
        object.__setattr__(self, "_den_off", self_d)
        dlo, dhi = den[0]
        if dlo != dhi:
            if dlo <= 0 <= dhi:
                raise ModelError(f"plant.den[{self_d}]", f"the leading coefficient's interval [{_fmt(dlo)}, {_fmt(dhi)}] "
                                                         "contains 0, so the plant's order (and relative degree) "
                                                         "varies over the box")
            raise ModelError(f"plant.den[{self_d}]", "the leading coefficient must be a number (the normal form is "
                                                     "affine in the coefficients only when it is fixed); divide num "
                                                     "and den by it")
        klo, khi = num[0]
        if klo <= 0 <= khi:
            raise ModelError(f"plant.num[{self_k}]", f"the leading coefficient's range [{_fmt(klo)}, {_fmt(khi)}] "
                                                     "contains 0, so the relative degree varies over the box")
        nu = (len(den) - 1) - (len(num) - 1)
        if nu < 1:
            raise ModelError("plant.num", f"the plant must be strictly proper (relative degree nu >= 1); numerator "
                                          f"degree {len(num) - 1} >= denominator degree {len(den) - 1}")
        n_desc = np.ones(len(num))
        for i in range(1, len(num)):
            c, d = num[i]
            # the interval n_i * [klo, khi] as a set: [n_i klo, n_i khi] for n_i >= 0, else reversed
            up, down = c / klo, d / klo
            if klo == khi and c == d:
                n_desc[i] = c / klo
            elif klo != khi and math.isclose(up, d / khi, rel_tol=1e-12, abs_tol=1e-300) and up >= 0:
                n_desc[i] = up
            elif klo != khi and math.isclose(down, c / khi, rel_tol=1e-12) and down < 0:
                n_desc[i] = down
            else:
                raise ModelError(f"plant.num[{self_k + i}]", "the zeros must be fixed: with the leading coefficient "
                                                             f"[{_fmt(klo)}, {_fmt(khi)}], this entry must be a fixed "
                                                             f"multiple n_i * [{_fmt(klo)}, {_fmt(khi)}]")
        zeros = np.roots(n_desc) if len(n_desc) > 1 else np.zeros(0)
        bad = [z for z in zeros if z.real >= -1e-10]
        if bad:
            z = max(bad, key=lambda w: w.real)
            zs = _fmt(z.real) if abs(z.imag) < 1e-12 else f"{z.real:.6g}{z.imag:+.6g}j"
            raise ModelError("plant.num", f"non-minimum-phase zero at s = {zs}: the zeros must lie in the open "
                                          "left half-plane (S Hurwitz, Assumption 1)")
        if (klo / dlo <= 0) or (khi / dlo <= 0):
            raise ModelError(f"plant.num[{self_k}]", f"the high-frequency gain g = num/den leading coefficients "
                                                     f"must be positive (Assumption 1), got {_fmt(klo / dlo)} .. "
                                                     f"{_fmt(khi / dlo)}; flip the sign of the plant's input")
        object.__setattr__(self, "_monic", n_desc[::-1].copy())  # ascending, monic

    @property
    def nu(self) -> int:
        """Relative degree ν."""
        return (len(self.den) - self._den_off) - (len(self.num) - self._num_off)

    @property
    def zeros(self) -> np.ndarray:
        """The (fixed) zeros, the eigenvalues of S."""
        return np.roots(self._monic[::-1]) if len(self._monic) > 1 else np.zeros(0)

    def to_box(self) -> AffinePlantBox:
        """The exact affine plant family in normal form (module docstring); θ = the interval coefficients."""
        nu, n_asc = self.nu, self._monic
        nz = len(n_asc) - 1
        den = self.den[self._den_off:]
        d0 = float(den[0, 0])
        deg = len(den) - 1
        L = 1 + 2 * nz + nu

        def stacked(g: float, d_asc: np.ndarray) -> np.ndarray:
            F1, F2 = _linear_part(d_asc, n_asc, nu)
            return np.concatenate([[g], F1, F2, np.zeros(nz)])

        lead = self.num[self._num_off]
        fixed = np.where(den[:, 0] == den[:, 1], den[:, 0], 0.0)[::-1] / d0   # ascending, intervals zeroed
        base = stacked(lead[0] / d0 if lead[0] == lead[1] else 0.0, fixed)
        if nz:
            base[1 + nz + nu + nz - 1] = 1.0   # G = e_(n-nu)
        names, lo, hi, dirs = [], [], [], []
        if lead[0] != lead[1]:
            names.append(f"num[{self._num_off}]"); lo.append(lead[0]); hi.append(lead[1])
            dirs.append(np.eye(1, L)[0] / d0)
        for i, (a, b) in enumerate(den):
            if a != b:
                e = np.zeros(deg + 1); e[deg - i] = 1.0 / d0
                names.append(f"den[{self._den_off + i}]"); lo.append(a); hi.append(b)
                dirs.append(stacked(0.0, e))
        S = companion_matrix(n_asc[:-1]) if nz else np.zeros((0, 0))
        return AffinePlantBox(nu=nu, base=base, directions=np.array(dirs).reshape(len(dirs), L), names=tuple(names),
                              lo=np.array(lo, dtype=float), hi=np.array(hi, dtype=float), S=S, origin=self)

    def scaled(self, k: float) -> "UncertainTF":
        """Every interval coefficient scaled by ``k`` about its centre (fixed ones stay fixed).

        θ of :meth:`to_box` are these coefficients (the numerator's as k·n(s), whose
        intervals all scale with the common factor), so ``self.scaled(k).to_box()`` is
        ``self.to_box().scaled(k)`` with a config form. Raises ModelError as the
        constructor does when the scaled function is not admissible (e.g. a leading
        coefficient's interval reaches 0).

        Examples
        --------
        >>> UncertainTF(num=[[1, 3]], den=[1, [2, 4], 0]).scaled(1.5).to_config()
        {'num': [[0.5, 3.5]], 'den': [1.0, [1.5, 4.5], 0.0]}
        """
        sc = lambda arr: [[(a + b) / 2 - k * (b - a) / 2, (a + b) / 2 + k * (b - a) / 2] for a, b in arr]
        return UncertainTF(num=sc(self.num), den=sc(self.den))

    def narrowed(self, box: Mapping[str, tuple[float, float]]) -> "UncertainTF":
        """The function with the interval coefficients named in ``box`` (the θ names of
        :meth:`to_box`, ``"num[k]"``, ``"den[i]"``) narrowed to their (lo, hi).

        The zeros stay fixed: narrowing the numerator's leading coefficient k to [a, b]
        writes every other numerator entry as n_i·[a, b], its end paired with a chosen so
        that dividing it by a gives back n_i exactly (the constructor recovers n(s) that
        way), so ``self.narrowed(box).to_box()`` has the same base and directions.

        Raises
        ------
        ModelError
            Naming ``box.NAME``: a name that is not an interval coefficient, or a
            numerator end with no float that gives back n_i exactly.

        Examples
        --------
        >>> UncertainTF(num=[[1, 2], [2, 4]], den=[1, [3, 4], 5]).narrowed({"num[0]": (1.0, 1.5)}).to_config()
        {'num': [[1.0, 1.5], [2.0, 3.0]], 'den': [1.0, [3.0, 4.0], 5.0]}
        """
        names = {p.name: p for p in self.to_box().parameters}
        num, den = self.num.copy(), self.den.copy()
        for name, (a, b) in box.items():
            if name not in names:
                raise ModelError("box", f"unknown uncertain coefficient {name!r}; known: {sorted(names)}")
            a, b = float(a), float(b)
            if name.startswith("den["):
                den[int(name[4:-1])] = (a, b)
                continue
            num[self._num_off] = (a, b)
            for i, n in enumerate(self._monic[::-1][1:], start=1):
                x = _exact_multiple(n, a, f"box.{name}")
                num[self._num_off + i] = (x, n * b) if n >= 0 else (n * b, x)
        return UncertainTF(num=num.tolist(), den=den.tolist())

    def to_config(self) -> dict:
        """``{"num": ..., "den": ...}`` in the TOML layout (numbers or [lo, hi])."""
        out = lambda arr: [float(a) if a == b else [float(a), float(b)] for a, b in arr]
        return {"num": out(self.num), "den": out(self.den)}
