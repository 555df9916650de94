"""Bounded-real-lemma certificates for the recovery error e = y − y_n (``docs/recovery.md``).

For one input channel k (ḋ or ẏ_r) of the error system
(:func:`dobcert.systems.error.error_system`), ``E Z̃' = M(θ) Z̃ − E ψ``, ``e = C Z̃`` with
ψ = Z_ss,k(θ) w the steady state, ``M(θ) ψ + N_k(θ) w = 0``, and ``V = Z̃ᵀ P E Z̃`` with P of
the structure of :mod:`dobcert.lmi.structure`:

    V̇ + e² − γ² w² = ξᵀ F ξ ≤ 0,

* **eliminated** form (Z_ss,k does not depend on θ), ξ = (Z̃, w):
  ``F = [[He(P M) + CᵀC, −P E Z_ss], [·, −γ²]]``;
* **lifted** form (Z_ss,k depends on θ), ξ = (Z̃, ψ, w); the identity
  ``2 (R_1ᵀ Z̃ + R_2ᵀ ψ)ᵀ (M ψ + N_k w) = 0`` with constant multipliers R_1, R_2 is added:
  ``F = [[He(P M) + CᵀC, −P E + R_1 M, R_1 N_k], [·, He(R_2 M), R_2 N_k], [·, ·, −γ²]]``.

F is multi-affine in (τ_q, τ_v) (P E is bilinear, He(P M) affine), so its four corner values
bound the rectangle [a, b] × [0, τ̄_v]; in u it is quadratic with the same leading
coefficient ``diag(He(P_j M̃_j), 0, …)`` as the stability LMI, so the multiconvexity
conditions of :mod:`dobcert.lmi.check` make the u-vertices suffice. F ⪯ −μ I at every
vertex, with P E ≻ 0, gives ‖T_k‖∞ ≤ γ for every (θ, τ) in the cell.

:func:`solve_channel` minimises γ² (one SDP per channel and cell) and :func:`check_channel`
re-checks the result in numpy: the stability part (P E ≻ 0, He(P M) ≺ 0, curvature) through
:func:`dobcert.lmi.check.check_solution` of the stacked system, and F at every vertex with
:func:`dobcert.lmi.check.fp_bound`, charged with the curvature deficit.

Examples
--------
>>> import dobcert
>>> from dobcert.systems.error import error_system
>>> es = error_system(dobcert.examples.paper())
>>> sol, out = solve_channel(es, "d_dot", (0.1, 0.105), 0.02, "pdlf")
>>> check_channel(es, sol, (0.1, 0.105), 0.02).ok
True
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, replace
from typing import cast

import numpy as np

from dobcert.core.exceptions import SolverFailure, VerificationError
from dobcert.lmi.check import Condition, VerificationReport, check_solution, fp_bound, normalise
from dobcert.lmi.solvers import CvxpySolver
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
    u_vertices,
)
from dobcert.lmi.structures import get_structure

__all__ = ["FORMS", "GainSolution", "NoGainSolution", "solve_channel", "check_channel", "certified_solution",
           "brl_matrix", "loop_data", "input_scale"]

#: How the steady state enters: eliminated (θ-free Z_ss) or lifted (ψ with multipliers).
FORMS = ("eliminated", "lifted")
#: Relative margins of the program: F ⪯ −μ I with μ = DECAY × scale, Q ⪰ PE_MARGIN I.
DECAY = 1e-9
PE_MARGIN = 1e-8
#: The larger margin of the second solve (:func:`certified_solution`'s caller retries once).
RETRY_DECAY = 1e-6
#: γ² inflations tried by the check when the solver's γ² fails by rounding.
INFLATE = (1.0 + 1e-7, 1.0 + 1e-5, 1.0 + 1e-3, 1.01)


class NoGainSolution(SolverFailure):
    """The solver returned no usable point; ``outcome`` is its :class:`~dobcert.lmi.solvers.SolveOutcome`."""

    def __init__(self, message: str, outcome):
        super().__init__(message)
        self.outcome = outcome


@dataclass(frozen=True, eq=False)
class GainSolution:
    """A numeric BRL solution for one channel: P (``lyapunov``), multipliers, γ².

    ``R1``, ``R2`` are the lifted form's multipliers (``None`` in eliminated form).
    """

    channel: str
    form: str
    lyapunov: LyapunovSolution
    gamma2: float
    R1: np.ndarray | None = None
    R2: np.ndarray | None = None

    @property
    def gamma(self) -> float:
        return float(np.sqrt(self.gamma2))

    def to_dict(self) -> dict:
        return {"channel": self.channel, "form": self.form, "gamma2": self.gamma2,
                "lyapunov": self.lyapunov.to_dict(),
                "R1": None if self.R1 is None else self.R1.tolist(),
                "R2": None if self.R2 is None else self.R2.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "GainSolution":
        try:
            mat = lambda x: None if x is None else np.array(x, dtype=float)
            return cls(channel=str(d["channel"]), form=str(d["form"]), gamma2=float(d["gamma2"]),
                       lyapunov=LyapunovSolution.from_dict(d["lyapunov"]), R1=mat(d.get("R1")), R2=mat(d.get("R2")))
        except (KeyError, TypeError, ValueError) as exc:
            raise VerificationError(f"recovery certificate: malformed gain solution ({exc})") from exc


_LOOP_DATA: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def loop_data(es) -> LoopData:
    """The stacked system (27)+(4)+(5) in normalised box coordinates (same class as stability).

    Assembled exactly and rounded once (:meth:`LoopData.from_descriptor`, some ms), once per
    error system: the program and every check of it use the same data.
    """
    if es not in _LOOP_DATA:
        _LOOP_DATA[es] = LoopData.from_descriptor(es.descriptor, es.lo, es.hi)
    return _LOOP_DATA[es]


def _n_u(es, data: LoopData, col: int, u) -> np.ndarray:
    c = (np.asarray(es.lo) + np.asarray(es.hi)) / 2
    r = (np.asarray(es.hi) - np.asarray(es.lo)) / 2
    return es.descriptor.N(c + r * np.asarray(u, dtype=float))[:, col] if data.p else es.descriptor.N0[:, col]


def brl_block(PM, PB, C, D, gamma2, bmat=np.block):
    """The bounded real lemma of ``E Ż = M Z + B w``, ``z = C Z + D w`` with V = Zᵀ P E Z:

        F = [[He(P M) + CᵀC, P B + CᵀD], [·, DᵀD − γ² I]],

    (V̇ + |z|² − γ² |w|² = (Z, w)ᵀ F (Z, w)); one builder for every channel, which is data
    (B, C, D): the recovery channels' eliminated form (B = −E Z_ss, D = 0) and the noise
    channels (``docs/recovery.md`` §2, §8). Numpy or cvxpy via ``bmat``.
    """
    off = PB + C.T @ D
    return bmat([[PM + PM.T + C.T @ C, off], [off.T, D.T @ D - gamma2 * np.eye(D.shape[1])]])


def brl_matrix(P, M, E, C, z, n_k, gamma2, R1=None, R2=None, bmat=np.block):
    """F of the module docstring (numpy or cvxpy via ``bmat``); P = P(u, τ), E = diag(e)."""
    PM = P @ M
    CC = C.T @ C
    if R1 is None:
        return brl_block(PM, -(P @ (E @ z)[:, None]), C, np.zeros((C.shape[0], 1)), gamma2, bmat)
    A12 = -P @ E + R1 @ M
    b1 = R1 @ n_k[:, None]
    b2 = R2 @ n_k[:, None]
    R2M = R2 @ M
    return bmat([[PM + PM.T + CC, A12, b1], [A12.T, R2M + R2M.T, b2], [b1.T, b2.T, -gamma2 * np.ones((1, 1))]])


def is_noise(es, channel: str) -> bool:
    """Whether ``channel`` is one of the error system's noise channels (n → y, n → u)."""
    return any(c.name == channel for c in es.noise)


