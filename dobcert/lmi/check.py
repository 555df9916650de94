"""Independent (numpy-only) verification of a full-loop Lyapunov certificate.

The certificate claims, for the descriptor form (27) ``E(τ_q, τ_v) Ż = M(θ) Z`` of
``shared/spec/equations.md`` (``E = diag(I, τ_q I, τ_v I)``, ``M(θ) = M_0 + Σ_j θ_j M_j``),
that ``V = Zᵀ P E Z`` is a Lyapunov function for every τ_q in the cell [a, b], every
τ_v in (0, τ̄_v] and every *constant* θ in the box. This module rebuilds each vertex
condition from the loop and the numeric P, and checks eigenvalues against a stated
floating-point bound. It never imports cvxpy.

**Structure of P** (design notes, "The full loop as a descriptor system"): with the
state blocks (slow X | fast Z1 = (ξ, ζ) | v),

    P(τ) = [[P11, P12, P13], [τ_q P12ᵀ, P22, τ_q X], [τ_v P13ᵀ, τ_v Xᵀ, P33]],

P11, P22, P33 symmetric, so that ``P E`` is symmetric and ``He(P M)`` is affine in
(τ_q, τ_v). After the congruence diag(I, τ_q^-1/2 I, τ_v^-1/2 I), ``P E ≻ 0`` is

    Q(s_q, s_v) = [[P11, s_q P12, s_v P13], [·, P22, s_q s_v X], [·, ·, P33]],   s = √τ,

multi-affine in (s_q, s_v). The box parameters are normalised, θ_j = c_j + r_j u_j with
u ∈ [−1, 1]^p, so ``M(u) = M_c + Σ u_j M̃_j`` (``M̃_j = r_j M_j``). ``common`` has one P;
``pdlf`` has ``P(u) = P_0 + Σ_j u_j P_j``, each term of the structure above.

**Conditions checked** (T = {a, b} × {0, τ̄_v}, S = {√a, √b} × {0, √τ̄_v}, U = {±1}^p):

1. ``decay``: λ_max(He(P(u, τ) M(u)) + Σ_j Λ'_j) < 0 for all u ∈ U, τ ∈ T;
2. ``pe``: λ_min(Q(u, s)) > 0 for all u ∈ U, s ∈ S;
3. ``curvature`` (pdlf): Λ'_j = Λ_j + δ_j I with Λ'_j ⪰ 0 and He(P_j(τ) M̃_j) + Λ'_j ⪰ 0
   for τ ∈ T; δ_j ≥ 0 is the *curvature deficit* this module computes from the stored
   Λ_j (δ_j = 0 when Λ_j and the multiconvexity terms pass with the floating-point bound).

Why these suffice. (2) Q is multi-affine in (s, u), so for any unit w, wᵀQw attains its
minimum over the box at a vertex: Q ≻ 0 on the box, hence P E ≻ 0 for every cell point.
(1)+(3): fix w and look along one u_j: f(t) = wᵀHe(P M)w = α + βt + γt² with
γ = wᵀHe(P_j M̃_j)w ≥ −wᵀΛ'_j w =: −c_j, c_j ≥ 0. Writing f = (linear interpolant of
the endpoint values) + γ(t − 1)(t + 1) and using (t − 1)(t + 1) ∈ [−1, 0] on [−1, 1],
f(t) ≤ max(f(−1), f(1)) + c_j (the half-width is 1 after normalisation). The curvature
term does not depend on the other u's, so applying this coordinate by coordinate,
max over the box ≤ max over the vertices of wᵀ(He(P M) + Σ_j Λ'_j)w < 0 by (1).
(Λ_j = 0 is exact multiconvexity, Gahinet, Apkarian & Chilali, IEEE TAC 41(3), 1996.)
Everything is affine in τ, so the τ vertices suffice. V̇ = Zᵀ He(P M) Z < 0 and V > 0 at
each fixed (τ, θ) then give exponential stability of E⁻¹ M(θ).

**Floating-point bound.** For a symmetric matrix H = Σ products of the stored terms,
the computed Ĥ satisfies ‖Ĥ − H‖_F ≤ γ ‖|P|·|M|‖_F-type bounds (Higham, *Accuracy and
Stability of Numerical Algorithms*, §3.5: |fl(AB) − AB| ≤ γ_n |A||B|, γ_n = nu/(1 − nu),
plus (K + 1)u for each K-term sum), and LAPACK's symmetric eigensolver returns the exact
eigenvalues of Ĥ + F with ‖F‖₂ ≤ p(n) u ‖Ĥ‖₂ (Weyl's inequality turns both into
eigenvalue errors). We take

    fp(H) = 4 (n + K + 4) eps ‖A_abs‖_F + 2 n eps ‖Ĥ‖_F,

eps = 2.2e-16 = 2u, A_abs the entrywise product of absolute values of the factors
(summed over terms), K the number of terms: a factor ≥ 2 above the first-order
bounds with p(n) = n. The loop data M_0, M_j are the float64 assembly of
:func:`dobcert.descriptor`; their own rounding (a few ulps relative) is covered by
the same factor. For a rigorous answer use ``exact=True`` (:mod:`dobcert.lmi.rational`).

Examples
--------
>>> import numpy as np, dobcert
>>> from dobcert.lmi.check import LoopData
>>> d = LoopData.from_loop(dobcert.examples.paper())
>>> d.sizes, len(d.Mt)
((2, 4, 2), 2)
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from dobcert.systems.realizations import descriptor
from dobcert.core.exceptions import VerificationError

__all__ = [
    "BLOCKS", "METHODS", "LoopData", "LyapunovSolution", "Condition", "VerificationReport",
    "p_matrix", "pe_scaled", "fp_bound", "tau_vertices", "s_vertices", "u_vertices", "check_solution",
]

#: Names of the blocks of one term of P (see the module docstring).
BLOCKS = ("P11", "P12", "P13", "P22", "X", "P33")
#: Lyapunov structures: one P for the box, or P affine in the normalised parameters.
METHODS = ("common", "pdlf")
#: Blocks that must be exactly symmetric for P E to be symmetric.
SYMMETRIC = ("P11", "P22", "P33")
EPS = float(np.finfo(float).eps)


def _sym(a):
    return (a + a.T) / 2


def p_matrix(B, tau_q, tau_v, bmat: Callable = np.block):
    """P(τ) = [[P11, P12, P13], [τ_q P12ᵀ, P22, τ_q X], [τ_v P13ᵀ, τ_v Xᵀ, P33]].

    Works on numpy arrays, object arrays of Fractions and cvxpy expressions (pass
    ``bmat=cvxpy.bmat``), so the program, the check and the exact check share one
    definition of the structure.
    """
    return bmat([[B["P11"], B["P12"], B["P13"]],
                 [tau_q * B["P12"].T, B["P22"], tau_q * B["X"]],
                 [tau_v * B["P13"].T, tau_v * B["X"].T, B["P33"]]])


def pe_scaled(B, s_q, s_v, s_qv, bmat: Callable = np.block):
    """Q(s) = [[P11, s_q P12, s_v P13], [·, P22, s_qv X], [·, ·, P33]], s_qv = s_q s_v.

    The congruence diag(I, τ_q^-1/2 I, τ_v^-1/2 I) of P E; ``s_qv`` is passed separately
    so that cvxpy programs stay DPP (a product of two parameters is not).
    """
    return bmat([[B["P11"], s_q * B["P12"], s_v * B["P13"]],
                 [s_q * B["P12"].T, B["P22"], s_qv * B["X"]],
                 [s_v * B["P13"].T, s_qv * B["X"].T, B["P33"]]])


def tau_vertices(a, b, tau_v_max):
    """T = {a, b} × {0, τ̄_v}: He(P M) is affine in (τ_q, τ_v)."""
    return [(a, 0.0), (a, tau_v_max), (b, 0.0), (b, tau_v_max)]


def s_vertices(s_lo, s_hi, s_v):
    """S = {√a, √b} × {0, √τ̄_v} as (s_q, s_v, s_q s_v) triples."""
    return [(s_lo, 0.0, 0.0), (s_lo, s_v, s_lo * s_v), (s_hi, 0.0, 0.0), (s_hi, s_v, s_hi * s_v)]


def u_vertices(p: int) -> list[tuple[float, ...]]:
    """{−1, 1}^p, the vertices of the normalised box."""
    return list(itertools.product((-1.0, 1.0), repeat=p))


@dataclass(frozen=True, eq=False)
class LoopData:
    """The descriptor data a certificate is about, in normalised box coordinates.

    Attributes
    ----------
    Mc : ndarray
        M at the box centre, ``M_0 + Σ c_j M_j``.
    Mt : tuple of ndarray
        ``M̃_j = r_j M_j`` (r_j the half-width of θ_j).
    M0, Mj, lo, hi :
        The raw affine family (for the exact check).
    sizes : (n_slow, n_fast, m)
    names : tuple of str
        The θ_j.
    scale : float
        ‖M_c‖₂ + Σ ‖M̃_j‖₂, the data's scale (margins are relative to it).
    """

    Mc: np.ndarray
    Mt: tuple
    M0: np.ndarray
    Mj: tuple
    lo: tuple
    hi: tuple
    sizes: tuple
    names: tuple
    scale: float

    @classmethod
    def from_loop(cls, loop) -> "LoopData":
        d = descriptor(loop)
        pars = loop.plant.parameters
        c = [(p.lo + p.hi) / 2 for p in pars]
        r = [(p.hi - p.lo) / 2 for p in pars]
        Mc = d.M(np.array(c)) if pars else d.M0.copy()
        Mt = tuple(rj * Mj for rj, Mj in zip(r, d.Mj))
        scale = float(np.linalg.norm(Mc, 2) + sum(np.linalg.norm(m, 2) for m in Mt))
        return cls(Mc=Mc, Mt=Mt, M0=d.M0, Mj=d.Mj, lo=tuple(p.lo for p in pars), hi=tuple(p.hi for p in pars),
                   sizes=(d.n_slow, d.n_fast, d.m), names=d.names, scale=scale)

    @property
    def n(self) -> int:
        return sum(self.sizes)

    @property
    def p(self) -> int:
        return len(self.Mt)

    def M(self, u) -> np.ndarray:
        """M at normalised parameters u ∈ [−1, 1]^p."""
        return self.Mc + sum((uj * m for uj, m in zip(u, self.Mt)), np.zeros_like(self.Mc))

    def block_shapes(self) -> dict:
        ns, nf, m = self.sizes
        return {"P11": (ns, ns), "P12": (ns, nf), "P13": (ns, m), "P22": (nf, nf), "X": (nf, m), "P33": (m, m)}


@dataclass(frozen=True, eq=False)
class LyapunovSolution:
    """Numeric P: ``terms[0]`` is P_0, ``terms[j]`` multiplies u_j (pdlf), each a dict of BLOCKS.

    ``curvature[j]`` is Λ_{j+1} (n × n, pdlf only; zeros for exact multiconvexity).
    """

    method: str
    terms: tuple
    curvature: tuple = ()

    def to_dict(self) -> dict:
        return {"method": self.method,
                "terms": [{k: np.asarray(t[k]).tolist() for k in BLOCKS} for t in self.terms],
                "curvature": [np.asarray(c).tolist() for c in self.curvature]}

    @classmethod
    def from_dict(cls, d: dict) -> "LyapunovSolution":
        try:
            terms = tuple({k: np.array(t[k], dtype=float).reshape(np.shape(t[k])) for k in BLOCKS} for t in d["terms"])
            curv = tuple(np.array(c, dtype=float) for c in d.get("curvature", []))
            return cls(method=str(d["method"]), terms=terms, curvature=curv)
        except (KeyError, TypeError, ValueError) as exc:
            raise VerificationError(f"certificate.lyapunov: malformed P ({exc}); regenerate the certificate") from exc

    def P(self, u, tau_q, tau_v) -> np.ndarray:
        """P(u, τ) = P_0(τ) + Σ u_j P_j(τ)."""
        coef = (1.0, *u)[: len(self.terms)]
        return sum(c * p_matrix(t, tau_q, tau_v) for c, t in zip(coef, self.terms))


@dataclass(frozen=True)
class Condition:
    """One checked family of vertex conditions.

    ``margin`` is the worst value over its vertices, signed so that > 0 passes
    (−λ_max for decay, λ_min for pe); ``required`` is the floating-point bound (plus the
    curvature deficit for decay) it must exceed; ``relative`` is margin / scale.
    """

    name: str
    margin: float
    required: float
    relative: float
    vertices: int
    worst_vertex: str

    @property
    def ok(self) -> bool:
        return bool(np.isfinite(self.margin) and self.margin > self.required)


@dataclass(frozen=True)
class VerificationReport:
    """Result of checking a certificate outside the solver.

    Attributes
    ----------
    ok : bool
        Every condition passed (and, in exact mode, the rational check too).
    conditions : tuple of Condition
        decay, pe, and (pdlf) curvature.
    curvature_deficit : tuple of float
        δ_j added to Λ_j (see the module docstring); 0 for a clean multiconvexity check.
    bound : str
        The floating-point bound used, as a formula.
    exact : bool or None
        Result of the rational re-check, None when not requested.
    reasons : tuple of str
        Why it failed (empty when ok).
    """

    ok: bool
    conditions: tuple
    curvature_deficit: tuple = ()
    bound: str = "fp(H) = 4 (n + K + 4) eps ||A_abs||_F + 2 n eps ||H||_F"
    exact: bool | None = None
    reasons: tuple = ()
    scale: float = 1.0

    def margins(self) -> dict:
        """{condition: relative margin}, as stored in certificates."""
        return {c.name: c.relative for c in self.conditions}

    def to_dict(self) -> dict:
        return {"ok": self.ok, "bound": self.bound, "exact": self.exact, "reasons": list(self.reasons),
                "scale": self.scale, "curvature_deficit": list(self.curvature_deficit),
                "conditions": [{"name": c.name, "margin": c.margin, "required": c.required,
                                "relative": c.relative, "vertices": c.vertices, "worst_vertex": c.worst_vertex,
                                "ok": c.ok} for c in self.conditions]}


class _Worst:
    """Keeps the vertex whose margin exceeds its requirement by the least."""

    def __init__(self):
        self.slack, self.margin, self.required, self.at = np.inf, np.inf, 0.0, ""

    def offer(self, margin: float, required: float, at: str) -> None:
        slack = margin - required
        if not np.isfinite(slack) or slack < self.slack or not self.at:
            self.slack, self.margin, self.required, self.at = slack, margin, required, at
            if not np.isfinite(slack):
                self.slack = -np.inf

    def condition(self, name: str, scale: float, count: int) -> "Condition":
        return Condition(name, self.margin, self.required, self.margin / scale, count, self.at)


def fp_bound(n: int, K: int, abs_prod: np.ndarray, H: np.ndarray) -> float:
    """fp(H) = 4 (n + K + 4) eps ‖A_abs‖_F + 2 n eps ‖Ĥ‖_F (module docstring).

    ``abs_prod`` is the entrywise bound Σ|factors| of the terms H was summed from.
    """
    return 4 * (n + K + 4) * EPS * float(np.linalg.norm(abs_prod)) + 2 * n * EPS * float(np.linalg.norm(H))


def _shape_problems(data: LoopData, sol: LyapunovSolution) -> list[str]:
    out = []
    if sol.method not in METHODS:
        out.append(f"unknown method {sol.method!r}; expected one of {METHODS}")
        return out
    want = 1 if sol.method == "common" else 1 + data.p
    if len(sol.terms) != want:
        out.append(f"{sol.method} needs {want} term(s) of P, the certificate has {len(sol.terms)}")
    if sol.method == "pdlf" and len(sol.curvature) not in (0, data.p):
        out.append(f"pdlf needs {data.p} curvature matrices, the certificate has {len(sol.curvature)}")
    shapes = data.block_shapes()
    for i, t in enumerate(sol.terms):
        for k, shp in shapes.items():
            a = np.asarray(t[k])
            if a.shape != shp:
                out.append(f"P term {i} block {k} has shape {a.shape}, the loop needs {shp}")
            elif not np.all(np.isfinite(a)):
                out.append(f"P term {i} block {k} is not finite")
            elif k in SYMMETRIC and not np.array_equal(a, a.T):
                out.append(f"P term {i} block {k} is not exactly symmetric, so P E would not be symmetric")
    for j, c in enumerate(sol.curvature):
        if np.shape(c) != (data.n, data.n) or not np.all(np.isfinite(c)):
            out.append(f"curvature matrix {j} must be a finite {data.n}x{data.n} matrix")
    return out


def check_solution(data: LoopData, sol: LyapunovSolution, tau_q: Sequence[float], tau_v_max: float) -> VerificationReport:
    """Check conditions (1)–(3) of the module docstring for a numeric P.

    Parameters
    ----------
    data : LoopData
    sol : LyapunovSolution
    tau_q : (a, b)
        The cell, 0 < a ≤ b.
    tau_v_max : float
        τ̄_v > 0.

    Returns
    -------
    VerificationReport
        ``ok`` only if every margin exceeds its floating-point bound.

    Raises
    ------
    VerificationError
        If the cell or τ̄_v is not a pair of positive numbers.

    Examples
    --------
    >>> import numpy as np, dobcert
    >>> data = LoopData.from_loop(dobcert.examples.paper())
    >>> zero = {k: np.zeros(s) for k, s in data.block_shapes().items()}
    >>> check_solution(data, LyapunovSolution("common", (zero,)), (0.1, 0.2), 0.02).ok
    False
    """
    a, b = (float(x) for x in tau_q)
    tv = float(tau_v_max)
    if not (np.isfinite(a) and np.isfinite(b) and np.isfinite(tv) and 0 < a <= b and tv > 0):
        raise VerificationError(f"cell: need 0 < a <= b and tau_v_max > 0, got tau_q = ({a}, {b}), tau_v_max = {tv}")
    problems = _shape_problems(data, sol)
    if problems:
        return VerificationReport(ok=False, conditions=(), reasons=tuple(problems), scale=data.scale)
    try:
        with np.errstate(over="raise", invalid="raise"):
            return _check(data, sol, a, b, tv)
    except (np.linalg.LinAlgError, FloatingPointError, ValueError) as exc:
        return VerificationReport(ok=False, conditions=(), scale=data.scale,
                                  reasons=(f"the vertex matrices cannot be evaluated in floating point ({exc})",))


def _check(data: LoopData, sol: LyapunovSolution, a: float, b: float, tv: float) -> VerificationReport:
    n, p = data.n, data.p
    K = len(sol.terms)
    pdlf = sol.method == "pdlf"
    us = u_vertices(p)
    absM = np.abs(data.Mc) + sum((np.abs(m) for m in data.Mt), np.zeros_like(data.Mc))
    abs_terms = lambda tq, tvv: sum(np.abs(p_matrix(t, tq, tvv)) for t in sol.terms)
    conds = []
    deficits = []
    lam_abs = np.zeros((n, n))
    lam_sum = np.zeros((n, n))
    # (3) curvature: δ_j so that Λ_j + δ_j I ⪰ 0 and He(P_j M̃_j) + Λ_j + δ_j I ⪰ 0 provably
    if pdlf:
        worst, worst_at, count = np.inf, "", 0
        for j in range(p):
            Lj = _sym(sol.curvature[j]) if sol.curvature else np.zeros((n, n))
            lam_sum = lam_sum + Lj
            lam_abs = lam_abs + np.abs(Lj)
            need = -float(np.linalg.eigvalsh(Lj)[0]) + 2 * n * EPS * float(np.linalg.norm(Lj))
            for tq, tvv in tau_vertices(a, b, tv):
                Pj = p_matrix(sol.terms[j + 1], tq, tvv)
                H = Pj @ data.Mt[j]
                H = H + H.T + Lj
                lam = float(np.linalg.eigvalsh(H)[0])
                fp = fp_bound(n, 2, 2 * np.abs(Pj) @ np.abs(data.Mt[j]) + np.abs(Lj), H)
                need = max(need, -lam + fp)
                count += 1
                if lam < worst:
                    worst, worst_at = lam, f"{data.names[j]}, tau=({tq:g}, {tvv:g})"
            deficits.append(max(0.0, need))
        # informational: its deficit Σ δ_j is charged to the decay condition below
        conds.append(Condition("curvature", worst, -np.inf, worst / data.scale, count, worst_at))
    total_deficit = float(sum(deficits))
    # (1) decay at every (u, τ) vertex
    best = _Worst()
    for u in us:
        M = data.M(u)
        for tq, tvv in tau_vertices(a, b, tv):
            P = sol.P(u, tq, tvv)
            H = P @ M
            H = H + H.T + lam_sum
            lam = float(np.linalg.eigvalsh(H)[-1])
            fp = fp_bound(n, K + p + 1, 2 * abs_terms(tq, tvv) @ absM + lam_abs, H)
            best.offer(-lam, fp + total_deficit, f"u={u}, tau=({tq:g}, {tvv:g})")
    conds.append(best.condition("decay", data.scale, len(us) * 4))
    # (2) P E > 0 at every (u, s) vertex
    best = _Worst()
    sq_lo, sq_hi, sv = np.sqrt(a), np.sqrt(b), np.sqrt(tv)
    for u in us:
        coef = (1.0, *u)[:K]
        for s in s_vertices(sq_lo, sq_hi, sv):
            Q = sum(c * pe_scaled(t, *s) for c, t in zip(coef, sol.terms))
            Q = _sym(Q)
            lam = float(np.linalg.eigvalsh(Q)[0])
            fp = fp_bound(n, K + 2, sum(np.abs(pe_scaled(t, *s)) for t in sol.terms), Q)
            best.offer(lam, fp, f"u={u}, s=({s[0]:.6g}, {s[1]:.6g})")
    pscale = max(1.0, float(sum(np.linalg.norm(t[k]) for t in sol.terms for k in BLOCKS)))
    conds.append(best.condition("pe", pscale, len(us) * 4))
    reasons = tuple(f"{c.name}: margin {c.margin:.3g} does not exceed the required {c.required:.3g} at {c.worst_vertex}"
                    for c in conds if c.name != "curvature" and not c.ok)
    ok = not reasons
    return VerificationReport(ok=ok, conditions=tuple(conds), curvature_deficit=tuple(deficits),
                              reasons=reasons, scale=data.scale)
