"""The full-loop LMIs assembled directly as a conic program for Clarabel (no cvxpy).

The program is the one of :mod:`dobcert.lmi.programs` with three changes that shrink it
and one that removes the compile (docs/theory.md, section 5; issue 17):

* **No upper bound Q ⪯ t I, no objective.** The scale is fixed by Q ⪰ I as before and
  the program is a pure feasibility problem (``objective="feasibility"``, the default):
  t was free, so the feasible set is the same as the cvxpy program's, with half the
  PSD blocks of size n for Q. Clarabel then stops at a point well inside the feasible
  set. Measured on the paper example's cells: 14–17 interior-point iterations against
  36–53 with ``objective="trace"`` (minimise tr P11 + tr P22 + tr P33 of P_0, i.e. tr Q
  at u = 0, bounded below by Q ⪰ I), and decay margins 10⁻³…0.4 instead of the
  required 10⁻⁵, so a P also covers neighbouring cells (:mod:`dobcert.certificates.shortcuts`).
* **The τ_v = 0 vertices of Q split.** At s_v = 0, Q = diag([[P11, s_q P12], [·, P22]],
  P33); P33 ⪰ I does not depend on s_q, so it is imposed once per u vertex.
* **common has one Q per s vertex**, not one per u vertex (Q does not depend on u).
* **Closed-form coefficients.** Each LMI is ``svec(F_0) + A x ⪰ 0`` with A built from
  sparse maps ``x ↦ vec P(τ)`` and ``vec P ↦ svec He(P M)`` (Kronecker products), per
  vertex and cell, in milliseconds; Clarabel's own API solves it
  (:class:`dobcert.lmi.conic_solvers.ClarabelSolver`).

**Constraint generation** for p ≥ ``CG_MIN_P``: the decay and Q LMIs are imposed on a
working set of box vertices, every vertex is screened with batched eigenvalues
(:func:`screen`), the most violated are added, and the solve repeats. This is sound
because a point is certified only by :func:`dobcert.lmi.check.check_solution` at every
vertex, never by the screen; an infeasible working-set program proves the full program
infeasible (it has a subset of the constraints).

Clarabel's PSD cone is the scaled upper triangle, column by column, off-diagonals × √2.

Examples
--------
>>> import dobcert
>>> from dobcert.lmi.structure import LoopData
>>> prog = ConicProgram(LoopData.from_loop(dobcert.examples.paper()), "pdlf")
>>> prog.set_cell((0.1, 0.12), 0.02, 1e-5)
>>> prob = prog.assemble(prog.all_vertices())
>>> prob.A.shape[1], len(prob.cones)   # 3 terms x 36 entries; 4 u x (4 decay + 5 Q) + 2 x 4 curvature
(108, 44)
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from dobcert.core.exceptions import SolverFailure
from dobcert.lmi.conic_solvers import ConicProblem
from dobcert.lmi.programs import balancing, unbalance
from dobcert.lmi.solvers import SolveOutcome
from dobcert.lmi.structure import (
    BLOCKS,
    SYMMETRIC,
    LoopData,
    LyapunovSolution,
    s_vertices,
    tau_vertices,
)
from dobcert.lmi.structures import Structure, get_structure

__all__ = ["ConicProgram", "screen", "CG_MIN_P", "OBJECTIVES", "svec_op"]

#: What the program minimises (see the module docstring): nothing, or tr Q at u = 0.
OBJECTIVES = ("feasibility", "trace")
#: Constraint generation over box vertices from this many uncertain parameters on.
CG_MIN_P = 8
#: At most this many working-set rounds per cell.
CG_MAX_ROUNDS = 30
_R2 = np.sqrt(2.0)


def svec_op(idx, n: int) -> sp.csr_matrix:
    """S with S vec(A) = svec(A + Aᵀ) on the principal submatrix ``idx`` (row-major vec).

    svec is Clarabel's: upper triangle column by column, off-diagonals × √2.
    """
    idx = list(idx)
    rows, cols, vals = [], [], []
    r = 0
    for jj, j in enumerate(idx):
        for i in idx[:jj + 1]:
            w = 1.0 if i == j else _R2
            rows += [r, r]
            cols += [i * n + j, j * n + i]
            vals += [w, w]
            r += 1
    return sp.csr_matrix((vals, (rows, cols)), shape=(r, n * n))


def _svec_identity(k: int) -> np.ndarray:
    return np.concatenate([np.r_[np.zeros(j), 1.0] for j in range(k)])


class _Layout:
    """Where each scalar variable of one term of P sits in P(τ) and Q(s) (row-major vec).

    ``P[key]`` maps the term's variables to vec of the part of P(τ) scaled by
    1, τ_q or τ_v (key "0", "q", "v"); ``Q[key]`` likewise for Q(s) with 1, s_q, s_v,
    s_q s_v ("0", "q", "v", "qv"). The maps are read off
    :func:`~dobcert.lmi.structure.p_matrix` and :func:`~dobcert.lmi.structure.pe_scaled`
    (both affine in their scalars), one unit block entry at a time, so the program has
    the structure the checks use, by construction.
    """

    def __init__(self, data: LoopData):
        from dobcert.lmi.structure import p_matrix, pe_scaled

        n = self.n = data.n
        self.shapes = data.block_shapes()
        self.index: list[tuple[str, int, int]] = []
        for k in BLOCKS:
            h, w = self.shapes[k]
            self.index += [(k, i, j) for i in range(h) for j in range(i if k in SYMMETRIC else 0, w)]
        self.nv = len(self.index)
        parts: dict[str, dict[str, tuple[float, ...]]] = {
            "P": {"0": (0.0, 0.0), "q": (1.0, 0.0), "v": (0.0, 1.0)},
            "Q": {"0": (0.0, 0.0, 0.0), "q": (1.0, 0.0, 0.0), "v": (0.0, 1.0, 0.0), "qv": (0.0, 0.0, 1.0)}}
        fns: dict[str, Any] = {"P": p_matrix, "Q": pe_scaled}
        cols: dict = {(m, key): ([], [], []) for m in parts for key in parts[m]}
        unit = np.zeros(self.nv)
        for v in range(self.nv):
            unit[v] = 1.0
            B = self.blocks(unit)
            unit[v] = 0.0
            for m, fn in fns.items():
                base = fn(B, *parts[m]["0"])
                for key, args in parts[m].items():
                    part = base if key == "0" else fn(B, *args) - base
                    nz = np.flatnonzero(part)
                    store = cols[(m, key)]
                    store[0].extend(part.ravel()[nz])
                    store[1].extend(nz)
                    store[2].extend([v] * len(nz))
        mk = lambda m: {key: sp.csr_matrix((cols[(m, key)][0], (cols[(m, key)][1], cols[(m, key)][2])),
                                           shape=(n * n, self.nv)) for key in parts[m]}
        self.P, self.Q = mk("P"), mk("Q")

    def blocks(self, x: np.ndarray) -> dict:
        """One term's blocks from its variable vector."""
        out = {k: np.zeros(s) for k, s in self.shapes.items()}
        for v, (k, i, j) in enumerate(self.index):
            out[k][i, j] = x[v]
            if k in SYMMETRIC:
                out[k][j, i] = x[v]
        return out


