"""The package's one set of argument checks: model fields and the numbers every layer takes.

Each check raises :class:`~dobcert.core.exceptions.ModelError` naming the field, so the
model classes, the simulator, the references and the searches report bad input the same
way (the CLI turns it into one line and exit status 2). The ``check_*`` functions check
one argument; ``parse_bounds``, ``parse_bounds_vector``, ``finite_array``, ``check_hurwitz``
and ``companion_matrix`` parse and check the model's fields (:mod:`dobcert.model`). The
module sits in the lowest layer (it needs only :mod:`dobcert.core`) because every layer
above reads it; its old path ``dobcert.model.validate`` still imports, as the same module.

Examples
--------
>>> parse_bounds("plant.g", [1.0, 4.0])
(1.0, 4.0)
>>> check_range("tau_q", (0.1, 0.2))
(0.1, 0.2)
>>> check_range("tau_q", (0.2, 0.1))
Traceback (most recent call last):
...
dobcert.core.exceptions.ModelError: tau_q: must satisfy 0 < lo < hi < inf, got (0.2, 0.1)
>>> check_positive("dt", -1)
Traceback (most recent call last):
...
dobcert.core.exceptions.ModelError: dt: must be a finite positive number, got -1
>>> check_hurwitz("plant.S", np.array([[0.5]]), "S")
Traceback (most recent call last):
...
dobcert.core.exceptions.ModelError: plant.S: S must be Hurwitz (...); its spectral abscissa is 0.5
"""

from __future__ import annotations

import math

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.limits import MAX_TIME_CONSTANT, MIN_RTOL, MIN_TIME_CONSTANT
from dobcert.core.spectra import spectral_abscissa

__all__ = ["DC_GAIN_RTOL", "MAX_MAGNITUDE", "MAX_NAME", "check_name", "MIN_TIME_CONSTANT", "MAX_TIME_CONSTANT",
           "MIN_RTOL", "spectral_abscissa", "check_number", "check_positive",
           "check_time_constant", "check_range", "check_cell", "check_rtol", "check_fraction", "check_count",
           "finite_array", "parse_bounds", "parse_bounds_vector", "check_hurwitz", "companion_matrix"]

#: Relative tolerance on the DC gain −C_v A_v⁻¹ B_v = 1 (Assumption 2).
DC_GAIN_RTOL = 1e-9

#: Largest magnitude of any number of loop data (a config refuses larger ones at load, and a
#: loop's TOML form must load back, so :func:`dobcert.model.dump.dumps` refuses them too).
MAX_MAGNITUDE = 1e6
#: Longest loop name (printed in titles and tables; a config's longer name is cut to it).
MAX_NAME = 200

# MIN_TIME_CONSTANT, MAX_TIME_CONSTANT and MIN_RTOL live in dobcert.core.limits (the CLI's
# argument parsers read them without loading numpy) and are re-exported here.


# --------------------------------------------------------------------------- numbers