def bernstein_weights(terms, a: float, b: float) -> tuple[float, float, np.ndarray]:
    """(l, h, W): B(τ_q) = Σ_k σ^k B_k, σ = 1/τ_q ∈ [l, h], lies in the convex hull of the
    control points c_i = Σ_k W[i, k] B_k, i = 0 … ν (``docs/recovery.md`` §8).

    With σ = l + (h − l) t, t ∈ [0, 1], B is a polynomial of degree ν in t, and a
    polynomial curve lies in the convex hull of its Bernstein coefficients: the weights
    β_i(t) = C(ν, i) tⁱ (1 − t)^(ν−i) are ≥ 0 and sum to 1. W[i, k] = Σ_{j ≤ min(i, k)}
    C(k, j) l^(k−j) (h − l)^j C(i, j)/C(ν, j) ≥ 0 is computed in rationals from the floats
    l, h and rounded once (relative error ≤ EPS/2 each). l = (1/b)(1 − 4 EPS) and
    h = (1/a)(1 + 4 EPS) in floats, so [l, h] contains the exact [1/b, 1/a]. F is affine in B,
    so F ⪯ −μ I at the ν + 1 control points gives it for every τ_q of the cell; the control
    points lie in the σ box Π_k [b^-k, a^-k] of the earlier program (products of k numbers of
    [l, h], averaged), and converge to the curve as the cell narrows, where that box did not.
    """
    from fractions import Fraction
    from math import comb

    ks = [k for k, _ in terms]
    nu = max(ks)
    lo = (1.0 / b) * (1 - 4 * EPS)
    hi = (1.0 / a) * (1 + 4 * EPS)
    L, Wd = Fraction(lo), Fraction(hi) - Fraction(lo)
    W = np.array([[float(sum((comb(k, j) * L ** (k - j) * Wd ** j * Fraction(comb(i, j), comb(nu, j))
                              for j in range(min(i, k) + 1)), Fraction(0)))
                   for k in ks] for i in range(nu + 1)])
    return lo, hi, W


