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
4. a matrix still in doubt gets a **Lyapunov certificate** (:func:`lyapunov_inertia`):
   on the exactly balanced matrix B = D⁻¹AD (D a diagonal of powers of 2, so B has A's
   spectrum), P solves BᵀP + PB = −I in float64, and BᵀP + PB ≺ 0 is checked against a
   rigorous bound on the rounding of the products (Higham's γ_n) and the eigenvalue
   allowance above. Then the inertia theorem counts A's right half-plane eigenvalues as
   P's negative ones (P ≻ 0: Hurwitz, Lyapunov's theorem), whatever the conditioning of
   the eigenvalues: this settles the stiff samples (τ_q ≪ τ_v, ‖A‖ ~ 1e10, slow
   eigenvalues ~ −0.1) in about a millisecond where the recomputation takes about a
   second. The verdict is taken when float64's abscissa has the proved sign (its value
   is then reported); otherwise, or when the certificate fails, nothing is decided;
5. anything left is recomputed in :data:`MP_DPS`-digit arithmetic (mpmath); a sample
   still within √(10^−MP_DPS)·‖A‖_F of the axis is *marginal* and counted as **not
   stable** (a necessary condition must not call stable what it cannot resolve).

Ill-conditioned (near-defective) eigenvalues have huge κ_i, so step 2 leaves them to
steps 3–5 instead of trusting a wrong sign. No step calls an unstable matrix stable: step 1
is the trusted one above, steps 2–3 need the bound, step 4 a verified certificate. Near a boundary α changes at a rate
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
import warnings
from dataclasses import dataclass

import numpy as np

from dobcert.core.exceptions import ModelError