def check_number(name: str, value) -> float:
    """``value`` as a float (booleans and non-numbers refused), or ModelError naming ``name``."""
    if isinstance(value, bool):
        raise ModelError(name, f"must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise ModelError(name, f"must be a number, got {value!r}") from exc


def check_positive(name: str, value, allow_inf: bool = False) -> float:
    """``value`` as a float > 0 (finite unless ``allow_inf``), or ModelError naming ``name``."""
    v = check_number(name, value)
    if not v > 0 or (not allow_inf and not math.isfinite(v)):
        raise ModelError(name, f"must be a {'' if allow_inf else 'finite '}positive number, got {value!r}")
    return v


def check_name(name: str, value) -> str:
    """A loop name: a string of at most :data:`MAX_NAME` printable characters (no newline,
    quote-safe in TOML, no terminal escape), so it prints on one line and loads back.

    >>> check_name("name", "a\\nb")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dobcert.core.exceptions.ModelError: name: must be printable text on one line (...), got 'a\\nb'
    """
    if not isinstance(value, str):
        raise ModelError(name, f"must be a string, got {type(value).__name__}")
    if not value.isprintable():
        raise ModelError(name, f"must be printable text on one line (no newline, tab or control character), "
                               f"got {value[:60]!r}")
    if len(value) > MAX_NAME:
        raise ModelError(name, f"must be at most {MAX_NAME} characters, got {len(value)}")
    return value


def check_time_constant(name: str, value) -> float:
    """A time constant (τ_q, τ_v, τ̄_v) in [MIN_TIME_CONSTANT, MAX_TIME_CONSTANT], as a float.

    >>> check_time_constant("tau_v_max", 1e300)
    Traceback (most recent call last):
    ...
    dobcert.core.exceptions.ModelError: tau_v_max: must lie in [1e-12, 1e+06] (the time constants the model can mean), got 1e+300
    """
    v = check_positive(name, value)
    _time_constants(name, v, v)
    return v


def _time_constants(name: str, lo: float, hi: float) -> None:
    if lo < MIN_TIME_CONSTANT or hi > MAX_TIME_CONSTANT:
        got = f"{lo:g}" if lo == hi else f"({lo:g}, {hi:g})"
        raise ModelError(name, f"must lie in [{MIN_TIME_CONSTANT:g}, {MAX_TIME_CONSTANT:g}] "
                               f"(the time constants the model can mean), got {got}")


def _pair(name: str, rng, what: str) -> tuple[float, float]:
    if isinstance(rng, (str, bytes)) or any(isinstance(x, (bool, str, bytes)) for x in _items(rng)):
        raise ModelError(name, f"must be two numbers {what}, got {rng!r}")
    try:
        lo, hi = (float(x) for x in rng)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ModelError(name, f"must be two numbers {what}, got {rng!r}") from exc
    return lo, hi


def _items(rng) -> tuple:
    try:
        return tuple(rng)
    except TypeError:
        return ()


def check_range(name: str, rng) -> tuple[float, float]:
    """A search range of time constants ``(lo, hi)`` with 0 < lo < hi, inside the model's limits."""
    lo, hi = _pair(name, rng, "(lo, hi)")
    if not (0 < lo < hi and math.isfinite(hi)):
        raise ModelError(name, f"must satisfy 0 < lo < hi < inf, got ({lo:g}, {hi:g})")
    _time_constants(name, lo, hi)
    return lo, hi


def check_cell(name: str, cell) -> tuple[float, float]:
    """A certification cell of time constants ``(a, b)`` with 0 < a <= b (a single point is a cell),
    inside [MIN_TIME_CONSTANT, MAX_TIME_CONSTANT]."""
    a, b = _pair(name, cell, "(a, b)")
    if not (0 < a <= b and math.isfinite(b)):
        raise ModelError(name, f"need a cell (a, b) with 0 < a <= b < inf, got ({a:g}, {b:g})")
    _time_constants(name, a, b)
    return a, b


def check_rtol(rtol, name: str = "rtol") -> float:
    """A relative tolerance: a finite number of at least :data:`MIN_RTOL`."""
    r = check_positive(name, rtol)
    if r < MIN_RTOL:
        raise ModelError(name, f"must be at least {MIN_RTOL:g} (finer than the float grid can bisect), got {r:g}")
    return r


def check_fraction(name: str, value) -> float:
    """A number in the open interval (0, 1)."""
    v = check_number(name, value)
    if not 0 < v < 1:
        raise ModelError(name, f"must lie in (0, 1), got {value!r}")
    return v


def check_count(name: str, value, minimum: int = 0) -> int:
    """An integer >= ``minimum`` (bools and non-integral floats refused)."""
    integral = isinstance(value, (int, np.integer)) or (isinstance(value, (float, np.floating)) and float(value).is_integer())
    if isinstance(value, bool) or not integral:
        raise ModelError(name, f"must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ModelError(name, f"must be >= {minimum}, got {value}")
    return int(value)


# --------------------------------------------------------------------------- model fields


def _not_a_number(value, depth: int = 0) -> str | None:
    """What is wrong with ``value`` as nested lists of real numbers, or None.

    Strings, bytes and booleans are refused outright, never coerced (``float("0.5")`` and
    ``float(True)`` would otherwise turn them into numbers); nesting deeper than a matrix is
    refused before numpy is asked to build it.
    """
    if isinstance(value, np.ndarray):
        return None if value.dtype.kind in "iuf" else f"an array of {value.dtype}"
    if isinstance(value, (bool, np.bool_)):
        return "a boolean"
    if isinstance(value, (str, bytes)):
        return "a string"
    if isinstance(value, (list, tuple)):
        if depth >= 2:
            return "lists nested deeper than a matrix"
        for v in value:
            bad = _not_a_number(v, depth + 1)
            if bad:
                return bad
        return None
    if isinstance(value, (int, float, np.integer, np.floating)):
        return None
    return f"a {type(value).__name__}"


def finite_array(name: str, value, ndim: int, shape: tuple | None = None) -> np.ndarray:
    """Convert ``value`` to a read-only float array of ``ndim`` dimensions, or raise."""
    bad = _not_a_number(value)
    if bad:
        raise ModelError(name, f"must be numeric, got {bad}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ModelError(name, "must be numeric with equally long rows (integers within the float range)") from exc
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


#: What an interval or a coefficient list may be given as (anything else is refused by type,
#: never iterated: iterating a python-control system raises OSError).
_SEQUENCES = (list, tuple, np.ndarray)


def parse_bounds(name: str, value) -> tuple[float, float]:
    """Parse a number or an interval ``[lo, hi]`` into ``(lo, hi)``."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ModelError(name, f"must be a number or an interval [lo, hi], got a {type(value).__name__}")
    if isinstance(value, (int, float, np.floating, np.integer)):
        try:
            lo = hi = float(value)
        except OverflowError as exc:
            raise ModelError(name, "integer too large for a float") from exc
    else:
        if not isinstance(value, _SEQUENCES):  # e.g. a python-control system, whose iteration raises OSError
            raise ModelError(name, f"must be a number or an interval [lo, hi], got a {type(value).__name__}")
        seq = list(value)
        if len(seq) != 2:
            raise ModelError(name, f"an interval must be [lo, hi] with two numbers, got {value!r}")
        if any(_not_a_number(x, 2) for x in seq):
            raise ModelError(name, "interval ends must be numbers (not strings or booleans)")
        try:
            lo, hi = float(seq[0]), float(seq[1])
        except (TypeError, ValueError, OverflowError) as exc:
            raise ModelError(name, f"interval ends must be numbers, got {value!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ModelError(name, f"must be finite, got [{lo}, {hi}]")
    if lo > hi:
        raise ModelError(name, f"interval lower end {lo:g} exceeds upper end {hi:g}; write [lo, hi] with lo <= hi")
    return lo, hi


def parse_bounds_vector(name: str, value) -> np.ndarray:
    """Parse a list whose entries are numbers or intervals into an ``(n, 2)`` array."""
    if value is None:
        value = []
    if isinstance(value, np.ndarray) and value.ndim == 2 and value.shape[1:] == (2,):
        rows = [parse_bounds(f"{name}[{i}]", tuple(r)) for i, r in enumerate(value)]
    else:
        if not isinstance(value, _SEQUENCES):
            raise ModelError(name, f"must be a list whose entries are numbers or [lo, hi], got a {type(value).__name__}")
        seq = list(value)
        rows = [parse_bounds(f"{name}[{i}]", v) for i, v in enumerate(seq)]
    arr = np.array(rows, dtype=float).reshape(len(rows), 2)
    arr.setflags(write=False)
    return arr


def check_hurwitz(name: str, a: np.ndarray, what: str) -> None:
    """Refuse a matrix ``a`` that is not Hurwitz (``what`` names it in the message)."""
    alpha = spectral_abscissa(a)  # the rounding-safe sign (dobcert.core.spectra)
    if not alpha < 0:
        raise ModelError(name, f"{what} must be Hurwitz (all eigenvalues in the open left half-plane); "
                               f"its spectral abscissa is {alpha:.6g}")


def companion_matrix(coeffs: np.ndarray) -> np.ndarray:
    """Companion matrix with last row ``-coeffs`` (coeffs = a_0 … a_{l-1})."""
    n = len(coeffs)
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1, :] = -np.asarray(coeffs)
    return a