def _inputs(es, channel: str, cell, tq: float, tvv: float) -> list[tuple]:
    """(B, |B|, rounding bound of B) at the vertex (τ_q, τ_v) of the cell, per σ-vertex.

    The recovery channels' eliminated form has one: B = −E Z_ss (exact products with
    E's entries 1, τ_q, τ_v are charged by fp_bound's |E||Z_ss|); a noise channel one per
    control point of :func:`bernstein_weights` (the rounding of Σ_k W[i, k] B_k, of W's
    entries and the stored bounds on B_k's own rounding are charged).
    """
    if not is_noise(es, channel):
        e = es.descriptor.e_diag(tq, tvv)
        z = es.channel(channel).z_ss
        return [(-(e * z)[:, None], (np.abs(e) * np.abs(z))[:, None], np.zeros((z.size, 1)))]
    ch = es.noise_channel(channel)
    err = dict(ch.errors)
    out = []
    _, _, W = bernstein_weights(ch.terms, *cell)
    for w in W:
        B = sum((wk * bk for wk, (k, bk) in zip(w, ch.terms)), np.zeros(es.C.shape[1]))
        absB = sum((wk * np.abs(bk) for wk, (k, bk) in zip(w, ch.terms)), np.zeros(es.C.shape[1]))
        bound = sum((wk * err.get(k, 0.0) for wk, (k, _) in zip(w, ch.terms)), np.zeros(es.C.shape[1]))
        out.append((B[:, None], absB[:, None], ((1 + EPS) * bound + (len(ch.terms) + 2) * EPS * absB)[:, None]))
    return out


