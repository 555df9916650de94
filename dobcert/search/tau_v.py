"""The dual question: the largest τ̄_v for which one τ_q cell is certified.

Users ask "how slow may my actuator be?". :func:`bisect_tau_v` answers it for one τ_q cell
with the same certifier as :func:`dobcert.search.intervals.bisect`: a *bracket search* (geometric
steps from the loop's τ̄_v) finds a certified τ̄_v and a failing one, then a geometric
*bisection* narrows them to ``rtol``. Only a verified certificate counts as success;
infeasible and inconclusive answers are recorded separately, never mixed. With
``compare=True`` the sampled analysis gives the τ̄_v above which no certificate can
exist (a necessary condition).

Examples
--------
>>> from types import SimpleNamespace
>>> from dobcert.lmi.status import CellStatus
>>> class Double:
...     method = "double"
...     def certify(self, tau_q, tau_v_max=None):
...         ok = tau_v_max <= 0.03
...         return SimpleNamespace(tau_q=tau_q, status=CellStatus.CERTIFIED if ok else CellStatus.INFEASIBLE, tau_v_max=tau_v_max)
>>> import dobcert
>>> r = bisect_tau_v(dobcert.examples.paper(), (0.1, 0.2), certifier=Double(), compare=False)
>>> round(r.tau_v_max, 3)
0.03
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.html import html_table
from dobcert.core.validate import MAX_TIME_CONSTANT, MIN_TIME_CONSTANT
from dobcert.lmi.status import CellStatus
from dobcert.model.loop import DOBLoop
from dobcert.search.common import DEFAULT_RTOL, CellCertifier, check_range, check_rtol, default_certifier
from dobcert.search.common import ask as ask_certifier
from dobcert.search.scalar import ScalarSearch, SearchStop, Step

if TYPE_CHECKING:
    from dobcert.references.sampled import Witness

__all__ = ["bisect_tau_v", "TauVResult", "TauVEvaluation"]

#: Default budget of LMI solves of :func:`bisect_tau_v`.
DEFAULT_MAX_SOLVES = 60



@dataclass(frozen=True)
class TauVEvaluation:
    """One certifier call of :func:`bisect_tau_v`."""

    tau_v_max: float
    status: CellStatus
    note: str = ""


@dataclass(frozen=True)
class TauVResult:
    """Outcome of :func:`bisect_tau_v`.

    ``tau_v_max`` is the largest τ̄_v at which the cell holds a verified certificate
    (``certificate``), or ``None`` when no τ̄_v in the range was certified. ``failed_at`` is
    the smallest τ̄_v above it that was tried and not certified (``failed_status`` says
    infeasible or inconclusive), or ``None`` when the top of the range was certified.
    ``sampled_limit`` (with ``compare=True``) is the smallest τ̄_v, to ``rtol``, at which the
    sampled analysis finds an unstable loop in the cell (``sampled_witness``): no
    certificate can exist above it. ``None`` when the whole range samples stable.
    """

    loop_name: str
    method: str
    tau_q: tuple[float, float]
    tau_v_range: tuple[float, float]
    rtol: float
    tau_v_max: float | None
    failed_at: float | None
    failed_status: CellStatus | None
    certificate: object
    evaluations: tuple[TauVEvaluation, ...]
    stop_reason: str
    wall_time: float
    compile_time: float
    sampled_limit: float | None = None
    sampled_witness: Witness | None = None

    def _repr_html_(self) -> str:
        """Jupyter's view: the largest certified tau_v_max and where the search failed."""
        return html_table(f"tau_v bisection of {self.loop_name}", [
            ("tau_q (s)", tuple(self.tau_q)), ("method", self.method),
            ("certified tau_v_max (s)", "none" if self.tau_v_max is None else self.tau_v_max),
            ("failed at (s)", "-" if self.failed_at is None else self.failed_at),
            ("sampled limit (s)", "-" if self.sampled_limit is None else self.sampled_limit), ("stop", self.stop_reason)])

    def __repr__(self) -> str:
        got = "none certified" if self.tau_v_max is None else f"certified up to {self.tau_v_max:.5g}"
        return (f"TauVResult({self.loop_name!r}, tau_q=[{self.tau_q[0]:g}, {self.tau_q[1]:g}], {got}, "
                f"failed_at={self.failed_at}, sampled_limit={self.sampled_limit}, stop={self.stop_reason!r})")

    def to_dict(self) -> dict:
        """JSON object of ``dobcert bisect --over tau-v``."""
        result = self
        return {
            "loop": result.loop_name, "method": result.method, "tau_q": list(result.tau_q),
            "tau_v_range": list(result.tau_v_range), "rtol": result.rtol,
            "tau_v_max": result.tau_v_max, "failed_at": result.failed_at,
            "failed_status": None if result.failed_status is None else result.failed_status.value,
            "evaluations": [{"tau_v_max": e.tau_v_max, "status": e.status.value, **({"note": e.note} if e.note else {})}
                            for e in result.evaluations],
            "stop_reason": result.stop_reason, "wall_time": result.wall_time, "compile_time": result.compile_time,
            "sampled_limit": result.sampled_limit,
            "ratio": None if result.tau_v_max is None or result.sampled_limit is None
            else result.tau_v_max / result.sampled_limit,
        }


def _tau_v_search(lo: float, hi: float, rtol: float, max_calls: int | None = None) -> ScalarSearch:
    """Both τ̄_v searches: geometric steps of 4 from the loop's τ̄_v, then a geometric bisection."""
    return ScalarSearch(lo=lo, hi=hi, rtol=rtol, step=Step.GEOMETRIC, factor=4.0, max_calls=max_calls)


