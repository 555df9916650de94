"""Recovery-gain certificates: γ_d, γ_r for one τ_q cell, checked outside the solver, saved.

A :class:`RecoveryCertificate` claims: for every plant in the box (constant parameters),
every τ_v in (0, τ̄_v] and every τ_q in the cell [a, b], the DOB loop is exponentially
stable and its error e = y − y_n obeys ``‖T_d‖∞ ≤ γ_d`` and ``‖T_r‖∞ ≤ γ_r``, where
``e = T_d ḋ + T_r ẏ_r`` (``docs/recovery.md``). Each channel carries a bounded-real-lemma
solution (:mod:`dobcert.lmi.recovery`) and is

* ``certified`` only when :func:`dobcert.lmi.recovery.check_channel` passed (numpy,
  stated floating-point bound, every vertex);
* ``infeasible`` when the solver proved the BRL program infeasible (not a claim that the
  gain is unbounded: another structure may succeed);
* ``inconclusive`` otherwise; its γ is ``inf``.

The certificate's status is the worst of its channels' (certified < infeasible <
inconclusive is not an order of truth: any non-certified channel makes it not certified).
:func:`verify_recovery` re-checks a certificate from the file alone and the loop.

Examples
--------
>>> import dobcert
>>> cert = certify_recovery(dobcert.examples.paper(), (0.1, 0.105))
>>> cert.status.value, sorted(cert.gains)
('certified', ['d_dot', 'yr_dot'])
>>> verify_recovery(cert).ok
True
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Sequence

import numpy as np

from dobcert.core.exceptions import DobcertError, ModelError, VerificationError
from dobcert.core.serial import jsonable
from dobcert.lmi.check import VerificationReport
from dobcert.lmi.record import _digest, _embedded, binding, header, write_json
from dobcert.lmi.recovery import (
    GainSolution,
    NoGainSolution,
    certified_solution,
    check_channel,
    loop_data,
    solve_channel,
)
from dobcert.lmi.solvers import Solver, SolverStatus
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structures import structure_names
from dobcert.model.validate import check_cell, check_positive

if TYPE_CHECKING:
    from dobcert.model.loop import DOBLoop
    from dobcert.systems.error import ErrorSystem

__all__ = ["FORMAT", "NORM", "ChannelCertificate", "RecoveryCertificate", "certify_recovery", "verify_recovery",
           "claimed_gamma"]

#: File format tag of saved recovery certificates.
FORMAT = "dobcert-recovery/2"


def _num(x: str | float | None) -> float:
    """A stored number: the strings "inf"/"-inf" (what jsonable writes for infinities), None as NaN."""
    if x == "inf":
        return float("inf")
    if x == "-inf":
        return float("-inf")
    return float("nan") if x is None else float(x)
#: The norm certified (the JSON key ``norm``).
NORM = "hinf"
#: Channels in the order they are certified.
CHANNEL_NAMES = ("d_dot", "yr_dot")


def claimed_gamma(gamma2: float) -> float:
    """The γ a certificate states for a checked γ²: √γ² rounded up by one ulp (never below)."""
    return float(np.nextafter(math.sqrt(gamma2), math.inf))


@dataclass(frozen=True, eq=False)
class ChannelCertificate:
    """One channel's answer: status, γ (inf unless certified), the BRL solution and its check."""

    channel: str
    status: CellStatus
    gamma: float
    solution: GainSolution | None
    solver_status: SolverStatus
    verification: VerificationReport | None = None
    solve_time: float = 0.0
    verify_time: float = 0.0
    message: str = ""

    def to_dict(self) -> dict:
        return jsonable({"channel": self.channel, "status": self.status.value, "gamma": self.gamma,
                         "solver_status": self.solver_status.value, "solve_time": self.solve_time,
                         "verify_time": self.verify_time, "message": self.message,
                         "verification": None if self.verification is None else self.verification.to_dict(),
                         "solution": None if self.solution is None else self.solution.to_dict()})

    @classmethod
    def from_dict(cls, d: dict) -> "ChannelCertificate":
        ver = d.get("verification")
        report = None if ver is None else VerificationReport.from_dict(ver)
        sol = None if d.get("solution") is None else GainSolution.from_dict(d["solution"])
        return cls(channel=str(d["channel"]), status=CellStatus(d["status"]), gamma=_num(d["gamma"]), solution=sol,
                   solver_status=SolverStatus(d["solver_status"]), verification=report,
                   solve_time=float(d.get("solve_time") or 0.0), verify_time=float(d.get("verify_time") or 0.0),
                   message=str(d.get("message", "")))


