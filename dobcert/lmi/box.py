"""The decay condition over the whole parameter box, without its vertices (issue 17).

For a P that does not depend on θ, the decay LMI ``He(P(τ) M(u)) ≺ 0`` for all u in
[−1, 1]^p has 2^p vertices. Each parameter enters M through a low-rank channel
(docs/theory.md, section 5): with the rank-one channels of
:func:`~dobcert.lmi.structure.channels`, ``M(u) = M_c + Σ_j u_j (Σ_{k∈j} l_k r_kᵀ + E_j)``.
For |u_j| ≤ 1 and any d_k > 0, Young's inequality gives, for every x,

    2 u_j (xᵀ P l_k)(r_kᵀ x) ≤ d_k⁻¹ (xᵀ P l_k)² + d_k (r_kᵀ x)²,

so He(P M(u)) ⪯ He(P M_c) + Σ_k (d_k r_k r_kᵀ + d_k⁻¹ P l_k l_kᵀ Pᵀ) + Σ_j 2‖P‖₂‖E_j‖₂ I.
By a Schur complement (the S-procedure for norm-bounded parameters; Boyd, El Ghaoui,
Feron & Balakrishnan, *Linear Matrix Inequalities in System and Control Theory*, SIAM
1994, §5.1), the sum of the first two terms is ≺ −m I if

    W(τ) = [[He(P(τ) M_c) + Σ_k d_k r_k r_kᵀ,  P(τ) L], [Lᵀ P(τ)ᵀ,  −diag(d)]] ⪯ −m I,

one LMI of size n + c per τ vertex (c channels; c = p for the built-in and synthetic
loops, whose channels all have rank one), and W ≺ 0 forces d ≻ 0. He(P M) is affine in
τ, so the four τ vertices of :func:`~dobcert.lmi.structure.tau_vertices` with one d
each cover the cell. The cost grows with p as (n + p)³ per τ vertex instead of 2^p.

This module only builds W and its entrywise bound; :func:`dobcert.lmi.check.check_solution`
takes the eigenvalues and applies the floating-point bound, as for the vertex matrices.
The residuals E_j (what the channels leave of M̃_j in floating point) enter the
requirement through :func:`residual_bound`, a rigorous upper bound of Σ_j 2‖P‖₂‖E_j‖₂.

Examples
--------
>>> import dobcert
>>> from dobcert.lmi.structure import LoopData, channels
>>> d = LoopData.from_loop(dobcert.examples.paper())
>>> L, R, owner, E = channels(d.Mt)
>>> L.shape, owner
((8, 2), (0, 1))
"""

from __future__ import annotations

import numpy as np

from dobcert.lmi.structure import EPS, data_bound, p_matrix, tau_vertices

__all__ = ["box_matrices", "residual_bound"]

_TINY = float(np.finfo(float).tiny)


def residual_bound(P: np.ndarray, Mt, L: np.ndarray, R: np.ndarray, owner: tuple, E: tuple) -> float:
    """An upper bound of Σ_j 2‖P‖₂‖E_j‖₂ for the exact residuals E_j = M̃_j − Σ_{k∈j} l_k r_kᵀ.

    ``E[j]`` is the floating-point residual; the exact one differs by at most
    γ (|M̃_j| + Σ |l_k||r_k|ᵀ) entrywise (Higham §3.5, r_j + 1 operations per entry,
    counted as 4(r_j + 2) eps). Norms are Frobenius norms (≥ the 2-norm) inflated by
    (1 + 4n² eps) for their own rounding, plus n²·tiny for underflow.
    """
    n = P.shape[0]
    grow = 1.0 + 4 * n * n * EPS
    total = 0.0
    for j, m in enumerate(Mt):
        ks = [k for k, o in enumerate(owner) if o == j]
        absj = np.abs(m) + sum((np.outer(np.abs(L[:, k]), np.abs(R[:, k])) for k in ks), np.zeros_like(m))
        ej = (float(np.linalg.norm(E[j])) + 4 * (len(ks) + 2) * EPS * float(np.linalg.norm(absj))) * grow
        total += ej + n * n * _TINY
    return 2.0 * total * (float(np.linalg.norm(P)) * grow + n * n * _TINY) * grow


def box_matrices(data, P0: dict, multipliers, a: float, b: float, tv: float) -> list:
    """(W, |W| bound, residual bound, label) per τ vertex, for a P constant over the box.

    ``P0`` holds the blocks of P; ``multipliers[i]`` the d of τ vertex i.
    """
    L, R, owner, E = data.channels
    absMc = np.abs(data.Mc)
    absM = absMc + sum((np.abs(m) for m in data.Mt), np.zeros_like(absMc))
    out = []
    for (tq, tvv), d in zip(tau_vertices(a, b, tv), multipliers):
        d = np.asarray(d, dtype=float)
        P = p_matrix(P0, tq, tvv)
        H = P @ data.Mc
        H = H + H.T + (R * d[None, :]) @ R.T
        PL = P @ L
        W = np.block([[H, PL], [PL.T, -np.diag(d)]])
        aP = np.abs(P)
        top = 2 * aP @ absMc + (np.abs(R) * np.abs(d)[None, :]) @ np.abs(R).T
        aPL = aP @ np.abs(L)
        A = np.block([[top, aPL], [aPL.T, np.diag(np.abs(d))]])
        # the residuals' bound, plus what rounding the loop data once can move (lmi.check, "The loop data")
        resid = residual_bound(P, data.Mt, L, R, owner, E) + data_bound(aP, absM)
        out.append((W, A, resid, f"box, tau=({tq:g}, {tvv:g})"))
    return out
