"""Sampled lower bound on the recovery gains ‖T_d‖∞ and ‖T_r‖∞ (``docs/recovery.md``).

**A lower bound, not a certificate.** For one plant, τ_q and τ_v, the error
e = y − y_n has the transfers G_d(s) (from d) and G_r(s) (from y_r), both zero at
s = 0 because Q(0) = 1, so ``e = T_d ḋ + T_r ẏ_r`` with T_k(s) = G_k(s)/s. Every
value |T_k(jω)| is a lower bound on the H∞ norm over the cell; this module takes the
maximum over

* the plants of :func:`dobcert.references.sampled.plant_samples` (box vertices, seeded
  random points, the actual plant),
* the cell ends and its geometric midpoint in τ_q, a :func:`~dobcert.references.sampled.tau_v_grid`
  in τ_v,
* a frequency grid that includes ω = 0, refined around its peak (golden section on
  log ω, :func:`scipy.optimize.minimize_scalar`).

It is computed from the *implementable* loop (1)–(3), (5), (6)–(9) of
:func:`dobcert.closed_loop_system` and the nominal loop (4)+(5), not from the
descriptor form the certificate uses: G_k(jω) = C (jωI − A)⁻¹ B_k − [k = r] C_n (jωI −
A_n)⁻¹ B_n, and at ω = 0 the limit T_k(0) = G_k'(0) = −C A⁻² B_k + [k = r] C_n A_n⁻² B_n.

Examples
--------
>>> import dobcert
>>> s = sampled_gains(dobcert.examples.paper(), (0.1, 0.105), 0.02, n_random=0, n_tau_v=3, n_omega=200)
>>> sorted(s), 0 < s["d_dot"].value < s["yr_dot"].value
(['d_dot', 'n_u', 'n_y', 'yr_dot'], True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from dobcert.core.exceptions import ModelError
from dobcert.core.serial import jsonable
from dobcert.core.validate import check_cell
from dobcert.model.loop import DOBLoop
from dobcert.references.sampled import plant_samples, tau_v_grid
from dobcert.systems.realizations import closed_loop_system, effort_row, noise_input, nominal_closed_loop

__all__ = ["CHANNEL_INPUT", "NOISE_OUTPUTS", "SampledGain", "error_transfer", "noise_transfer", "sampled_gains",
           "omega_grid", "balanced"]

#: Channel name -> column of the loop's input [y_r, d].
CHANNEL_INPUT = {"d_dot": 1, "yr_dot": 0}
#: Noise channel name -> what it measures: the plant output y or the plant input u = C_v v.
NOISE_OUTPUTS = {"n_y": "y", "n_u": "u"}


@dataclass(frozen=True)
class SampledGain:
    """max |T(jω)| over the samples, and where it was attained (the argmax; ``plant`` as
    :meth:`~dobcert.model.plant.PlantPoint.to_dict`, accepted by ``loop.point``)."""

    channel: str
    value: float
    tau_q: float
    tau_v: float
    omega: float
    plant: dict
    samples: int

    def to_dict(self) -> dict:
        return jsonable({"value": self.value, "argmax": {"tau_q": self.tau_q, "tau_v": self.tau_v,
                                                         "omega": self.omega, "plant": self.plant},
                         "samples": self.samples})


def omega_grid(n: int = 400, lo: float = 1e-3, hi: float = 1e5) -> np.ndarray:
    """ω = 0 followed by ``n − 1`` geometric frequencies in [lo, hi] rad/s.

    >>> omega_grid(3, 1.0, 100.0)
    array([  0.,   1., 100.])
    """
    if n < 2:
        raise ModelError("n_omega", f"must be >= 2 (omega = 0 and at least one frequency), got {n}")
    return np.r_[0.0, np.geomspace(lo, hi, n - 1)]


def error_transfer(loop: DOBLoop, channel: str, tau_q: float, tau_v: float, plant=None):
    """ω ↦ T_k(jω) (array in, array out) for one plant, from the implementable loop.

    >>> import dobcert
    >>> T = error_transfer(dobcert.examples.paper(), "d_dot", 0.1, 0.02)
    >>> bool(abs(T([0.0])[0] - T([1e-6])[0]) < 1e-4)      # continuous at ω = 0
    True
    """
    if channel not in CHANNEL_INPUT:
        raise ModelError("channel", f"must be one of {sorted(CHANNEL_INPUT)}, got {channel!r}")
    k = CHANNEL_INPUT[channel]
    A, B, C = closed_loop_system(loop, tau_q, tau_v, loop.point(plant))
    A, b, C = balanced(A, B[:, k], C)
    An, Bn, Cn = nominal_closed_loop(loop)
    An, bn, Cn = balanced(An, Bn[:, 0], Cn)
    nominal = k == CHANNEL_INPUT["yr_dot"]

    def T(omega) -> np.ndarray:
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        out = np.empty(w.shape, dtype=complex)
        pos = w > 0
        if np.any(pos):
            s = 1j * w[pos]
            g = _freq(A, b, C, s)
            if nominal:
                g = g - _freq(An, bn, Cn, s)
            out[pos] = g / s
        if np.any(~pos):
            x = np.linalg.solve(A, np.linalg.solve(A, b))
            t0 = -(C @ x).item()
            if nominal:
                t0 += (Cn @ np.linalg.solve(An, np.linalg.solve(An, bn))).item()
            out[~pos] = t0
        return out

    return T


def noise_transfer(loop: DOBLoop, channel: str, tau_q: float, tau_v: float, plant=None):
    """ω ↦ T_n(jω) from measurement noise n to y (``n_y``) or u (``n_u``), implementable loop.

    The loop of :func:`dobcert.closed_loop_system` with the controller and the DOB reading
    y + n (:func:`dobcert.systems.realizations.noise_input`); no DC subtlety (T_n(0) is
    −C A⁻¹ b_n).

    >>> import dobcert
    >>> T = noise_transfer(dobcert.examples.paper(), "n_y", 0.1, 0.02)
    >>> bool(abs(abs(T([0.0])[0]) - 1) < 1e-9)     # at DC the loop follows y + n: y = −n
    True
    """
    if channel not in NOISE_OUTPUTS:
        raise ModelError("channel", f"must be one of {sorted(NOISE_OUTPUTS)}, got {channel!r}")
    pt = loop.point(plant)
    A, _, C = closed_loop_system(loop, tau_q, tau_v, pt)
    b = noise_input(loop, tau_q, tau_v, pt)
    if NOISE_OUTPUTS[channel] == "u":
        C = effort_row(loop, A.shape[0])
    A, b, C = balanced(A, b, C)

    def T(omega) -> np.ndarray:
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        out = np.empty(w.shape, dtype=complex)
        pos = w > 0
        if np.any(pos):
            out[pos] = _freq(A, b, C, 1j * w[pos])
        if np.any(~pos):
            out[~pos] = -(C @ np.linalg.solve(A, b)).item()
        return out

    return T


def balanced(A: np.ndarray, b: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(D⁻¹ A D, D⁻¹ b, C D) with D diagonal, powers of two (scipy's ``matrix_balance``, no
    permutation): the same transfer C (sI − A)⁻¹ b, exactly (scaling by 2^k is exact in floats).

    Why: the implementable loop's entries reach 1/(τ_q^ν τ_v) and beyond; on synthetic seed 2434
    (ν = 3, τ_q ≈ 0.0131, τ_v = 1e-5) ‖A‖₂ ≈ 1.6e19 and cond(jωI − A) ≈ 3.5e29 at a resonance
    of damping 8e-4, where the unbalanced solve returned |T_d| = 3.177 against 2.937 (the same
    float matrices in 60-digit mpmath, and the descriptor realization); balanced, ‖A‖₂ ≈ 3.4e5
    (``docs/recovery.md``, "The sampled bound's arithmetic").

    >>> A = np.array([[-1.0, 1e12], [0.0, -2.0]])
    >>> Ab, bb, Cb = balanced(A, np.array([0.0, 1.0]), np.array([[1.0, 0.0]]))
    >>> bool(np.abs(Ab).max() < 1e7), bool(np.isclose((Cb @ np.linalg.solve(-Ab, bb))[0], np.linalg.solve(-A, [0.0, 1.0])[0]))
    (True, True)
    """
    from scipy.linalg import matrix_balance

    if A.shape[0] == 0:
        return A, b, C
    Ab, (scale, _) = matrix_balance(A, permute=False, separate=True)
    return Ab, b / scale, C * scale[None, :]