def input_scale(es, channel: str, cell) -> float:
    """s = 2^e ≥ 1, the smallest power of two ≥ max |B| over the control points of a noise
    channel's input (1 for the recovery channels): the program is solved for the input w/s.

    With T = diag(I, 1/s), Tᵀ F(B, γ²) T = F(B/s, γ²/s²) (:func:`brl_block`), so the program
    asks F(B/s, g) ⪯ −μ Tᵀ T (:func:`margin_weights`), which is F(B, s² g) ⪯ −μ I: the same
    feasible set and the same optimal γ² = s² g as unscaled, only better conditioned. A
    power of two makes B/s and s² g exact, and :func:`check_channel` re-checks F(B, γ²)
    itself, never the scaled matrix. Why: on the paper example's cell [0.0649, 0.0682], B
    reaches ≈ 712, P B ≈ 2e4 and γ² ≈ 3.1e6 (the largest entry of the solver's vector)
    against a margin μ ≈ 8e-6, and Clarabel's feasibility test is relative
    (tol_feas × max(1, ‖b‖ + ‖x‖ + ‖s‖)): the unscaled point violated its own F ⪯ −μ I by
    3.6e-5 in the state block, which the check rightly refused; scaled (s = 1024), it meets
    it to 1e-9 in 20 iterations instead of 36 (``docs/recovery.md`` §8).

    Examples
    --------
    >>> import dobcert
    >>> from dobcert.systems.error import error_system
    >>> es = error_system(dobcert.examples.paper())
    >>> input_scale(es, "n_u", (0.0649, 0.0682)), input_scale(es, "d_dot", (0.0649, 0.0682))
    (1024.0, 1.0)
    """
    if not is_noise(es, channel):
        return 1.0
    a, b = (float(x) for x in cell)
    m = max(float(np.max(np.abs(B))) for B, _, _ in _inputs(es, channel, (a, b), a, 0.0))
    return float(np.ldexp(1.0, np.frexp(m)[1])) if m >= 1 else 1.0


def _output(es, channel: str) -> tuple[np.ndarray, np.ndarray]:
    """(C, D) of the channel's output: e = C_e Z (recovery) or y, u (noise)."""
    if is_noise(es, channel):
        ch = es.noise_channel(channel)
        return ch.C, ch.D
    return es.C, np.zeros((1, 1))


def margin_weights(size: int, n: int, w_scale: float) -> np.ndarray:
    """The diagonal of Tᵀ T = diag(I_n, s⁻² I) (:func:`input_scale`): F(B/s, g) ⪯ −μ Tᵀ T is F ⪯ −μ I.

    Examples
    --------
    >>> margin_weights(3, 2, 4.0)
    array([1.    , 1.    , 0.0625])
    """
    return np.concatenate([np.ones(n), np.full(size - n, 1.0 / (w_scale * w_scale))])


def _program(es, channel: str, cell, tv: float, structure, terms, R1, R2, g2, mu: float, bmat,
             w_scale: float = 1.0) -> list:
    """The BRL program's matrices G ⪰ 0 (module docstring): −F − μ I at every vertex, Q − PE_MARGIN I,
    and the curvature conditions; ``bmat`` is cvxpy's or :func:`dobcert.lmi.linear_forms.bmat`, so the
    cvxpy program and the conic one are built by the same code (and the check evaluates the same F).
    ``w_scale`` s (:func:`input_scale`) divides the input, ``g2`` stands for γ²/s² and the margin is
    −μ Tᵀ T: the congruent form Tᵀ F T of the same condition (s = 1: F itself)."""
    data = loop_data(es)
    ch = None if is_noise(es, channel) else es.channel(channel)
    a, b = cell
    n, p = data.n, data.p
    C, D = _output(es, channel)
    out = []
    for u in u_vertices(p):
        coef = structure.coefficients(u)
        M = data.M(u)
        for tq, tvv in tau_vertices(a, b, tv):
            P = structure.P(terms, u, tq, tvv, bmat)
            if R1 is not None and ch is not None:
                E = np.diag(es.descriptor.e_diag(tq, tvv))
                Fs = [brl_matrix(P, M, E, C, ch.z_ss, _n_u(es, data, ch.column, u), g2, R1, R2, bmat=bmat)]
            else:
                Fs = [brl_block(P @ M, P @ (B / w_scale), C, D / w_scale, g2, bmat=bmat)
                      for B, _, _ in _inputs(es, channel, (a, b), tq, tvv)]
            out += [-sym(F) - np.diag(mu * margin_weights(F.shape[0], n, w_scale)) for F in Fs]
        for s in s_vertices(np.sqrt(a), np.sqrt(b), np.sqrt(tv)):
            Q = sym(sum(c * pe_scaled(t, s[0], s[1], s[2], bmat=bmat) for c, t in zip(coef, terms)))
            out.append(Q - PE_MARGIN * np.eye(n))
    for k, j in structure.curvature_terms(p):  # multiconvexity along u_j of the term P_k
        for tq, tvv in tau_vertices(a, b, tv):
            H = p_matrix(terms[k], tq, tvv, bmat) @ data.Mt[j]
            out.append(sym(H + H.T))
    return out


