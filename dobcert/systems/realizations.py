"""Closed-loop matrices of the DOB loop, in numpy.

Three forms of the same loop (Joo 2024; docs/theory.md §1–3):

* :func:`closed_loop` / :func:`closed_loop_system` — the *implementable* realization
  (1)–(3), (5), (6)–(9) as a plain state-space system, states ordered
  ``[η, x, z, z̄, q, p, v]``.
* :func:`descriptor` — the analysis form (17)–(18) / (27), ``E(τ_q, τ_v) Ż = M(θ) Z + N(θ) V``
  with states ``[η, x, z, z̄, ξ, ζ, v]`` and ``M(θ) = M_0 + Σ_j θ_j M_j``
  (:mod:`dobcert.systems.descriptor`, re-exported here).
* :func:`reduced` — the reduced matrices of the two-time-scale analysis
  (A_f (24), A_qx, B_q, A_s, A_xq, B_x, F_s (23), F_q, F_v, B_r, B̄_r).

The two realizations differ by the swap of P_n⁻¹ and Q_q ((6)–(7) vs (11)–(12)) and the
scaling (15); they have the same eigenvalues, which the test-suite checks on random loops.

Examples
--------
>>> import numpy as np, dobcert
>>> loop = dobcert.examples.paper()
>>> A = closed_loop(loop, tau_q=0.1, tau_v=0.02)
>>> A.shape, bool(np.linalg.eigvals(A).real.max() < 0)
((8, 8), True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike

from dobcert.core.exceptions import ModelError
from dobcert.core.validate import check_positive
from dobcert.model.loop import DOBLoop, PlantPoint
from dobcert.model.normal_form import col, nominal_closed_loop, row, shift_matrices
from dobcert.systems.descriptor import (  # re-exported: the descriptor form (27) has its own module
    Blocks,
    Descriptor,
    descriptor,
    descriptor_matrices,
    rational,
    rational_affine,
    rounded,
)
from dobcert.systems.descriptor import descriptor_matrices as _descriptor_raw  # noqa: F401  (the older private name)

__all__ = [
    "Blocks",
    "closed_loop",
    "closed_loop_system",
    "without_dob_system",
    "effort_row",
    "nominal_closed_loop",
    "Descriptor",
    "descriptor",
    "descriptor_matrices",
    "rational",
    "rounded",
    "rational_affine",
    "Reduced",
    "reduced",
]


# --------------------------------------------------------------------------- implementable form


def _point(loop: DOBLoop, plant: Mapping | PlantPoint | None) -> PlantPoint:
    return loop.point(plant)


def closed_loop_system(loop: DOBLoop, tau_q: float, tau_v: float,
                       plant: Mapping | PlantPoint | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Implementable closed loop (1)–(3), (5), (6)–(9) with inputs ``[y_r, d]`` and output y.

    States are ``[η, x, z, z̄, q, p, v]``. The DOB is realised as printed in (6)–(9):
    ``q̇ = A_q(τ_q) q + B_q y``, ``w̄ = C_q q``, ``z̄̇ = S̄ z̄ + Ḡ w̄``,
    ``w = (−F̄1 z̄ − F̄2 w̄_vec + w̄^(ν)) / g_n`` with ``w̄^(j) = C_q A_q^j q`` for j < l − k
    and ``w̄^(l−k) = C_q A_q^(l−k) q + C_q A_q^(l−k−1) B_q y``; ``ṗ = A_q p + B_q u_v``,
    ``u_v = u_r + C_q p − w``; the actuator ``τ_v v̇ = A_v v + B_v u_v``, ``u = C_v v``.

    Parameters
    ----------
    loop : DOBLoop
    tau_q, tau_v : float
        Q-filter and unmodeled time constants, both > 0.
    plant : mapping or PlantPoint, optional
        Values for some of "g", "F1", "F2", "G"; missing keys take the actual plant's
        value (or the box centre when the loop has no actual plant).

    Returns
    -------
    A, B, C : ndarray
        ``(N, N)``, ``(N, 2)`` and ``(1, N)`` with N = ``loop.n_states``.

    Raises
    ------
    ModelError
        If a τ is not positive, or the plant point has wrong lengths.

    Examples
    --------
    >>> import dobcert
    >>> A, B, C = closed_loop_system(dobcert.examples.paper(), 0.1, 0.02)
    >>> A.shape, B.shape, C.shape
    ((8, 8), (8, 2), (1, 8))
    """
    tau_q = check_positive("tau_q", tau_q)
    tau_v = check_positive("tau_v", tau_v)
    pt = _point(loop, plant)
    nu, nb, ctl, qf, um = loop.plant.nu, loop.nominal, loop.controller, loop.qfilter, loop.unmodeled
    l = qf.order
    bl = Blocks([("eta", ctl.h), ("x", nu), ("z", loop.plant.nz), ("zb", nb.nz),
                 ("q", l), ("p", l), ("v", um.m), ("yr", 1), ("d", 1)])
    N = bl.n - 2
    Ax, Bx, Cx = shift_matrices(nu)
    Aq, Bq, Cq = qf.A(tau_q), qf.B(), qf.C(tau_q)

    def sig(**parts: ArrayLike) -> np.ndarray:
        """Rows (k × (N+2)) of signals written as sums of block rows."""
        vals = {k: np.atleast_2d(np.asarray(v, dtype=float)) for k, v in parts.items()}
        r = np.zeros((max(v.shape[0] for v in vals.values()), bl.n))
        for name, val in vals.items():
            r[:, bl.sl(name)] += val
        return r

    y = sig(x=Cx)
    u_r = sig(eta=row(ctl.C), yr=ctl.D) - ctl.H * y
    # w̄ and its derivatives from the Q_q state (no differentiator: l − k ≥ ν)
    wvec = np.vstack([sig(q=Cq @ np.linalg.matrix_power(Aq, j)) for j in range(nu)])
    w_nu = sig(q=Cq @ np.linalg.matrix_power(Aq, nu))
    if qf.relative_degree == nu:
        w_nu = w_nu + (Cq @ np.linalg.matrix_power(Aq, nu - 1) @ Bq).item() * y
    w = sig(zb=-row(nb.F1)) - row(nb.F2) @ wvec + w_nu
    w = w / nb.g
    u_v = u_r + sig(p=Cq) - w
    u = sig(v=row(um.C), d=1.0)

    F = np.zeros((N, bl.n))

    def put(block: str, rows: np.ndarray) -> None:
        F[bl.sl(block), :] += rows

    if ctl.h:
        put("eta", sig(eta=ctl.A, yr=col(ctl.B)) - col(ctl.E) @ y)
    put("x", sig(x=Ax + Bx @ row(pt.F2), z=Bx @ row(pt.F1)) + Bx @ (pt.g * u))
    if loop.plant.nz:
        put("z", sig(z=loop.plant.S) + col(pt.G) @ y)
    if nb.nz:
        put("zb", sig(zb=nb.S) + col(nb.G) @ sig(q=Cq))
    put("q", sig(q=Aq) + Bq @ y)
    put("p", sig(p=Aq) + Bq @ u_v)
    put("v", (sig(v=um.A) + col(um.B) @ u_v) / tau_v)
    C = y[:, :N]
    return F[:, :N], F[:, N:], C