def _freq(A, b, C, s) -> np.ndarray:
    n = A.shape[0]
    M = s[:, None, None] * np.eye(n)[None] - A[None]
    x = np.linalg.solve(M, np.broadcast_to(b.astype(complex)[None, :, None], (s.size, n, 1)))
    return (C[None] @ x)[:, 0, 0]


def _refine(T, w: np.ndarray, mag: np.ndarray) -> tuple[float, float]:
    """Golden-section refinement of the grid peak on log ω (never below the grid value)."""
    i = int(np.argmax(mag))
    best = (float(mag[i]), float(w[i]))
    if w[i] <= 0 or i in (0, w.size - 1) or w[i - 1] <= 0:
        return best
    lo, hi = math.log(w[i - 1]), math.log(w[i + 1])
    r = minimize_scalar(lambda x: -abs(T([math.exp(x)])[0]), bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-6})
    if r.success and -r.fun > best[0]:
        return float(-r.fun), float(math.exp(r.x))
    return best


def sampled_gains(loop: DOBLoop, tau_q, tau_v_max: float, *, n_random: int = 4, n_tau_v: int = 6,
                  n_omega: int = 400, seed: int = 0, channels=None) -> dict:
    """Max of |T_k(jω)| over plants, τ (cell ends and midpoint, τ_v grid) and ω; per channel.

    Parameters
    ----------
    loop : DOBLoop
    tau_q : (a, b)
    tau_v_max : float
    n_random, seed : int
        Random box points besides the vertices and the actual plant.
    n_tau_v : int
        τ_v samples (geometric, up to τ̄_v).
    n_omega : int
        Frequencies (ω = 0 included), :func:`omega_grid`.
    channels : sequence of str, optional
        The channels sampled (default all four).

    Returns
    -------
    dict
        {"d_dot": …, "yr_dot": …, "n_y": …, "n_u": …} of SampledGain (the ``channels`` asked).
    """
    a, b = check_cell("tau_q", tau_q)
    plants = plant_samples(loop, n_random, seed)
    taus_q = sorted({a, math.sqrt(a * b), b})
    taus_v = tau_v_grid(float(tau_v_max), n_tau_v)
    w = omega_grid(n_omega)
    out = {}
    for name in (*CHANNEL_INPUT, *NOISE_OUTPUTS):
        if channels is not None and name not in channels:
            continue
        best = (-1.0, 0.0, 0.0, 0.0)
        best_plant: dict = {}
        count = 0
        for pt in plants:
            for tq in taus_q:
                for tv in taus_v:
                    T = (noise_transfer if name in NOISE_OUTPUTS else error_transfer)(loop, name, tq, tv, pt)
                    mag = np.abs(T(w))
                    count += w.size
                    if not np.all(np.isfinite(mag)):
                        continue
                    value, om = _refine(T, w, mag)
                    if value > best[0]:
                        best, best_plant = (value, tq, float(tv), om), pt.to_dict()
        out[name] = SampledGain(channel=name, value=best[0], tau_q=best[1], tau_v=best[2], omega=best[3],
                                plant=best_plant, samples=count)
    return out
