"""Recovery-gain certificates: γ_d, γ_r for one τ_q cell, checked outside the solver, saved.

A :class:`RecoveryCertificate` claims: for every plant in the box (constant parameters),
every τ_v in (0, τ̄_v] and every τ_q in the cell [a, b], the DOB loop is exponentially
stable and its error e = y − y_n obeys ``‖T_d‖∞ ≤ γ_d`` and ``‖T_r‖∞ ≤ γ_r``, where
``e = T_d ḋ + T_r ẏ_r`` (``docs/recovery.md``), and, for measurement noise n added to the
measured output, ``‖T_n→y‖∞ ≤ γ_n_y`` and ``‖T_n→u‖∞ ≤ γ_n_u`` (§8). Each channel carries a bounded-real-lemma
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
('certified', ['d_dot', 'n_u', 'n_y', 'yr_dot'])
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

from dobcert.certificates.certificate import (
    _digest,
    _embedded,
    _enum,
    binding,
    format_fields,
    header,
    read_report,
    strict_keys,
    write_json,
)
from dobcert.certificates.files import Fields, read_json
from dobcert.certificates.gain_cover import (
    MAX_GAMMA2,
    GainNode,
    RefineOptions,
    claimed_gamma,
    read_solution,
    refine_channel,
    verify_cover,
)
from dobcert.core.exceptions import DobcertError, ModelError
from dobcert.core.serial import jsonable
from dobcert.core.validate import check_cell, check_positive
from dobcert.lmi.check import VerificationReport
from dobcert.lmi.recovery import (
    DECAY,
    RETRY_DECAY,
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

if TYPE_CHECKING:
    from dobcert.model.loop import DOBLoop
    from dobcert.systems.error import ErrorSystem

__all__ = ["FORMAT", "NORM", "ChannelCertificate", "RecoveryCertificate", "certify_recovery", "verify_recovery",
           "claimed_gamma", "RefineOptions", "MAX_GAMMA2"]

#: File format tag of saved recovery certificates.
FORMAT = "dobcert-recovery/2"


#: Every top-level key of the format (anything else is refused when read).
_KEYS = ("format", "loop", "status", "tau_q", "tau_v_max", "method", "fingerprint", "source", "norm", "gains",
         "channels", "digest")
#: The norm certified (the JSON key ``norm``).
NORM = "hinf"
#: Channels in the order they are certified: the recovery pair, then measurement noise n → y, n → u.
CHANNEL_NAMES = ("d_dot", "yr_dot", "n_y", "n_u")
#: The channel sets a complete certificate carries: all four, or the recovery pair alone (the
#: files written before the noise channels existed; they still verify).
COMPLETE = (CHANNEL_NAMES, CHANNEL_NAMES[:2])


@dataclass(frozen=True, eq=False)
class ChannelCertificate:
    """One channel's answer: status, γ (inf unless certified), the BRL solution and its check.

    A refined channel (``cover``, :mod:`dobcert.certificates.gain_cover`) has no single
    ``solution``: its γ is certified by the cover's leaves, each with its own solution.
    """

    channel: str
    status: CellStatus
    gamma: float
    solution: GainSolution | None
    solver_status: SolverStatus
    verification: VerificationReport | None = None
    solve_time: float = 0.0
    verify_time: float = 0.0
    message: str = ""
    cover: GainNode | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        d = {"channel": self.channel, "status": self.status.value, "gamma": self.gamma,
             "solver_status": self.solver_status.value, "solve_time": self.solve_time,
             "verify_time": self.verify_time, "message": self.message,
             "verification": None if self.verification is None else self.verification.to_dict(),
             "solution": None if self.solution is None else self.solution.to_dict()}
        if self.cover is not None:  # only refined channels carry the key: older files are unchanged
            d["cover"] = self.cover.to_dict()
        return jsonable(d)

    @classmethod
    def from_dict(cls, d: dict, f: Fields | None = None, at: str = "channels[0]") -> "ChannelCertificate":
        """Read one channel strictly (:class:`~dobcert.certificates.files.Fields`): γ a number ≥ 0 or
        ``"inf"``, the BRL solution's P by :meth:`~dobcert.certificates.files.Fields.lyapunov`, the
        stored check by :func:`~dobcert.certificates.certificate.read_report`; no unknown field."""
        f = f or Fields("certificate")
        if not isinstance(d, dict):
            raise f.fail(at, "must be an object")
        strict_keys(f, d, ("channel", "status", "gamma", "solver_status", "solve_time", "verify_time", "message",
                           "verification", "solution", "cover"), at)
        cover = f.get(d, "cover", f"{at}.cover", default=None)
        ver = f.get(d, "verification", f"{at}.verification", default=None)
        report = None if ver is None else read_report(f, f.obj(d, "verification", f"{at}.verification"),
                                                      f"{at}.verification")
        sol = f.get(d, "solution", f"{at}.solution", default=None)
        gamma = f.number(d, "gamma", f"{at}.gamma", inf=True)
        if not (0 <= gamma <= math.sqrt(MAX_GAMMA2) or gamma == math.inf):
            raise f.fail(f"{at}.gamma", f"a gain must lie in [0, {math.sqrt(MAX_GAMMA2):g}] (or be \"inf\"), got {gamma:g}")
        return cls(channel=f.text(d, "channel", f"{at}.channel"),
                   status=_enum(f, CellStatus, f.text(d, "status", f"{at}.status"), f"{at}.status"),
                   gamma=gamma, solution=None if sol is None else read_solution(f, sol, f"{at}.solution"),
                   solver_status=_enum(f, SolverStatus, f.text(d, "solver_status", f"{at}.solver_status"),
                                       f"{at}.solver_status"),
                   verification=report, solve_time=f.number(d, "solve_time", f"{at}.solve_time", default=0.0),
                   verify_time=f.number(d, "verify_time", f"{at}.verify_time", default=0.0),
                   message=f.text(d, "message", f"{at}.message", default=""),
                   cover=None if cover is None else GainNode.from_dict(cover, f, f"{at}.cover"))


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
    #: What the file recorded that disagrees with what it is derived from (reported by verify; not written)
    inconsistent: tuple = field(default=(), repr=False)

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
    def from_dict(cls, d: dict, where: str = "certificate") -> "RecoveryCertificate":
        """Rebuild from :meth:`to_dict` output, reading every field as untrusted input (the
        shared :func:`~dobcert.certificates.certificate.header`, each channel by
        :meth:`ChannelCertificate.from_dict`); no unknown field. Recorded ``gains`` that are
        not the channels' γ are kept in ``inconsistent`` and :func:`verify_recovery` answers
        not verified (the stored checks are kept as recorded).

        Raises
        ------
        VerificationError
            Naming ``where`` and the field.
        """
        f = format_fields(d, where, FORMAT, _KEYS)
        chans = tuple(ChannelCertificate.from_dict(c, f, f"channels[{i}]")
                      for i, c in enumerate(f.array(d, "channels")))
        cert = cls(**header(d, where), norm=f.text(d, "norm", default=NORM), channels=chans)
        # derived from the channels: a recorded copy that disagrees is an edit the payload's digest
        # would not see (it is recomputed from the channels), so it is reported by verify
        gains = {str(k): f.to_number(g, f"gains.{k}", inf=True) for k, g in f.obj(d, "gains", default={}).items()}
        if "gains" in d and gains != cert.gains:
            return replace(cert, inconsistent=(f"gains: recorded {gains}, but the channels give {cert.gains}",))
        return cert

    @classmethod
    def from_json(cls, path: str | os.PathLike[str]) -> "RecoveryCertificate":
        """Read a file written by :meth:`to_json` (bounded, strict; duplicate keys refused)."""
        return cls.from_dict(read_json(path), where=str(path))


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
    # the noise channels' data reach 1/τ_q^ν: their first solve at DECAY failed the check by more than rounding on
    # the paper example's cells (80 interior-point iterations, then the retry), so they start at RETRY_DECAY, and
    # their retry is the scaled program (lmi.recovery.input_scale: the same program for n/s), which restored
    # [0.0649, 0.0682] where the unscaled retry at DECAY failed too; not after a solver error, where the scaled
    # solve can take minutes on a large loop (docs/recovery.md §8)
    noise = name in CHANNEL_NAMES[2:]
    first, second = (RETRY_DECAY, RETRY_DECAY) if noise else (DECAY, RETRY_DECAY)
    try:
        sol, out = solve_channel(es, name, tau_q, tv, method, solver, decay=first)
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
        if not report.ok:  # the solver's point fails by more than rounding: once more with a wider margin
            try:
                retry, out2 = solve_channel(es, name, tau_q, tv, method, solver, decay=second, scaled=noise)
                retry, report2 = certified_solution(es, retry, tau_q, tv)
                if report2.ok:
                    sol, report, out = retry, report2, out2
            except NoGainSolution:
                pass
    except DobcertError as exc:
        return ChannelCertificate(name, CellStatus.INCONCLUSIVE, math.inf, sol, out.status, solve_time=t1 - t0,
                                  message=str(exc))
    ok = report.ok
    return ChannelCertificate(name, CellStatus.CERTIFIED if ok else CellStatus.INCONCLUSIVE,
                              claimed_gamma(sol.gamma2) if ok else math.inf, sol, out.status, report,
                              solve_time=t1 - t0, verify_time=time.perf_counter() - t1, message=out.message)


def _refined(loop: DOBLoop, first: ChannelCertificate, cell: tuple[float, float], tv: float, method: str,
             solver: Solver | None, refine: RefineOptions) -> ChannelCertificate:
    """The channel refined over a cover (:func:`dobcert.certificates.gain_cover.refine_channel`);
    ``first`` itself when no split lowered its γ."""
    t0 = time.perf_counter()
    name = first.channel
    cover, worst, solves = refine_channel(loop, name, cell, tv, first,
                                          lambda es, tq: _certify_channel(es, name, tq, tv, method, solver), refine)
    if cover is None:
        return first
    ok = math.isfinite(cover.gamma2)
    n = len(cover.leaves())
    return ChannelCertificate(name, CellStatus.CERTIFIED if ok else CellStatus.INCONCLUSIVE,
                              claimed_gamma(cover.gamma2) if ok else math.inf, None, worst.solver_status,
                              worst.verification, solve_time=first.solve_time + time.perf_counter() - t0,
                              verify_time=first.verify_time,
                              message=f"cover of {n} sub-boxes ({solves} leaf solves); the largest leaf gamma is the "
                                      f"bound" + ("" if ok else ", and a leaf is not certified"), cover=cover)


def certify_recovery(loop: DOBLoop, tau_q: Sequence[float], method: str = "pdlf", *, tau_v_max: float | None = None,
                     solver: Solver | None = None, channels: Sequence[str] = CHANNEL_NAMES,
                     refine: RefineOptions | None = None) -> RecoveryCertificate:
    """Minimise γ_d, γ_r, γ_n→y, γ_n→u over the cell (one BRL program each), check each outside the solver.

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
        Which of "d_dot", "yr_dot", "n_y", "n_u" to certify (default all four;
        :func:`verify_recovery` accepts only a certificate with all four, or with the
        recovery pair alone).
    refine : RefineOptions, optional
        Refine the channels ``refine.channels`` by a cover of the plant box × cell
        (:func:`dobcert.certificates.gain_cover.refine_channel`, up to ``refine.max_boxes``
        leaves each); default none: one solution per channel for the whole box and cell.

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
    if refine is not None and not isinstance(refine, RefineOptions):
        raise ModelError("refine", f"must be a RefineOptions, got {type(refine).__name__}")
    if refine is not None and any(c not in CHANNEL_NAMES for c in refine.channels):
        raise ModelError("refine.channels", f"must be names of {CHANNEL_NAMES}, got {refine.channels!r}")
    es = error_system(loop)
    chans = []
    for name in channels:
        c = _certify_channel(es, name, (a, b), tv, method, solver)
        if refine is not None and refine.max_boxes > 1 and name in refine.channels:
            c = _refined(loop, c, (a, b), tv, method, solver, refine)
        chans.append(c)
    return RecoveryCertificate(status=_overall(c.status for c in chans), tau_q=(a, b), tau_v_max=tv, method=method,
                               fingerprint=loop.fingerprint(), source=loop.source, channels=tuple(chans),
                               loop=_embedded(loop)).sealed()


