"""Theorem 1's fast subsystem: LMI certificates that A_f(g) (24) is Hurwitz on a g-range.

A_f ((24); docs/theory.md §3) is affine in g, A_f(g) = A_c + u A_r with
g = g_c + u g_r, u ∈ [−1, 1]. Two Lyapunov structures:

* ``common``: one P ≻ 0 with He(P A_f(g)) ≺ 0 at g_lo and g_hi (quadratic stability;
  affine in g, so the two ends suffice);
* ``pdlf``: P(u) = P_0 + u P_1 ≻ 0 at u = ±1 (affine) and He(P(u) A_f(u)) ≺ 0 at u = ±1,
  plus the multiconvexity condition He(P_1 A_r) ⪰ 0 (Gahinet, Apkarian & Chilali, IEEE
  TAC 41(3), 1996), under which the quadratic u ↦ wᵀHe(P A_f)w is convex, so its maximum
  is at an end.

Each solution is checked in numpy against the floating-point bound of
:func:`dobcert.lmi.check.fp_bound` and then exactly (Sylvester's criterion on the
rational P, :func:`dobcert.lmi.rational.is_positive_definite`; a slightly negative
numeric multiconvexity term is charged to the end conditions as in
:mod:`dobcert.lmi.check`). The result is reported beside Lemma 1's symbolic set
(:func:`dobcert.references.lemma1.af_symbolic`): a certified range must lie inside it.

Examples
--------
>>> import dobcert
>>> c = certify_af(dobcert.examples.triple(), method="pdlf")
>>> c.status.value, c.lemma1_box_inside
('certified', True)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Sequence, cast

import numpy as np

from dobcert.core.serial import jsonable
from dobcert.lmi.check import fp_bound
from dobcert.lmi.rational import is_positive_definite
from dobcert.lmi.solvers import Attempt, CvxpySolver, Solver, SolverStatus
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structures import Structure, get_structure
from dobcert.systems.realizations import reduced

if TYPE_CHECKING:
    from dobcert.model.loop import DOBLoop

__all__ = ["AfCertificate", "certify_af", "af_matrices"]


def af_matrices(loop: DOBLoop, g_range: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray, tuple]:
    """(A_c, A_r, (g_lo, g_hi)) with A_f(g_c + u g_r) = A_c + u A_r, from :func:`dobcert.reduced`."""
    glo, ghi = (float(loop.plant.g[0, 0]), float(loop.plant.g[0, 1])) if g_range is None else map(float, g_range)
    if not (0 < glo <= ghi and np.isfinite(ghi)):
        raise ValueError(f"g_range: need 0 < g_lo <= g_hi, got ({glo}, {ghi})")
    lo, hi = reduced(loop, {"g": glo}).A_f, reduced(loop, {"g": ghi}).A_f
    return (lo + hi) / 2, (hi - lo) / 2, (glo, ghi)


@dataclass(frozen=True, eq=False)
class AfCertificate:
    """Result of :func:`certify_af`.

    ``status`` is CERTIFIED only if the numpy check and the rational check passed;
    INFEASIBLE (the solver proved the LMI infeasible) is not a claim that A_f has an
    unstable g in the range. ``lemma1_box_inside`` is Lemma 1's exact answer for the
    same range (None if :mod:`dobcert.references.lemma1` is unavailable).
    """

    status: CellStatus
    method: str
    g_range: tuple
    P: tuple
    solver_status: SolverStatus
    margins: dict = field(default_factory=dict)
    exact: bool = False
    lemma1_box_inside: bool | None = None
    lemma1_intervals: tuple = ()
    attempts: tuple = ()

    def to_dict(self) -> dict:
        """JSON-ready; P's terms as nested lists."""
        return jsonable({"status": self.status.value, "method": self.method, "g_range": list(self.g_range),
                         "P": [np.asarray(p).tolist() for p in self.P], "solver_status": self.solver_status.value,
                         "margins": dict(self.margins), "exact": self.exact, "lemma1_box_inside": self.lemma1_box_inside,
                         "lemma1_intervals": [list(iv) for iv in self.lemma1_intervals],
                         "attempts": [a.to_dict() for a in self.attempts]})

    def __repr__(self) -> str:
        return (f"AfCertificate({self.status.value}, method={self.method!r}, g in [{self.g_range[0]:g}, {self.g_range[1]:g}], "
                f"exact={self.exact}, lemma1_box_inside={self.lemma1_box_inside})")


def _lemma1(loop: DOBLoop, g_range: tuple[float, float]
            ) -> tuple[bool | None, tuple[tuple[float, float], ...]]:
    try:
        from dobcert.references.lemma1 import af_symbolic
    except ImportError:  # pragma: no cover - lemma1 is another stage of the package
        return None, ()
    ex = af_symbolic(loop)
    inside = any(lo < g_range[0] and g_range[1] < hi for lo, hi in ex.g_intervals)
    return inside, tuple(ex.g_intervals)


