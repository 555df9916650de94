"""A saved certificate for one τ_q cell, and its check outside the solver.

:class:`Certificate` is the answer :class:`dobcert.certificates.certifier.Certifier` returns
and the file ``dobcert certify --out`` writes (format ``dobcert-certificate/2``): the
cell, τ̄_v, the Lyapunov solution P, the loop it is for (embedded as data), every solver
attempt, the verification report and margins, and a SHA-256 digest of all of it.
:func:`verify` re-checks one with numpy only (and in rationals with ``rational=True``),
on the loop the file embeds; nothing named inside a file is ever opened
(docs/design.md, "How a certificate is checked").

Examples
--------
>>> import dobcert
>>> cert = dobcert.certify(dobcert.examples.paper(), tau_q=(0.1, 0.12))
>>> verify(cert).ok, cert.to_dict()["format"]
(True, 'dobcert-certificate/2')
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dobcert.certificates.files import Fields, coverage, read_json
from dobcert.core.exceptions import ModelError, VerificationError
from dobcert.core.text import safe
from dobcert.lmi.check import Condition, VerificationReport, check_solution
from dobcert.lmi.solvers import Attempt, SolverStatus
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structure import LoopData, LyapunovSolution

if TYPE_CHECKING:
    from dobcert.model.loop import DOBLoop

__all__ = ["Certificate", "verify", "binding", "header", "embedded_loop", "write_json", "read_report", "strict_keys",
           "format_fields",
           "FORMAT", "MARGIN_RTOL"]

#: File format tag of saved certificates.
FORMAT = "dobcert-certificate/2"
#: Relative tolerance when comparing a file's recorded margins with recomputed ones.
MARGIN_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class Certificate:
    """One cell's answer. ``INFEASIBLE`` is not a claim of instability (module docstring).

    Attributes
    ----------
    status : CellStatus
    tau_q : (a, b)
    tau_v_max : float
    method : str
    fingerprint, source : str
        ``loop.fingerprint()`` and ``loop.source`` (config path or "builtin:NAME").
    lyapunov : LyapunovSolution or None
        P's blocks (numpy) and the curvature matrices; None when no P was obtained.
    solver : str
        Solver of the deciding attempt.
    solver_status : SolverStatus
    formulation : str
    attempts : tuple of Attempt
        Everything that was tried, in order.
    compile_time, solve_time, verify_time : float
        cvxpy compilation of the deciding attempt, the solver's own solve time
        (``problem.solver_stats.solve_time``) and the numpy check.
    verification : VerificationReport or None
    margins : dict
        Relative margins per condition, as recomputed by the check.
    digest : str
        SHA-256 of the canonical JSON of everything else (:meth:`compute_digest`): tamper
        evidence, not a signature. :class:`Certifier` seals every certificate it returns.
    loop : dict
        The loop the certificate was made for, as data (:func:`dobcert.model.config.loop_to_dict`);
        :func:`verify` rebuilds it from here and never opens ``source``.
    """

    status: CellStatus
    tau_q: tuple
    tau_v_max: float
    method: str
    fingerprint: str
    source: str
    lyapunov: LyapunovSolution | None
    solver: str
    solver_status: SolverStatus
    formulation: str = ""
    curvature: str = ""
    attempts: tuple = ()
    compile_time: float = 0.0
    solve_time: float | None = None
    verify_time: float = 0.0
    verification: VerificationReport | None = None
    margins: dict = field(default_factory=dict)
    digest: str = ""
    loop: dict = field(default_factory=dict)

    def _repr_html_(self) -> str:
        """Jupyter's view: the answer, the cell, the solver and the verification margins."""
        from dobcert.core.html import html_table

        return html_table(f"certificate: {self.status.value}", [
            ("tau_q (s)", tuple(self.tau_q)), ("tau_v_max (s)", self.tau_v_max), ("method", self.method),
            ("loop", self.source), ("solver", f"{self.solver} ({self.solver_status.value})"),
            *((f"margin {k}", v) for k, v in self.margins.items()), ("digest", self.digest[:16])])

    def __repr__(self) -> str:
        worst = ", ".join(f"{k} {v:.3g}" for k, v in self.margins.items())
        return (f"Certificate({self.status.value}, tau_q=[{self.tau_q[0]:g}, {self.tau_q[1]:g}], "
                f"tau_v_max={self.tau_v_max:g}, method={self.method!r}, solver={self.solver} {self.solver_status.value}"
                + (f", margins: {worst}" if worst else "") + ")")

    @property
    def blocks(self) -> tuple:
        """P's terms, each a dict of blocks (empty when there is no P)."""
        return () if self.lyapunov is None else self.lyapunov.terms

    def _payload(self) -> dict:
        return {"format": FORMAT, "status": self.status.value, "tau_q": list(self.tau_q),
                "tau_v_max": self.tau_v_max, "method": self.method, "fingerprint": self.fingerprint,
                "source": self.source, "solver": self.solver, "solver_status": self.solver_status.value,
                "formulation": self.formulation, "curvature": self.curvature,
                "attempts": [a.to_dict() for a in self.attempts], "compile_time": self.compile_time,
                "solve_time": self.solve_time, "verify_time": self.verify_time,
                "margins": dict(self.margins),
                "verification": None if self.verification is None else self.verification.to_dict(),
                "lyapunov": None if self.lyapunov is None else self.lyapunov.to_dict(),
                "loop": self.loop}

    def to_dict(self) -> dict:
        """Plain-JSON form with the stored digest (computed now if the certificate has none)."""
        from dobcert.core.serial import jsonable

        d = jsonable(self._payload())
        d["digest"] = self.digest or _digest(d)
        return d

    def to_json(self, path: str | os.PathLike[str]) -> Path:
        """Write the certificate to ``path`` (JSON); returns the path."""
        return write_json(path, self.to_dict())

    def compute_digest(self) -> str:
        """SHA-256 of the canonical JSON of everything but the digest (tamper evidence, not a signature)."""
        from dobcert.core.serial import jsonable

        return _digest(jsonable(self._payload()))

    def sealed(self) -> "Certificate":
        """This certificate with its :meth:`compute_digest` stored (what :class:`Certifier` returns)."""
        return replace(self, digest=self.compute_digest())

    @classmethod
    def from_dict(cls, d: dict, where: str = "certificate") -> "Certificate":
        """Rebuild from :meth:`to_dict` output, reading every field as untrusted input.

        The stored verification is kept as recorded (only :func:`verify` decides anything).

        Raises
        ------
        VerificationError
            Naming ``where`` (the file) and the field: an older or unknown format, a
            missing field, a wrong type (a number written as a string, margins as a list),
            an integer too large for a float, an unknown status.
        """
        f = Fields(where)
        if not isinstance(d, dict):
            raise f.fail("file", f"a certificate is a JSON object, got {type(d).__name__}")
        fmt = d.get("format")
        if fmt != FORMAT:
            old = " (an older format that does not embed its loop; regenerate it with `dobcert certify`)" \
                if isinstance(fmt, str) and fmt.startswith("dobcert-certificate/") else ""
            raise f.fail("format", f"expected {FORMAT!r}, got {safe(repr(fmt), 60)}{old}")
        ver = f.get(d, "verification", default=None)
        report = None if ver is None else read_report(f, f.obj(d, "verification"))
        lyap = f.get(d, "lyapunov", default=None)
        lyap = None if lyap is None else f.lyapunov(f.obj(d, "lyapunov"))
        cell = f.array(d, "tau_q")
        if len(cell) != 2:
            raise f.fail("tau_q", f"must be [a, b], got a list of {len(cell)}")
        margins = f.obj(d, "margins", default={})
        attempts = []
        for i, a in enumerate(f.array(d, "attempts", default=[])):
            at = f"attempts[{i}]"
            if not isinstance(a, dict):
                raise f.fail(at, "must be an object")
            st = f.text(a, "status", f"{at}.status")
            attempts.append(Attempt(solver=f.text(a, "solver", f"{at}.solver"),
                                    formulation=f.text(a, "formulation", f"{at}.formulation"),
                                    status=_enum(f, SolverStatus, st, f"{at}.status"),
                                    wall_time=f.number(a, "wall_time", f"{at}.wall_time"),
                                    solve_time=f.number(a, "solve_time", f"{at}.solve_time", none=True, default=None),
                                    verified=f.flag(a, "verified", f"{at}.verified", none=True, default=None),
                                    message=f.text(a, "message", f"{at}.message", default=""),
                                    output=f.text(a, "output", f"{at}.output", default="")))
        return cls(status=_enum(f, CellStatus, f.text(d, "status"), "status"),
                   tau_q=(f.to_number(cell[0], "tau_q[0]"), f.to_number(cell[1], "tau_q[1]")),
                   tau_v_max=f.number(d, "tau_v_max"), method=f.text(d, "method"),
                   fingerprint=f.text(d, "fingerprint"), source=f.text(d, "source"), lyapunov=lyap,
                   solver=f.text(d, "solver"),
                   solver_status=_enum(f, SolverStatus, f.text(d, "solver_status"), "solver_status"),
                   formulation=f.text(d, "formulation", default=""), curvature=f.text(d, "curvature", default=""),
                   attempts=tuple(attempts),
                   compile_time=f.number(d, "compile_time", default=0.0),
                   solve_time=f.number(d, "solve_time", none=True, default=None),
                   verify_time=f.number(d, "verify_time", default=0.0), verification=report,
                   margins={str(k): f.to_number(v, f"margins.{k}", none=True, inf=True) for k, v in margins.items()},
                   digest=f.text(d, "digest", default=""), loop=f.obj(d, "loop"))

    @classmethod
    def from_json(cls, path: str | os.PathLike[str]) -> "Certificate":
        """Read a certificate written by :meth:`to_json`.

        Raises
        ------
        VerificationError
            Naming the file (and the field): unreadable, not a regular file, not JSON,
            truncated, empty, UTF-16 or binary, nested too deeply, or malformed.
        """
        return cls.from_dict(read_json(path), where=str(path))


