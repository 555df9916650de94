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


class CertifyEverything:
    """An unsound certifier: every cell it is asked about is CERTIFIED, with no P.

    The soundness tests must flag what a search built on it reports
    (tests/integration/test_hard_questions.py); if they could not, they would not test the certifier.
    """

    method = "certify-everything"

    def certify(self, tau_q, tau_v_max=None):
        return SimpleCertificate(tau_q=tuple(tau_q), status=CellStatus.CERTIFIED, tau_v_max=tau_v_max)
