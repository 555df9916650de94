"""Certified performance recovery: γ_d, γ_r for a τ_q cell beside their sampled lower bounds.

:func:`recovery_gains` certifies ``‖T_d‖∞ ≤ γ_d`` and ``‖T_r‖∞ ≤ γ_r`` for the error
e = y − y_n = T_d ḋ + T_r ẏ_r over the cell (:func:`dobcert.certificates.recovery_certificate.certify_recovery`)
and measures the sampled lower bound max |T(jω)| (:func:`dobcert.references.recovery.sampled_gains`,
computed from another realization of the loop). A certified γ below its sampled value
would be a bug; the result then says ``inconclusive`` and names the contradiction.

:func:`recovery_sweep` does this on geometric cells across a τ_q range and fits the
log-log slopes of γ, of the sampled bound and of the simulated tail error of Figs. 2–3
divided by the disturbance's derivative bound (|ḋ| ≤ 0.5 for d = 1 + 0.5 sin t).

Examples
--------
>>> import dobcert
>>> r = dobcert.recovery_gains(dobcert.examples.paper(), tau_q=(0.1, 0.105), n_random=0, n_tau_v=3,
...                            channels=("d_dot", "yr_dot"))
>>> r.status.value, all(r.gains[k] >= r.sampled[k].value for k in r.gains)
('certified', True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from dobcert.certificates.recovery_certificate import (
    CHANNEL_NAMES,
    NORM,
    RecoveryCertificate,
    RefineOptions,
    certify_recovery,
)
from dobcert.core.figures import new_axes
from dobcert.core.html import html_table
from dobcert.core.progress import ProgressCallback, report
from dobcert.core.serial import jsonable
from dobcert.core.validate import check_count, check_positive, check_range
from dobcert.lmi.solvers import Solver
from dobcert.lmi.status import CellStatus
from dobcert.references.recovery import error_transfer, omega_grid, sampled_gains

if TYPE_CHECKING:
    from dobcert.model.loop import DOBLoop

__all__ = ["RecoveryResult", "recovery_gains", "RecoverySweep", "recovery_sweep", "FIG23_DDOT_BOUND"]

#: sup |ḋ| of the Figs. 2–3 disturbance d = 1 + 0.5 sin t.
FIG23_DDOT_BOUND = 0.5
#: Relative slack below which a certified γ under the sampled value counts as a contradiction.
CONTRADICTION_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class RecoveryResult:
    """One cell: status, certified gains, sampled lower bounds (with argmax), certificate.

    Attributes
    ----------
    status : CellStatus
        ``certified`` only if every channel is certified and neither γ is below its
        sampled value.
    tau_q : (a, b)
    tau_v_max : float
    gains : dict
        {"d_dot": γ_d, "yr_dot": γ_r, "n_y": γ_n→y, "n_u": γ_n→u}; inf for a channel that
        is not certified.
    sampled : dict
        The same keys, each a SampledGain.
    certificate : RecoveryCertificate
    reasons : tuple of str
        Why the status is not certified (empty when it is).
    """

    status: CellStatus
    tau_q: tuple
    tau_v_max: float
    gains: dict
    sampled: dict
    certificate: RecoveryCertificate
    reasons: tuple = ()
    norm: str = NORM

    def ratios(self) -> dict:
        """γ / sampled per channel (≥ 1 for a sound certificate; near 1 when tight)."""
        return {k: self.gains[k] / self.sampled[k].value if self.sampled[k].value > 0 else math.inf for k in self.gains}

    def to_dict(self) -> dict:
        """The ``dobcert recovery --json`` object."""
        return jsonable({"status": self.status.value, "tau_q": list(self.tau_q), "tau_v_max": self.tau_v_max,
                         "norm": self.norm, "gains": dict(self.gains),
                         "sampled": {k: v.value for k, v in self.sampled.items()},
                         "sampled_argmax": {k: v.to_dict()["argmax"] for k, v in self.sampled.items()},
                         "ratio": self.ratios(), "reasons": list(self.reasons)})

    def _repr_html_(self) -> str:
        """Jupyter's view: the certified gain per channel beside its sampled lower bound."""
        rows: list[tuple[str, object]] = [("status", self.status.value), ("tau_q (s)", tuple(self.tau_q)),
                                          ("tau_v_max (s)", self.tau_v_max)]
        rows += [(f"gamma_{k} (certified; sampled)", f"{self.gains[k]:.6g}; {self.sampled[k].value:.6g}")
                 for k in self.gains]
        return html_table("recovery gains", rows)

    def __repr__(self) -> str:
        g = ", ".join(f"{k} {self.gains[k]:.4g} (sampled {self.sampled[k].value:.4g})" for k in self.gains)
        return f"RecoveryResult({self.status.value}, tau_q=[{self.tau_q[0]:g}, {self.tau_q[1]:g}], {g})"

    def plot(self, ax: Any = None, loop: DOBLoop | None = None) -> Any:
        """|T(jω)| at each channel's argmax sample (needs ``loop``) and the certified γ; returns the Figure."""
        fig, ax = new_axes(ax, figsize=(6.0, 4.0))
        w = omega_grid(400)[1:]
        for (k, s), color in zip(self.sampled.items(), ("tab:blue", "tab:orange")):
            if loop is not None:
                T = error_transfer(loop, k, s.tau_q, s.tau_v, s.plant or None)
                ax.loglog(w, np.abs(T(w)), color=color, label=f"|T_{k}(jω)| at the sampled argmax")
            if math.isfinite(self.gains[k]):
                ax.axhline(self.gains[k], color=color, ls="--", label=f"certified γ ({k}) = {self.gains[k]:.4g}")
            ax.plot([max(s.omega, w[0])], [s.value], "o", color=color)
        ax.set_xlabel("ω (rad/s)")
        ax.set_ylabel("|T(jω)|")
        ax.set_title(f"recovery gains, τ_q ∈ [{self.tau_q[0]:g}, {self.tau_q[1]:g}] s, τ_v ≤ {self.tau_v_max:g} s",
                     fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        return fig


def recovery_gains(loop: DOBLoop, tau_q: Sequence[float], method: str = "pdlf", *, tau_v_max: float | None = None,
                   n_random: int = 4, n_tau_v: int = 6, n_omega: int = 400, seed: int = 0,
                   solver: Solver | None = None, progress: ProgressCallback | None = None,
                   channels: Sequence[str] = CHANNEL_NAMES, refine: RefineOptions | None = None) -> RecoveryResult:
    """Certified H∞ bounds γ_d, γ_r of e = T_d ḋ + T_r ẏ_r over a cell, and sampled lower bounds.

    Parameters
    ----------
    loop : DOBLoop
    tau_q : (a, b)
        The cell, 0 < a ≤ b.
    method : {"pdlf", "common"}
    tau_v_max : float, optional
        Default: the loop's τ̄_v.
    n_random, n_tau_v, n_omega, seed : int
        Sampling of the lower bound (:func:`dobcert.references.recovery.sampled_gains`).
    solver : Solver, optional
    progress : callable, optional
        ``progress(step)`` (:class:`~dobcert.core.progress.ProgressStep`) before the LMI
        solve and before the sampled lower bound (2 stages).
    channels : sequence of str
        Default all four: "d_dot", "yr_dot" (recovery) and "n_y", "n_u" (measurement
        noise n → y, n → u, ``docs/recovery.md`` §8).
    refine : RefineOptions, optional
        Refine the noise gains (or ``refine.channels``) over a cover of the plant box × cell
        until each is within ``refine.target`` of the sampled bound in its worst leaf, or
        ``refine.max_boxes`` leaves (:mod:`dobcert.certificates.gain_cover`,
        ``docs/recovery.md`` §10); default none (one solve per channel).

    Returns
    -------
    RecoveryResult
    """
    report(progress, "recovery cell", 0, total=2, info="solving the H-infinity LMIs")
    cert = certify_recovery(loop, tau_q, method, tau_v_max=tau_v_max, solver=solver, channels=channels, refine=refine)
    report(progress, "recovery cell", 1, total=2, info="sampling the lower bound max |T(jw)|")
    sampled = {k: v for k, v in sampled_gains(loop, cert.tau_q, cert.tau_v_max, n_random=n_random, n_tau_v=n_tau_v,
                                              n_omega=n_omega, seed=seed).items() if k in cert.gains}
    reasons = [f"{c.channel}: {c.status.value} ({c.message or 'see the certificate'})"
               for c in cert.channels if c.status is not CellStatus.CERTIFIED]
    for k, g in cert.gains.items():
        if g < sampled[k].value * (1 - CONTRADICTION_RTOL):
            reasons.append(f"{k}: certified {g:.6g} is below the sampled {sampled[k].value:.6g} (a bug: please report)")
    status = cert.status if cert.status is not CellStatus.CERTIFIED or not reasons else CellStatus.INCONCLUSIVE
    return RecoveryResult(status=status, tau_q=cert.tau_q, tau_v_max=cert.tau_v_max, gains=cert.gains,
                          sampled=sampled, certificate=cert, reasons=tuple(reasons))


@dataclass(frozen=True, eq=False)
class RecoverySweep:
    """γ, sampled bound and simulated tail error / sup|ḋ| on cells across a τ_q range, with slopes.

    ``slopes`` maps "d_dot", "yr_dot", "sampled_d_dot", "sampled_yr_dot" and "simulated" to
    the least-squares log-log slope against the cells' geometric centres (certified cells only).
    """

    cells: tuple
    results: tuple
    simulated: np.ndarray
    slopes: dict
    ddot_bound: float = FIG23_DDOT_BOUND

    @property
    def centres(self) -> np.ndarray:
        return np.array([math.sqrt(a * b) for a, b in self.cells])

    def to_dict(self) -> dict:
        return jsonable({"cells": [list(c) for c in self.cells], "results": [r.to_dict() for r in self.results],
                         "simulated_tail_over_ddot": self.simulated, "ddot_bound": self.ddot_bound,
                         "slopes": dict(self.slopes)})

    def __repr__(self) -> str:
        s = ", ".join(f"{k} {v:.3f}" for k, v in self.slopes.items())
        return f"RecoverySweep({len(self.cells)} cells, tau_q [{self.cells[0][0]:.4g}, {self.cells[-1][1]:.4g}], slopes: {s})"

    def plot(self, ax: Any = None) -> Any:
        """Log-log γ, sampled bound, simulated tail / sup|ḋ| and a √τ_q line against τ_q; returns the Figure."""
        fig, ax = new_axes(ax, figsize=(6.5, 4.5))
        tq = self.centres
        for k, color in (("d_dot", "tab:blue"), ("yr_dot", "tab:orange")):
            g = np.array([r.gains[k] for r in self.results])
            s = np.array([r.sampled[k].value for r in self.results])
            ax.loglog(tq, g, "-o", color=color, ms=4, label=f"certified γ ({k}), slope {self.slopes.get(k, math.nan):.2f}")
            ax.loglog(tq, s, "x", color=color, label=f"sampled lower bound ({k})")
        sim_slope = self.slopes.get("simulated", math.nan)
        ax.loglog(tq, self.simulated, "s", color="tab:green", ms=4, mfc="none",
                  label=f"simulated tail |e| / {self.ddot_bound:g} (Figs. 2–3), slope {sim_slope:.2f}")
        ref = np.array([r.gains["d_dot"] for r in self.results])
        ok = np.isfinite(ref)
        if np.any(ok):
            i = int(np.argmax(ok))
            ax.loglog(tq, ref[i] * np.sqrt(tq / tq[i]), ":", color="gray", label="∝ √τ_q (the paper's bound)")
        ax.set_xlabel("τ_q (s)")
        ax.set_ylabel("gain")
        ax.set_title(f"certified recovery gains (H∞), τ_v ≤ {self.results[0].tau_v_max:g} s", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        return fig


def _slope(xs: Sequence[float] | np.ndarray, ys: Sequence[float] | np.ndarray) -> float:
    x, y = np.asarray(xs, float), np.asarray(ys, float)
    ok = np.isfinite(y) & (y > 0)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def recovery_sweep(loop: DOBLoop, tau_q_range: Sequence[float], *, n: int = 6, width: float = 0.05, method: str = "pdlf",
                   tau_v_max: float | None = None, simulate_kw: dict | None = None,
                   progress: ProgressCallback | None = None, **sample_kw: Any) -> RecoverySweep:
    """Certify γ_d, γ_r on ``n`` geometric cells [t, t(1 + width)] spread across ``tau_q_range``.

    The simulation runs at each cell's geometric centre, at the loop's actual plant and
    τ_v = τ̄_v, with the Figs. 2–3 signals (reference tanh, d = 1 + 0.5 sin t); its tail
    error is divided by sup|ḋ| = 0.5. ``progress(step)`` is called after each certified cell
    and each simulation (:class:`~dobcert.core.progress.ProgressStep`, with their total ``n``).

    Raises
    ------
    ModelError
        If the range is not 0 < lo < hi < inf, n < 2 or width ≤ 0.
    """
    from dobcert.systems.simulation import simulate

    lo, hi = check_range("tau_q_range", tau_q_range)
    n = check_count("n", n, 2)
    width = check_positive("width", width)
    starts = np.geomspace(lo, hi / (1 + width), int(n))
    cells = tuple((float(t), float(t * (1 + width))) for t in starts)
    results: list[RecoveryResult] = []
    report(progress, "certified cells", 0, total=len(cells))
    for c in cells:
        results.append(recovery_gains(loop, c, method, tau_v_max=tau_v_max, **sample_kw))
        report(progress, "certified cells", len(results), total=len(cells),
               info=f"last [{c[0]:.4g}, {c[1]:.4g}] {results[-1].status.value}")
    kw = {"t_final": 40.0, "dt": 1e-3, **(simulate_kw or {})}
    tv = results[0].tau_v_max
    tails = []
    for a, b in cells:
        tails.append(simulate(loop, math.sqrt(a * b), tv, reference="tanh", disturbance="1+0.5sin", **kw).max_error_tail)
        report(progress, "simulations", len(tails), total=len(cells), info=f"tau_q = {math.sqrt(a * b):.4g} s")
    sim = np.array(tails) / FIG23_DDOT_BOUND
    centres = [math.sqrt(a * b) for a, b in cells]
    slopes = {k: _slope(centres, [r.gains[k] for r in results]) for k in ("d_dot", "yr_dot")}
    slopes.update({f"sampled_{k}": _slope(centres, [r.sampled[k].value for r in results]) for k in ("d_dot", "yr_dot")})
    slopes["simulated"] = _slope(centres, sim)
    return RecoverySweep(cells=cells, results=tuple(results), simulated=sim, slopes=slopes)
