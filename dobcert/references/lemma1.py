"""Lemma 1, symbolically: the set of gains g > 0 for which A_f (24) is Hurwitz.

*Symbolic* is this module's word: the Hurwitz determinants are polynomials in g, built
and decided in sympy's rational arithmetic, so the set is exact, not sampled. It is not
the *rational re-check* of a certificate (:mod:`dobcert.lmi.rational`), nor the *sampled*
eigenvalue answer (:mod:`dobcert.references.sampled`). :func:`af_exact` and
:class:`AfExact` are the documented older names of :func:`af_symbolic` and :class:`AfSymbolic`.

Lemma 1 of Joo (2024) (docs/theory.md §3): A_f is Hurwitz iff

    p_a(s) = s^l + a_(l−1) s^(l−1) + … + a_0                       and
    p_b(s) = s^l + … + a_(k+1) s^(k+1) + (a_k + r c_k) s^k + … + (a_0 + r c_0),   r = (g − g_n)/g_n

are Hurwitz. p_a is Hurwitz by the model's own validation (:class:`~dobcert.model.loop.QFilter`).
The coefficients of p_b are affine in g, so each Hurwitz determinant Δ_i of p_b
(i = 1 … l) is a polynomial in g of degree at most i, and for a monic polynomial

    p_b Hurwitz  ⇔  Δ_1(g) > 0, …, Δ_l(g) > 0        (Hurwitz criterion).

:func:`af_symbolic` builds the Δ_i in exact rational arithmetic (sympy; every float of the
model is converted to the rational number it stores, so nothing is rounded), isolates
the real roots of their product with rational intervals, and decides the sign pattern
between consecutive roots at rational test points. The resulting set of g is exact;
only its end points are rounded, once, to the nearest float. No grid is involved.

Degenerate cases are handled by the same rule: a Δ_i that does not depend on g is a
constant sign (a constant Δ_i ≤ 0, including Δ_i ≡ 0, empties the set), and a root at
which Δ_i only touches zero splits an interval in two (there Δ_i = 0, so p_b is not
Hurwitz at that single point). Δ_l = b_0 Δ_(l−1) with b_0 = a_0 g/g_n (because c_0 = a_0)
always has the root g = 0, which is why the domain is g > 0 (Assumption 1).

Theorem 1's condition is that the whole g-box of the loop lies inside this set; it is
decided exactly too (no root of any Δ_i in [g_lo, g_hi] and all Δ_i > 0 at g_lo).

Examples
--------
>>> import dobcert
>>> af_symbolic(dobcert.examples.triple()).g_intervals   # p_b = s³+3s²+3s+g: 0 < g < 9
[(0.0, 9.0)]
>>> af = af_symbolic(dobcert.examples.paper())
>>> af.g_intervals, af.box_inside
([(0.0, inf)], True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sympy as sp

from dobcert.core.serial import jsonable
from dobcert.model.loop import DOBLoop

__all__ = ["AfSymbolic", "af_symbolic", "AfExact", "af_exact", "pb_coefficients", "hurwitz_minors"]

_G = sp.Symbol("g", positive=True)


@dataclass(frozen=True)
class AfSymbolic:
    """The exact Lemma 1 set {g > 0 : A_f(g) Hurwitz} and Theorem 1's box condition.

    Attributes
    ----------
    g_intervals : list of (float, float)
        Disjoint open intervals, increasing; ``math.inf`` may be the last upper end.
        Their union is exactly the set of g > 0 for which p_a and p_b are Hurwitz
        (ends rounded to the nearest float).
    box_inside : bool
        True iff the loop's g-box [g_lo, g_hi] lies inside one of the intervals
        (Theorem 1: A_f Hurwitz for every g of the box). Decided in exact arithmetic.
    g_box : (float, float)
        The loop's [g_lo, g_hi].
    g_n : float
        The nominal gain (always inside the set: p_b = p_a there).
    critical_points : tuple of float
        The positive real roots of the Hurwitz determinants Δ_1 … Δ_l of p_b.
    minors : tuple of str
        Δ_1(g) … Δ_l(g) as text, for reports (exact when the coefficients are integers,
        else rounded to 10 digits; the computation itself is exact).
    """

    g_intervals: list
    box_inside: bool
    g_box: tuple
    g_n: float
    critical_points: tuple
    minors: tuple

    def to_dict(self) -> dict:
        """JSON-ready: the intervals (inf written "inf"), the box test, the critical points, Δ_i as text."""
        return jsonable({"g_intervals": [list(iv) for iv in self.g_intervals], "box_inside": self.box_inside,
                         "g_box": list(self.g_box), "g_n": self.g_n, "critical_points": list(self.critical_points),
                         "minors": list(self.minors)})

    def __repr__(self) -> str:
        sets = " ∪ ".join(f"({lo:.6g}, {hi:.6g})" for lo, hi in self.g_intervals) or "empty"
        return f"AfSymbolic(g in {sets}, g_box=[{self.g_box[0]:g}, {self.g_box[1]:g}], box_inside={self.box_inside})"

    def contains(self, g: float) -> bool:
        """True iff g lies in one of :attr:`g_intervals` (float comparison).

        Examples
        --------
        >>> import dobcert
        >>> af = af_symbolic(dobcert.examples.triple())
        >>> af.contains(8.9), af.contains(9.1)
        (True, False)
        """
        return any(lo < g < hi for lo, hi in self.g_intervals)


def pb_coefficients(loop: DOBLoop, g: float) -> np.ndarray:
    """Ascending coefficients b_0 … b_(l−1) of the monic p_b of Lemma 1 at gain g.

    ``b_i = a_i + ((g − g_n)/g_n) c_i`` for i ≤ k and ``b_i = a_i`` above (docs/theory.md §3, Lemma 1).

    Examples
    --------
    >>> import dobcert
    >>> pb_coefficients(dobcert.examples.paper(), 4.0)   # s² + 2s + 4
    array([4., 2.])
    """
    qf, g_n = loop.qfilter, loop.nominal.g
    b = np.array(qf.a, dtype=float)
    b[: qf.c.size] += (float(g) - g_n) / g_n * qf.c
    return b


def _exact(x: float) -> sp.Rational:
    """The rational number a float stores (no rounding)."""
    return sp.Rational(float(x))


def hurwitz_minors(loop: DOBLoop) -> list[sp.Poly]:
    """Hurwitz determinants Δ_1(g) … Δ_l(g) of p_b, exact polynomials in g.

    With the descending coefficients d_0 = 1, d_1 = b_(l−1), …, d_l = b_0 the Hurwitz
    matrix is H[i, j] = d_(2j − i) (1-based, zero outside 0 … l); Δ_i is its i-th
    leading principal minor.

    Examples
    --------
    >>> import dobcert
    >>> [str(m.as_expr()) for m in hurwitz_minors(dobcert.examples.triple())]
    ['3', '9 - g', '-g**2 + 9*g']
    """
    qf = loop.qfilter
    l = qf.order
    g_n = _exact(loop.nominal.g)
    r = (_G - g_n) / g_n
    b = [_exact(a) for a in qf.a]
    for i, c in enumerate(qf.c):
        b[i] = b[i] + r * _exact(c)
    d = [sp.Integer(1)] + [sp.expand(b[l - j]) for j in range(1, l + 1)]  # descending

    def coef(m: int) -> sp.Expr:
        return d[m] if 0 <= m <= l else sp.Integer(0)

    H = sp.Matrix(l, l, lambda i, j: coef(2 * (j + 1) - (i + 1)))
    return [sp.Poly(sp.expand(H[:i, :i].det(method="berkowitz")), _G) for i in range(1, l + 1)]


def _critical_points(minors: list[sp.Poly]) -> list:
    """The distinct real roots g > 0 of the product of the Δ_i, sorted, as exact algebraic numbers."""
    prod = sp.Poly(sp.Integer(1), _G)
    for m in minors:
        if m.degree() > 0:
            prod = prod * m
    if prod.degree() == 0:
        return []
    return [r for r in sp.real_roots(prod.sqf_part()) if r > 0]


def _between(lo: sp.Expr, hi: sp.Expr | None) -> sp.Rational:
    """A rational number strictly between the exact reals lo < hi (hi may be None: +inf)."""
    if hi is None:
        return sp.floor(lo) + 1
    digits = 30
    while True:
        t = sp.Rational(str(((lo.evalf(digits) + hi.evalf(digits)) / 2).evalf(digits)))
        if lo < t < hi:
            return t
        digits *= 2


def _all_positive(minors: list[sp.Poly], t: sp.Rational) -> bool:
    return all(m.eval(t) > 0 for m in minors)


def af_symbolic(loop: DOBLoop) -> AfSymbolic:
    """The exact set of g > 0 for which A_f (24) is Hurwitz, by Lemma 1.

    Parameters
    ----------
    loop : DOBLoop
        Its Q-filter (a, c) and nominal gain g_n define p_b; its plant box gives the g-box.

    Returns
    -------
    AfSymbolic
        ``g_intervals`` (the exact set, a list of open intervals) and ``box_inside``
        (Theorem 1's condition for the loop's g-box).

    Raises
    ------
    ModelError
        Never for a validated loop (p_a is Hurwitz by construction of the QFilter).

    Examples
    --------
    >>> import dobcert
    >>> af_symbolic(dobcert.examples.zero_dynamics()).g_intervals   # p_b = s² + 2s + g
    [(0.0, inf)]
    """
    minors = hurwitz_minors(loop)
    roots = _critical_points(minors)
    edges = [sp.Integer(0)] + roots + [None]
    bounds = [0.0] + [float(r.evalf(30)) for r in roots] + [math.inf]
    intervals = [(bounds[i], bounds[i + 1]) for i in range(len(edges) - 1)
                 if _all_positive(minors, _between(edges[i], edges[i + 1]))]
    g_lo, g_hi = (float(v) for v in loop.plant.g[0])
    qlo, qhi = _exact(g_lo), _exact(g_hi)
    inside = _all_positive(minors, qlo) and all(m.degree() == 0 or m.count_roots(qlo, qhi) == 0 for m in minors)
    return AfSymbolic(g_intervals=intervals, box_inside=bool(inside), g_box=(g_lo, g_hi), g_n=float(loop.nominal.g),
                   critical_points=tuple(bounds[1:-1]), minors=tuple(_show(m) for m in minors))


def _show(m: sp.Poly) -> str:
    """Δ_i as text: exact when its coefficients are integers, else to 10 significant digits."""
    if all(c.is_integer for c in m.all_coeffs()):
        return str(m.as_expr())
    return str(sp.N(m.as_expr(), 10))


#: The documented older names (``dobcert.af_exact``, README): the same function and class.
af_exact = af_symbolic
AfExact = AfSymbolic