def _check(Ac: np.ndarray, Ar: np.ndarray, P: Sequence[np.ndarray], structure: Structure
           ) -> tuple[bool, bool, dict[str, float]]:
    """Numeric then rational check of the ``structure``'s terms ``P`` over u ∈ [−1, 1]; returns (ok, exact_ok, margins)."""
    n = Ac.shape[0]
    us = (-1.0, 1.0)
    curv = structure.curvature_terms(1)
    at = lambda terms, u: cast(np.ndarray, sum(c * Pk for c, Pk in zip(structure.coefficients((u,)), terms)))
    Ps = [at(P, u) for u in us]
    absP = cast(np.ndarray, sum(np.abs(Pk) for Pk in P))
    absA = np.abs(Ac) + np.abs(Ar)
    deficit = 0.0
    for k, _ in curv:  # multiconvexity along u: He(P_k A_r) ⪰ 0, its deficit charged to the ends
        H = P[k] @ Ar
        H = H + H.T
        deficit += max(0.0, -float(np.linalg.eigvalsh(H)[0]) + fp_bound(n, 2, 2 * np.abs(P[k]) @ np.abs(Ar), H))
    dec, pe = np.inf, np.inf
    ok = True
    for u, Pu in zip(us, Ps):
        H = Pu @ (Ac + u * Ar)
        H = H + H.T
        m = -float(np.linalg.eigvalsh(H)[-1])
        ok &= m > fp_bound(n, 4, 2 * absP @ absA, H) + deficit
        q = float(np.linalg.eigvalsh((Pu + Pu.T) / 2)[0])
        ok &= q > fp_bound(n, 2, absP, Pu)
        dec, pe = min(dec, m), min(pe, q)
    margins = {"decay": dec, "pe": pe, "curvature_deficit": deficit}
    if not ok:
        return False, False, margins
    # exact: Fractions of the float data; δ = 2·deficit + tiny, charged to the end conditions
    fq = lambda a: [[Fraction(float(x)) for x in row] for row in np.atleast_2d(a)]
    A_c, A_r = np.array(fq(Ac), dtype=object), np.array(fq(Ar), dtype=object)
    Pq = [np.array(fq(Pk), dtype=object) for Pk in P]
    eye = np.array([[Fraction(int(i == k)) for k in range(n)] for i in range(n)], dtype=object)
    delta = Fraction(0)
    if curv:
        delta = Fraction(2 * deficit + 1e-12 * max(1.0, max(float(np.linalg.norm(P[k])) for k, _ in curv)))
    exact = True
    for k, _ in curv:
        H = Pq[k] @ A_r
        exact &= is_positive_definite((H + H.T + delta * eye).tolist())
    for uq in (Fraction(-1), Fraction(1)):  # the vertices again, as exact rationals
        Pu = at(Pq, uq)
        H = Pu @ (A_c + uq * A_r)
        exact &= is_positive_definite((-(H + H.T) - delta * eye).tolist())
        exact &= is_positive_definite(((Pu + Pu.T) / 2).tolist())
    return bool(exact), bool(exact), margins


def certify_af(loop: DOBLoop, method: str = "common", *, g_range: tuple[float, float] | None = None,
               decay_margin: float = 1e-6, solvers: Sequence[str | Solver] = ("CLARABEL", "SCS")) -> AfCertificate:
    """Certify that A_f(g) is Hurwitz for every g in ``g_range`` (default: the loop's g-box).

    Parameters
    ----------
    loop : DOBLoop
    method : str
        A registered Lyapunov structure (:mod:`dobcert.lmi.structures`), read with one
        parameter (g): ``"common"`` or ``"pdlf"``.
    g_range : (g_lo, g_hi), optional
    decay_margin : float
        He(P A_f) ⪯ −μ I with μ = decay_margin × (‖A_c‖ + ‖A_r‖); P ⪰ I fixes the scale.
    solvers : sequence of str or Solver

    Returns
    -------
    AfCertificate

    Raises
    ------
    ValueError
        On an unknown method or a bad g-range.
    """
    import cvxpy as cp

    structure = get_structure(method)
    Ac, Ar, grange = af_matrices(loop, g_range)
    n = Ac.shape[0]
    Pv = [cp.Variable((n, n), symmetric=True) for _ in range(structure.n_terms(1))]
    t = cp.Variable()
    mu = decay_margin * (np.linalg.norm(Ac, 2) + np.linalg.norm(Ar, 2))
    sym = lambda A: (A + A.T) / 2
    cons = []
    for u in (-1.0, 1.0):
        Pu = cast(Any, sum(c * Pk for c, Pk in zip(structure.coefficients((u,)), Pv)))   # a cvxpy expression
        cons += [sym(Pu @ (Ac + u * Ar) + (Pu @ (Ac + u * Ar)).T) << -mu * np.eye(n), Pu >> np.eye(n), Pu << t * np.eye(n)]
    for k, _ in structure.curvature_terms(1):
        cons.append(sym(Pv[k] @ Ar + (Pv[k] @ Ar).T) >> 0)
    prob = cp.Problem(cp.Minimize(t), cons)
    lemma_inside, lemma_int = _lemma1(loop, grange)
    attempts, last = [], SolverStatus.UNKNOWN
    for s in solvers:
        solver = CvxpySolver(s) if isinstance(s, str) else s
        try:
            out = solver.solve(prob)
        except Exception as exc:  # an injected or broken solver: never certified
            attempts.append(Attempt(getattr(solver, "name", "?"), "af", SolverStatus.RAISED, 0.0, message=str(exc)))
            continue
        last = out.status
        attempts.append(Attempt(solver.name, "af", out.status, out.wall_time, out.solve_time))
        if out.status.proves_infeasible:
            return AfCertificate(CellStatus.INFEASIBLE, method, grange, (), out.status, attempts=tuple(attempts),
                                 lemma1_box_inside=lemma_inside, lemma1_intervals=lemma_int)
        vals = [Pk.value for Pk in Pv]
        if any(v is None or not np.all(np.isfinite(v)) for v in vals):
            continue
        P = tuple(np.asarray(v, dtype=float) for v in vals)
        ok, exact, margins = _check(Ac, Ar, P, structure)
        if ok:
            return AfCertificate(CellStatus.CERTIFIED, method, grange, P, out.status, margins, exact,
                                 lemma_inside, lemma_int, tuple(attempts))
    return AfCertificate(CellStatus.INCONCLUSIVE, method, grange, (), last, attempts=tuple(attempts),
                         lemma1_box_inside=lemma_inside, lemma1_intervals=lemma_int)