def bisect_tau_v(loop: DOBLoop, tau_q: tuple[float, float], method: str = "pdlf", rtol: float = DEFAULT_RTOL, *,
                 tau_v_range: tuple[float, float] | None = None, certifier: CellCertifier | None = None,
                 max_solves: int = DEFAULT_MAX_SOLVES, progress: Callable[[TauVEvaluation, int], None] | None = None,
                 compare: bool = True) -> TauVResult:
    """The largest τ̄_v for which one τ_q cell is certified ("how slow may my actuator be?").

    A bracket search from the loop's τ̄_v (geometric steps of 4) finds a certified τ̄_v and a
    failing one; a geometric bisection then narrows them to ``rtol``. Only a verified
    certificate counts as success; infeasible and inconclusive answers both stop the
    bracket and are recorded separately in ``evaluations``.

    Parameters
    ----------
    loop : DOBLoop
    tau_q : (float, float)
        The τ_q cell [a, b].
    method : str
        ``"pdlf"`` or ``"common"`` (default certifier only).
    rtol : float
        Relative tolerance on τ̄_v (default 0.01).
    tau_v_range : (float, float), optional
        Where to search; default ``(τ̄_v / 1000, 100 τ̄_v)`` around the loop's τ̄_v.
    certifier : CellCertifier, optional
    max_solves : int
        Budget of certifier calls (default 60); ``stop_reason`` says if it was reached.
    progress : callable, optional
        ``progress(evaluation, n_solves)`` after each call.
    compare : bool
        Also bisect the sampled analysis for ``sampled_limit`` (cheap: spectra only).

    Returns
    -------
    TauVResult

    Raises
    ------
    ModelError
        On a bad cell, range, tolerance or budget.

    Examples
    --------
    A driver-logic run with a test double certifying τ̄_v ≤ 0.03:

    >>> import dobcert
    >>> from types import SimpleNamespace
    >>> class Double:
    ...     method = "double"
    ...     def certify(self, tau_q, tau_v_max=None):
    ...         ok = tau_v_max <= 0.03
    ...         status = CellStatus.CERTIFIED if ok else CellStatus.INFEASIBLE
    ...         return SimpleNamespace(tau_q=tau_q, status=status, tau_v_max=tau_v_max)
    >>> r = bisect_tau_v(dobcert.examples.paper(), (0.1, 0.2), certifier=Double(), compare=False)
    >>> 0.03 / 1.01 <= r.tau_v_max <= 0.03 < r.failed_at
    True
    """
    t_start = time.perf_counter()
    cell = check_range("tau_q", tau_q)
    rtol = check_rtol(rtol)
    tv0 = loop.tau_v_max
    default = (max(tv0 / 1000.0, MIN_TIME_CONSTANT), min(tv0 * 100.0, MAX_TIME_CONSTANT))  # within the model's limits
    lo, hi = check_range("tau_v_range", default if tau_v_range is None else tau_v_range)
    if isinstance(max_solves, bool) or not isinstance(max_solves, (int, np.integer)) or max_solves < 1:
        raise ModelError("max_solves", f"must be an integer >= 1, got {max_solves!r}")
    certifier = default_certifier(loop, method) if certifier is None else certifier
    compile_time = 0.0
    evaluations: list[TauVEvaluation] = []
    certs: dict[float, object] = {}

    def ask(x: float) -> bool:
        nonlocal compile_time
        status, cert, note = ask_certifier(certifier, cell, x)
        compile_time += float(getattr(cert, "compile_time", 0.0) or 0.0)
        evaluations.append(TauVEvaluation(x, status, note))
        if progress is not None:
            progress(evaluations[-1], len(evaluations))
        if status is CellStatus.CERTIFIED:
            certs[x] = cert
        return status is CellStatus.CERTIFIED

    # Only a verified certificate holds; infeasible and inconclusive both end the bracket.
    found = _tau_v_search(lo, hi, rtol, max_solves).run(ask, start=min(max(tv0, lo), hi))
    stop = "max_solves" if found.stop is SearchStop.BUDGET else "complete"
    # Report only what was verified: the largest certified τ̄_v, and the smallest failure above it.
    good = found.holds
    first = None if found.fails is None else next(e for e in evaluations if e.tau_v_max == found.fails)
    limit, witness = _sampled_tau_v_limit(loop, cell, lo, hi, rtol) if compare else (None, None)
    return TauVResult(
        loop_name=loop.name, method=str(getattr(certifier, "method", method)), tau_q=cell, tau_v_range=(lo, hi),
        rtol=rtol, tau_v_max=good, failed_at=None if first is None else first.tau_v_max,
        failed_status=None if first is None else first.status, certificate=None if good is None else certs.get(good),
        evaluations=tuple(evaluations), stop_reason=stop, wall_time=time.perf_counter() - t_start,
        compile_time=compile_time, sampled_limit=limit, sampled_witness=witness)


def _sampled_tau_v_limit(loop: DOBLoop, cell: tuple[float, float], lo: float, hi: float,
                         rtol: float) -> tuple[float | None, Witness | None]:
    """Smallest τ̄_v in [lo, hi] at which sampling finds the cell unstable, and its witness."""
    from dobcert.references.sampled import sampled_stability

    witnesses: dict[float, Witness] = {}

    def stable(x: float) -> bool:
        s = sampled_stability(loop, cell, tau_v_max=x, n_grid=8)
        if s.witnesses:
            witnesses[x] = s.witnesses[0]
        return list(s.stable_intervals) == [tuple(cell)]

    bad = _tau_v_search(lo, hi, rtol).run(stable, start=min(max(loop.tau_v_max, lo), hi)).fails
    return bad, None if bad is None else witnesses.get(bad)
