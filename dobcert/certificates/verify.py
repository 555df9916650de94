"""Re-check a saved certificate of any kind: a stability cell, a box partition, or recovery (BRL).

:func:`read_certificate` tells the kinds apart by the file's ``format`` tag (read with the
bounded, strict reader of :mod:`dobcert.certificates.files`) and :func:`verify` dispatches to
:func:`dobcert.certificates.certifier.verify`, :func:`dobcert.certificates.partition.verify_partition` or
:func:`dobcert.certificates.recovery_certificate.verify_recovery`; each rebuilds every vertex
condition from the stored matrices and the loop the file embeds, with numpy only.

Examples
--------
>>> import dobcert
>>> verify(dobcert.certify(dobcert.examples.paper(), (0.1, 0.12))).ok
True
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

from dobcert.certificates import certifier as stability
from dobcert.certificates import partition
from dobcert.certificates import recovery_certificate as recovery
from dobcert.certificates.files import read_json
from dobcert.core.exceptions import VerificationError
from dobcert.lmi.check import VerificationReport

if TYPE_CHECKING:
    from dobcert.model.loop import DOBLoop

__all__ = ["AnyCertificate", "read_certificate", "certificate_from_dict", "verify"]


AnyCertificate = stability.Certificate | partition.PartitionCertificate | recovery.RecoveryCertificate


def read_certificate(path: str | os.PathLike[str]) -> AnyCertificate:
    """A :class:`~dobcert.certificates.certificate.Certificate`, a partition or a
    :class:`~dobcert.certificates.recovery_certificate.RecoveryCertificate`.

    Raises
    ------
    VerificationError
        If the file is unreadable, not a JSON object, or of an unknown format.
    """
    return certificate_from_dict(read_json(path), where=str(path))


def certificate_from_dict(d: dict, where: str = "") -> AnyCertificate:
    """The certificate a ``to_dict()`` output describes, by its ``format`` key (VerificationError if malformed)."""
    fmt = d.get("format")
    if fmt == recovery.FORMAT:
        return recovery.RecoveryCertificate.from_dict(d, where=where or "certificate")
    if fmt == partition.FORMAT:
        return partition.PartitionCertificate.from_dict(d, where=where or "partition")
    return stability.Certificate.from_dict(d, where=where)  # names the format it expects when it is neither


def verify(certificate: AnyCertificate, loop: DOBLoop | None = None, *,
           rational: bool = False, exact: bool = False) -> VerificationReport | partition.PartitionReport:
    """Re-check a cell, partition or recovery certificate on the loop it embeds; ``loop``, if given, must be covered.

    ``rational=True`` (the rational re-check; ``exact=True`` is its older name) exists for
    stability certificates only.

    Raises
    ------
    VerificationError
        If the loop cannot be found or differs, or the rational re-check is asked of a recovery certificate.
    """
    rational = rational or exact
    if isinstance(certificate, recovery.RecoveryCertificate):
        if rational:
            raise VerificationError("exact: the rational re-check covers stability certificates only; "
                                    "verify a recovery certificate without --exact")
        return recovery.verify_recovery(certificate, loop)
    if isinstance(certificate, partition.PartitionCertificate):
        return partition.verify_partition(certificate, loop, rational=rational)
    return stability.verify(certificate, loop, rational=rational)
