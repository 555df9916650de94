"""The ``gap`` example's Lemma 1 set (moved here from the model's doctest, which may not call
the references layer above it): p_b is Hurwitz for g in (0, 2.878) ∪ (3.216, ∞), so the
box g ∈ [1, 5] is not inside it.

The symbolic answer (:func:`dobcert.references.lemma1.af_symbolic`) is checked against the
roots of p_b(s) = s⁴ + Σ_i (a_i + r c_i) s^i, r = g/g_n − 1, computed by numpy on either side
of each end (a margin of 1e-3 in g, far above the root finder's error for a quartic with
coefficients of order 1).
"""

from __future__ import annotations

import numpy as np

import dobcert
from dobcert.references.lemma1 import af_symbolic


def _pb_stable(loop, g: float) -> bool:
    a, c = loop.qfilter.a, loop.qfilter.c
    r = g / loop.nominal.g - 1
    low = a + r * np.pad(c, (0, len(a) - len(c)))  # a_0 … a_{l-1}, shifted by r c
    return bool(np.roots([1.0, *low[::-1]]).real.max() < 0)


def test_gap_lemma1_set():
    loop = dobcert.examples.gap()
    af = af_symbolic(loop)
    (lo1, e1), (e2, hi2) = af.g_intervals
    assert (lo1, hi2) == (0.0, np.inf)
    assert (round(e1, 3), round(e2, 3)) == (2.878, 3.216)  # the digits the docstring states
    assert af.box_inside is False
    for g, stable in ((0.5, True), (e1 - 1e-3, True), (e1 + 1e-3, False), (e2 - 1e-3, False), (e2 + 1e-3, True),
                      (5.0, True)):
        assert _pb_stable(loop, g) is stable, g