@dataclass(frozen=True, eq=False)
class RecoveryCertificate:
    """γ_d and γ_r for one cell (module docstring); ``gains`` maps channel → γ."""

    status: CellStatus
    tau_q: tuple
    tau_v_max: float
    method: str
    fingerprint: str
    source: str
    channels: tuple
    norm: str = NORM
    digest: str = ""
    loop: dict = field(default_factory=dict)  # the loop as data, embedded (as in format-2 cell certificates)

    def __repr__(self) -> str:
        g = ", ".join(f"{c.channel} {c.gamma:.4g}" for c in self.channels)
        return (f"RecoveryCertificate({self.status.value}, tau_q=[{self.tau_q[0]:g}, {self.tau_q[1]:g}], "
                f"tau_v_max={self.tau_v_max:g}, method={self.method!r}, {self.norm}: {g})")

    @property
    def gains(self) -> dict:
        return {c.channel: c.gamma for c in self.channels}

    def channel(self, name: str) -> ChannelCertificate:
        for c in self.channels:
            if c.channel == name:
                return c
        raise KeyError(name)

    def _payload(self) -> dict:
        return {"format": FORMAT, "loop": self.loop, "status": self.status.value, "tau_q": list(self.tau_q),
                "tau_v_max": self.tau_v_max,
                "method": self.method, "fingerprint": self.fingerprint, "source": self.source, "norm": self.norm,
                "gains": self.gains, "channels": [c.to_dict() for c in self.channels]}

    def to_dict(self) -> dict:
        """Plain-JSON form with a SHA-256 digest of its content."""
        d = jsonable(self._payload())
        d["digest"] = _digest(d)
        return d

    def sealed(self) -> "RecoveryCertificate":
        """This certificate with the digest of its content."""
        return replace(self, digest=_digest(jsonable(self._payload())))

    def to_json(self, path: str | os.PathLike[str]) -> Path:
        """Write the certificate to ``path`` (JSON); returns the path."""
        return write_json(path, self.to_dict())

    @classmethod
    def from_dict(cls, d: dict) -> "RecoveryCertificate":
        """Rebuild from :meth:`to_dict` output (the stored checks are kept as recorded)."""
        try:
            if d.get("format") != FORMAT:
                raise VerificationError(f"certificate.format: expected {FORMAT!r}, got {d.get('format')!r}")
            return cls(**header(d, "certificate"), norm=str(d.get("norm", NORM)),
                       channels=tuple(ChannelCertificate.from_dict(c) for c in d["channels"]))
        except VerificationError:
            raise
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise VerificationError(f"certificate: malformed field ({type(exc).__name__}: {exc}); "
                                    "regenerate it with `dobcert recovery --out`") from exc


def _overall(statuses: Iterable[CellStatus]) -> CellStatus:
    statuses = list(statuses)
    if all(s is CellStatus.CERTIFIED for s in statuses):
        return CellStatus.CERTIFIED
    if CellStatus.INCONCLUSIVE in statuses:
        return CellStatus.INCONCLUSIVE
    return CellStatus.INFEASIBLE


def _certify_channel(es: ErrorSystem, name: str, tau_q: tuple[float, float], tv: float, method: str,
                     solver: Solver | None) -> ChannelCertificate:
    t0 = time.perf_counter()
    try:
        sol, out = solve_channel(es, name, tau_q, tv, method, solver)
    except NoGainSolution as exc:
        st = CellStatus.INFEASIBLE if exc.outcome.status.proves_infeasible else CellStatus.INCONCLUSIVE
        return ChannelCertificate(name, st, math.inf, None, exc.outcome.status, solve_time=time.perf_counter() - t0,
                                  message=str(exc))
    except Exception as exc:  # an injected or broken solver: never certified
        return ChannelCertificate(name, CellStatus.INCONCLUSIVE, math.inf, None, SolverStatus.RAISED,
                                  solve_time=time.perf_counter() - t0, message=f"{type(exc).__name__}: {exc}")
    t1 = time.perf_counter()
    try:
        sol, report = certified_solution(es, sol, tau_q, tv)
    except DobcertError as exc:
        return ChannelCertificate(name, CellStatus.INCONCLUSIVE, math.inf, sol, out.status, solve_time=t1 - t0,
                                  message=str(exc))
    ok = report.ok
    return ChannelCertificate(name, CellStatus.CERTIFIED if ok else CellStatus.INCONCLUSIVE,
                              claimed_gamma(sol.gamma2) if ok else math.inf, sol, out.status, report,
                              solve_time=t1 - t0, verify_time=time.perf_counter() - t1, message=out.message)


