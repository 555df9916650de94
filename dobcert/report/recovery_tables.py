"""Text tables of ``dobcert recovery`` (one cell, or a sweep) and ``dobcert design``.

Each function takes the run's result object (:class:`~dobcert.search.recovery.RecoveryResult`,
:class:`~dobcert.search.recovery.RecoverySweep`, :class:`~dobcert.batch.design.DesignResult`)
and only formats what it holds, as lines; the CLI prints them.

Examples
--------
>>> from types import SimpleNamespace as NS
>>> r = NS(cells=(), limits=NS(disturbance_rate=0.5, noise=0.01, max_error=1.0, max_input=2.0), tau_v_max=0.02,
...        feasible=(), chosen_tau_q=())
>>> design_lines(r)[-1]
'chosen tau_q    none'
"""

from __future__ import annotations

from dobcert.core.text import format_plant
from dobcert.report.batch_tables import union_text

__all__ = ["cell_lines", "sweep_lines", "design_lines"]

#: The gains of a design table, in column order.
GAINS = ("d_dot", "yr_dot", "n_y", "n_u")


def cell_lines(r) -> list[str]:
    """One recovery cell: status, the cell, each gain beside its sampled bound and argmax, the reasons."""
    lines = [f"status          {r.status.value}",
             f"cell            tau_q in [{r.tau_q[0]:g}, {r.tau_q[1]:g}] s, tau_v in (0, {r.tau_v_max:g}] s, norm {r.norm}"]
    for k, g in r.gains.items():
        s = r.sampled[k]
        lines.append(f"gain {k:<10} certified {g:.6g}, sampled {s.value:.6g}, ratio {r.ratios()[k]:.4f} "
                     f"(argmax tau_q {s.tau_q:.4g} s, tau_v {s.tau_v:.3g} s, omega {s.omega:.4g} rad/s, "
                     f"plant {format_plant(s.plant)})")
    lines += [f"reason          {x}" for x in r.reasons]
    return lines


def sweep_lines(sw) -> list[str]:
    """A recovery sweep: per cell γ_d, γ_r beside their sampled bounds and the simulated tail, then the slopes."""
    lines = [f"{'tau_q cell (s)':<22}{'status':<14}{'gamma_d':>10}{'sampled':>10}{'ratio':>8}"
             f"{'gamma_r':>10}{'sampled':>10}{'ratio':>8}{'sim/0.5':>10}"]
    for r, sim in zip(sw.results, sw.simulated):
        q = r.ratios()
        lines.append(f"[{r.tau_q[0]:.4g}, {r.tau_q[1]:.4g}]".ljust(22) + f"{r.status.value:<14}"
                     f"{r.gains['d_dot']:>10.4g}{r.sampled['d_dot'].value:>10.4g}{q['d_dot']:>8.4f}"
                     f"{r.gains['yr_dot']:>10.4g}{r.sampled['yr_dot'].value:>10.4g}{q['yr_dot']:>8.4f}{sim:>10.4g}")
    lines.append("slopes          " + ", ".join(f"{k} {v:.3f}" for k, v in sw.slopes.items()) + " (paper's bound: 0.5)")
    return lines


def design_lines(r) -> list[str]:
    """A design run: the bounds read, one row per cell (gains, sampled bounds, error and input bounds),
    the feasible τ_q set and the chosen cell."""
    lim = r.limits
    lines = [f"bounds          rms(e) <= gamma_d*{lim.disturbance_rate:g} + gamma_ny*{lim.noise:g}, "
             f"rms(u_n) <= gamma_nu*{lim.noise:g}  (tau_v <= {r.tau_v_max:g} s, every plant of the box)"]
    head = f"{'tau_q cell (s)':<22}{'status':<14}" + "".join(f"{k:>11}{'sampled':>10}" for k in GAINS)
    lines.append(head + f"{'error':>11}{'input':>11}")
    for c in r.cells:
        row = f"[{c.tau_q[0]:.4g}, {c.tau_q[1]:.4g}]".ljust(22) + f"{c.status.value:<14}"
        row += "".join(f"{c.gains[k]:>11.4g}{c.sampled[k]:>10.4g}" for k in GAINS)
        lines.append(row + f"{c.error_bound(lim):>11.4g}{c.input_bound(lim):>11.4g}")
    lines.append(f"feasible        {union_text(r.feasible) if r.feasible else 'none'} "
                 f"(max error {lim.max_error:g}, max input {lim.max_input:g})")
    lines.append("chosen tau_q    " + (f"[{r.chosen_tau_q[0]:.4g}, {r.chosen_tau_q[1]:.4g}] s" if r.chosen_tau_q
                                       else "none"))
    return lines