def read_report(f: Fields, ver: dict, at: str = "verification") -> VerificationReport:
    """A stored :class:`~dobcert.lmi.check.VerificationReport`, read strictly with ``f``
    (every field typed, a recorded ``ok`` of a condition must agree with its margins).

    Raises
    ------
    VerificationError
        Naming the field.
    """
    conds = []
    for i, c in enumerate(f.array(ver, "conditions", f"{at}.conditions")):
        ci = f"{at}.conditions[{i}]"
        if not isinstance(c, dict):
            raise f.fail(ci, "must be an object")
        cond = Condition(f.text(c, "name", f"{ci}.name"),
                         f.nan_number(c, "margin", f"{ci}.margin"),
                         f.nan_number(c, "required", f"{ci}.required"),
                         f.nan_number(c, "relative", f"{ci}.relative"),
                         _count(f, c, "vertices", f"{ci}.vertices"),
                         f.text(c, "worst_vertex", f"{ci}.worst_vertex"))
        # "ok" is derived from margin and required; a recorded one must agree (every field is read)
        if f.flag(c, "ok", f"{ci}.ok", none=True, default=None) not in (None, cond.ok):
            raise f.fail(f"{ci}.ok", f"recorded {c['ok']}, but its margin and required give {cond.ok}")
        conds.append(cond)
    deficit = tuple(f.to_number(x, f"{at}.curvature_deficit[{i}]", inf=True)
                    for i, x in enumerate(f.array(ver, "curvature_deficit", f"{at}.curvature_deficit")))
    reasons = tuple(f.text({"r": r}, "r", f"{at}.reasons[{i}]")
                    for i, r in enumerate(f.array(ver, "reasons", f"{at}.reasons")))
    return VerificationReport(ok=f.flag(ver, "ok", f"{at}.ok"), conditions=tuple(conds),
                              curvature_deficit=deficit, bound=f.text(ver, "bound", f"{at}.bound"),
                              exact=f.flag(ver, "exact", f"{at}.exact", none=True, default=None),
                              reasons=reasons, scale=f.number(ver, "scale", f"{at}.scale"))


