"""Independent (numpy-only) verification of a full-loop Lyapunov certificate.

**Conditions checked** (T = {a, b} × {0, τ̄_v}, S = {√a, √b} × {0, √τ̄_v}, U = {±1}^p):

1. ``decay``: λ_max(He(P(u, τ) M(u)) + Σ_j Λ'_j) < 0 for all u ∈ U, τ ∈ T;
2. ``pe``: λ_min(Q(u, s)) > 0 for all u ∈ U, s ∈ S;
3. ``curvature`` (a structure with parameter terms, pdlf): Λ'_j = Λ_j + δ_j I with Λ'_j ⪰ 0 and He(P_j(τ) M̃_j) + Λ'_j ⪰ 0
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

4. ``decay_box``, for a certificate with S-procedure ``multipliers`` (a P constant over
   the box): λ_max(W(τ)) < 0 at the four τ vertices, W of :mod:`dobcert.lmi.box`, with
   the requirement raised by the bound on the channels' residuals. It implies (1) at
   every point of the box, vertices included, at a cost that grows as (n + p)³ rather
   than 2^p. The vertex family (1) is checked as well up to :data:`VERTEX_MAX_P`
   parameters (both must pass); above that, (1) is implied and not enumerated. (2) is
   unchanged (for such a P, Q does not depend on u: four matrices).

**Scale.** The conditions are homogeneous in (P, Λ): multiplying every term of P and
every Λ_j by c > 0 multiplies each vertex matrix by c and leaves every sign unchanged.
The rounding bound below, however, is mostly relative, and for a P whose entries are
tiny (near or in the subnormal range) a relative bound would shrink to zero while the
absolute rounding error does not. So before checking, :func:`normalise` multiplies P
and Λ by the power of two 2^-e that brings their largest entry into [1/2, 1). A power
of two changes no mantissa, so this is exact (it is checked: every entry scales back
to itself, and no scaled entry is subnormal). Non-finite and subnormal entries are
rejected outright, with a reason. Recorded margins are those of the normalised P, so
a P multiplied by a power of two has exactly the same margins.

**Floating-point bound.** For a symmetric matrix H = Σ products of the stored terms,
the computed Ĥ satisfies ‖Ĥ − H‖_F ≤ γ ‖|P|·|M|‖_F-type bounds (Higham, *Accuracy and
Stability of Numerical Algorithms*, §3.5: |fl(AB) − AB| ≤ γ_n |A||B|, γ_n = nu/(1 − nu),
plus (K + 1)u for each K-term sum), and LAPACK's symmetric eigensolver returns the exact
eigenvalues of Ĥ + F with ‖F‖₂ ≤ p(n) u ‖Ĥ‖₂ (Weyl's inequality turns both into
eigenvalue errors). We take

    fp(H) = 4 (n + K + 4) (eps ‖A_abs‖_F + n · tiny) + 2 n eps ‖Ĥ‖_F,

eps = 2.2e-16 = 2u, tiny = 2.2e-308 (the smallest normal float), A_abs the entrywise
product of absolute values of the factors (summed over terms), K the number of terms:
a factor ≥ 2 above the first-order bounds with p(n) = n.

The ``n · tiny`` term makes the bound hold in absolute terms, where underflow breaks
the relative model. With gradual underflow, fl(x·y) = x·y(1 + δ) + η with |δ| ≤ u and
|η| ≤ 2⁻¹⁰⁷⁵ (half the smallest subnormal), while additions of subnormals are exact.
Each entry of Ĥ takes at most 2(nK + K) products (the τ-scalings, the matrix products
and Λ), so underflow adds at most 2(n + 1)K·2⁻¹⁰⁷⁵ per entry and n times that in the
Frobenius norm; LAPACK's eigensolvers add absolute terms of order n·safmin (safmin =
tiny). 4(n + K + 4)·n·tiny exceeds the first by a factor above 2⁵¹ and the second by
4(n + K + 4). After :func:`normalise` the relative terms dominate for any reasonable
P, so the absolute term matters only for data that would otherwise underflow; it also
makes the requirement strictly positive, so a margin of +1e-320 never passes.

**The loop data.** M_c and M̃_j are assembled in exact rational arithmetic from the
loop's numbers and rounded once (:class:`~dobcert.lmi.structure.LoopData`), so each
entry of the float data differs from the exact one by at most
ρ = :data:`~dobcert.lmi.structure.DATA_ROUNDING` times its size: |M̂(u) − M(u)| ≤
ρ M_abs entrywise for |u_j| ≤ 1, M_abs = |M̂_c| + Σ|M̂_j|. Hence
‖He(P (M̂ − M))‖₂ ≤ ρ ‖2 |P| M_abs‖_F, which is added to every decay requirement, as
ρ ‖2 |P_j| |M̃_j|‖_F to every curvature term (:func:`~dobcert.lmi.structure.data_bound`). (Assembled in floats,
M_j = M(e_j) − M(0) cancels when the nominal entries are large: an error 10³ times
the rest of the bound was seen.) ``rational=True`` (:mod:`dobcert.lmi.rational`) uses the
exact data themselves.

The structure of P and the vertex sets are in :mod:`dobcert.lmi.structure`.

Examples
--------
Solve the pdlf program of one cell with Clarabel and check its P here, outside the solver
(the :class:`~dobcert.certificates.certifier.Certifier` does the same, a layer above):

>>> import dobcert
>>> from dobcert.lmi.conic import ConicProgram
>>> from dobcert.lmi.conic_solvers import ClarabelSolver
>>> from dobcert.lmi.structure import LoopData
>>> data = LoopData.from_loop(dobcert.examples.paper())
>>> prog = ConicProgram(data, "pdlf")
>>> prog.set_cell((0.1, 0.12), 0.02, 1e-5)
>>> prog.solve(ClarabelSolver()).status.value
'optimal'
>>> check_solution(data, prog.solution(), (0.1, 0.12), 0.02).ok
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Sequence, cast

import numpy as np

from dobcert.core.exceptions import VerificationError
from dobcert.core.serial import jsonable
from dobcert.lmi.box import box_matrices
from dobcert.lmi.structure import (
    BLOCKS,
    EPS,
    SYMMETRIC,
    LoopData,
    LyapunovSolution,
    data_bound,
    p_matrix,
    pe_scaled,
    s_vertices,
    sym,
    tau_vertices,
)
from dobcert.lmi.structures import COMMON, get_structure, structure_names

__all__ = ["Condition", "VerificationReport", "fp_bound", "check_solution", "normalise", "TINY"]

#: The smallest normal float64 (the absolute term of :func:`fp_bound`).
TINY = float(np.finfo(float).tiny)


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
        Every condition passed (and, with ``rational=True``, the rational re-check too).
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
    bound: str = "fp(H) = 4 (n + K + 4) (eps ||A_abs||_F + n tiny) + 2 n eps ||H||_F, P scaled by 2^-e to unit size"
    exact: bool | None = None
    reasons: tuple = ()
    scale: float = 1.0

    def __repr__(self) -> str:
        parts = ", ".join(f"{c.name} {'ok' if c.ok else 'FAILED'} ({c.margin:.3g} > {c.required:.3g})" for c in self.conditions)
        return f"VerificationReport(ok={self.ok}, {parts}" + (f", exact={self.exact}" if self.exact is not None else "") + ")"

    def margins(self) -> dict:
        """{condition: relative margin}, as stored in certificates."""
        return {c.name: c.relative for c in self.conditions}

    @classmethod
    def from_dict(cls, d: dict) -> "VerificationReport":
        """Rebuild from :meth:`to_dict` output ("inf"/"-inf" read back; raises KeyError/TypeError/ValueError)."""
        def num(x: str | float | None) -> float:
            if isinstance(x, str):
                return {"inf": np.inf, "-inf": -np.inf}.get(x, np.nan)
            return np.nan if x is None else float(x)

        conds = tuple(Condition(c["name"], num(c["margin"]), num(c["required"]), num(c["relative"]),
                                int(c["vertices"]), str(c["worst_vertex"])) for c in d["conditions"])
        return cls(ok=bool(d["ok"]), conditions=conds, curvature_deficit=tuple(float(x) for x in d["curvature_deficit"]),
                   bound=str(d["bound"]), exact=d.get("exact"), reasons=tuple(d["reasons"]), scale=float(d["scale"]))

    def to_dict(self) -> dict:
        """JSON-ready (a non-finite margin or bound is written "inf"/"-inf")."""
        return jsonable({"ok": self.ok, "bound": self.bound, "exact": self.exact, "reasons": list(self.reasons),
                "scale": self.scale, "curvature_deficit": list(self.curvature_deficit),
                "conditions": [{"name": c.name, "margin": c.margin, "required": c.required,
                                "relative": c.relative, "vertices": c.vertices, "worst_vertex": c.worst_vertex,
                                "ok": c.ok} for c in self.conditions]})


class _Worst:
    """Keeps the vertex whose margin exceeds its requirement by the least."""

    def __init__(self) -> None:
        self.slack, self.margin, self.required, self.at = np.inf, np.inf, 0.0, ""

    def offer(self, margin: float, required: float, at: str) -> None:
        slack = margin - required
        if not np.isfinite(slack) or slack < self.slack or not self.at:
            self.slack, self.margin, self.required, self.at = slack, margin, required, at
            if not np.isfinite(slack):
                self.slack = -np.inf

    def condition(self, name: str, scale: float, count: int) -> "Condition":
        return Condition(name, self.margin, self.required, self.margin / scale, count, self.at)


#: With multipliers, the box vertices are also enumerated up to this many parameters.
VERTEX_MAX_P = 12
#: Vertices per batch of the vectorised check (memory: BATCH · n² floats per array).
BATCH = 4096


def _vertex_batches(p: int) -> Iterator[np.ndarray]:
    """{−1, 1}^p in the order of :func:`~dobcert.lmi.structure.u_vertices`, BATCH rows at a time."""
    bits = np.arange(p - 1, -1, -1)
    for lo in range(0, 2 ** p, BATCH):
        idx = np.arange(lo, min(lo + BATCH, 2 ** p))
        yield ((idx[:, None] >> bits[None, :]) & 1) * 2.0 - 1.0


def _least(slack: np.ndarray) -> int:
    """Index of the smallest slack; a non-finite slack counts as the smallest."""
    bad = ~np.isfinite(slack)
    return int(np.argmax(bad)) if bad.any() else int(np.argmin(slack))


def _u(row: np.ndarray) -> tuple:
    return tuple(float(x) for x in row)


def fp_bound(n: int, K: int, abs_prod: np.ndarray, H: np.ndarray) -> float:
    """fp(H) = 4 (n + K + 4) (eps ‖A_abs‖_F + n·tiny) + 2 n eps ‖Ĥ‖_F (module docstring).

    ``abs_prod`` is the entrywise bound Σ|factors| of the terms H was summed from. The
    ``n·tiny`` term covers underflow, so the bound is never 0.

    Examples
    --------
    >>> fp_bound(2, 1, np.zeros((2, 2)), np.zeros((2, 2))) > 0
    True
    """
    return (4 * (n + K + 4) * (EPS * float(np.linalg.norm(abs_prod)) + n * TINY)
            + 2 * n * EPS * float(np.linalg.norm(H)))


def normalise(sol: LyapunovSolution) -> tuple[LyapunovSolution, int, tuple]:
    """(P, Λ) multiplied by 2^-e so that the largest entry lies in [1/2, 1) (exact), e, problems.

    ``problems`` names non-finite or subnormal entries, or a P whose entries span more
    than the float range (so that scaling would round); it is empty when the scaled
    solution is exactly the given one times 2^-e.

    Examples
    --------
    >>> s = LyapunovSolution("common", ({k: np.full((1, 1), 2.0 ** -1060) for k in BLOCKS},))
    >>> normalise(s)[2][0]
    'P term 0 block P11 has subnormal entries (below 2.2e-308; 6 matrices do), where rounding is not relative; rescale P'
    >>> s = LyapunovSolution("common", ({k: np.full((1, 1), 3 * 2.0 ** -1000) for k in BLOCKS},))
    >>> float(normalise(s)[0].terms[0]["P11"][0, 0]), normalise(s)[1]
    (0.75, -998)
    """
    problems = []
    named = [(f"P term {i} block {k}", np.asarray(t[k], dtype=float)) for i, t in enumerate(sol.terms) for k in BLOCKS]
    named += [(f"curvature matrix {j}", np.asarray(c, dtype=float)) for j, c in enumerate(sol.curvature)]
    named += [(f"multipliers of tau vertex {i}", np.asarray(m, dtype=float)) for i, m in enumerate(sol.multipliers)]
    bad = [label for label, a in named if not np.all(np.isfinite(a))]
    if bad:
        problems.append(f"{bad[0]} is not finite ({len(bad)} matrices have NaN or inf entries)")
    sub = [label for label, a in named if np.all(np.isfinite(a)) and np.any((a != 0) & (np.abs(a) < TINY))]
    if sub:
        problems.append(f"{sub[0]} has subnormal entries (below {TINY:.2g}; {len(sub)} matrices do), where "
                        "rounding is not relative; rescale P")
    if problems:
        return sol, 0, tuple(problems)
    big = max((float(np.max(np.abs(a))) for _, a in named if a.size), default=0.0)
    if big == 0.0:
        return sol, 0, ()
    e = int(np.frexp(big)[1])
    scale = lambda a: np.ldexp(a, -e)
    for label, a in named:
        s = scale(a)
        if not np.array_equal(np.ldexp(s, e), a) or np.any((s != 0) & (np.abs(s) < TINY)):
            return sol, e, (f"{label}: P's entries span more than the float range, so rescaling it to unit "
                            "size is not exact",)
    terms = tuple({k: scale(np.asarray(t[k], dtype=float)) for k in BLOCKS} for t in sol.terms)
    curv = tuple(scale(np.asarray(c, dtype=float)) for c in sol.curvature)
    mult = tuple(scale(np.asarray(m, dtype=float)) for m in sol.multipliers)
    return LyapunovSolution(method=sol.method, terms=terms, curvature=curv, multipliers=mult), e, ()


def _shape_problems(data: LoopData, sol: LyapunovSolution) -> list[str]:
    out = []
    if sol.method not in structure_names():
        out.append(f"unknown method {sol.method!r}; expected one of {structure_names()}")
        return out
    structure = get_structure(sol.method)
    want = structure.n_terms(data.p)
    if len(sol.terms) != want:
        out.append(f"{sol.method} needs {want} term(s) of P, the certificate has {len(sol.terms)}")
    ncurv = len(structure.curvature_terms(data.p))
    if len(sol.curvature) not in (0, ncurv):
        out.append(f"{sol.method} needs {ncurv} curvature matrices, the certificate has {len(sol.curvature)}")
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
    if sol.multipliers:
        c = data.channels[0].shape[1]
        if len(sol.multipliers) != 4 or any(np.shape(m) != (c,) for m in sol.multipliers):
            out.append(f"multipliers must be 4 rows (one per tau vertex) of {c} numbers (one per channel)")
        moving = [i for i, t in enumerate(sol.terms[1:], 1) for k in BLOCKS if np.any(np.asarray(t[k]) != 0)]
        if moving or any(np.any(np.asarray(m) != 0) for m in sol.curvature):
            out.append("multipliers certify a P that is constant over the box; this P has nonzero P_j or curvature "
                       f"terms (term {moving[0] if moving else '-'})")
    return out


def check_solution(data: LoopData, sol: LyapunovSolution, tau_q: Sequence[float], tau_v_max: float) -> VerificationReport:
    """Check conditions (1)–(3) of the module docstring for a numeric P, normalised first.

    P and Λ are scaled by a power of two to unit size (:func:`normalise`, exact); the
    margins are those of the normalised P.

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
    problems: tuple[str, ...] = tuple(_shape_problems(data, sol))
    if not problems:
        sol, _, problems = normalise(sol)
    if min(a, tv) < TINY:
        problems = (*problems, f"cell: tau_q = ({a:g}, {b:g}), tau_v_max = {tv:g} reach below the normal float "
                               "range; no rounding bound holds there")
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
    box = bool(sol.multipliers)
    if box:  # one P for the box (shape-checked): zero P_j terms add nothing, so check it as common
        sol = LyapunovSolution(COMMON.name, sol.terms[:1], (), sol.multipliers)
    structure = get_structure(sol.method)  # known: _shape_problems refused any other name
    K = len(sol.terms)
    absM = np.abs(data.Mc) + sum((np.abs(m) for m in data.Mt), np.zeros_like(data.Mc))
    abs_terms = lambda tq, tvv: cast(np.ndarray, sum(np.abs(p_matrix(t, tq, tvv)) for t in sol.terms))
    conds = []
    deficits = []
    lam_abs = np.zeros((n, n))
    lam_sum = np.zeros((n, n))
    # (3) curvature: δ_j so that Λ_j + δ_j I ⪰ 0 and He(P_k M̃_j) + Λ_j + δ_j I ⪰ 0 provably
    curv = structure.curvature_terms(p)
    if structure.parameter_dependent:  # recorded even when p = 0 (no term: margin +inf), as files always had it
        worst, worst_at, count = np.inf, "", 0
        for i, (k, j) in enumerate(curv):
            Lj = sym(sol.curvature[i]) if sol.curvature else np.zeros((n, n))
            lam_sum = lam_sum + Lj
            lam_abs = lam_abs + np.abs(Lj)
            need = -float(np.linalg.eigvalsh(Lj)[0]) + 2 * n * EPS * float(np.linalg.norm(Lj))
            for tq, tvv in tau_vertices(a, b, tv):
                Pj = p_matrix(sol.terms[k], tq, tvv)
                H = Pj @ data.Mt[j]
                H = H + H.T + Lj
                lam = float(np.linalg.eigvalsh(H)[0])
                fp = (fp_bound(n, 2, 2 * np.abs(Pj) @ np.abs(data.Mt[j]) + np.abs(Lj), H)
                      + data_bound(np.abs(Pj), np.abs(data.Mt[j])))
                need = max(need, -lam + fp)
                count += 1
                if lam < worst:
                    worst, worst_at = lam, f"{data.names[j]}, tau=({tq:g}, {tvv:g})"
            deficits.append(max(0.0, need))
        # informational: its deficit Σ δ_j is charged to the decay condition below
        conds.append(Condition("curvature", worst, -np.inf, worst / data.scale, count, worst_at))
    total_deficit = float(sum(deficits))
    # (4) decay over the whole box through the S-procedure multipliers (lmi.box)
    if box:
        best = _Worst()
        for W, A, resid, label in box_matrices(data, sol.terms[0], sol.multipliers, a, b, tv):
            lam = float(np.linalg.eigvalsh(W)[-1])
            best.offer(-lam, fp_bound(W.shape[0], W.shape[0] - n + 3, A, W) + resid, label)
        conds.append(best.condition("decay_box", data.scale, 4))
    # (1) decay at every (u, τ) vertex, in batches of vertices (the same matrices and bound as
    # one vertex at a time: abs_terms and absM bound every u, since |u_j| <= 1)
    best = _Worst()
    Mts = np.array(data.Mt).reshape(p, n, n)
    for tq, tvv in (tau_vertices(a, b, tv) if not box or p <= VERTEX_MAX_P else []):
        Pk = np.array([p_matrix(t, tq, tvv) for t in sol.terms])
        aP = abs_terms(tq, tvv)
        fp0 = fp_bound(n, K + p + 1, 2 * aP @ absM + lam_abs, np.zeros((n, n))) + data_bound(aP, absM)
        for U in _vertex_batches(p):
            M = data.Mc[None] + np.einsum("vj,jab->vab", U, Mts)
            P = np.einsum("vk,kab->vab", structure.coefficient_matrix(U), Pk)
            H = P @ M
            H = H + H.transpose(0, 2, 1) + lam_sum
            margin = -np.linalg.eigvalsh(H)[:, -1]
            required = fp0 + 2 * n * EPS * np.linalg.norm(H, axis=(1, 2)) + total_deficit
            i = _least(margin - required)
            best.offer(float(margin[i]), float(required[i]), f"u={_u(U[i])}, tau=({tq:g}, {tvv:g})")
    if not box or p <= VERTEX_MAX_P:
        conds.append(best.condition("decay", data.scale, 2 ** p * 4))
    # (2) P E > 0 at every (u, s) vertex (for common, Q does not depend on u: one batch of one)
    best = _Worst()
    sq_lo, sq_hi, sv = np.sqrt(a), np.sqrt(b), np.sqrt(tv)
    for s in s_vertices(sq_lo, sq_hi, sv):
        Qk = np.array([pe_scaled(t, *s) for t in sol.terms])
        fp0 = fp_bound(n, K + 2, cast(np.ndarray, sum(np.abs(pe_scaled(t, *s)) for t in sol.terms)), np.zeros((n, n)))
        for U in (_vertex_batches(p) if K > 1 else [np.full((1, p), -1.0)]):
            Q = np.einsum("vk,kab->vab", structure.coefficient_matrix(U), Qk)
            Q = (Q + Q.transpose(0, 2, 1)) / 2
            low = np.linalg.eigvalsh(Q)[:, 0]
            floor = fp0 + 2 * n * EPS * np.linalg.norm(Q, axis=(1, 2))
            i = _least(low - floor)
            best.offer(float(low[i]), float(floor[i]), f"u={_u(U[i])}, s=({s[0]:.6g}, {s[1]:.6g})")
    pscale = max(1.0, float(sum(np.linalg.norm(t[k]) for t in sol.terms for k in BLOCKS)))
    conds.append(best.condition("pe", pscale, 2 ** p * 4))
    reasons = tuple(f"{c.name}: margin {c.margin:.3g} does not exceed the required {c.required:.3g} at {c.worst_vertex}"
                    for c in conds if c.name != "curvature" and not c.ok)
    ok = not reasons
    return VerificationReport(ok=ok, conditions=tuple(conds), curvature_deficit=tuple(deficits),
                              reasons=reasons, scale=data.scale)
