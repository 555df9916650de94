"""Spectral abscissas decided beyond eigenvalue rounding, for stacks of matrices.

Used by the sampled analysis (:mod:`dobcert.references.sampled`): its verdicts are only as
good as the sign of each computed abscissa, so the sign is never taken from float64
alone when rounding could flip it.

Rounding, and the threshold
---------------------------
LAPACK's eigenvalues are backward stable: exact for A + E with ‖E‖ ≲ p(N)·eps·‖A‖, and
‖A‖ grows like 1/τ_v. A simple eigenvalue then moves by about κ_i‖E‖ (κ_i its condition
number); a defective one (a double pole: the paper's Q = 1/(τ_q s + 1)² and actuator
1/(τ_v s + 1)² give Jordan blocks at the nominal plant) moves by about √(‖E‖·ν), ν the
coupling, and non-normality can make that far larger than ‖A‖·√eps (the test-suite
has an exactly known 8×8 matrix, abscissa −2⁻²⁰, for which float64 returns +0.013). So
:func:`spectral_abscissae` decides each matrix as follows (band b = √eps·‖A‖_F,
:data:`AMBIGUOUS_FACTOR`):

1. every float64 eigenvalue has Re λ < −b: **stable**. This is the one trusted step:
   rounding would have had to move the rightmost eigenvalue *left* by more than
   √eps·‖A‖. A perturbed Jordan block of size k spreads its eigenvalues around a circle
   of radius ~|δ|^(1/k), so its rightmost one moves right, not left; a simple
   eigenvalue moves by at most κ_i·BACKWARD_FACTOR·N·eps·‖A‖, below b unless
   κ_i ≳ 1e6.
2. otherwise each eigenvalue with Re λ ≥ −b gets the first-order bound
   err_i = κ_i·:data:`BACKWARD_FACTOR`·N·eps·‖A‖_F (κ_i = ‖x_i‖‖y_i‖ from the right
   eigenvectors and the rows of their inverse): Re λ_i − err_i > 0 anywhere is
   **unstable**; Re λ_i + err_i < 0 for all of them is **stable**. **No unstable verdict
   is taken from a float64 sign alone.**
3. eigenvalues still in doubt are looked up as μ = 1/λ in A⁻¹ = M⁻¹E (Re μ has the
   sign of Re λ; ‖M⁻¹E‖ does not grow like 1/τ_v, so the slow eigenvalues of stiff
   samples, τ_v ≪ τ_q, are accurate there), with the same bound;
4. anything left is recomputed in :data:`MP_DPS`-digit arithmetic (mpmath); a sample
   still within √(10^−MP_DPS)·‖A‖_F of the axis is *marginal* and counted as **not
   stable** (a necessary condition must not call stable what it cannot resolve).

Ill-conditioned (near-defective) eigenvalues have huge κ_i, so step 2 leaves them to
steps 3–4 instead of trusting a wrong sign. Near a boundary α changes at a rate
|dα/dτ_q| of order one or more, so none of this moves a bisected end by anything near
``rtol``.

Examples
--------
>>> import numpy as np
>>> A = np.array([[[-1.0, 0.0], [0.0, -2.0]], [[0.5, 1.0], [0.0, -1.0]]])
>>> [bool(v < 0) for v in spectral_abscissae(A).values]
[True, False]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dobcert.core.exceptions import ModelError

__all__ = ["Abscissae", "spectral_abscissae", "spectral_abscissa", "is_hurwitz", "AMBIGUOUS_FACTOR", "BACKWARD_FACTOR",
           "MP_DPS"]

#: Eigenvalues with Re λ ≥ −AMBIGUOUS_FACTOR·‖A‖_F need an error bound before a verdict (√eps).
AMBIGUOUS_FACTOR = math.sqrt(np.finfo(float).eps)
#: Decimal digits of the mpmath recomputation.
MP_DPS = 40
#: Allowance p(N) = BACKWARD_FACTOR·N in the backward error ‖E‖ ≤ p(N)·eps·‖A‖_F of the QR algorithm.
BACKWARD_FACTOR = 10.0
_EPS = float(np.finfo(float).eps)


def _kappa_err(w: np.ndarray, V: np.ndarray, norm: np.ndarray) -> np.ndarray:
    """First-order error bound κ_i·‖E‖ per eigenvalue, ‖E‖ = BACKWARD_FACTOR·N·eps·‖·‖_F.

    κ_i = ‖x_i‖‖y_i‖ with x_i the right eigenvector and y_i the matching row of V⁻¹
    (so y_i x_i = 1); inf where V is numerically singular.
    """
    N = w.shape[1]
    with np.errstate(all="ignore"):
        try:
            Y = np.linalg.inv(V)
            kappa = np.linalg.norm(V, axis=1) * np.linalg.norm(Y, axis=2)
        except np.linalg.LinAlgError:
            kappa = np.full(w.shape, np.inf)
        kappa = np.where(np.isfinite(kappa), kappa, np.inf)
        return BACKWARD_FACTOR * N * _EPS * norm[:, None] * kappa


@dataclass(frozen=True, eq=False)
class Abscissae:
    """Spectral abscissas of a stack of matrices, each decided beyond rounding.

    Attributes
    ----------
    values : ndarray, shape (K,)
        Abscissas; negative iff the matrix was found Hurwitz.
    n_extended : int
        Matrices recomputed in :data:`MP_DPS`-digit arithmetic.
    n_marginal : int
        Matrices still unresolved there (their value is ≥ 0: counted as not stable).
    """

    values: np.ndarray
    n_extended: int = 0
    n_marginal: int = 0


def spectral_abscissae(A: np.ndarray, inverse=None) -> Abscissae:
    """Spectral abscissas of a stack (K, N, N) whose signs are decided beyond rounding.

    The procedure of the module docstring ("Rounding, and the threshold"): float64
    eigenvalues; for matrices with an eigenvalue at Re λ ≥ −√eps·‖A‖_F, a per-eigenvalue
    first-order bound in A, then the same bound for the matching eigenvalue 1/λ of A⁻¹,
    then MP_DPS-digit arithmetic.

    Parameters
    ----------
    A : ndarray, shape (K, N, N)
    inverse : callable or ndarray, optional
        A⁻¹ for the matrices that need it: an array (K, N, N), or ``inverse(idx)`` returning
        the inverses of ``A[idx]``. Pass a well-conditioned product (e.g. M⁻¹E for
        A = E⁻¹M) rather than a computed inverse of a stiff A. Default: not used.

    Returns
    -------
    Abscissae

    Examples
    --------
    >>> J = np.array([[[-1.0, 1e8], [0.0, -1.0]]])            # a Jordan block, ‖A‖ = 1e8
    >>> float(spectral_abscissae(J).values[0])
    -1.0
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ModelError("A", f"must be a stack of square matrices (K, N, N), got shape {A.shape}")
    K = A.shape[0]
    if K == 0:
        return Abscissae(values=np.zeros(0))
    w = np.linalg.eigvals(A)
    norm = np.sqrt((A * A).sum(axis=(1, 2)))                                 # ‖A‖_F
    a = w.real.max(axis=1)
    sus = np.nonzero(a >= -AMBIGUOUS_FACTOR * norm)[0]    # not clearly stable: every unstable verdict needs a bound
    if sus.size == 0:
        return Abscissae(values=a)
    As, ns = A[sus], norm[sus]
    w, V = np.linalg.eig(As)
    band = AMBIGUOUS_FACTOR * ns[:, None]
    err = _kappa_err(w, V, ns)
    re = w.real
    inb = re >= -band                                                       # eigenvalues in doubt
    pos = inb & (re - err > 0)                                              # certainly unstable
    und = inb & ~pos & ~(re + err < 0)                                      # still in doubt
    todo = np.nonzero(und.any(axis=1) & ~pos.any(axis=1))[0]
    if todo.size and inverse is not None:
        B = inverse(sus[todo]) if callable(inverse) else np.asarray(inverse, dtype=float)[sus[todo]]
        wb, Vb = np.linalg.eig(B)
        errb = _kappa_err(wb, Vb, np.sqrt((B * B).sum(axis=(1, 2))))
        with np.errstate(all="ignore"):
            target = 1.0 / w[todo]                                          # where each λ appears in A⁻¹
            k = np.abs(wb[:, None, :] - target[:, :, None]).argmin(axis=2)
        mu = np.take_along_axis(wb, k, axis=1)
        emu = np.take_along_axis(errb, k, axis=1)
        sub = und[todo]
        neg_b = sub & (mu.real + emu < 0)
        pos_b = sub & (mu.real - emu > 0)
        with np.errstate(all="ignore"):
            w[todo] = np.where(neg_b | pos_b, 1.0 / mu, w[todo])
        und[todo] = sub & ~neg_b & ~pos_b
        pos[todo] |= pos_b
    vals = w.real.max(axis=1)
    n_ext = n_marg = 0
    for j in np.nonzero(und.any(axis=1) & ~pos.any(axis=1))[0]:
        vals[j], marginal = _extended_abscissa(As[j], ns[j])
        n_ext += 1
        n_marg += marginal
    a[sus] = vals
    return Abscissae(values=a, n_extended=n_ext, n_marginal=n_marg)


