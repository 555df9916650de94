"""Validation helpers shared by the model classes (internal).

Each helper raises :class:`~dobcert.core.exceptions.ModelError` naming the field, so every
model class reports bad input the same way.

Examples
--------
>>> _bounds("plant.g", [1.0, 4.0])
(1.0, 4.0)
>>> _check_hurwitz("plant.S", np.array([[0.5]]), "S")
Traceback (most recent call last):
...
dobcert.core.exceptions.ModelError: plant.S: S must be Hurwitz (...); its spectral abscissa is 0.5
"""

from __future__ import annotations

import math

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.spectra import spectral_abscissa

__all__ = ["DC_GAIN_RTOL", "spectral_abscissa"]

#: Relative tolerance on the DC gain −C_v A_v⁻¹ B_v = 1 (Assumption 2).
DC_GAIN_RTOL = 1e-9


# --------------------------------------------------------------------------- helpers


def _finite_array(name: str, value, ndim: int, shape: tuple | None = None) -> np.ndarray:
    """Convert ``value`` to a read-only float array of ``ndim`` dimensions, or raise."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(name, f"must be numeric, got {value!r}") from exc
    if ndim == 2 and arr.size == 0:
        n = shape[0] if shape else 0
        arr = np.zeros((n, n if shape is None else shape[1]))
    if ndim == 1 and arr.size == 0:
        arr = np.zeros(0)
    if arr.ndim != ndim:
        kind = {0: "a number", 1: "a list of numbers", 2: "a list of rows"}[ndim]
        raise ModelError(name, f"must be {kind}, got an array of shape {arr.shape}")
    if shape is not None and arr.shape != tuple(shape):
        raise ModelError(name, f"must have shape {tuple(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ModelError(name, "contains NaN or inf; every entry must be finite")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


def _bounds(name: str, value) -> tuple[float, float]:
    """Parse a number or an interval ``[lo, hi]`` into ``(lo, hi)``."""
    if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
        lo = hi = float(value)
    else:
        try:
            seq = list(value)
        except TypeError as exc:
            raise ModelError(name, f"must be a number or an interval [lo, hi], got {value!r}") from exc
        if len(seq) != 2:
            raise ModelError(name, f"an interval must be [lo, hi] with two numbers, got {value!r}")
        try:
            lo, hi = float(seq[0]), float(seq[1])
        except (TypeError, ValueError) as exc:
            raise ModelError(name, f"interval ends must be numbers, got {value!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ModelError(name, f"must be finite, got [{lo}, {hi}]")
    if lo > hi:
        raise ModelError(name, f"interval lower end {lo:g} exceeds upper end {hi:g}; write [lo, hi] with lo <= hi")
    return lo, hi


def _bounds_vector(name: str, value) -> np.ndarray:
    """Parse a list whose entries are numbers or intervals into an ``(n, 2)`` array."""
    if value is None:
        value = []
    if isinstance(value, np.ndarray) and value.ndim == 2 and value.shape[1:] == (2,):
        rows = [_bounds(f"{name}[{i}]", tuple(r)) for i, r in enumerate(value)]
    else:
        try:
            seq = list(value)
        except TypeError as exc:
            raise ModelError(name, f"must be a list whose entries are numbers or [lo, hi], got {value!r}") from exc
        rows = [_bounds(f"{name}[{i}]", v) for i, v in enumerate(seq)]
    arr = np.array(rows, dtype=float).reshape(len(rows), 2)
    arr.setflags(write=False)
    return arr


def _check_hurwitz(name: str, a: np.ndarray, what: str) -> None:
    alpha = spectral_abscissa(a)  # the rounding-safe sign (dobcert.core.spectra)
    if not alpha < 0:
        raise ModelError(name, f"{what} must be Hurwitz (all eigenvalues in the open left half-plane); "
                               f"its spectral abscissa is {alpha:.6g}")


def _companion(coeffs: np.ndarray) -> np.ndarray:
    """Companion matrix with last row ``-coeffs`` (coeffs = a_0 … a_{l-1})."""
    n = len(coeffs)
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1, :] = -np.asarray(coeffs)
    return a


def _fmt(x: float) -> str:
    return f"{x:.6g}"