def screen(terms, Mc, Mt, tau_q, tau_v_max, structure: Structure, chunk: int = 4096):
    """λ_max(He(P(u, τ) M(u))) and λ_min(Q(u, s)) at every box vertex, batched (numpy eigvalsh).

    ``terms`` are the blocks of the ``structure``'s terms of P in the coordinates of ``Mc``/``Mt``.
    Returns (vertices V × p, decay V × 4, pe V × 4), vertices in the order of
    :func:`~dobcert.lmi.structure.u_vertices`. A screen, not a check: it has no
    floating-point bound and certifies nothing (:func:`dobcert.lmi.check.check_solution` does).
    """
    from dobcert.lmi.structure import p_matrix, pe_scaled

    p = len(Mt)
    a, b = tau_q
    V = ((np.arange(2 ** p)[:, None] >> np.arange(p - 1, -1, -1)[None, :]) & 1) * 2.0 - 1.0
    Mts = np.array(Mt).reshape(p, *Mc.shape) if p else np.zeros((0, *Mc.shape))
    taus = tau_vertices(a, b, tau_v_max)
    ss = s_vertices(np.sqrt(a), np.sqrt(b), np.sqrt(tau_v_max))
    Pt = [np.array([p_matrix(t, tq, tv) for t in terms]) for tq, tv in taus]
    Qt = [np.array([pe_scaled(t, *s) for t in terms]) for s in ss]
    decay, pe = np.empty((len(V), 4)), np.empty((len(V), 4))
    for lo in range(0, len(V), chunk):
        U = V[lo:lo + chunk]
        C = structure.coefficient_matrix(U)
        Mu = Mc[None] + np.einsum("vj,jab->vab", U, Mts)
        for i in range(4):
            H = np.einsum("vk,kab->vab", C, Pt[i]) @ Mu
            decay[lo:lo + chunk, i] = np.linalg.eigvalsh(H + H.transpose(0, 2, 1))[:, -1]
            Q = np.einsum("vk,kab->vab", C, Qt[i])
            pe[lo:lo + chunk, i] = np.linalg.eigvalsh((Q + Q.transpose(0, 2, 1)) / 2)[:, 0]
    return V, decay, pe