def _solve_conic(es, channel: str, cell, tv: float, structure, lifted: bool, mu: float, solver, w_scale: float):
    """The program as conic data (:mod:`dobcert.lmi.linear_forms`), solved by Clarabel's own API:
    (term blocks, R1, R2, γ², outcome); no cvxpy compile."""
    from dobcert.lmi.linear_forms import bmat, conic_problem, variables

    data = loop_data(es)
    n = data.n
    shapes = data.block_shapes()
    K = structure.n_terms(data.p)
    spec = [(*shapes[k], k in SYMMETRIC) for _ in range(K) for k in BLOCKS] + ([(n, n, False)] * 2 if lifted else [])
    vs = variables(spec, extra=1)
    terms = [dict(zip(BLOCKS, vs[i * len(BLOCKS):(i + 1) * len(BLOCKS)])) for i in range(K)]
    R1, R2 = (vs[K * len(BLOCKS)], vs[K * len(BLOCKS) + 1]) if lifted else (None, None)
    g2 = vs[-1]
    nv = g2.coef.shape[0] - 1
    objective = np.zeros(nv)
    objective[nv - 1] = 1.0
    prob = conic_problem(_program(es, channel, cell, tv, structure, terms, R1, R2, g2, mu, bmat, w_scale),
                         objective, nonneg=(nv - 1,))
    out = solver.solve(prob)
    if not out.status.has_solution or out.x is None:
        return None, None, None, None, out
    x = np.asarray(out.x, dtype=float)
    blocks = [{k: t[k].value(x) for k in BLOCKS} for t in terms]
    mats = [None if R is None else R.value(x) for R in (R1, R2)]
    return blocks, mats[0], mats[1], float(g2.value(x)[0, 0]), out