def closed_loop(loop: DOBLoop, tau_q: float, tau_v: float,
                plant: Mapping | PlantPoint | None = None) -> np.ndarray:
    """State matrix A_cl(τ_q, τ_v, plant) of the implementable realization (6)–(9).

    See :func:`closed_loop_system` for the realization and the parameters.

    Examples
    --------
    >>> import numpy as np, dobcert
    >>> loop = dobcert.examples.paper()
    >>> bool(np.linalg.eigvals(closed_loop(loop, 0.05, 0.02)).real.max() > 0)  # Fig. 4: unstable
    True
    """
    return closed_loop_system(loop, tau_q, tau_v, plant)[0]


def effort_row(loop: DOBLoop, n: int) -> np.ndarray:
    """The row ``[0 … 0, C_v]`` (1 × n) that reads u = C_v v (3) off either realization's state (v is last)."""
    r = np.zeros((1, n))
    r[0, n - loop.unmodeled.m:] = loop.unmodeled.C
    return r


def without_dob_system(loop: DOBLoop, tau_v: float,
                       plant: Mapping | PlantPoint | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Real loop without DOB: plant (1)–(2), actuator (3) and controller (5) with u_v = u_r.

    States ``[η, x, z, v]``, inputs ``[y_r, d]``, output y.

    Examples
    --------
    >>> import dobcert
    >>> without_dob_system(dobcert.examples.paper(), 0.02)[0].shape
    (4, 4)
    """
    tau_v = check_positive("tau_v", tau_v)
    pt = _point(loop, plant)
    nu, ctl, um = loop.plant.nu, loop.controller, loop.unmodeled
    bl = Blocks([("eta", ctl.h), ("x", nu), ("z", loop.plant.nz), ("v", um.m), ("yr", 1), ("d", 1)])
    N = bl.n - 2
    Ax, Bx, Cx = shift_matrices(nu)
    F = np.zeros((N, bl.n))
    y = np.zeros((1, bl.n)); y[:, bl.sl("x")] = Cx
    u_r = -ctl.H * y; u_r[:, bl.sl("eta")] += row(ctl.C); u_r[:, bl.sl("yr")] += ctl.D
    u = np.zeros((1, bl.n)); u[:, bl.sl("v")] = row(um.C); u[:, bl.sl("d")] = 1.0
    if ctl.h:
        F[bl.sl("eta"), bl.sl("eta")] = ctl.A
        F[bl.sl("eta"), bl.sl("yr")] = col(ctl.B)
        F[bl.sl("eta")] -= col(ctl.E) @ y
    F[bl.sl("x"), bl.sl("x")] = Ax + Bx @ row(pt.F2)
    F[bl.sl("x"), bl.sl("z")] = Bx @ row(pt.F1)
    F[bl.sl("x")] += Bx @ (pt.g * u)
    if loop.plant.nz:
        F[bl.sl("z"), bl.sl("z")] = loop.plant.S
        F[bl.sl("z")] += col(pt.G) @ y
    F[bl.sl("v"), bl.sl("v")] = um.A / tau_v
    F[bl.sl("v")] += col(um.B) @ u_r / tau_v
    return F[:, :N], F[:, N:], y[:, :N]


# --------------------------------------------------------------------------- reduced matrices


@dataclass(frozen=True, eq=False)
class Reduced:
    """Block partition of (27) and the reduced matrices of the singular-perturbation analysis.

    All at one plant point. Names follow docs/theory.md §3: ``Abar_s`` is Ā_s,
    ``Bbar_r`` is B̄_r, and so on.
    """

    Abar_s: np.ndarray; A_xv: np.ndarray; Bbar_x: np.ndarray
    Abar_qx: np.ndarray; Abar_f: np.ndarray; A_qv: np.ndarray; Bbar_q: np.ndarray
    A_vx: np.ndarray; A_vq: np.ndarray; A_v: np.ndarray; Bbar_v: np.ndarray
    A_f: np.ndarray; A_qx: np.ndarray; B_q: np.ndarray
    A_s: np.ndarray; A_xq: np.ndarray; B_x: np.ndarray
    F_s: np.ndarray; F_q: np.ndarray; F_v: np.ndarray
    B_r: np.ndarray; Bbar_r: np.ndarray


def reduced(loop: DOBLoop, plant: Mapping | PlantPoint | None = None) -> Reduced:
    """Reduced matrices of the two-time-scale analysis at one plant point.

    From the blocks of (27), eliminating v (τ_v → 0) and then Z1 (τ_q → 0):
    ``A_f = Ā_f − A_qv A_v⁻¹ A_vq`` (24), ``A_qx = Ā_qx − A_qv A_v⁻¹ A_vx``,
    ``B_q = B̄_q − A_qv A_v⁻¹ B̄_v``, ``A_s = Ā_s − A_xv A_v⁻¹ A_vx``,
    ``A_xq = −A_xv A_v⁻¹ A_vq``, ``B_x = B̄_x − A_xv A_v⁻¹ B̄_v``,
    ``F_s = A_s − A_xq A_f⁻¹ A_qx`` (23), ``F_q = A_f⁻¹ A_qx F_s``, ``F_v = A_v⁻¹ A_vx F_s``,
    ``B_r = [F_q, A_f⁻¹ A_qx (B_x − A_xq A_f⁻¹ B_q), A_f⁻¹ B_q]`` and
    ``B̄_r = [F_v, A_v⁻¹ A_vx (B_x − A_xq A_f⁻¹ B_q), A_v⁻¹ B̄_v]``.
    The closed forms of docs/theory.md §3 follow from −C_v A_v⁻¹ B_v = 1; the test-suite
    compares them.

    Raises
    ------
    ModelError
        If A_f is singular at this plant (p_b has a root at 0: g/g_n makes a_0 + (g−g_n)c_0/g_n = 0).

    Examples
    --------
    >>> import dobcert
    >>> r = reduced(dobcert.examples.paper(), {"g": 1.0, "F2": [0.0, -3.0]})
    >>> r.A_f.shape, r.F_s.shape
    ((4, 4), (2, 2))
    """
    pt = loop.point(plant)
    M, N, bl = descriptor_matrices(loop, pt.g, pt.F1, pt.F2, pt.G)
    X = bl.idx("eta", "x", "z", "zb"); Z1 = bl.idx("xi", "zeta"); Z2 = bl.idx("v")
    b = lambda r, c: M[np.ix_(r, c)]
    Abar_s, A_xv, Abar_qx, Abar_f, A_qv = b(X, X), b(X, Z2), b(Z1, X), b(Z1, Z1), b(Z1, Z2)
    A_vx, A_vq, A_v = b(Z2, X), b(Z2, Z1), b(Z2, Z2)
    Bbar_x, Bbar_q, Bbar_v = N[X], N[Z1], N[Z2]
    Avi = np.linalg.inv(A_v)
    A_f = Abar_f - A_qv @ Avi @ A_vq
    A_qx = Abar_qx - A_qv @ Avi @ A_vx
    B_q = Bbar_q - A_qv @ Avi @ Bbar_v
    A_s = Abar_s - A_xv @ Avi @ A_vx
    A_xq = -A_xv @ Avi @ A_vq
    B_x = Bbar_x - A_xv @ Avi @ Bbar_v
    if np.linalg.cond(A_f) > 1e13:
        raise ModelError("plant.g", f"A_f is singular at g = {pt.g:g}: p_b(0) = 0 (Lemma 1)")
    Afi = np.linalg.inv(A_f)
    F_s = A_s - A_xq @ Afi @ A_qx
    F_q = Afi @ A_qx @ F_s
    F_v = Avi @ A_vx @ F_s
    Bmid = B_x - A_xq @ Afi @ B_q
    B_r = np.hstack([F_q, Afi @ A_qx @ Bmid, Afi @ B_q])
    Bbar_r = np.hstack([F_v, Avi @ A_vx @ Bmid, Avi @ Bbar_v])
    return Reduced(Abar_s=Abar_s, A_xv=A_xv, Bbar_x=Bbar_x, Abar_qx=Abar_qx, Abar_f=Abar_f, A_qv=A_qv,
                   Bbar_q=Bbar_q, A_vx=A_vx, A_vq=A_vq, A_v=A_v, Bbar_v=Bbar_v, A_f=A_f, A_qx=A_qx,
                   B_q=B_q, A_s=A_s, A_xq=A_xq, B_x=B_x, F_s=F_s, F_q=F_q, F_v=F_v, B_r=B_r, Bbar_r=Bbar_r)