def certify_recovery(loop: DOBLoop, tau_q: Sequence[float], method: str = "pdlf", *, tau_v_max: float | None = None,
                     solver: Solver | None = None, channels: Sequence[str] = CHANNEL_NAMES) -> RecoveryCertificate:
    """Minimise γ_d and γ_r over the cell (one BRL program each) and check both outside the solver.

    Parameters
    ----------
    loop : DOBLoop
    tau_q : (a, b)
        The cell, 0 < a ≤ b.
    method : {"pdlf", "common"}
        Structure of P (:mod:`dobcert.lmi.structure`).
    tau_v_max : float, optional
        Default: the loop's τ̄_v.
    solver : Solver, optional
        Default Clarabel (:class:`~dobcert.lmi.solvers.CvxpySolver`).
    channels : sequence of str
        Which of "d_dot", "yr_dot" to certify (default both; :func:`verify_recovery`
        accepts only a certificate with both).

    Returns
    -------
    RecoveryCertificate

    Raises
    ------
    ModelError
        If the cell is not 0 < a ≤ b, τ̄_v is not positive or the method is unknown.
    """
    from dobcert.systems.error import error_system

    a, b = check_cell("tau_q", tau_q)
    tv = check_positive("tau_v_max", loop.tau_v_max if tau_v_max is None else tau_v_max)
    if method not in structure_names():
        raise ModelError("method", f"must be one of {structure_names()}, got {method!r}")
    if not channels or any(c not in CHANNEL_NAMES for c in channels):
        raise ModelError("channels", f"must be a non-empty subset of {CHANNEL_NAMES}, got {tuple(channels)!r}")
    es = error_system(loop)
    chans = tuple(_certify_channel(es, name, (a, b), tv, method, solver) for name in channels)
    return RecoveryCertificate(status=_overall(c.status for c in chans), tau_q=(a, b), tau_v_max=tv, method=method,
                               fingerprint=loop.fingerprint(), source=loop.source, channels=chans,
                               loop=_embedded(loop)).sealed()


def verify_recovery(certificate: RecoveryCertificate, loop: DOBLoop | None = None) -> VerificationReport:
    """Re-check a recovery certificate from its BRL solutions and the loop (numpy only).

    Checks the digest, that each certified channel's γ is :func:`claimed_gamma` of its
    stored γ², and every vertex condition (:func:`dobcert.lmi.recovery.check_channel`).
    ``ok`` only if every channel is certified and re-checks.

    The conditions are rebuilt on the loop the file embeds; ``loop``, if given, must be
    covered by it (:func:`dobcert.lmi.certfile.coverage`).

    Raises
    ------
    VerificationError
        If the certificate embeds no loop or an invalid one.
    """
    from dobcert.systems.error import error_system

    own, problems = binding(certificate, loop, _digest(jsonable(certificate._payload())))  # the loop the file carries
    loop = own
    if certificate.norm != NORM:
        problems.append(f"norm: {certificate.norm!r} is not checked by this version (only {NORM!r})")
    names = tuple(c.channel for c in certificate.channels)
    if sorted(names) != sorted(CHANNEL_NAMES):
        problems.append(f"channels: expected {CHANNEL_NAMES}, the certificate has {names}")
    es = error_system(loop)
    conds, reasons = [], []
    for c in certificate.channels:
        if c.solution is None or c.channel not in CHANNEL_NAMES:
            problems.append(f"{c.channel}: no BRL solution to verify (status {c.status.value})")
            continue
        if c.solution.channel != c.channel or c.solution.lyapunov.method != certificate.method:
            problems.append(f"{c.channel}: the stored solution is for {c.solution.channel}/{c.solution.lyapunov.method}")
            continue
        if not c.gamma >= claimed_gamma(c.solution.gamma2):
            problems.append(f"{c.channel}: gamma {c.gamma:.6g} is below sqrt of the checked gamma^2 {c.solution.gamma2:.6g}")
        rep = check_channel(es, c.solution, certificate.tau_q, certificate.tau_v_max)
        conds += [replace(k, name=f"{c.channel}.{k.name}") for k in rep.conditions]
        reasons += [f"{c.channel}: {r}" for r in rep.reasons]
        if rep.ok and c.status is not CellStatus.CERTIFIED:
            problems.append(f"{c.channel}: recorded {c.status.value}, the check passes but the file does not claim it")
        if not rep.ok and not rep.reasons:
            reasons.append(f"{c.channel}: the check failed")
    ok = not problems and not reasons and certificate.status is CellStatus.CERTIFIED
    if certificate.status is not CellStatus.CERTIFIED and not problems and not reasons:
        problems.append(f"status: the certificate is {certificate.status.value}")
    return VerificationReport(ok=bool(ok), conditions=tuple(conds), reasons=tuple(problems + reasons),
                              scale=loop_data(es).scale)

