"""cvxpy programs for the full-loop descriptor LMIs over a τ_q cell, built once per loop.

One function, :func:`build_program`, writes the LMIs of :mod:`dobcert.lmi.check`
(same structure helpers :func:`~dobcert.lmi.check.p_matrix` and
:func:`~dobcert.lmi.check.pe_scaled`, so program and check cannot drift apart):

    minimise t  subject to, at every vertex u ∈ {±1}^p,
        I ⪯ Q(u, s) ⪯ t I                                   s ∈ {√a, √b} × {0, √τ̄_v}
        He(P(u, τ) M(u)) + Σ_j Λ_j ⪯ −μ I                   τ ∈ {a, b} × {0, τ̄_v}
        He(P_j(τ) M̃_j) + Λ_j ⪰ 0,  Λ_j ⪰ 0                  (pdlf; Λ_j = 0 for "strict")

The LMIs are homogeneous in P, so ``Q ⪰ I`` fixes the scale and t bounds the condition
number of the scaled P E; μ = ``decay_margin`` × the data's scale (‖M_c‖ + Σ‖M̃_j‖) is
the strictness margin. The cell ends, τ̄_v, their square roots and μ are cvxpy
Parameters and the program is DPP, so a new cell is a re-solve, not a recompile.

Curvature: ``"strict"`` is multiconvexity He(P_j M̃_j) ⪰ 0 (Gahinet, Apkarian & Chilali,
IEEE TAC 41(3), 1996); ``"relaxed"`` allows concavity along u_j paid for on the vertex
LMIs (the curvature-deficit bound of :mod:`dobcert.lmi.check`); it contains the
strict program (Λ_j = 0).

Formulations: ``"plain"`` uses the descriptor coordinates; ``"balanced"`` applies a
diagonal power-of-two similarity T (scipy's ``matrix_balance`` on |M_c| + Σ|M̃_j|),
which keeps the block structure of P because T commutes with E, and maps P back as
P = T⁻ᵀ P̃ T⁻¹ (Λ likewise), so the check always runs in the original coordinates.

Examples
--------
>>> import dobcert
>>> from dobcert.lmi.structure import LoopData
>>> prog = build_program(LoopData.from_loop(dobcert.examples.paper()), "common")
>>> prog.problem.is_dcp(dpp=True)
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dobcert.core.exceptions import SolverFailure
from dobcert.lmi.structure import (
    BLOCKS,
    SYMMETRIC,
    LoopData,
    LyapunovSolution,
    p_matrix,
    pe_scaled,
    tau_vertices,
    u_vertices,
)
from dobcert.lmi.structures import get_structure

__all__ = ["CURVATURES", "FORMULATIONS", "Program", "build_program", "balancing", "unbalance"]

CURVATURES = ("strict", "relaxed")
FORMULATIONS = ("plain", "balanced")


def balancing(data: LoopData) -> np.ndarray:
    """Diagonal (powers of two) d with diag(d)⁻¹ |M| diag(d) balanced (scipy ``matrix_balance``)."""
    from scipy.linalg import matrix_balance

    absM = np.abs(data.Mc) + sum((np.abs(m) for m in data.Mt), np.zeros_like(data.Mc))
    _, (scale, _) = matrix_balance(absM + 1e-300, permute=False, separate=True)
    return np.asarray(scale, dtype=float)


def unbalance(terms, d: np.ndarray, ns: int, nf: int) -> tuple:
    """Map P̃'s blocks back to the original coordinates, P = T⁻ᵀ P̃ T⁻¹ with T = diag(d).

    The symmetric blocks are made exactly symmetric (fl(a + b) = fl(b + a)), as the
    check requires.
    """
    di = 1.0 / np.asarray(d, dtype=float)
    d1, d2, d3 = di[:ns], di[ns:ns + nf], di[ns + nf:]
    left = {"P11": d1, "P12": d1, "P13": d1, "P22": d2, "X": d2, "P33": d3}
    right = {"P11": d1, "P12": d2, "P13": d3, "P22": d2, "X": d3, "P33": d3}
    out = []
    for t in terms:
        blk = {}
        for k in BLOCKS:
            v = left[k][:, None] * np.asarray(t[k], dtype=float) * right[k][None, :]
            blk[k] = (v + v.T) / 2 if k in SYMMETRIC else v
        out.append(blk)
    return tuple(out)


@dataclass(eq=False)
class Program:
    """A compiled-once cvxpy program and the handles needed to re-solve it.

    Attributes
    ----------
    problem : cvxpy.Problem
    method, curvature, formulation : str
    compile_time : float
        Seconds cvxpy spent compiling in the last solve (``problem.compilation_time``:
        the full compilation on the first solve, the DPP parameter update afterwards).
    first_compile_time : float
        The same for the first solve.
    """

    problem: object
    method: str
    curvature: str
    formulation: str
    params: dict
    terms: list
    lams: list
    d: np.ndarray
    scale: float
    compile_time: float = 0.0
    first_compile_time: float = 0.0
    solves: int = 0

    def set_cell(self, tau_q, tau_v_max: float, decay_margin: float) -> None:
        """Set the Parameters for the cell [a, b], τ̄_v and the relative margin."""
        a, b = (float(x) for x in tau_q)
        tv = float(tau_v_max)
        vals = {"a": a, "b": b, "tv": tv, "sa": np.sqrt(a), "sb": np.sqrt(b), "sv": np.sqrt(tv),
                "sav": np.sqrt(a * tv), "sbv": np.sqrt(b * tv), "mu": float(decay_margin) * self.scale}
        for k, v in vals.items():
            self.params[k].value = v

    def solve(self, solver):
        """Solve with ``solver`` (a :class:`~dobcert.lmi.solvers.Solver`); records compile time once."""
        out = solver.solve(self.problem)
        ct = getattr(self.problem, "compilation_time", None)
        self.compile_time = float(ct) if ct is not None else 0.0
        if self.solves == 0:
            self.first_compile_time = self.compile_time
        self.solves += 1
        return out

    def solution(self) -> LyapunovSolution:
        """The numeric P (and Λ) in the original coordinates.

        Raises
        ------
        SolverFailure
            If the variables hold no finite values.
        """
        vals = []
        for t in self.terms:
            blk = {}
            for k in BLOCKS:
                v = t[k].value
                if v is None or not np.all(np.isfinite(v)):
                    raise SolverFailure(f"the solver left P block {k} without a finite value")
                blk[k] = np.asarray(v, dtype=float)
            vals.append(blk)
        ns = self.terms[0]["P11"].shape[0]
        nf = self.terms[0]["P22"].shape[0]
        terms = unbalance(vals, self.d, ns, nf)
        di = 1.0 / self.d
        lams = []
        for L in self.lams:
            v = L.value
            if v is None or not np.all(np.isfinite(v)):
                raise SolverFailure("the solver left a curvature matrix without a finite value")
            lams.append(di[:, None] * np.asarray(v, dtype=float) * di[None, :])
        return LyapunovSolution(method=self.method, terms=terms, curvature=tuple(lams))


def build_program(data: LoopData, method: str = "pdlf", curvature: str = "strict",
                  formulation: str = "plain") -> Program:
    """Build the cvxpy program for the Lyapunov structure ``method`` once.

    Parameters
    ----------
    data : LoopData
    method : str
        A registered structure (:func:`dobcert.lmi.structures.get_structure`): "common", "pdlf", ...
    curvature : {"strict", "relaxed"}
        Only for a structure with curvature conditions (see the module docstring).
    formulation : {"plain", "balanced"}

    Returns
    -------
    Program

    Raises
    ------
    ValueError
        On an unknown method, curvature or formulation.
    """
    import cvxpy as cp

    structure = get_structure(method)
    if curvature not in CURVATURES:
        raise ValueError(f"curvature must be one of {CURVATURES}, got {curvature!r}")
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {FORMULATIONS}, got {formulation!r}")
    d = balancing(data) if formulation == "balanced" else np.ones(data.n)
    Mc = data.Mc / d[:, None] * d[None, :]
    Mt = [m / d[:, None] * d[None, :] for m in data.Mt]
    p, n = data.p, data.n
    shapes = data.block_shapes()

    def new_term():
        return {k: cp.Variable(s, symmetric=(k in ("P11", "P22", "P33"))) for k, s in shapes.items()}

    K = structure.n_terms(p)
    terms = [new_term() for _ in range(K)]
    curv = structure.curvature_terms(p)
    relaxed = curvature == "relaxed" and bool(curv)
    lams = [cp.Variable((n, n), symmetric=True) for _ in curv] if relaxed else []
    par = {k: cp.Parameter(nonneg=True, value=1.0) for k in ("a", "b", "tv", "sa", "sb", "sv", "sav", "sbv", "mu")}
    t = cp.Variable()
    eye = np.eye(n)
    sym = lambda A: (A + A.T) / 2
    lam_sum = sum(lams) if lams else 0
    taus = tau_vertices(par["a"], par["b"], par["tv"])
    ss = [(par["sa"], 0.0, 0.0), (par["sa"], par["sv"], par["sav"]), (par["sb"], 0.0, 0.0), (par["sb"], par["sv"], par["sbv"])]
    cons = []
    for u in u_vertices(p):
        coef = structure.coefficients(u)
        M = Mc + sum((uj * m for uj, m in zip(u, Mt)), np.zeros_like(Mc))
        for tq, tv in taus:
            P = sum(c * p_matrix(tm, tq, tv, cp.bmat) for c, tm in zip(coef, terms))
            cons.append(sym(P @ M + (P @ M).T + lam_sum) << -par["mu"] * eye)
        for s in ss:
            Q = sym(sum(c * pe_scaled(tm, *s, bmat=cp.bmat) for c, tm in zip(coef, terms)))
            cons += [Q >> eye, Q << t * eye]
    for i, (k, j) in enumerate(curv):  # multiconvexity along u_j of the term P_k
        for tq, tv in taus:
            H = p_matrix(terms[k], tq, tv, cp.bmat) @ Mt[j]
            cons.append(sym(H + H.T + (lams[i] if lams else 0)) >> 0)
        if lams:
            cons.append(lams[i] >> 0)
    problem = cp.Problem(cp.Minimize(t), cons)
    return Program(problem=problem, method=method, curvature=structure.curvature(curvature),
                   formulation=formulation, params=par, terms=terms, lams=lams, d=d, scale=data.scale)
