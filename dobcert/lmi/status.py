"""The three-valued answer of a certificate: certified, infeasible or inconclusive.

A cell (a τ_q interval [a, b] at a given τ̄_v) is exactly one of:

* ``CERTIFIED`` — an LMI solution was verified outside the solver;
* ``INFEASIBLE`` — the solver *proved* the LMI program infeasible. This is a statement
  about the program (this Lyapunov structure, these margins), **not** a claim that the
  loop is unstable;
* ``INCONCLUSIVE`` — anything else: solver failure, inaccurate solution, failed
  verification, budget exhausted.

Only ``CERTIFIED`` may be reported as stable. ``INCONCLUSIVE`` never counts as stable
or as unstable.

Examples
--------
>>> CellStatus("certified") is CellStatus.CERTIFIED
True
>>> CellStatus.INFEASIBLE.value
'infeasible'
"""

from __future__ import annotations

from enum import Enum

__all__ = ["CellStatus"]


class CellStatus(str, Enum):
    """Final status of one certified cell."""

    CERTIFIED = "certified"
    INFEASIBLE = "infeasible"
    INCONCLUSIVE = "inconclusive"

    def __str__(self) -> str:  # pragma: no cover - trivial
        return self.value
