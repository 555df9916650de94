"""The integrator of the time-domain simulation: ẋ = A x + B u, y = C x, from rest, on a uniform grid.

The loops :mod:`dobcert.systems.simulation` drives are stiff for small τ_q, τ_v, so they
are not integrated by a Runge–Kutta method: on a uniform grid of step h each is
discretised exactly by the matrix exponential of an augmented matrix (Van Loan's trick),

    expm([[A h, B h, 0], [0, 0, I], [0, 0, 0]]) = [[Φ, Γ1, Γ2], [0, I, I], [0, 0, I]],
    x_{k+1} = Φ x_k + Γ1 u_k + Γ2 (u_{k+1} − u_k)          (first-order hold, "foh")
    x_{k+1} = Φ x_k + Γ1 u_k                               (zero-order hold, "zoh")

The propagation is exact for inputs that are piecewise linear (FOH) or piecewise
constant (ZOH) on the grid, whatever the stiffness. A run whose state leaves
``|x| ≤ bound`` is stopped and marked ``diverged``; its samples after the stop are NaN.
``scipy.signal`` (about 1 s to import) is loaded by the one function that discretises.

Examples
--------
>>> import math, numpy as np
>>> tr = lsim([[-2.0]], [[2.0]], [[1.0]], np.ones((201, 1)), 0.01, hold="zoh")   # 1 − e^{−2t}, a step: exact
>>> abs(float(tr.y[-1]) - (1 - math.exp(-4.0))) < 1e-12, tr.diverged
(True, False)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from dobcert.core.exceptions import ModelError
from dobcert.core.validate import check_positive

__all__ = ["lsim", "Trajectory", "HOLDS"]

#: Input interpolation between grid points: first-order hold (default) or zero-order hold.
HOLDS = ("foh", "zoh")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Output of one linear system on a grid (see :func:`lsim`).

    Attributes
    ----------
    y : ndarray
        Output samples (the first row of C); NaN after ``t_stop`` if the run diverged.
    outputs : ndarray
        All rows of C, shape (K + 1, rows of C); ``outputs[:, 0]`` is ``y``.
    diverged : bool
        The state left ``|x|_∞ ≤ bound`` and the integration stopped.
    t_stop : float
        Last time integrated (the horizon, unless the run diverged).
    """

    y: np.ndarray
    outputs: np.ndarray
    diverged: bool
    t_stop: float


def _discretise(A: np.ndarray, B: np.ndarray, dt: float, hold: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ and the input matrices of u_k and u_{k+1}: x_{k+1} = Φ x_k + G_k u_k + G_{k+1} u_{k+1}.

    The exact ZOH/FOH discretisation of :func:`scipy.signal.cont2discrete`. For FOH scipy
    returns the shifted-state form x̃ = x − Γ₂ u (its ``D`` is Γ₂ when ``C = I``), so
    Γ₂ = D, Φ = A_d and G_k = B_d − A_d Γ₂ recover the unshifted recursion, whose state is
    the loop's own and can be checked against the divergence bound.
    """
    from scipy.signal import cont2discrete  # here: scipy.signal alone takes ~1 s to import

    n, m = B.shape
    method = "zoh" if hold == "zoh" else "foh"
    Ad, Bd, _, Dd, _ = cont2discrete((A, B, np.eye(n), np.zeros((n, m))), dt, method=method)
    if hold == "zoh":
        return Ad, Bd, np.zeros((n, m))
    return Ad, Bd - Ad @ Dd, Dd


def lsim(A: ArrayLike, B: ArrayLike, C: ArrayLike, u: np.ndarray | Sequence[Sequence[float]], dt: float, *,
         hold: str = "foh", bound: float = 1e6) -> Trajectory:
    """Simulate ẋ = A x + B u, y = C x from x(0) = 0 on a uniform grid, exactly for the hold.

    Parameters
    ----------
    A, B, C : array_like
        ``(n, n)``, ``(n, m)``, ``(p, n)``; y is the first output.
    u : array_like, shape (K + 1, m)
        Input samples at t_k = k·dt.
    dt : float
        Grid step.
    hold : {"foh", "zoh"}
        Input interpolation between samples (module docstring).
    bound : float
        Stop and mark ``diverged`` when ``max |x_i|`` exceeds it.

    Returns
    -------
    Trajectory

    Raises
    ------
    ModelError
        If ``hold`` is unknown or dt, bound are not positive.

    Examples
    --------
    >>> tr = lsim([[-1.0]], [[1.0]], [[1.0]], np.ones((101, 1)), 0.01)   # 1 − e^{−t}
    >>> round(float(tr.y[-1]), 10) == round(1 - float(np.exp(-1.0)), 10)
    True
    """
    if hold not in HOLDS:
        raise ModelError("hold", f"must be one of {', '.join(HOLDS)}, got {hold!r}")
    dt = check_positive("dt", dt)
    bound = check_positive("bound", bound, allow_inf=True)
    A, B, C = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (A, B, C))
    u = np.asarray(u, dtype=float).reshape(len(u), -1)
    Phi, Gk, Gk1 = _discretise(A, B, dt, hold)
    drive = u[:-1] @ Gk.T + u[1:] @ Gk1.T
    X = np.full((len(u), A.shape[0]), np.nan)
    x = np.zeros(A.shape[0])
    X[0] = x
    diverged, last = False, len(u) - 1
    for k in range(len(u) - 1):
        x = Phi @ x + drive[k]
        if not np.abs(x).max() <= bound:  # also catches NaN
            diverged, last = True, k
            break
        X[k + 1] = x
    Y = X @ C.T
    Y.setflags(write=False)
    return Trajectory(y=Y[:, 0], outputs=Y, diverged=diverged, t_stop=last * dt)
