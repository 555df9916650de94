"""Re-check a saved certificate of either kind: stability (Theorem 1 LMIs) or recovery (BRL).

:func:`read_certificate` tells the kinds apart by the file's ``format`` tag and
:func:`verify` dispatches to :func:`dobcert.lmi.certificate.verify` or
:func:`dobcert.lmi.recovery_certificate.verify_recovery`; both rebuild every vertex
condition from the stored matrices and the loop, with numpy only.

Examples
--------
>>> import dobcert
>>> verify(dobcert.certify(dobcert.examples.paper(), (0.1, 0.12))).ok
True
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

from dobcert.core.exceptions import VerificationError
from dobcert.lmi import certificate as stability
from dobcert.lmi import recovery_certificate as recovery
from dobcert.lmi.check import VerificationReport

if TYPE_CHECKING:
    from dobcert.model.loop import DOBLoop

__all__ = ["read_certificate", "verify"]


def read_certificate(path: str | os.PathLike[str]) -> stability.Certificate | recovery.RecoveryCertificate:
    """A :class:`~dobcert.lmi.certificate.Certificate` or a :class:`~dobcert.lmi.recovery_certificate.RecoveryCertificate`.

    Raises
    ------
    VerificationError
        If the file is unreadable, not a JSON object, or of an unknown format.
    """
    d = stability.read_json(path)
    fmt = d.get("format")
    if fmt == stability.FORMAT:
        return stability.Certificate.from_dict(d)
    if fmt == recovery.FORMAT:
        return recovery.RecoveryCertificate.from_dict(d)
    raise VerificationError(f"{path}: certificate.format {fmt!r} is not one of {[stability.FORMAT, recovery.FORMAT]}")


def verify(certificate: stability.Certificate | recovery.RecoveryCertificate, loop: DOBLoop | None = None, *,
           exact: bool = False) -> VerificationReport:
    """Re-check a stability or recovery certificate against the loop (default: its recorded source).

    ``exact=True`` (the rational re-check) exists for stability certificates only.

    Raises
    ------
    VerificationError
        If the loop cannot be found or differs, or ``exact`` is asked of a recovery certificate.
    """
    if isinstance(certificate, recovery.RecoveryCertificate):
        if exact:
            raise VerificationError("exact: the rational re-check covers stability certificates only; "
                                    "verify a recovery certificate without --exact")
        return recovery.verify_recovery(certificate, loop)
    return stability.verify(certificate, loop, exact=exact)
