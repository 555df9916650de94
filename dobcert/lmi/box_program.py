"""The box program: one P and S-procedure multipliers instead of 2^p vertex LMIs (issue 17).

Finds a P constant over the box and scalars d_k > 0 per τ vertex with W(τ) ⪯ −μ I
(the matrix of :mod:`dobcert.lmi.box`) and Q(s) ⪰ I, as a conic program for Clarabel
or CVXOPT (:mod:`dobcert.lmi.conic_solvers`). The program has four blocks of size
n + c and the Q blocks of the common program, whatever p is: it grows with the
number of channels c, not with the 2^p box vertices.

It satisfies the interface of :class:`dobcert.lmi.conic.ConicProgram` (``set_cell``,
``solve``, ``solution``). Its P and multipliers certify nothing by themselves:
:func:`dobcert.lmi.check.check_solution` checks them, and the W blocks it rebuilds come
from the same :func:`~dobcert.lmi.structure.channels` of the loop data.

In the balanced coordinates of the program (T = diag(t), M̃_b = T⁻¹ M̃ T) the channels
are (T⁻¹ l_k, T r_k), so that W in the original coordinates is the congruence
diag(T⁻ᵀ, I) W_b diag(T⁻¹, I): the multipliers are the same in both.

Examples
--------
A 14-state loop with 10 uncertain parameters (1,024 box vertices, 4,096 vertex LMIs):

>>> from dobcert.lmi.check import check_solution
>>> from dobcert.lmi.conic_solvers import ClarabelSolver
>>> from dobcert.lmi.structure import LoopData
>>> from dobcert.model.examples import synthetic
>>> data = LoopData.from_loop(synthetic(seed=3, nu=2, nz=7, l=2, m=1, n_uncertain=10, tau_max=0.005))
>>> prog = BoxProgram(data)
>>> prog.set_cell((0.5, 0.6), 0.005, 1e-5)
>>> prog.solve(ClarabelSolver()).status.value
'optimal'
>>> prog.stats["cones"], prog.N   # 4 blocks W of size n + c, and the Q blocks
(9, 24)
>>> check_solution(data, prog.solution(), (0.5, 0.6), 0.005).ok
True
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from dobcert.core.exceptions import SolverFailure
from dobcert.lmi.conic import ConicProgram, svec_op
from dobcert.lmi.conic_solvers import ConicProblem
from dobcert.lmi.programs import unbalance
from dobcert.lmi.solvers import SolveOutcome
from dobcert.lmi.structure import LoopData, LyapunovSolution, tau_vertices
from dobcert.lmi.structures import COMMON

__all__ = ["BoxProgram"]


def _embed(n: int, N: int, rows: int, cols: int, r0: int, c0: int) -> sp.csr_matrix:
    """Row-major vec of a rows × cols block → row-major vec of an N × N matrix at (r0, c0)."""
    i, j = np.divmod(np.arange(rows * cols), cols)
    return sp.csr_matrix((np.ones(rows * cols), ((i + r0) * N + j + c0, np.arange(rows * cols))),
                         shape=(N * N, rows * cols))


class BoxProgram:
    """P constant over the box and four rows of multipliers, as conic data (see the module docstring)."""

    method = "common"

    def __init__(self, data: LoopData, formulation: str = "balanced", base: ConicProgram | None = None):
        t0 = time.perf_counter()
        self.data, self.formulation = data, formulation
        if base is not None and (base.method != COMMON.name or base.formulation != formulation or base.data is not data):
            raise ValueError("base must be the common ConicProgram of the same data and formulation")
        # the layout, the Q blocks and the balancing; the certifier passes the one it already has
        self.base = base if base is not None else ConicProgram(data, "common", formulation)
        t = self.base.d
        L, R, self.owner, _ = data.channels
        self.c = L.shape[1]
        n, c = data.n, self.c
        N = self.N = n + c
        lay = self.base.lay
        self.nv = lay.nv
        Lb, Rb = L / t[:, None], R * t[:, None]
        eye = sp.identity(n, format="csr")
        top = _embed(n, N, n, n, 0, 0) @ sp.kron(eye, sp.csr_matrix(self.base.Mc.T))
        right = _embed(n, N, n, c, 0, n) @ sp.kron(eye, sp.csr_matrix(Lb.T))
        self.S = svec_op(range(N), N)
        # vec of the non-symmetric half Wh (W = Wh + Whᵀ) per P part; the d columns per channel
        self.WP = {key: (self.S @ ((top + right) @ lay.P[key])).tocsr() for key in lay.P}
        dcols = np.zeros((N * N, c))
        for k in range(c):
            dcols[:n * N, k] = 0.5 * np.block([[np.outer(Rb[:, k], Rb[:, k]), np.zeros((n, c))]]).ravel()
            dcols[(n + k) * N + n + k, k] = -0.5
        self.WD = sp.csr_matrix(self.S @ sp.csr_matrix(dcols))
        self.IN = np.concatenate([np.r_[np.zeros(j), 1.0] for j in range(N)])
        self.compile_time = self.first_compile_time = 0.0
        self.build_time = time.perf_counter() - t0
        self.solves = 0
        self.stats: dict[str, Any] = {}
        self.x: np.ndarray | None = None

    def size_hint(self) -> tuple[int, int]:
        """(largest PSD block, number of blocks): four W blocks of n + c and the Q blocks."""
        return self.N, 4 + 4 + (1 if self.data.sizes[2] else 0)

    def set_cell(self, tau_q, tau_v_max: float, decay_margin: float) -> None:
        self.base.set_cell(tau_q, tau_v_max, decay_margin)

    def assemble(self) -> ConicProblem:
        """−W(τ) − μ I ⪰ 0 at the four τ vertices and Q(s) − I ⪰ 0 (s = b − A x ∈ PSD cones)."""
        a, b, tv, mu = self.base._current()
        nv, c = self.nv, self.c
        rows, rhs, cones = [], [], []
        for i, (tq, tvv) in enumerate(tau_vertices(a, b, tv)):
            AP = self.WP["0"] + tq * self.WP["q"] + tvv * self.WP["v"]
            z = AP.shape[0]
            rows.append(sp.hstack([AP, sp.csr_matrix((z, i * c)), self.WD, sp.csr_matrix((z, (3 - i) * c))],
                                  format="csr"))
            rhs.append(-mu * self.IN)
            cones.append(("psd", self.N))
        for A, b0 in self.base.q_lmis((1.0,)):
            rows.append(sp.hstack([A, sp.csr_matrix((A.shape[0], 4 * c))], format="csr"))
            rhs.append(b0)
            cones.append(("psd", int(round((np.sqrt(8 * len(b0) + 1) - 1) / 2))))
        A = sp.vstack(rows, format="csc")
        nx = nv + 4 * c
        return ConicProblem(P=sp.csc_matrix((nx, nx)), q=np.zeros(nx), A=A, b=np.concatenate(rhs), cones=tuple(cones))

    def solve(self, solver) -> SolveOutcome:
        t0 = time.perf_counter()
        prob = self.assemble()
        self.compile_time = time.perf_counter() - t0
        if self.solves == 0:
            self.first_compile_time = self.compile_time
        self.solves += 1
        out = solver.solve(prob)
        self.x = np.asarray(out.x, dtype=float) if out.x is not None and out.status.has_solution else None
        self.stats = {"rounds": 1, "working_set": 0, "vertices": 2 ** self.data.p, "iterations": out.iterations,
                      "solve_s": out.solve_time, "compile_s": self.compile_time, "cones": len(prob.cones),
                      "variables": self.nv + 4 * self.c, "channels": self.c, "screen_s": 0.0}
        return SolveOutcome(out.status, out.solve_time, time.perf_counter() - t0,
                            f"{out.message}; box program, {self.c} channels", out.output, iterations=out.iterations)

    def solution(self) -> LyapunovSolution:
        """P in the original coordinates and the multipliers, one row per τ vertex."""
        if self.x is None or not np.all(np.isfinite(self.x)):
            raise SolverFailure("the solver left P without a finite value")
        ns, nf, _ = self.data.sizes
        terms = unbalance([self.base.lay.blocks(self.x[:self.nv])], self.base.d, ns, nf)
        mult = tuple(self.x[self.nv + i * self.c:self.nv + (i + 1) * self.c].copy() for i in range(4))
        return LyapunovSolution(method="common", terms=terms, curvature=(), multipliers=mult)
