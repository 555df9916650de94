"""Matrices affine in a vector of decision variables, in numpy, and their conic program.

A :class:`Linear` holds the coefficients of ``X(x) = X_0 + Σ_i x_i X_i`` as one array of
shape (1 + nv, r, c) and supports what the LMI builders of :mod:`dobcert.lmi.structure` and
:mod:`dobcert.lmi.recovery` use (``+``, ``-``, ``@`` and ``*`` with constants, ``.T``, block
matrices through :func:`bmat`). Passing such matrices, instead of cvxpy variables, through
the *same* builders gives the program's conic data directly, in milliseconds: the cvxpy
compile of the recovery and noise programs took 80–85 % of ``dobcert design``'s time
(benchmarks/README.md, section 9). The program is only a search: what is certified is
re-checked by :func:`dobcert.lmi.recovery.check_channel` at every vertex, never taken
from the solver.

Examples
--------
>>> import numpy as np
>>> X, g = variables([(2, 2, True)], 1)   # a symmetric 2 x 2 variable (3 scalars) and a scalar
>>> G = X @ np.diag([1.0, 2.0]) + np.eye(2)
>>> G.value(np.array([1.0, 0.0, 0.0, 5.0]))   # X = [[1, 0], [0, 0]]
array([[2., 0.],
       [0., 1.]])
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import scipy.sparse as sp

from dobcert.lmi.conic_solvers import ConicProblem

__all__ = ["Linear", "bmat", "variables", "conic_problem", "svec_indices"]

_R2 = float(np.sqrt(2.0))


class Linear:
    """``X(x) = coef[0] + Σ_i x_i coef[i + 1]``, an (r, c) matrix affine in x (module docstring)."""

    __array_ufunc__ = None  # numpy defers to the reflected operators below

    def __init__(self, coef: np.ndarray):
        self.coef = coef

    @property
    def shape(self) -> tuple:
        return self.coef.shape[1:]

    @property
    def T(self) -> "Linear":
        return Linear(np.swapaxes(self.coef, 1, 2))

    @staticmethod
    def _lift(other: Any, nb: int, shape: tuple) -> np.ndarray:
        if isinstance(other, Linear):
            return other.coef
        c = np.zeros((nb, *shape))
        c[0] = np.broadcast_to(np.asarray(other, dtype=float), shape)
        return c

    def __add__(self, other: Any) -> "Linear":
        if isinstance(other, Linear):
            return Linear(self.coef + other.coef)
        if np.isscalar(other) and other == 0:
            return self
        c = self.coef.copy()
        c[0] = c[0] + np.asarray(other, dtype=float)
        return Linear(c)

    __radd__ = __add__

    def __neg__(self) -> "Linear":
        return Linear(-self.coef)

    def __sub__(self, other: Any) -> "Linear":
        return self + (-other if isinstance(other, Linear) else -np.asarray(other, dtype=float))

    def __rsub__(self, other: Any) -> "Linear":
        return (-self) + other

    def __mul__(self, s: Any) -> "Linear":
        if isinstance(s, Linear):  # a scalar variable times a constant matrix is the only product kept affine
            raise TypeError("the product of two affine matrices is not affine")
        a = np.asarray(s, dtype=float)
        if a.ndim == 0:
            return Linear(self.coef * float(a))
        if self.shape == (1, 1):  # a 1 x 1 variable (gamma^2) times a constant matrix
            return Linear(self.coef * a[None])
        return Linear(self.coef * a[None])

    __rmul__ = __mul__

    def __truediv__(self, s: float) -> "Linear":
        return Linear(self.coef / float(s))

    def __matmul__(self, other: Any) -> "Linear":
        if isinstance(other, Linear):
            raise TypeError("the product of two affine matrices is not affine")
        return Linear(self.coef @ np.asarray(other, dtype=float))

    def __rmatmul__(self, other: Any) -> "Linear":
        return Linear(np.asarray(other, dtype=float) @ self.coef)

    def value(self, x: np.ndarray) -> np.ndarray:
        """X at the variable vector x."""
        return self.coef[0] + np.tensordot(np.asarray(x, dtype=float), self.coef[1:], axes=1)


def bmat(rows: Sequence[Sequence[Any]]) -> Linear:
    """A block matrix of :class:`Linear` and constant blocks (numpy's ``np.block`` layout)."""
    nb = next(b.coef.shape[0] for r in rows for b in r if isinstance(b, Linear))
    lifted = [[Linear._lift(b, nb, np.shape(b) if not isinstance(b, Linear) else b.shape) for b in r] for r in rows]
    return Linear(np.concatenate([np.concatenate(r, axis=2) for r in lifted], axis=1))


def variables(shapes: Sequence[tuple], extra: int = 0) -> list:
    """One :class:`Linear` per (rows, cols, symmetric) of ``shapes`` over a shared variable
    vector (a symmetric block has one scalar per upper-triangle entry), then ``extra``
    scalar (1 × 1) variables."""
    index = []
    for k, (h, w, symmetric) in enumerate(shapes):
        index += [(k, i, j) for i in range(h) for j in range(i if symmetric else 0, w)]
    nv = len(index) + extra
    coefs = [np.zeros((nv + 1, h, w)) for h, w, _ in shapes]
    for v, (k, i, j) in enumerate(index):
        coefs[k][v + 1, i, j] = 1.0
        if shapes[k][2]:
            coefs[k][v + 1, j, i] = 1.0
    out = [Linear(c) for c in coefs]
    for e in range(extra):
        c = np.zeros((nv + 1, 1, 1))
        c[len(index) + e + 1, 0, 0] = 1.0
        out.append(Linear(c))
    return out


_SVEC: dict = {}


def svec_indices(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, cols, weights) of Clarabel's svec: the upper triangle column by column, off-diagonals × √2."""
    if n not in _SVEC:
        rows, cols = [], []
        for j in range(n):
            for i in range(j + 1):
                rows.append(i)
                cols.append(j)
        r, c = np.array(rows), np.array(cols)
        _SVEC[n] = (r, c, np.where(r == c, 1.0, _R2))
    return _SVEC[n]


def conic_problem(psd: Sequence[Linear], objective: np.ndarray, nonneg: Sequence[int] = ()) -> ConicProblem:
    """minimise objectiveᵀx subject to every G of ``psd`` ⪰ 0 (symmetrised) and x_i ≥ 0 for i in ``nonneg``."""
    nv = len(objective)
    blocks, rhs, cones = [], [], []
    for i in nonneg:
        blocks.append(sp.csr_matrix(([-1.0], ([0], [i])), shape=(1, nv)))
        rhs.append(np.zeros(1))
        cones.append(("nonneg", 1))
    for G in psd:
        n = G.shape[0]
        r, c, w = svec_indices(n)
        S = (G.coef[:, r, c] + G.coef[:, c, r]) / 2 * w  # (1 + nv, n(n+1)/2)
        rhs.append(S[0])
        blocks.append(sp.csr_matrix(-S[1:].T))
        cones.append(("psd", n))
    return ConicProblem(P=sp.csc_matrix((nv, nv)), q=np.asarray(objective, dtype=float),
                        A=sp.vstack(blocks, format="csc"), b=np.concatenate(rhs), cones=tuple(cones))
