"""The rational re-check of a full-loop certificate: every condition in exact rational arithmetic.

Every vertex condition of :mod:`dobcert.lmi.check` is rebuilt from the float64 P
(each float is a dyadic rational, ``fractions.Fraction`` converts it exactly) and the
loop's affine family M(θ) = M_0 + Σ_j θ_j M_j, assembled without rounding from the
loop's own numbers (:func:`dobcert.systems.descriptor.rational_affine`, normalised over
the box in :class:`~dobcert.lmi.structure.LoopData`: ``data.exact``), and each
"≻ 0" is decided exactly by Sylvester's criterion: a symmetric matrix is positive
definite iff all its leading principal minors are positive. The minors come from
fraction-free Bareiss elimination on the matrix scaled to integers (the k-th pivot of
Bareiss elimination without pivoting is the k-th leading principal minor), so no
rounding happens anywhere.

What is checked (u ∈ {±1}^p, θ_j = c_j + r_j u_j exactly):

* curvature (each (term, parameter) pair of the structure, pdlf): Λ'_j = Λ_j + δ_j I ≻ 0 and He(P_j(τ) r_j M_j) + Λ'_j ≻ 0 at the
  four τ vertices. The curvature deficit δ_j ≥ 0 is found in exact arithmetic
  (:func:`curvature_deficit`): the smallest dyadic rational, to a relative 2⁻⁴⁰ of the
  matrices' size, for which those five matrices pass Sylvester's test, found by
  bisection between 0 and an exactly verified upper bound. No floor and no safety
  factor: a certificate whose Λ_j = −1000·I is charged δ_j ≈ 1000, not 2000, so a
  deficit the decay margin pays for is accepted;
* decay: −(He(P(u, τ) M(u)) + Σ_j Λ'_j) ≻ 0 at every u and τ ∈ {a, b} × {0, τ̄_v};
* pe: Q(u, s) ≻ 0 at s ∈ {s_lo, s_hi} × {0, s_v}, with rationals s_lo ≤ √a, s_hi ≥ √b,
  s_v ≥ √τ̄_v (√ is irrational; Q is multi-affine in s, so positivity at the vertices of
  this slightly larger box implies it on [√a, √b] × [0, √τ̄_v]).

The argument that these imply stability is the one in :mod:`dobcert.lmi.check`. The
conditions are homogeneous in (P, Λ), and rational arithmetic does not round, so no
rescaling is needed here; non-finite and subnormal entries are still refused, as in
the numeric check, so that both checks accept the same inputs.
Nothing is rounded: neither P nor the loop data (the config's numbers, as the float64
values they were read as, are the exact rationals the check starts from).

Examples
--------
>>> from fractions import Fraction
>>> is_positive_definite([[Fraction(2), Fraction(1)], [Fraction(1), Fraction(2)]])
True
>>> is_positive_definite([[1, 2], [2, 1]])
False
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Sequence, cast

import numpy as np

from dobcert.lmi.check import normalise
from dobcert.lmi.structure import SYMMETRIC, LoopData, LyapunovSolution, p_matrix, pe_scaled, s_vertices, tau_vertices, u_vertices
from dobcert.lmi.structures import get_structure, structure_names
from dobcert.systems.descriptor import rational

__all__ = ["RationalReport", "rational_check", "ExactReport", "exact_check", "is_positive_definite", "sqrt_bounds",
           "curvature_deficit"]

_SQRT_BITS = 60


@dataclass(frozen=True)
class RationalReport:
    """Result of the rational re-check: ``ok``, how many matrices, and which failed."""

    ok: bool
    checked: int
    failures: tuple = ()


def _q(a) -> np.ndarray:
    """Float array → object array of exact Fractions."""
    return rational(np.asarray(a, dtype=float))


def _obmat(rows):
    return np.block([[np.asarray(x, dtype=object) for x in row] for row in rows])


def is_positive_definite(a) -> bool:
    """Exact Sylvester test of a symmetric matrix of rationals (or ints).

    The matrix is scaled by the lcm of its denominators to integers and reduced by
    Bareiss elimination; PD iff every pivot (= leading principal minor) is > 0.
    """
    rows = [[Fraction(x) for x in row] for row in a]
    n = len(rows)
    if n == 0:
        return True
    den = 1
    for row in rows:
        for x in row:
            den = den * x.denominator // math.gcd(den, x.denominator)
    m = [[int(x * den) for x in row] for row in rows]
    prev = 1
    for k in range(n):
        piv = m[k][k]
        if piv <= 0:
            return False
        for i in range(k + 1, n):
            mik = m[i][k]
            row_i, row_k = m[i], m[k]
            for j in range(k + 1, n):
                row_i[j] = (row_i[j] * piv - mik * row_k[j]) // prev
        prev = piv
    return True


def sqrt_bounds(x: Fraction) -> tuple[Fraction, Fraction]:
    """Dyadic rationals lo ≤ √x ≤ hi with hi − lo ≤ 2^-59 (x ≥ 0)."""
    x = Fraction(x)
    if x < 0:
        raise ValueError("sqrt_bounds needs x >= 0")
    D = 1 << _SQRT_BITS
    scaled = x * D * D
    fl = scaled.numerator // scaled.denominator
    lo = math.isqrt(fl)
    hi = lo if lo * lo == scaled else lo + 1
    return Fraction(lo, D), Fraction(hi, D)


def _he(A):
    return A + A.T


def _eye(n: int) -> np.ndarray:
    return np.array([[Fraction(int(i == k)) for k in range(n)] for i in range(n)], dtype=object)


#: Relative resolution of the exact curvature deficit (δ_j is within this of the least).
DEFICIT_BITS = 40


def curvature_deficit(mats: list) -> Fraction:
    """The least δ ≥ 0 (to a relative 2⁻⁴⁰) with every A + δI ≻ 0, decided exactly.

    ``mats`` are symmetric matrices of Fractions. δ = 0 when they are already positive
    definite. Otherwise an upper bound is found by doubling from the Gershgorin bound
    (max row sum), then bisected on dyadic rationals; every candidate is decided by
    :func:`is_positive_definite`, so the returned δ passes exactly.

    Examples
    --------
    >>> A = np.array([[Fraction(-1000), Fraction(0)], [Fraction(0), Fraction(-1000)]], dtype=object)
    >>> d = curvature_deficit([A])
    >>> 1000 < d <= 1000 + 1000 * 2 ** -40
    True
    """
    if not mats:
        return Fraction(0)
    n = len(mats[0])
    eye = _eye(n)
    ok = lambda d: all(is_positive_definite((A + d * eye).tolist()) for A in mats)
    if ok(Fraction(0)):
        return Fraction(0)
    size = Fraction(max(max((sum(abs(x) for x in row) for row in A.tolist()), default=Fraction(0)) for A in mats))
    tol = max(size, Fraction(1, 1 << 1074)) / (1 << DEFICIT_BITS)
    # a float estimate brackets the answer tightly; it is only a starting point
    worst = min(float(np.linalg.eigvalsh(np.array(A, dtype=float))[0]) for A in mats)
    guess = Fraction(max(0.0, -worst))
    lo, hi = Fraction(0), guess + tol
    if ok(hi):
        lo = max(Fraction(0), guess - tol) if not ok(max(Fraction(0), guess - tol)) else Fraction(0)
    else:
        lo, hi = hi, 2 * size + tol  # Gershgorin: every eigenvalue of A is >= -size, so this passes
        while not ok(hi):  # pragma: no cover - guard against a wrong size
            hi *= 2
    while hi - lo > tol:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def rational_check(data: LoopData, sol: LyapunovSolution, tau_q: Sequence[float], tau_v_max: float) -> RationalReport:
    """Re-check every vertex condition of ``sol`` exactly (module docstring).

    Parameters
    ----------
    data : LoopData
    sol : LyapunovSolution
    tau_q : (a, b)
    tau_v_max : float

    Returns
    -------
    RationalReport
        ``ok`` iff every matrix passed Sylvester's test (or the P is malformed: not ok).

    Examples
    --------
    >>> import dobcert
    >>> from dobcert.lmi.conic import ConicProgram
    >>> from dobcert.lmi.conic_solvers import ClarabelSolver
    >>> data = LoopData.from_loop(dobcert.examples.paper())
    >>> prog = ConicProgram(data, "pdlf")
    >>> prog.set_cell((0.1, 0.12), 0.02, 1e-5)
    >>> prog.solve(ClarabelSolver()).status.value
    'optimal'
    >>> rational_check(data, prog.solution(), (0.1, 0.12), 0.02).ok
    True
    """
    a, b, tv = (Fraction(float(x)) for x in (*tau_q, tau_v_max))
    p, n = data.p, data.n
    asym = [f"P term {i} block {k} is not exactly symmetric" for i, t in enumerate(sol.terms)
            for k in SYMMETRIC if not np.array_equal(np.asarray(t[k]), np.asarray(t[k]).T)]
    asym += list(normalise(sol)[2])  # non-finite or subnormal entries: refused as by the numeric check
    if sol.method not in structure_names():
        return RationalReport(ok=False, checked=0, failures=(*asym, f"unknown method {sol.method!r}"))
    structure = get_structure(sol.method)
    curv_terms = structure.curvature_terms(p)
    if curv_terms and (len(sol.terms) != structure.n_terms(p) or len(sol.curvature) not in (0, len(curv_terms))):
        asym.append(f"{sol.method} needs {structure.n_terms(p)} terms and 0 or {len(curv_terms)} curvature matrices")
    if asym:
        return RationalReport(ok=False, checked=0, failures=tuple(asym))
    terms = [{k: _q(v) for k, v in t.items()} for t in sol.terms]
    Mc, Mt = data.exact[0], list(data.exact[1:])  # the exact family, never the rounded floats
    eye = _eye(n)
    taus = tau_vertices(a, b, tv)
    failures, checked = [], 0

    def need_pd(A, label):
        nonlocal checked
        checked += 1
        if not is_positive_definite(A.tolist()):
            failures.append(label)

    lam_total = np.zeros((n, n), dtype=object) + Fraction(0)
    for i, (k, j) in enumerate(curv_terms):  # one curvature condition per (term, parameter) of the structure
        L = _q(sol.curvature[i]) if sol.curvature else np.zeros((n, n), dtype=object) + Fraction(0)
        L = (L + L.T) / 2
        curv = [_he(p_matrix(terms[k], tq, tvv, _obmat) @ Mt[j]) + L for tq, tvv in taus]
        delta = curvature_deficit([L, *curv]) * eye
        L = L + delta
        need_pd(L, f"curvature Lambda'_{j} not positive definite")
        for (tq, tvv), C in zip(taus, curv):
            need_pd(C + delta, f"curvature {data.names[j]} at tau=({float(tq):g}, {float(tvv):g})")
        lam_total = lam_total + L
    for u in u_vertices(p):
        qu = [Fraction(int(x)) for x in u]
        M = Mc + sum((uj * m for uj, m in zip(qu, Mt)), np.zeros((n, n), dtype=object))
        for tq, tvv in taus:
            P = structure.P(terms, qu, tq, tvv, _obmat)
            need_pd(-(_he(P @ M) + lam_total), f"decay at u={u}, tau=({float(tq):g}, {float(tvv):g})")
    s_lo, _ = sqrt_bounds(a)
    _, s_hi = sqrt_bounds(b)
    _, s_v = sqrt_bounds(tv)
    for u in u_vertices(p):
        coef = structure.coefficients([Fraction(int(x)) for x in u])
        for s in s_vertices(s_lo, s_hi, s_v):
            Q = cast(np.ndarray, sum(cf * pe_scaled(t, *s, bmat=_obmat) for cf, t in zip(coef, terms)))
            need_pd((Q + Q.T) / 2, f"pe at u={u}, s=({float(s[0]):.6g}, {float(s[1]):.6g})")
    return RationalReport(ok=not failures, checked=checked, failures=tuple(failures))


#: The older names of :class:`RationalReport` and :func:`rational_check` (the "exact" re-check).
ExactReport = RationalReport
exact_check = rational_check