def _count(f: Fields, d: dict, key: str, field: str, default: Any = KeyError) -> int:
    """A JSON integer in [0, 2^53] (not a float, a string or a boolean; a 400-digit one is refused)."""
    v = f.get(d, key, field, default)
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 2**53:
        raise f.fail(field, f"must be an integer from 0 to 2^53, got {safe(repr(v), 40)}")
    return v


def format_fields(d: Any, where: str, fmt: str, known) -> Fields:
    """The :class:`~dobcert.certificates.files.Fields` reader of a certificate dict of format ``fmt``,
    after checking that it is an object of that format with no key outside ``known``."""
    f = Fields(where)
    if not isinstance(d, dict):
        raise f.fail("file", f"a certificate is a JSON object, got {type(d).__name__}")
    if d.get("format") != fmt:
        raise f.fail("format", f"expected {fmt!r}, got {safe(repr(d.get('format')), 60)}")
    strict_keys(f, d, known)
    return f


def strict_keys(f: Fields, d: dict, known, at: str = "") -> None:
    """Refuse keys of ``d`` outside ``known`` (a field nobody reads would escape every check)."""
    extra = sorted(set(d) - set(known))
    if extra:
        where = f"{at}." if at else ""
        raise f.fail(where + safe(extra[0], 60), f"unknown field; expected only {sorted(known)}")


