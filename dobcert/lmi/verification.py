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

from dobcert.core.exceptions import VerificationError
from dobcert.lmi import certificate as stability
from dobcert.lmi import recovery_certificate as recovery
from dobcert.lmi.check import VerificationReport

__all__ = ["read_certificate", "verify"]


def read_certificate(path):
    """A :class:`~dobcert.lmi.certificate.Certificate` or a :class:`~dobcert.lmi.recovery_certificate.RecoveryCertificate`.

    Raises
    ------
    VerificationError
        If the file is unreadable, not a JSON object, or of an unknown format.
    """
    d = stability.read_json(path)
    kinds = {stability.FORMAT: stability.Certificate, recovery.FORMAT: recovery.RecoveryCertificate}
    kind = kinds.get(d.get("format"))
    if kind is None:
        raise VerificationError(f"{path}: certificate.format {d.get('format')!r} is not one of {sorted(kinds)}")
    return kind.from_dict(d)


def verify(certificate, loop=None, *, exact: bool = False) -> VerificationReport:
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
