"""The outer-loop controller (5) as engineers write it: a transfer function or a PID.

The paper's controller (5) is a two-degree-of-freedom state-space system
η̇ = A η + B y_r − E y, u_r = C η + D y_r − H y (``docs/theory.md``). A controller in
error feedback, u_r = C(s) (y_r − y), is the case B = E, D = H of a realisation
(A, B, C, D) of C(s); C(s) must be proper (a feedthrough D is allowed, an improper C(s)
has no realisation (5)). Two shorthands of the ``[controller]`` table are read here:

* ``num``, ``den``: C(s) = num(s)/den(s), coefficients highest power first, as
  ``control.tf(num, den)``;
* ``kp``, ``ki``, ``kd``, ``tf``: C(s) = kp + ki/s + kd s/(tf s + 1), MATLAB's
  ``pid(Kp, Ki, Kd, Tf)`` (a PD without ``ki``, a PI without ``kd``). The derivative
  needs its filter time constant tf > 0 (in seconds): kd s alone is improper.

Both are realised in controllable canonical form (:func:`companion_realization`), with
no state for a term that is absent (so no cancelled pole at s = 0 is left in the loop).

Examples
--------
>>> c = controller_from_table({"kp": 3.0, "ki": 1.0, "kd": 0.5, "tf": 0.1})
>>> c.h, c.D == c.H, bool((c.B == c.E).all())
(2, True, True)
>>> round(c.D, 12)                                      # kp + kd/tf: C(s) at s -> infinity
8.0
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.model.loop import Controller

__all__ = ["companion_realization", "controller_from_tf", "controller_from_table", "TF_KEYS", "PID_KEYS"]

#: Keys of a transfer-function controller and of the PID shorthand.
TF_KEYS = frozenset({"num", "den"})
PID_KEYS = frozenset({"kp", "ki", "kd", "tf"})


def companion_realization(field: str, num: Any, den: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Controllable canonical form (A, B, C, D) of a proper num/den (highest power first).

    A is the companion matrix of the monic denominator (last row −a_0 … −a_{m−1}),
    B = e_m, C = (b_0 − D a_0, …), D the direct feedthrough.

    Examples
    --------
    >>> A, B, C, D = companion_realization("x", [1.0], [1.0, 2.0, 1.0])   # 1/(s+1)^2
    >>> A.tolist(), B.tolist(), C.tolist(), D
    ([[0.0, 1.0], [-1.0, -2.0]], [0.0, 1.0], [1.0, 0.0], 0.0)
    """
    num, den = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    if num.size > den.size:
        raise ModelError(field, f"must be proper: numerator degree {num.size - 1} exceeds denominator degree {den.size - 1}")
    num, den = num / den[0], den / den[0]
    m = den.size - 1
    b = np.concatenate([np.zeros(m + 1 - num.size), num])[::-1]   # ascending, length m + 1
    a = den[::-1]
    D = float(b[m])
    A = np.zeros((m, m))
    if m:
        A[:-1, 1:] = np.eye(m - 1)
        A[-1, :] = -a[:m]
    B = np.zeros(m)
    B[-1:] = 1.0
    return A, B, b[:m] - D * a[:m], D


def controller_from_tf(num: Any, den: Any, field: str = "controller") -> Controller:
    """(5) for u_r = C(s)(y_r − y), C(s) = num/den (highest power first; leading zeros dropped).

    Raises
    ------
    ModelError
        Naming ``field.num`` or ``field.den``: a zero denominator, or an improper C(s).
    """
    n = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    d = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if d.size == 0:
        raise ModelError(f"{field}.den", "is zero; C(s) = num/den needs a nonzero denominator")
    if n.size > d.size:
        raise ModelError(f"{field}.num", f"C(s) must be proper (numerator degree {n.size - 1} exceeds denominator "
                                         f"degree {d.size - 1}): the loop (5) has no realisation of it; add a "
                                         "derivative filter, e.g. kd s/(tf s + 1)")
    A, B, C, D = companion_realization(field, n if n.size else np.zeros(1), d)
    return Controller(A=A, B=B, C=C, E=B, D=D, H=D)


def _pid_tf(kp: float, ki: float, kd: float, tf: float | None) -> tuple[np.ndarray, np.ndarray]:
    """num, den of kp + ki/s + kd s/(tf s + 1) with only the poles its nonzero terms need."""
    den: np.ndarray = np.array([1.0])
    if ki:
        den = np.polymul(den, [1.0, 0.0])
    if kd:
        den = np.polymul(den, [tf, 1.0])
    num: np.ndarray = kp * den
    if ki:
        num = np.polyadd(num, ki * np.polydiv(den, [1.0, 0.0])[0])
    if kd:
        num = np.polyadd(num, kd * np.polymul([1.0, 0.0], np.polydiv(den, [tf, 1.0])[0]))
    return num, den


def controller_from_table(table: Mapping[str, Any], field: str = "controller") -> Controller:
    """(5) from a checked ``[controller]`` table in the transfer-function or PID shorthand.

    Raises
    ------
    ModelError
        Naming the key: mixed shorthands, a missing ``num``/``den``, kd without tf > 0, or
        a tf without kd.
    """
    keys = set(table)
    if keys & TF_KEYS and keys & PID_KEYS:
        raise ModelError(f"{field}.{sorted(keys & PID_KEYS)[0]}", "give C(s) either as num, den or as kp, ki, kd, tf, "
                                                                  "not both")
    if keys & TF_KEYS:
        missing = TF_KEYS - keys
        if missing:
            raise ModelError(f"{field}.{sorted(missing)[0]}", "required key is missing from controller (C(s) = num/den "
                                                              "needs both num and den)")
        return controller_from_tf(table["num"], table["den"], field)
    kp, ki, kd = (float(table.get(k, 0.0)) for k in ("kp", "ki", "kd"))
    tf = table.get("tf")
    if kd and (tf is None or not tf > 0):
        raise ModelError(f"{field}.tf", "the derivative kd s needs a filter, kd s/(tf s + 1) with tf > 0 seconds "
                                        "(kd s alone is improper); e.g. tf = kd/(10 kp)"
                                        + ("" if tf is None else f", got tf = {tf:g}"))
    if tf is not None and not kd:
        raise ModelError(f"{field}.tf", "is the derivative filter's time constant; it needs kd (drop tf, or give kd)")
    num, den = _pid_tf(kp, ki, kd, None if tf is None else float(tf))
    return controller_from_tf(num, den, field)