def write_json(path: str | os.PathLike[str], d: dict) -> Path:
    """Write a certificate's dict to ``path`` (indented JSON), whole or not at all
    (:func:`dobcert.core.files.write_atomic`); returns the path."""
    from dobcert.core.files import write_atomic

    text = json.dumps(d, indent=1) + "\n"
    return write_atomic(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def _enum(f: Fields, enum: Any, value: str, field: str) -> Any:
    try:
        return enum(value)
    except ValueError:
        raise f.fail(field, f"unknown value {safe(repr(value), 40)}; one of {[e.value for e in enum]}") from None


def _digest(d: dict) -> str:
    body = {k: v for k, v in d.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _embedded(loop: DOBLoop) -> dict:
    """The loop as data (the config layout), for the certificate to carry."""
    from dobcert.core.serial import jsonable
    from dobcert.model.config import loop_to_dict

    return jsonable(loop_to_dict(loop))


def embedded_loop(certificate: Certificate) -> DOBLoop:
    """Rebuild the loop a certificate embeds (its ``loop`` field); nothing is read from disk.

    Raises
    ------
    VerificationError
        If the certificate embeds no loop, or the embedded loop is invalid (naming the field).
    """
    from dobcert.model.config import loop_from_dict

    if not certificate.loop:
        raise VerificationError("loop: the certificate embeds no loop; regenerate it with `dobcert certify`")
    try:
        return loop_from_dict(certificate.loop, source="certificate")
    except ModelError as exc:
        raise VerificationError(f"loop.{safe(exc.field, 200)}: {safe(exc.reason, 400)}") from exc
    except RecursionError as exc:
        raise VerificationError("loop: nested too deeply to be a loop description") from exc


def header(d: dict, where: str = "certificate") -> dict:
    """The fields every certificate format shares, read strictly (:class:`~dobcert.certificates.files.Fields`):
    status, tau_q, tau_v_max, method, fingerprint, source, digest and the embedded loop.

    Raises
    ------
    VerificationError
        Naming ``where`` and the field (a number written as a string, a missing loop, ...).
    """
    f = Fields(where)
    if not isinstance(d, dict):
        raise f.fail("file", f"a certificate is a JSON object, got {type(d).__name__}")
    cell = f.array(d, "tau_q")
    if len(cell) != 2:
        raise f.fail("tau_q", f"must be [a, b], got a list of {len(cell)}")
    a, b = f.to_number(cell[0], "tau_q[0]"), f.to_number(cell[1], "tau_q[1]")
    if not 0 < a <= b:
        raise f.fail("tau_q", f"must be a cell [a, b] with 0 < a <= b, got [{a:g}, {b:g}]")
    tau_v_max = f.number(d, "tau_v_max")
    if not tau_v_max > 0:
        raise f.fail("tau_v_max", f"must be positive, got {tau_v_max:g}")
    return dict(status=_enum(f, CellStatus, f.text(d, "status"), "status"), tau_q=(a, b), tau_v_max=tau_v_max,
                method=f.text(d, "method"), fingerprint=f.text(d, "fingerprint"),
                source=f.text(d, "source"), digest=f.text(d, "digest", default=""), loop=f.obj(d, "loop"))


def binding(certificate: Any, loop: DOBLoop | None, expected_digest: str) -> tuple[DOBLoop, list[str]]:
    """What binds a certificate of any format to a loop: (the embedded loop, the problems found).

    The embedded loop must have the certificate's fingerprint; ``loop``, if given, must be
    covered by it (:func:`dobcert.certificates.files.coverage`); the digest must be present and
    equal ``expected_digest`` (the SHA-256 of the content, as the format computes it).
    Nothing named inside the certificate is read from disk.

    Raises
    ------
    VerificationError
        If the certificate embeds no loop or an invalid one.
    """
    own = embedded_loop(certificate)
    problems = []
    if own.fingerprint() != certificate.fingerprint:
        problems.append("fingerprint: does not match the loop embedded in the certificate")
    if loop is not None:
        why = coverage(own, loop, certificate.tau_v_max)
        if why is not None:
            problems.append(f"covers: the certificate does not cover this loop: {why}")
    if not certificate.digest:
        problems.append("digest: missing; a certificate must carry the SHA-256 of its content")
    elif certificate.digest != expected_digest:
        problems.append("digest: the certificate's content does not match its digest (edited after it was made)")
    return own, problems


def _margin_holds(recorded: float, recomputed: float, rtol: float) -> bool:
    """Does a recorded relative margin not overstate the recomputed one?

    Finite margins may exceed the recomputed one by ``rtol`` (relative, plus ``rtol``·1e-3
    absolute): the margin is printed from the solver's side, the recomputation redone in
    numpy, and both are rounded eigenvalue bounds. A margin over no constraint at all (a
    point box has no θ direction, so no curvature condition) is +inf exactly, with no
    rounding; a recorded +inf is accepted only when the recomputed one is +inf too. NaN
    is never accepted.
    """
    if np.isnan(recorded) or np.isnan(recomputed):
        return False
    if recorded == np.inf:
        return recomputed == np.inf
    if recorded == -np.inf or recomputed == np.inf:
        return True
    return bool(recorded <= recomputed + rtol * abs(recomputed) + rtol * 1e-3)


def verify(certificate: Certificate, loop: DOBLoop | None = None, *, rational: bool = False,
           exact: bool = False) -> VerificationReport:
    """Re-check a certificate from its P and the loop it embeds, with numpy only (no cvxpy).

    1. Rebuilds the embedded loop (:func:`embedded_loop`) and checks that it has the
       certificate's fingerprint. No path named in the certificate is ever opened.
    2. With ``loop``, checks that the certificate covers it (:func:`dobcert.certificates.files.coverage`):
       the same fixed data, a plant box inside the certificate's, and
       ``loop.tau_v_max`` ≤ the certificate's τ̄_v.
    3. Requires the digest and compares it (tamper evidence, not a signature: anyone can
       recompute it, so it adds no validity).
    4. Rebuilds every vertex condition on the embedded loop
       (:func:`dobcert.lmi.check.check_solution`), and refuses recorded margins that
       overstate the recomputed ones or a status that disagrees with the check.
    5. With ``rational=True``, re-checks in rational arithmetic (:mod:`dobcert.lmi.rational`).

    Only the mathematics (4, 5) makes a certificate valid; 1–3 bind it to a loop and
    catch edits.

    Parameters
    ----------
    certificate : Certificate
    loop : DOBLoop, optional
        The user's loop; it must be covered by the certificate.
    rational : bool
        Also run the rational re-check; the report's ``exact`` field (JSON key ``exact``)
        holds its verdict.
    exact : bool
        The older name of ``rational``.

    Returns
    -------
    VerificationReport
        ``ok`` only if every step passed; ``reasons`` say why not (including "does not cover").

    Raises
    ------
    VerificationError
        If the certificate embeds no loop or an invalid one (the input is malformed).

    Examples
    --------
    >>> import dataclasses, dobcert
    >>> cert = dobcert.certify(dobcert.examples.paper(), (0.1, 0.12))
    >>> verify(cert, rational=True).exact
    True
    >>> verify(dataclasses.replace(cert, tau_q=(0.04, 0.12)).sealed()).ok   # 0.04 is unstable
    False
    >>> verify(cert, dobcert.examples.paper().with_tau_v_max(0.04)).reasons[0][:40]
    'covers: the certificate does not cover t'
    """
    own, problems = binding(certificate, loop, certificate.compute_digest())
    if certificate.lyapunov is None:
        return VerificationReport(ok=False, conditions=(), reasons=(*problems, f"no P to verify (status "
                                                                    f"{certificate.status.value})"))
    if certificate.lyapunov.method != certificate.method:
        problems.append(f"method: P is {safe(certificate.lyapunov.method, 40)}, the certificate says "
                        f"{safe(certificate.method, 40)}")
    data = LoopData.from_loop(own)
    report = check_solution(data, certificate.lyapunov, certificate.tau_q, certificate.tau_v_max)
    rtol = MARGIN_RTOL
    new_margins = report.margins()
    for name, value in certificate.margins.items():
        new = new_margins.get(name)
        if new is None or not _margin_holds(value, new, rtol):
            shown = "nothing" if new is None else f"{new:.6g}"
            problems.append(f"margins.{safe(name, 40)}: recorded {value:.6g} overstates the recomputed {shown}")
    if report.ok and certificate.status is not CellStatus.CERTIFIED:
        problems.append(f"status: recorded {certificate.status.value}, the check passes but the file does not claim it")
    ex = None
    if (rational or exact) and report.ok:
        from dobcert.lmi.rational import rational_check

        ex = rational_check(data, certificate.lyapunov, certificate.tau_q, certificate.tau_v_max).ok
        if not ex:
            problems.append("exact: the rational re-check failed")
    reasons = (*problems, *report.reasons)
    return replace(report, ok=bool(report.ok and not problems), exact=ex, reasons=tuple(reasons))