def solve_channel(es, channel: str, tau_q, tau_v_max: float, method: str = "pdlf", solver=None,
                  decay: float = DECAY, scaled: bool = False):
    """Minimise γ² for one channel over the cell; returns (GainSolution, SolveOutcome).

    ``decay`` is the relative margin μ/scale of F ⪯ −μ I (:data:`DECAY`; the certifier
    retries with :data:`RETRY_DECAY` when the solver's point fails the check by more than
    rounding, as it can on the noise channels, whose data reach 1/τ_q^ν).

    With ``scaled``, a noise channel's program is solved for the input scaled by
    :func:`input_scale` (s, a power of two; the same program) and γ² = s² × the solver's
    value, exactly; the check is of F itself. The certifier uses it as the retry of a noise
    channel whose first point fails the check (``docs/recovery.md`` §8).

    With no ``solver`` (or a conic one, :class:`~dobcert.lmi.conic_solvers.ClarabelSolver`)
    the program is assembled as conic data directly (:mod:`dobcert.lmi.linear_forms`, the
    same constraints from the same builders) and solved by Clarabel's own API; any other
    solver gets the cvxpy program (:class:`~dobcert.lmi.solvers.CvxpySolver`).

    Raises
    ------
    NoGainSolution
        If the solver returns no finite point; its ``outcome`` says whether the solver
        proved the program infeasible (the caller records infeasible or inconclusive).
    """
    from dobcert.lmi.conic_solvers import ClarabelSolver

    structure = get_structure(method)
    noise = is_noise(es, channel)
    ch = None if noise else es.channel(channel)
    data = loop_data(es)
    cell = tuple(float(x) for x in tau_q)
    tv = float(tau_v_max)
    lifted = ch is not None and not ch.theta_free
    mu = decay * data.scale
    w_scale = input_scale(es, channel, cell) if scaled else 1.0
    if solver is None or getattr(solver, "backend", "") == "conic":
        blocks_, R1v, R2v, g2v, out = _solve_conic(es, channel, cell, tv, structure, lifted, mu,
                                                   solver or ClarabelSolver(), w_scale)
        if blocks_ is None:
            raise NoGainSolution(f"{channel}: the solver returned {out.status.value} ({out.message})", out)
        values = [{k: (v + v.T) / 2 if k in SYMMETRIC else v for k, v in blk.items()} for blk in blocks_]
    else:
        values, R1v, R2v, g2v, out = _solve_cvxpy(es, channel, cell, tv, structure, lifted, mu, solver, w_scale)
    for blk in values:
        if not all(np.all(np.isfinite(v)) for v in blk.values()):
            raise NoGainSolution(f"{channel}: the solver left a P block without a finite value", out)
    if g2v is None or not np.isfinite(g2v) or any(m is not None and not np.all(np.isfinite(m)) for m in (R1v, R2v)):
        raise NoGainSolution(f"{channel}: the solver left gamma^2 or a multiplier without a finite value", out)
    sol = GainSolution(channel=channel, form="lifted" if lifted else "eliminated",
                       lyapunov=LyapunovSolution(method=method, terms=tuple(values)),
                       gamma2=max(float(g2v), 0.0) * w_scale * w_scale, R1=R1v, R2=R2v)
    return sol, out


def _solve_cvxpy(es, channel: str, cell, tv: float, structure, lifted: bool, mu: float, solver, w_scale: float):
    """The same program through cvxpy (an injected solver); (term blocks, R1, R2, γ², outcome)."""
    import cvxpy as cp

    data = loop_data(es)
    n = data.n
    shapes = data.block_shapes()
    K = structure.n_terms(data.p)
    terms = [{k: cp.Variable(s, symmetric=(k in SYMMETRIC)) for k, s in shapes.items()} for _ in range(K)]
    R1 = cp.Variable((n, n)) if lifted else None
    R2 = cp.Variable((n, n)) if lifted else None
    g2 = cp.Variable(nonneg=True)
    cons = [G >> 0 for G in _program(es, channel, cell, tv, structure, terms, R1, R2, g2, mu, cp.bmat, w_scale)]
    problem = cp.Problem(cp.Minimize(g2), cons)
    out = (solver or CvxpySolver("CLARABEL")).solve(problem)
    if not out.status.has_solution:
        raise NoGainSolution(f"{channel}: the solver returned {out.status.value} ({out.message})", out)
    blocks = []
    for t in terms:
        blk = {}
        for k in BLOCKS:
            v = t[k].value
            if v is None or not np.all(np.isfinite(v)):
                raise NoGainSolution(f"{channel}: the solver left P block {k} without a finite value", out)
            v = np.asarray(v, dtype=float)
            blk[k] = (v + v.T) / 2 if k in SYMMETRIC else v
        blocks.append(blk)
    mats = [None if R is None or R.value is None else np.asarray(R.value, dtype=float) for R in (R1, R2)]
    if lifted and any(m is None for m in mats):
        raise NoGainSolution(f"{channel}: the solver left a multiplier without a value", out)
    return blocks, mats[0], mats[1], None if g2.value is None else float(g2.value), out


