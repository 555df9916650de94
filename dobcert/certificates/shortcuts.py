"""Cheap ways to a certificate before a full solve (issue 17); none of them certifies.

:class:`Shortcuts` remembers the P of a certifier's certified cells and when the common P
last failed. The :class:`~dobcert.certificates.certifier.Certifier` tries, in order, the P of the
nearest certified cells on a new cell (a check costs milliseconds), a common P before the
pdlf program (about a third of the cost), and only then the full plan. Whatever produced
P, a cell is certified only by :func:`dobcert.lmi.check.check_solution` at every vertex.

Examples
--------
>>> s = Shortcuts()
>>> [s.common_due() for _ in range(2)]
[True, True]
>>> s.common_result(False); s.common_result(False)
>>> [s.common_due() for _ in range(4)]   # after CHEAP_PATIENCE failures: every other cell
[False, True, False, True]
>>> s.common_result(False)                # one more: the gap doubles (up to CHEAP_MAX_SKIP)
>>> [s.common_due() for _ in range(6)]
[False, False, True, False, False, True]
"""

from __future__ import annotations

import numpy as np

from dobcert.lmi.structure import LyapunovSolution
from dobcert.lmi.structures import PDLF, get_structure

__all__ = ["Shortcuts", "REUSE_TRIES", "CHEAP_PATIENCE", "CHEAP_MAX_SKIP", "as_pdlf", "screen_passes"]

#: How many of the nearest certified cells' P are re-checked on a new cell before solving.
REUSE_TRIES = 2
#: The common P is skipped after this many failures in a row: tried again after one pdlf
#: solve, and after each further failure the gap doubles, so a loop where one P never
#: suffices pays little for it; a success resets it.
CHEAP_PATIENCE = 2
#: The longest gap, in cells, between two common tries.
CHEAP_MAX_SKIP = 8


class Shortcuts:
    """The certified P of one certifier, nearest first, and the common-first patience."""

    def __init__(self):
        self.certified: list = []  # (a, b, τ̄_v, LyapunovSolution)
        self.fails = self.skipped = 0

    def remember(self, tau_q, tau_v_max: float, sol: LyapunovSolution) -> None:
        self.certified.append((float(tau_q[0]), float(tau_q[1]), float(tau_v_max), sol))

    def nearest(self, a: float, b: float, tv: float) -> list:
        """The REUSE_TRIES certified cells nearest to [a, b] at τ̄_v = tv (log distance)."""
        dist = lambda c: abs(np.log(c[0] * c[1] / (a * b))) + abs(np.log(c[2] / tv))
        return sorted(self.certified, key=dist)[:REUSE_TRIES]

    def common_due(self) -> bool:
        """Try common first, unless it failed CHEAP_PATIENCE times in a row (then again after
        1, 2, 4, ... skipped cells, at most CHEAP_MAX_SKIP)."""
        if self.fails < CHEAP_PATIENCE:
            return True
        self.skipped += 1
        if self.skipped > min(2 ** min(self.fails - CHEAP_PATIENCE, 30), CHEAP_MAX_SKIP):
            self.skipped = 0
            return True
        return False

    def common_result(self, certified: bool) -> None:
        self.fails = 0 if certified else self.fails + 1


def as_pdlf(sol: LyapunovSolution, p: int) -> LyapunovSolution:
    """A common P as the pdlf P (P_0, 0, ..., 0): the same matrix at every θ (:meth:`PDLF.embed
    <dobcert.lmi.structures.AffineStructure.embed>`)."""
    return PDLF.embed(sol, p)


def screen_passes(data, sol: LyapunovSolution, tau_q, tau_v_max: float) -> bool:
    """Batched eigenvalue screen (:func:`dobcert.lmi.conic.screen`) before the per-vertex
    check of a reused P on many vertices; a screen only rules out, never certifies."""
    from dobcert.lmi.conic import screen

    _, decay, pe = screen(sol.terms, data.Mc, list(data.Mt), tau_q, tau_v_max, get_structure(sol.method))
    return bool(decay.max() < 0 and pe.min() > 0)
