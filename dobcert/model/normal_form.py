"""The normal form's fixed blocks and the nominal closed loop (4)+(5).

The chain of integrators of the normal form (1)–(2) is ``ẋ = A_ν x + B_ν (...)``,
``y = C_ν x`` with A_ν the ν×ν upper shift, B_ν = e_ν and C_ν = e_1ᵀ. The nominal closed
loop (4)+(5) belongs to the model layer because Assumption 3 (it is exponentially stable)
is checked when a :class:`~dobcert.model.loop.DOBLoop` is built.

Examples
--------
>>> A, B, C = shift_matrices(2)
>>> A.tolist(), B.ravel().tolist(), C.ravel().tolist()
([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], [1.0, 0.0])
"""

from __future__ import annotations

import numpy as np

__all__ = ["col", "row", "shift_matrices", "nominal_closed_loop"]


def col(v) -> np.ndarray:
    return np.asarray(v, dtype=float).reshape(-1, 1)


def row(v) -> np.ndarray:
    return np.asarray(v, dtype=float).reshape(1, -1)


def shift_matrices(nu: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (ν×ν shift), B = e_ν, C = e_1ᵀ of the normal form (1)–(2)."""
    A = np.eye(nu, k=1)
    B = np.zeros((nu, 1))
    B[-1, 0] = 1.0
    C = np.zeros((1, nu))
    C[0, 0] = 1.0
    return A, B, C


def nominal_closed_loop(loop) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nominal closed loop (4)+(5), states ``[η, x_n, z_n]``, input y_r, output y_n.

    Written directly from (4) and (5), independently of the DOB assembly, so that the
    reduced system F_s (23) can be checked against it. ``loop`` needs only ``.nominal``
    and ``.controller`` (a :class:`~dobcert.model.loop.DOBLoop`, or the pair while one is
    being built: Assumption 3 is checked on it).

    Examples
    --------
    >>> import numpy as np, dobcert
    >>> A, B, C = nominal_closed_loop(dobcert.examples.paper())
    >>> A
    array([[ 0.,  1.],
           [-3., -3.]])
    """
    nu, nb, ctl = loop.nominal.nu, loop.nominal, loop.controller
    h, nz = ctl.h, nb.nz
    Ax, Bx, Cx = shift_matrices(nu)
    N = h + nu + nz
    A = np.zeros((N, N)); B = np.zeros((N, 1))
    e, x, z = slice(0, h), slice(h, h + nu), slice(h + nu, N)
    A[e, e] = ctl.A
    A[e, x] = -col(ctl.E) @ Cx
    B[e, 0] = ctl.B
    A[x, x] = Ax + Bx @ row(nb.F2) - nb.g * ctl.H * Bx @ Cx
    A[x, e] = nb.g * Bx @ row(ctl.C)
    A[x, z] = Bx @ row(nb.F1)
    B[x] = nb.g * ctl.D * Bx
    A[z, z] = nb.S
    A[z, x] = col(nb.G) @ Cx
    C = np.zeros((1, N)); C[0, h] = 1.0
    return A, B, C