def check_channel(es, sol: GainSolution, tau_q, tau_v_max: float) -> VerificationReport:
    """Re-check a :class:`GainSolution` in numpy (module docstring); ``ok`` only if all pass.

    Conditions: those of :func:`dobcert.lmi.check.check_solution` on the stacked system
    (decay, pe, curvature), and ``brl``: −λ_max(F + diag(Σ_j Λ_j, 0)) above ``fp_bound``
    plus the curvature deficit Σ_j δ_j and the loop data's rounding at every (u, τ) vertex.

    **Why Λ_j is charged to F.** Along u_j, ξᵀFξ is quadratic with leading coefficient
    ξ_1ᵀ He(P_j M̃_j) ξ_1 (``docs/recovery.md`` §3; every other block of F is affine in u).
    The stability check accepts it only as ≥ −ξ_1ᵀ Λ'_j ξ_1 with Λ'_j = Λ_j + δ_j I ⪰ 0
    (:mod:`dobcert.lmi.check`, condition 3), so the argument of ``docs/theory.md`` §5
    (relaxed curvature) gives max over the box ≤ max over the vertices of
    ξᵀ(F + diag(Σ_j Λ'_j, 0))ξ. Charging δ_j alone, as before, left a file free to carry a
    large Λ_j that pays for negative curvature in the stability check but not in the gain:
    a γ below the true worst-case gain of an interior plant then passed. The program never
    writes Λ_j (they are zero), so honest certificates are unchanged. Both δ_j and Λ_j are
    in P's own units here (the stability check works on P scaled by 2^-e; δ_j is scaled
    back exactly).
    """
    data = loop_data(es)
    noise = is_noise(es, sol.channel)
    ch = None if noise else es.channel(sol.channel)
    a, b = (float(x) for x in tau_q)
    tv = float(tau_v_max)
    base = check_solution(data, sol.lyapunov, (a, b), tv)
    problems = list(base.reasons)
    free = ch is None or ch.theta_free
    want = "eliminated" if free else "lifted"
    if sol.form not in FORMS or (sol.form != want and (noise or want == "lifted")):
        problems.append(f"{sol.channel}: form {sol.form!r} is not valid here (" + (
            "a noise channel has no steady state to lift)" if noise else
            f"the steady state {'does not depend' if free else 'depends'} on theta)"))
    if sol.form == "lifted" and (sol.R1 is None or sol.R2 is None or np.shape(sol.R1) != (data.n, data.n)
                                 or np.shape(sol.R2) != (data.n, data.n)):
        problems.append(f"{sol.channel}: the lifted form needs two {data.n}x{data.n} multipliers")
    if ch is not None and ch.dc > ch.tol:
        problems.append(f"{sol.channel}: C Z_ss = {ch.dc:.3g} is not zero, so T has a pole at s = 0")
    if problems or not base.conditions:
        return replace(base, ok=False, reasons=tuple(problems))
    e = normalise(sol.lyapunov)[1]  # check_solution's deficits are for P·2^-e: back to P's units (exact)
    deficit = float(np.ldexp(float(sum(base.curvature_deficit)), e))
    lam, lam_abs = _curvature_charge(sol.lyapunov, data.n)
    structure = get_structure(sol.lyapunov.method)  # known: check_solution refused any other name
    K = len(sol.lyapunov.terms) + len(sol.lyapunov.curvature)
    C, D = _output(es, sol.channel)
    absR = [None if R is None else np.abs(R) for R in (sol.R1, sol.R2)]
    worst = (np.inf, 0.0, "")
    count = 0
    with np.errstate(over="raise", invalid="raise"):
        for u in u_vertices(data.p):
            M = data.M(u)
            absM = np.abs(data.Mc) + sum((np.abs(m) for m in data.Mt), np.zeros_like(M))
            for tq, tvv in tau_vertices(a, b, tv):
                P = structure.P(sol.lyapunov.terms, u, tq, tvv)
                absP = cast(np.ndarray, sum(np.abs(p_matrix(t, tq, tvv)) for t in sol.lyapunov.terms))
                if sol.form == "lifted" and ch is not None:
                    E = np.diag(es.descriptor.e_diag(tq, tvv))
                    nk = _n_u(es, data, ch.column, u)
                    pairs = [(brl_matrix(P, M, E, C, ch.z_ss, nk, sol.gamma2, sol.R1, sol.R2),
                              brl_matrix(absP, absM, E, np.abs(C), np.abs(ch.z_ss), np.abs(nk), -abs(sol.gamma2),
                                         *absR), 0.0)]
                else:
                    pairs = [(brl_block(P @ M, P @ B, C, D, sol.gamma2),
                              brl_block(absP @ absM, absP @ absB, np.abs(C), np.abs(D), -abs(sol.gamma2)),
                              2 * float(np.linalg.norm(absP @ err)))
                             for B, absB, err in _inputs(es, sol.channel, (a, b), tq, tvv)]
                for F, Fabs, b_err in pairs:
                    F = (F + F.T) / 2
                    F[:data.n, :data.n] += lam
                    Fabs = np.abs(Fabs) + np.abs(Fabs).T
                    Fabs[:data.n, :data.n] += lam_abs
                    top = float(np.linalg.eigvalsh(F)[-1])
                    fp = (fp_bound(F.shape[0], K + data.p + 3, Fabs, F) + deficit + _data_bound(absP, absM, absR)
                          + b_err)
                    count += 1
                    if -top - fp < worst[0] - worst[1] or not worst[2]:
                        worst = (-top, fp, f"u={u}, tau=({tq:g}, {tvv:g})")
    brl = Condition("brl", worst[0], worst[1], worst[0] / data.scale, count, worst[2])
    charged = (f" (F includes the curvature matrices Lambda_j, lambda_max(sum Lambda_j) = "
               f"{float(np.linalg.eigvalsh(lam)[-1]):.3g}, charged to the gain as to stability)"
               if np.any(lam != 0) else "")
    reasons = () if brl.ok else (f"brl: margin {brl.margin:.3g} does not exceed the required {brl.required:.3g} "
                                 f"at {brl.worst_vertex}{charged}",)
    return replace(base, ok=bool(base.ok and brl.ok), conditions=(*base.conditions, brl),
                   reasons=tuple(base.reasons) + reasons)