def spectral_abscissa(a) -> float:
    """The spectral abscissa of one matrix, its sign decided as :func:`spectral_abscissae` does.

    This is the package's one stability-sign rule: a matrix is Hurwitz iff this is
    negative (:func:`is_hurwitz`). A matrix that even extended precision cannot resolve
    gets a value ≥ 0 (not stable). −inf for an empty matrix.

    Examples
    --------
    >>> spectral_abscissa(np.array([[-1.0, 0.0], [0.0, -3.0]]))
    -1.0
    >>> spectral_abscissa(np.zeros((0, 0)))
    -inf
    """
    a = np.asarray(a, dtype=float)
    if a.size == 0:
        return -math.inf
    return float(spectral_abscissae(a.reshape(1, *a.shape)).values[0])


def is_hurwitz(a) -> bool:
    """True iff every eigenvalue of ``a`` lies in the open left half-plane, beyond rounding."""
    return spectral_abscissa(a) < 0


def _extended_abscissa(A: np.ndarray, norm: float) -> tuple[float, bool]:
    """Abscissa in MP_DPS-digit arithmetic, and whether it is still unresolved (then ≥ 0)."""
    import mpmath

    with mpmath.workdps(MP_DPS):
        ev = mpmath.eig(mpmath.matrix(A.tolist()), left=False, right=False)
        a = max(float(mpmath.re(z)) for z in ev)
    if abs(a) <= 10.0 ** (-MP_DPS / 2) * norm:
        return max(a, 0.0), True
    return a, False