class ConicProgram:
    """The full-loop program of one loop and method as sparse conic data; satisfies the
    interface of :class:`dobcert.lmi.programs.Program` (``set_cell``, ``solve``, ``solution``).

    Attributes
    ----------
    compile_time : float
        Seconds spent assembling the conic data for the last cell (all rounds).
    stats : dict
        Of the last solve: rounds, working-set size, vertices, iterations, solve and
        screen seconds.
    """

    def __init__(self, data: LoopData, method: str = "pdlf", formulation: str = "balanced",
                 objective: str = "feasibility"):
        if objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
        self.structure = get_structure(method)
        if formulation not in ("plain", "balanced"):
            raise ValueError(f"formulation must be 'plain' or 'balanced', got {formulation!r}")
        t0 = time.perf_counter()
        self.data, self.method, self.formulation = data, method, formulation
        self.curvature = self.structure.curvature("strict")
        self.d = balancing(data) if formulation == "balanced" else np.ones(data.n)
        d = self.d
        self.Mc = data.Mc / d[:, None] * d[None, :]
        self.Mt = [m / d[:, None] * d[None, :] for m in data.Mt]
        self.K = self.structure.n_terms(data.p)
        self.curv = self.structure.curvature_terms(data.p)
        self.scale = data.scale
        lay = self.lay = _Layout(data)
        n, (ns, nf, _) = data.n, data.sizes
        self.S = {"full": svec_op(range(n), n), "top": svec_op(range(ns + nf), n), "v": svec_op(range(ns + nf, n), n)}
        self.I = {k: _svec_identity(len(r)) for k, r in
                  (("full", range(n)), ("top", range(ns + nf)), ("v", range(ns + nf, n)))}
        eye = sp.identity(n, format="csr")
        he = lambda M: (self.S["full"] @ sp.kron(eye, sp.csr_matrix(M.T))).tocsr()
        self.G = [{key: (he(M) @ lay.P[key]).tocsr() for key in lay.P} for M in [self.Mc, *self.Mt]]
        self.EQ = {part: {key: (0.5 * self.S[part] @ lay.Q[key]).tocsr() for key in lay.Q} for part in self.S}
        self.q = np.zeros(self.K * lay.nv)
        if objective == "trace":
            for v, (k, i, j) in enumerate(lay.index):
                if k in SYMMETRIC and i == j:
                    self.q[v] = 1.0
        self.working: list | None = None  # kept across cells: active vertices move little
        self.cell: tuple[float, float, float, float] | None = None
        self.compile_time = self.first_compile_time = 0.0
        self.build_time = time.perf_counter() - t0
        self.solves = 0
        self.stats: dict[str, Any] = {}
        self.x: np.ndarray | None = None

    def all_vertices(self) -> list:
        from dobcert.lmi.structure import u_vertices

        return u_vertices(self.data.p)

    def set_cell(self, tau_q, tau_v_max: float, decay_margin: float) -> None:
        a, b = (float(x) for x in tau_q)
        self.cell = (a, b, float(tau_v_max), float(decay_margin) * self.scale)

    def _current(self) -> tuple[float, float, float, float]:
        if self.cell is None:
            raise SolverFailure("set_cell must be called before solve")
        return self.cell

    def _row(self, coef, D) -> sp.csr_matrix:
        return sp.kron(sp.csr_matrix(np.asarray(coef, dtype=float)[None, :]), D, format="csr")

    def size_hint(self) -> tuple[int, int]:
        """(largest PSD block, number of blocks) of the program on all 2^p box vertices.

        With constraint generation (p ≥ CG_MIN_P) a round has fewer, but the working set
        grows inside one solve, so the hint is the full program's (the solver chosen for
        the first round would otherwise meet hundreds of blocks in the last).
        """
        p, K = self.data.p, self.K
        m = self.data.sizes[2]
        nq = 4 + (1 if m else 0)
        V = 2 ** p
        return self.data.n, (V * (4 + nq) + 4 * len(self.curv) if K > 1 else 4 * V + nq)

    def q_lmis(self, coef) -> list:
        """(A, b) of Q(u, s) − I ⪰ 0 at the s vertices of the current cell, for the term
        coefficients ``coef`` = c(u) of the structure (common: (1,)). At s_v = 0, Q = diag(top, P33): the
        top block per s_q, and P33 once."""
        a, b, tv, _ = self._current()
        EQ, out = self.EQ, []
        svs = s_vertices(np.sqrt(a), np.sqrt(b), np.sqrt(tv))
        for sq, sv, sqv in svs:
            if sv == 0:
                out.append((self._row(coef, -(EQ["top"]["0"] + sq * EQ["top"]["q"])), -self.I["top"]))
            else:
                out.append((self._row(coef, -(EQ["full"]["0"] + sq * EQ["full"]["q"] + sv * EQ["full"]["v"]
                                              + sqv * EQ["full"]["qv"])), -self.I["full"]))
        if self.I["v"].size and any(sv == 0 for _, sv, _ in svs):
            out.append((self._row(coef, -EQ["v"]["0"]), -self.I["v"]))
        return out

    def assemble(self, vertices) -> ConicProblem:
        """The conic data (s = b − A x ∈ PSD cones) for the current cell on these box vertices."""
        a, b, tv, mu = self._current()
        K = self.K
        rows, rhs, cones = [], [], []

        def lmi(A, b0):
            rows.append(A)
            rhs.append(b0)
            cones.append(("psd", int(round((np.sqrt(8 * len(b0) + 1) - 1) / 2))))

        taus = tau_vertices(a, b, tv)  # the vertex sets the checks use (lmi.structure)
        for u in vertices:
            coef = self.structure.coefficients(u)
            Dk = {key: self.G[0][key] + sum((uj * self.G[j + 1][key] for j, uj in enumerate(u)),
                                            sp.csr_matrix(self.G[0][key].shape)) for key in ("0", "q", "v")}
            for tq, tvv in taus:  # −He(P M) − μ I ⪰ 0
                lmi(self._row(coef, Dk["0"] + tq * Dk["q"] + tvv * Dk["v"]), -mu * self.I["full"])
            if K > 1 or u is vertices[0]:  # Q − I ⪰ 0 (common: Q does not depend on u)
                for A, b0 in self.q_lmis(coef):
                    lmi(A, b0)
        if self.curv:  # multiconvexity He(P_k(τ) M̃_j) ⪰ 0
            for k, j in self.curv:
                e = np.zeros(K)
                e[k] = 1.0
                G = self.G[j + 1]
                for tq, tvv in taus:
                    lmi(self._row(e, -(G["0"] + tq * G["q"] + tvv * G["v"])), np.zeros(G["0"].shape[0]))
        A = sp.vstack(rows, format="csc")
        nx = A.shape[1]
        return ConicProblem(P=sp.csc_matrix((nx, nx)), q=self.q.copy(), A=A, b=np.concatenate(rhs),
                            cones=tuple(cones))

    def solve(self, solver) -> SolveOutcome:
        """Solve the cell; from p ≥ CG_MIN_P on a working set of vertices grown by :func:`screen`."""
        if self.cell is None:
            raise SolverFailure("set_cell must be called before solve")
        t0 = time.perf_counter()
        p = self.data.p
        full = p < CG_MIN_P
        verts = self.all_vertices() if full else list(self.working or [(-1.0,) * p, (1.0,) * p])
        self.compile_time, self.x = 0.0, None
        rounds, st, iters, screen_t = 0, 0.0, 0, 0.0
        while True:
            tc = time.perf_counter()
            prob = self.assemble(verts)
            self.compile_time += time.perf_counter() - tc
            out = solver.solve(prob)
            rounds += 1
            st += out.solve_time or 0.0
            iters += out.iterations or 0
            if out.x is None or not out.status.has_solution:
                break
            self.x = np.asarray(out.x, dtype=float)
            if full or rounds >= CG_MAX_ROUNDS:
                break
            ts = time.perf_counter()
            add = self._violated(set(verts))
            screen_t += time.perf_counter() - ts
            if not add:
                break
            verts = verts + add
        if not full and self.x is not None:
            self.working = verts
        if self.solves == 0:
            self.first_compile_time = self.compile_time
        self.solves += 1
        self.stats = {"rounds": rounds, "working_set": len(verts), "vertices": 2 ** p, "iterations": iters,
                      "solve_s": st, "screen_s": screen_t, "compile_s": self.compile_time, "cones": len(prob.cones),
                      "variables": self.K * self.lay.nv}
        msg = f"{out.message}; {rounds} round(s), {len(verts)}/{2 ** p} vertices, {iters} iterations"
        return SolveOutcome(out.status, st, time.perf_counter() - t0, msg, iterations=iters)

    def _violated(self, have: set, per_round: int = 4) -> list:
        """The box vertices outside the working set whose decay or Q condition the point misses."""
        a, b, tv, mu = self._current()
        if self.x is None:
            raise SolverFailure("no point to screen")
        terms = [self.lay.blocks(self.x[k * self.lay.nv:(k + 1) * self.lay.nv]) for k in range(self.K)]
        V, decay, pe = screen(terms, self.Mc, self.Mt, (a, b), tv, self.structure)
        bad_d = decay.max(axis=1) + mu / 2  # > 0: misses half the decay margin
        bad_q = 0.5 - pe.min(axis=1)  # > 0: Q ⪰ I/2 fails
        out: list[tuple[float, ...]] = []
        for bad in (bad_d, bad_q):
            for i in np.argsort(-bad)[:per_round * 4]:
                u = tuple(float(x) for x in V[i])
                if bad[i] > 0 and u not in have and u not in out and len(out) < 2 * per_round:
                    out.append(u)
        return out

    def solution(self) -> LyapunovSolution:
        """The numeric P in the original coordinates (``Program.solution``'s contract)."""
        if self.x is None or not np.all(np.isfinite(self.x)):
            raise SolverFailure("the solver left P without a finite value")
        nv, (ns, nf, _) = self.lay.nv, self.data.sizes
        terms = [self.lay.blocks(self.x[k * nv:(k + 1) * nv]) for k in range(self.K)]
        return LyapunovSolution(method=self.method, terms=unbalance(terms, self.d, ns, nf), curvature=())