def _curvature_charge(lyap: LyapunovSolution, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(Σ_j sym(Λ_j), Σ_j |sym(Λ_j)|): what the curvature matrices add to F's (1,1) block."""
    lam, lam_abs = np.zeros((n, n)), np.zeros((n, n))
    for c in lyap.curvature:
        L = sym(np.asarray(c, dtype=float))
        lam, lam_abs = lam + L, lam_abs + np.abs(L)
    return lam, lam_abs


def _data_bound(absP: np.ndarray, absM: np.ndarray, absR: list) -> float:
    """How far rounding the loop data once moves F: ρ ‖2 |P| M_abs‖_F, plus ρ ‖|R_1| M_abs‖_F
    and ρ ‖2 |R_2| M_abs‖_F in lifted form (:mod:`dobcert.lmi.check`, "The loop data")."""
    out = data_bound(absP, absM)
    if absR[0] is not None:
        out += data_bound(absR[0], absM) / np.sqrt(2) + data_bound(absR[1], absM)
    return float(out)


def certified_solution(es, sol: GainSolution, tau_q, tau_v_max: float):
    """Check ``sol``, inflating γ² by :data:`INFLATE` while only rounding fails; (sol, report)."""
    report = check_channel(es, sol, tau_q, tau_v_max)
    for f in INFLATE:
        if report.ok:
            break
        sol = replace(sol, gamma2=sol.gamma2 * f)
        report = check_channel(es, sol, tau_q, tau_v_max)
    return sol, report
