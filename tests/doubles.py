"""Test doubles for the searches: certifier answers that need no solver."""

from __future__ import annotations

from dataclasses import dataclass

from dobcert.lmi.status import CellStatus


@dataclass(frozen=True)
class SimpleCertificate:
    """Minimal certifier answer: the cell, its status and the τ̄_v it was asked at."""

    tau_q: tuple[float, float]
    status: CellStatus
    tau_v_max: float | None = None
