"""Which τ_q? The certified trade-off between disturbance recovery and measurement noise.

:func:`design` certifies, on geometric cells covering a τ_q range, the four H∞ gains of
:func:`dobcert.recovery_gains` (γ_d, γ_r, γ_n→y, γ_n→u, ``docs/recovery.md`` §2, §8)
beside their sampled lower bounds, and reads off, for a disturbance rate D and a noise
level N (``docs/recovery.md`` §9):

    RMS(e)   ≤ γ_d D + γ_n→y N       (the output error e = y − y_n, y_r constant)
    RMS(u_n) ≤ γ_n→u N               (the part of the plant input caused by the noise)

for every plant of the box, τ_v ∈ (0, τ̄_v] and τ_q in the cell, where D bounds the RMS of
ḋ and N that of n (steady-state amplitudes of sinusoids obey the same bounds). The
feasible set is the union of the cells whose bounds meet ``max_error`` and ``max_input``;
the chosen cell is the feasible one with the least certified error bound. The cells
(narrow, 5 % by default, geometric across the range: the noise gains are tight only on
narrow cells) are
independent jobs on an executor of :mod:`dobcert.batch.executors` (local processes or Dask).

Examples
--------
>>> import dobcert
>>> from dobcert.batch.executors import InlineExecutor
>>> r = design(dobcert.examples.paper(), (0.02, 0.03), cells=1, noise=0.01, n_random=0,
...            executor=InlineExecutor())       # Fig. 4: too fast a Q-filter, refuted without a program
>>> r.cells[0].status.value, r.chosen_tau_q, r.to_dict()["chosen_tau_q"]
('refuted', (), None)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from dobcert.core.figures import new_axes
from dobcert.core.serial import jsonable
from dobcert.lmi.status import CellStatus
from dobcert.model.validate import check_count, check_positive, check_range

if TYPE_CHECKING:
    from dobcert.batch.executors import Executor
    from dobcert.model.loop import DOBLoop

__all__ = ["StabilityStatus", "DesignLimits", "DesignCell", "DesignResult", "design", "select"]

#: The four gains, in the order of the tables.
GAINS = ("d_dot", "yr_dot", "n_y", "n_u")


class StabilityStatus(str, Enum):
    """Robust stability of a design cell: certified (a channel's Lyapunov certificate passed
    the numpy check), refuted (an unstable sample inside the cell, re-checked), or neither."""

    CERTIFIED = "certified"
    REFUTED = "refuted"
    INCONCLUSIVE = "inconclusive"


@dataclass(frozen=True)
class DesignLimits:
    """D (RMS of ḋ), N (RMS of n) and the limits on the certified bounds (inf: none)."""

    disturbance_rate: float = 1.0
    noise: float = 0.0
    max_error: float = math.inf
    max_input: float = math.inf

    def __post_init__(self) -> None:
        from dobcert.core.exceptions import ModelError

        for name in ("disturbance_rate", "noise"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ModelError(name, f"must be a finite number >= 0, got {v!r}")
        for name in ("max_error", "max_input"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise ModelError(name, f"must be a number > 0 (inf for no limit), got {v!r}")


@dataclass(frozen=True, eq=False)
class DesignCell:
    """One τ_q cell: stability, certified gains (inf when not certified) and sampled bounds."""

    tau_q: tuple
    status: StabilityStatus
    gains: dict
    sampled: dict
    reasons: tuple = ()

    def error_bound(self, limits: DesignLimits) -> float:
        """γ_d D + γ_n→y N (inf unless both are certified)."""
        return _combine(self.gains["d_dot"], limits.disturbance_rate, self.gains["n_y"], limits.noise)

    def input_bound(self, limits: DesignLimits) -> float:
        """γ_n→u N (inf unless certified)."""
        return _combine(self.gains["n_u"], limits.noise, 0.0, 0.0)

    def sampled_error(self, limits: DesignLimits) -> float:
        """The same formula with the sampled lower bounds (a necessary value, not a bound)."""
        return _combine(self.sampled["d_dot"], limits.disturbance_rate, self.sampled["n_y"], limits.noise)

    def to_dict(self, limits: DesignLimits) -> dict:
        return jsonable({"tau_q": list(self.tau_q), "status": self.status.value, "gains": dict(self.gains),
                         "sampled": dict(self.sampled), "error_bound": self.error_bound(limits),
                         "input_bound": self.input_bound(limits), "reasons": list(self.reasons)})


def _combine(g1: float, x1: float, g2: float, x2: float) -> float:
    """g1 x1 + g2 x2, with a term whose weight is 0 left out (an uncertified gain there costs nothing)."""
    return sum((g * x for g, x in ((g1, x1), (g2, x2)) if x > 0), 0.0)


@dataclass(frozen=True, eq=False)
class DesignResult:
    """The cells, the limits, the feasible τ_q set and the chosen cell (module docstring).

    ``chosen_tau_q`` is the feasible cell with the least certified error bound, or ``()``
    when no cell is feasible (JSON ``null``).
    """

    cells: tuple
    limits: DesignLimits
    tau_v_max: float
    feasible: tuple
    chosen_tau_q: tuple

    def __repr__(self) -> str:
        ch = f"[{self.chosen_tau_q[0]:.4g}, {self.chosen_tau_q[1]:.4g}]" if self.chosen_tau_q else "none"
        return (f"DesignResult({len(self.cells)} cells, {sum(c.status is StabilityStatus.CERTIFIED for c in self.cells)} "
                f"certified, {len(self.feasible)} feasible interval(s), chosen tau_q {ch})")

    def to_dict(self) -> dict:
        """The ``dobcert design --json`` object."""
        lim = self.limits
        return jsonable({"cells": [c.to_dict(lim) for c in self.cells], "feasible": [list(f) for f in self.feasible],
                         "chosen_tau_q": list(self.chosen_tau_q) if self.chosen_tau_q else None,
                         "tau_v_max": self.tau_v_max,
                         "limits": {"disturbance_rate": lim.disturbance_rate, "noise": lim.noise,
                                    "max_error": lim.max_error, "max_input": lim.max_input},
                         "bounds": "rms(e) <= gamma_d*D + gamma_ny*N; rms(u_n) <= gamma_nu*N"})

    def plot(self, ax: Any = None) -> Any:
        """The trade-off: certified and sampled error and input bounds against τ_q; returns the Figure."""
        fig, ax = new_axes(ax, figsize=(6.5, 4.5))
        lim = self.limits
        centres = np.array([math.sqrt(a * b) for a, b in (c.tau_q for c in self.cells)])
        series = (("output error  γ_d·D + γ_ny·N", "tab:blue", [c.error_bound(lim) for c in self.cells],
                   [c.sampled_error(lim) for c in self.cells], lim.max_error),
                  ("noise input  γ_nu·N", "tab:orange", [c.input_bound(lim) for c in self.cells],
                   [c.sampled["n_u"] * lim.noise for c in self.cells], lim.max_input))
        for label, color, cert, samp, limit in series:
            cert_a = np.array(cert, float)
            ok = np.isfinite(cert_a) & (cert_a > 0)
            if np.any(ok):
                ax.loglog(centres[ok], cert_a[ok], "-o", color=color, ms=4, label=f"certified {label}")
            samp_a = np.array(samp, float)
            good = np.isfinite(samp_a) & (samp_a > 0)
            if np.any(good):
                ax.loglog(centres[good], samp_a[good], "x", color=color, label="sampled lower bounds, same formula")
            if math.isfinite(limit):
                ax.axhline(limit, color=color, ls=":", lw=1, label=f"limit {limit:g}")
        for a, b in self.feasible:
            ax.axvspan(a, b, color="tab:green", alpha=0.08)
        if self.chosen_tau_q:
            t = math.sqrt(self.chosen_tau_q[0] * self.chosen_tau_q[1])
            ax.axvline(t, color="tab:green", lw=1.5, label=f"chosen τ_q ∈ [{self.chosen_tau_q[0]:.3g}, "
                                                          f"{self.chosen_tau_q[1]:.3g}] s")
        ax.set_xscale("log")
        ax.set_xlabel("τ_q (s)")
        ax.set_ylabel("certified RMS bound")
        ax.set_title(f"τ_q trade-off: D = {lim.disturbance_rate:g}, N = {lim.noise:g}, τ_v ≤ {self.tau_v_max:g} s "
                     "(green: feasible)", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        return fig


@dataclass(frozen=True, eq=False)
class _CellJob:
    loop: Any
    tau_q: tuple
    tau_v_max: float
    method: str
    n_random: int


def _run_cell(job: _CellJob) -> DesignCell:
    """One cell (a picklable job): the four gains, their sampled bounds, and stability."""
    from dobcert.search.recovery import recovery_gains

    witness = _witness(job)
    if witness:  # unstable somewhere in the cell: every gain is infinite, no program to solve
        inf = {k: math.inf for k in GAINS}
        return DesignCell(tau_q=job.tau_q, status=StabilityStatus.REFUTED, gains=inf, sampled=dict(inf),
                          reasons=(witness,))
    r = recovery_gains(job.loop, job.tau_q, job.method, tau_v_max=job.tau_v_max, n_random=job.n_random, n_tau_v=4)
    stable = any(c.status is CellStatus.CERTIFIED for c in r.certificate.channels)
    return DesignCell(tau_q=r.tau_q, status=StabilityStatus.CERTIFIED if stable else StabilityStatus.INCONCLUSIVE,
                      gains=dict(r.gains), sampled={k: v.value for k, v in r.sampled.items()}, reasons=r.reasons)


def _witness(job: _CellJob) -> str:
    """An unstable sample at the cell's ends or centre that survives the re-check, described
    (empty when there is none: the cell may still be unstable between the samples)."""
    from dobcert.references.sampled import worst_abscissa
    from dobcert.search.comparison import Refuter

    check = Refuter(job.loop, job.tau_v_max, stable=())
    a, b = job.tau_q
    for t in (a, math.sqrt(a * b), b):
        w = worst_abscissa(job.loop, t, tau_v_max=job.tau_v_max, n_random=job.n_random)
        if w.abscissa > 0 and check.confirms(w):
            return (f"refuted: spectral abscissa {w.abscissa:.3g} > 0 at tau_q {w.tau_q:.4g}, tau_v {w.tau_v:.3g}, "
                    f"plant {w.plant}")
    return ""


def _merge(cells: Sequence[tuple]) -> tuple:
    out: list[list[float]] = []
    for a, b in sorted(cells):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return tuple((float(a), float(b)) for a, b in out)


def design(loop: DOBLoop, tau_q_range: Sequence[float], *, cells: int = 12, width: float = 0.05,
           disturbance_rate: float = 1.0,
           noise: float = 0.0, max_error: float = math.inf, max_input: float = math.inf, method: str = "pdlf",
           tau_v_max: float | None = None, n_random: int = 2, executor: Executor | None = None) -> DesignResult:
    """Certified gains on ``cells`` geometric cells across ``tau_q_range``, and the τ_q to pick.

    Parameters
    ----------
    loop : DOBLoop
    tau_q_range : (A, B)
        0 < A < B; the cells are [t_i, t_i (1 + width)] with t_i geometric from A to
        B/(1 + width) (so the first starts at A and the last ends at B).
    cells : int
    width : float
        Relative width of a cell (default 5 %; at most B/A − 1). The noise gains are tight
        only on narrow cells (``docs/recovery.md`` §8); ``width = (B/A)^(1/cells) − 1``
        makes the cells cover the range.
    disturbance_rate, noise : float
        D, the RMS of ḋ, and N, the RMS of the measurement noise.
    max_error, max_input : float
        Limits on the certified RMS(e) and RMS(u_n) bounds (default none).
    method : {"pdlf", "common"}
    tau_v_max : float, optional
        Default the loop's τ̄_v.
    n_random : int
        Random plants of the sampled lower bounds and the refutation.
    executor : Executor, optional
        Default :class:`~dobcert.batch.executors.LocalExecutor` (one process per core).

    Returns
    -------
    DesignResult
        A cell whose job failed is inconclusive, with infinite gains.

    Raises
    ------
    ModelError
        Bad range, count, levels or limits.
    """
    from dobcert.batch.executors import JobFailure, LocalExecutor

    lo, hi = check_range("tau_q_range", tau_q_range)
    n = check_count("cells", cells, 1)
    tv = check_positive("tau_v_max", loop.tau_v_max if tau_v_max is None else tau_v_max)
    limits = DesignLimits(float(disturbance_rate), float(noise), float(max_error), float(max_input))
    w = min(check_positive("width", width), hi / lo - 1.0)
    starts = np.geomspace(lo, hi / (1.0 + w), n)
    bounds = [(float(t), float(t * (1.0 + w))) for t in starts]
    if abs(bounds[-1][1] - hi) <= 1e-12 * hi:  # the last cell ends at B (not one rounding off it)
        bounds[-1] = (bounds[-1][0], float(hi))
    jobs = [_CellJob(loop, cell, tv, method, n_random) for cell in bounds]
    own = executor is None
    ex: Executor = LocalExecutor() if executor is None else executor
    results: dict[int, DesignCell] = {}
    try:
        for i, out in ex.run(_run_cell, jobs):
            if isinstance(out, DesignCell):
                results[i] = out
                continue
            why = out.reason if isinstance(out, JobFailure) else f"unexpected result {type(out).__name__}"
            results[i] = DesignCell(jobs[i].tau_q, StabilityStatus.INCONCLUSIVE, {k: math.inf for k in GAINS},
                                    {k: math.nan for k in GAINS}, reasons=(f"job failed: {why}",))
    finally:
        if own:
            ex.close()
    done = tuple(results[i] for i in range(len(jobs)))
    feasible, chosen = select(done, limits)
    return DesignResult(cells=done, limits=limits, tau_v_max=tv, feasible=feasible, chosen_tau_q=chosen)


def select(cells: Sequence[DesignCell], limits: DesignLimits) -> tuple[tuple, tuple]:
    """(feasible τ_q set as merged intervals, chosen cell or ()): the certified cells whose
    finite bounds meet the limits, and among them the least error bound (then the lowest τ_q).

    Examples
    --------
    >>> inf = float("inf")
    >>> c = [DesignCell((0.1, 0.2), StabilityStatus.CERTIFIED, {"d_dot": 0.1, "yr_dot": 0.2, "n_y": 2.0, "n_u": 90.0}, {}),
    ...      DesignCell((0.2, 0.4), StabilityStatus.CERTIFIED, {"d_dot": 0.2, "yr_dot": 0.3, "n_y": 1.0, "n_u": 20.0}, {})]
    >>> select(c, DesignLimits(1.0, 0.1, max_input=5.0))
    (((0.2, 0.4),), (0.2, 0.4))
    """
    ok = [c for c in cells if c.status is StabilityStatus.CERTIFIED and math.isfinite(c.error_bound(limits))
          and math.isfinite(c.input_bound(limits)) and c.error_bound(limits) <= limits.max_error
          and c.input_bound(limits) <= limits.max_input]
    chosen = min(ok, key=lambda c: (c.error_bound(limits), c.tau_q)).tau_q if ok else ()
    return _merge([c.tau_q for c in ok]), tuple(chosen)
