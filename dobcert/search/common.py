"""What the τ_q and τ̄_v searches share: the certifier interface, argument checks, one call.

The searches take any object with ``certify(tau_q, tau_v_max=None)`` (a
:class:`CellCertifier`, injected as dkpy injects its D-K steps); the default is
:class:`dobcert.certificates.certifier.Certifier`. :func:`ask` makes one call and refuses an
answer that covers less than was asked.

The argument checks are :mod:`dobcert.core.validate`'s (``check_range``, ``check_rtol``).
"""

from __future__ import annotations

from typing import Protocol, cast, runtime_checkable

from dobcert.core.exceptions import ModelError, SolverFailure, VerificationError
from dobcert.core.validate import check_range, check_rtol  # the one set of checks, re-exported for the searches
from dobcert.lmi.status import CellStatus
from dobcert.model.loop import DOBLoop

__all__ = ["CellCertifier", "QuickCellCertifier", "DEFAULT_RTOL", "DEFAULT_MAX_CELLS", "check_range", "check_rtol",
           "default_certifier", "ask"]

#: Default relative tolerance on the edges of the certified set (b/a − 1 of the last cell).
DEFAULT_RTOL = 0.01
#: Default budget: at most this many cells are solved in one run.
DEFAULT_MAX_CELLS = 300


@runtime_checkable
class CellCertifier(Protocol):
    """What the driver needs: certify one τ_q cell, optionally at another τ̄_v.

    Implementations build their convex program once and re-solve it per cell
    (``dobcert.certificates.certifier.Certifier``). The returned object has at least ``.status``
    (a :class:`CellStatus`) and ``.tau_q`` (the cell).
    """

    method: str

    def certify(self, tau_q: tuple[float, float], tau_v_max: float | None = None): ...


class QuickCellCertifier(Protocol):
    """A certifier that also has a quick plan (``certify(..., quick=True)``, see :func:`ask`)."""

    method: str
    supports_quick: bool

    def certify(self, tau_q: tuple[float, float], tau_v_max: float | None = None, *, quick: bool = False): ...


def default_certifier(loop: DOBLoop, method: str) -> CellCertifier:
    from dobcert.certificates.certifier import Certifier
    from dobcert.lmi.structures import structure_names

    if method not in structure_names():
        raise ModelError("method", f"must be one of {', '.join(structure_names())}, got {method!r}")
    return Certifier(loop, method)


def ask(certifier: CellCertifier, cell: tuple[float, float], tau_v_max: float, quick: bool = False):
    """One certifier call; returns (status, certificate, note). Only a CERTIFIED answer for a
    cell covering the one asked (at least the asked τ̄_v) counts as certified. ``quick`` is
    passed on to a certifier that declares ``supports_quick`` (the first step of its plan
    only, :meth:`dobcert.certificates.certifier.Certifier.certify`); others get the plain call."""
    try:
        if quick and getattr(certifier, "supports_quick", False) is True:
            cert = cast(QuickCellCertifier, certifier).certify(cell, tau_v_max=tau_v_max, quick=True)
        else:
            cert = certifier.certify(cell, tau_v_max=tau_v_max)
    except SolverFailure as exc:  # a solver failure is inconclusive (status.py), not a crash
        return CellStatus.INCONCLUSIVE, None, f"solver failure: {exc}"
    status = getattr(cert, "status", None)
    if not isinstance(status, CellStatus):
        raise TypeError(f"certifier {certifier!r} returned status {status!r}; expected a CellStatus")
    if status is CellStatus.CERTIFIED:
        a, b = (float(x) for x in cert.tau_q)
        tv = getattr(cert, "tau_v_max", None)
        if a > cell[0] or b < cell[1] or (tv is not None and tv < tau_v_max):
            raise VerificationError(f"certifier answered for tau_q = [{a:g}, {b:g}], tau_v_max = {tv}; "
                                    f"asked [{cell[0]:g}, {cell[1]:g}], tau_v_max = {tau_v_max:g}")
    return status, cert, ""