__all__ = ["Abscissae", "spectral_abscissae", "spectral_abscissa", "is_hurwitz", "lyapunov_certifies_stable",
           "lyapunov_inertia",
           "AMBIGUOUS_FACTOR", "BACKWARD_FACTOR", "MP_DPS"]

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
    n_lyapunov : int
        Matrices in doubt after the eigenvalue bounds whose sign a verified Lyapunov
        certificate settled (step 4 of the module docstring), so not recomputed.
    """

    values: np.ndarray
    n_extended: int = 0
    n_marginal: int = 0
    n_lyapunov: int = 0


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
    n_ext = n_marg = n_lyap = 0
    for j in np.nonzero(und.any(axis=1) & ~pos.any(axis=1))[0]:
        k = lyapunov_inertia(As[j])
        if k is not None and (k == 0) == (vals[j] < 0):   # proved, and float64's value has the proved sign
            n_lyap += 1
            continue
        vals[j], marginal = _extended_abscissa(As[j], ns[j])
        n_ext += 1
        n_marg += marginal
    a[sus] = vals
    return Abscissae(values=a, n_extended=n_ext, n_marginal=n_marg, n_lyapunov=n_lyap)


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


def _exact_balance(A: np.ndarray) -> np.ndarray:
    """D⁻¹AD with D diagonal powers of 2 (LAPACK's balancing), or A itself where that would not be exact.

    Scaling by a power of 2 is exact unless a result leaves the normal range, so the
    balanced matrix is used only when every entry stays normal (or zero) and finite; then
    it has exactly A's eigenvalues.
    """
    from scipy.linalg import matrix_balance

    with np.errstate(all="ignore"):
        _, t = matrix_balance(A, permute=False, separate=True)
        d = np.asarray(t[0], dtype=float)
        if not (np.all(np.isfinite(d)) and np.all(d > 0) and np.all(np.frexp(d)[0] == 0.5)):
            return A
        B = A * (d[None, :] / d[:, None])   # ratios of powers of 2 are exact; so is each product, if normal
    nz = B != 0
    if not (np.all(np.isfinite(B)) and np.array_equal(nz, A != 0)
            and (not nz.any() or np.abs(B[nz]).min() >= np.finfo(float).tiny)):
        return A
    return B


def lyapunov_inertia(A: np.ndarray) -> int | None:
    """How many eigenvalues of A lie in the open right half-plane, proved by a float64 Lyapunov matrix; None if not.

    With B the exactly balanced A (:func:`_exact_balance`, same spectrum) and P = Pᵀ the
    float solution of BᵀP + PB = −I: the computed X = fl(BᵀP + PB) differs from the exact
    one entrywise by at most γ_{n+1}(|Bᵀ||P| + |P||B|) (Higham, *Accuracy and Stability of
    Numerical Algorithms*, §3.5; taken here with γ = 2(n+2)·eps/(1 − (n+2)·eps), twice that,
    which also covers the rounding of the bound itself and of X's symmetric part). Then
    λ_max(BᵀP + PB) ≤ λ̂_max + ‖bound‖_F + BACKWARD_FACTOR·n·eps·‖X‖_F (Weyl, with the
    eigensolver's backward-error allowance of the module docstring). When that is < 0,
    the inertia theorem (Ostrowski–Schneider) says A has no eigenvalue on the imaginary
    axis and as many in the right half-plane as P has negative eigenvalues; each of P's
    computed eigenvalues is within BACKWARD_FACTOR·n·eps·‖P‖_F of an exact one. The count
    is returned only when every eigenvalue of P is that far from 0 (0: A is Hurwitz).

    Examples
    --------
    >>> A = np.array([[-1e-6, 1e8], [0.0, -1e-6]])     # a stiff Jordan-like block, abscissa -1e-6
    >>> lyapunov_inertia(A), lyapunov_inertia(-A), lyapunov_inertia(np.diag([1.0, -2.0]))
    (0, 2, 1)
    """
    from scipy.linalg import solve_continuous_lyapunov

    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if n == 0 or not np.all(np.isfinite(A)):
        return None
    B = _exact_balance(A)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # λ_i + λ_j ≈ 0: scipy perturbs; P is checked below anyway
        try:
            P = solve_continuous_lyapunov(B.T, -np.eye(n))
        except (np.linalg.LinAlgError, ValueError):
            return None
        P = (P + P.T) / 2                       # exactly symmetric: fl(a + b) = fl(b + a)
        if not np.all(np.isfinite(P)):
            return None
        X = B.T @ P + P @ B
        Xs = (X + X.T) / 2
        gam = 2 * (n + 2) * _EPS / (1 - (n + 2) * _EPS)
        bound = gam * (np.abs(B.T) @ np.abs(P) + np.abs(P) @ np.abs(B)) + _EPS * np.abs(Xs)
        if not (np.all(np.isfinite(bound)) and np.all(np.isfinite(Xs))):
            return None
        slack = 1.01                            # the float norms' own rounding (n·eps ≪ 0.01)
        allow = BACKWARD_FACTOR * n * _EPS
        x_max = np.linalg.eigvalsh(Xs)[-1] + slack * (np.linalg.norm(bound) + allow * np.linalg.norm(Xs))
        p_ev = np.linalg.eigvalsh(P)
        p_tol = slack * allow * np.linalg.norm(P)
    if not (x_max < 0 and np.all(np.abs(p_ev) > p_tol)):
        return None
    return int((p_ev < 0).sum())


def lyapunov_certifies_stable(A: np.ndarray) -> bool:
    """True only if :func:`lyapunov_inertia` proves A Hurwitz (step 4 of the module docstring); False decides nothing.

    Examples
    --------
    >>> lyapunov_certifies_stable(np.array([[-1e-6, 1e8], [0.0, -1e-6]])), lyapunov_certifies_stable(np.eye(2))
    (True, False)
    """
    return lyapunov_inertia(A) == 0


def _extended_abscissa(A: np.ndarray, norm: float) -> tuple[float, bool]:
    """Abscissa in MP_DPS-digit arithmetic, and whether it is still unresolved (then ≥ 0)."""
    import mpmath

    with mpmath.workdps(MP_DPS):
        ev = mpmath.eig(mpmath.matrix(A.tolist()), left=False, right=False)
        a = max(float(mpmath.re(z)) for z in ev)
    if abs(a) <= 10.0 ** (-MP_DPS / 2) * norm:
        return max(a, 0.0), True
    return a, False