def verify_recovery(certificate: RecoveryCertificate, loop: DOBLoop | None = None) -> VerificationReport:
    """Re-check a recovery certificate from its BRL solutions and the loop (numpy only).

    Checks the digest, that each certified channel's γ is :func:`claimed_gamma` of its
    stored γ², and every vertex condition (:func:`dobcert.lmi.recovery.check_channel`).
    ``ok`` only if every channel is certified and re-checks.

    The conditions are rebuilt on the loop the file embeds; ``loop``, if given, must be
    covered by it (:func:`dobcert.certificates.files.coverage`).

    Raises
    ------
    VerificationError
        If the certificate embeds no loop or an invalid one.
    """
    from dobcert.systems.error import error_system

    own, problems = binding(certificate, loop, _digest(jsonable(certificate._payload())))  # the loop the file carries
    problems = [*certificate.inconsistent, *problems]
    loop = own
    if certificate.norm != NORM:
        problems.append(f"norm: {certificate.norm!r} is not checked by this version (only {NORM!r})")
    names = tuple(c.channel for c in certificate.channels)
    if not any(sorted(names) == sorted(want) for want in COMPLETE):
        problems.append(f"channels: expected {CHANNEL_NAMES} (or {CHANNEL_NAMES[:2]}), the certificate has {names}")
    es = error_system(loop)
    conds, reasons = [], []
    for c in certificate.channels:
        if c.cover is not None and c.channel in CHANNEL_NAMES:
            if c.solution is not None:
                problems.append(f"{c.channel}: a refined channel carries a cover, not a single solution")
                continue
            cc, bad, gammas = verify_cover(loop, c.cover, c.channel, certificate.method, certificate.tau_q,
                                           certificate.tau_v_max)
            conds += cc
            reasons += bad
            if not bad and not (gammas and c.gamma >= claimed_gamma(max(gammas))):
                problems.append(f"{c.channel}: gamma {c.gamma:.6g} is below sqrt of the cover's largest checked gamma^2 "
                                f"{max(gammas, default=math.inf):.6g}")
            if not bad and c.status is not CellStatus.CERTIFIED:
                problems.append(f"{c.channel}: recorded {c.status.value}, the cover checks but the file does not claim it")
            continue
        if c.solution is None or c.channel not in CHANNEL_NAMES:
            problems.append(f"{c.channel}: no BRL solution to verify (status {c.status.value})")
            continue
        if c.solution.channel != c.channel or c.solution.lyapunov.method != certificate.method:
            problems.append(f"{c.channel}: the stored solution is for {c.solution.channel}/{c.solution.lyapunov.method}")
            continue
        if not c.gamma >= claimed_gamma(c.solution.gamma2):
            problems.append(f"{c.channel}: gamma {c.gamma:.6g} is below sqrt of the checked gamma^2 {c.solution.gamma2:.6g}")
        try:
            rep = check_channel(es, c.solution, certificate.tau_q, certificate.tau_v_max)
        except FloatingPointError as exc:  # entries of P too large to check: nothing is confirmed
            problems.append(f"{c.channel}: the check overflows at the stored solution's magnitudes ({exc}); not verified")
            continue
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

