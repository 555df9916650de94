"""Plots of simulation results in the style of Joo (2024), Figs. 2–6.

:func:`plot_simulation` takes :class:`~dobcert.systems.simulation.SimulationResult` objects and
draws up to three panels: the outputs (nominal loop, loop without DOB, one line per run;
Figs. 2 and 4), the errors against the nominal loop (Figs. 3, 5 and 6), and the control
effort u = C_v v, the actuator's output (not in the paper; saturation is checked there). Lines are
labelled by whatever differs between the runs (τ_q, or τ_v as in Fig. 6). Runs whose
eigenvalues are unstable say so in the legend; a diverged run is drawn up to where it
stopped. When unstable lines span more than 4× the range of the stable ones, the
vertical axis becomes symmetric-logarithmic (linear over the stable lines' range,
shaded), so that one growing line does not flatten the others.

matplotlib is the optional ``plot`` extra (``pip install 'dobcert[plot]'``). It is
imported only when a plot is drawn; without it,
:class:`~dobcert.core.figures.MissingMatplotlib` is raised.
The figure is built with :class:`matplotlib.figure.Figure` (no pyplot state, no GUI
backend).

Examples
--------
>>> import dobcert, tempfile, os
>>> from dobcert.core.figures import MissingMatplotlib
>>> from dobcert.systems.simulation import simulate
>>> r = simulate(dobcert.examples.paper(), 0.1, t_final=5.0, dt=1e-2)
>>> with tempfile.TemporaryDirectory() as d:
...     try:
...         fig = plot_simulation([r], os.path.join(d, "f.png"))
...         written = os.path.getsize(os.path.join(d, "f.png")) > 0
...     except MissingMatplotlib:    # matplotlib is optional; the doctest still runs without it
...         written = True
>>> written
True
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from dobcert.core.figures import new_axes, require_matplotlib, save

__all__ = ["plot_simulation", "plot_sweep", "PANELS"]

#: Panels that can be drawn.
PANELS = ("outputs", "errors", "effort")

_YLABELS = {"outputs": "output y", "errors": "error y − y_nominal", "effort": "control effort u = C_v v"}

# The paper's line styles (Section 5): runs τ1, τ2, τ3 blue dashed, red dash-dotted, black solid.
_RUN_STYLES = [("tab:blue", "--"), ("tab:red", "-."), ("black", "-"), ("tab:purple", ":"),
               ("tab:orange", "--"), ("tab:brown", "-.")]


def _label(r, vary: str) -> str:
    if vary == "tau_v":
        text = f"w/ τ_v = {r.tau_v:g} s"
    elif vary == "both":
        text = f"w/ τ_q = {r.tau_q:g} s, τ_v = {r.tau_v:g} s"
    else:
        text = f"w/ τ_q = {r.tau_q:g} s"
    if r.diverged:
        text += f" (unstable, diverged at t = {r.t_stop:.3g} s)"
    elif not r.stable:
        text += " (unstable, growing)"
    return text


def _varying(results) -> str:
    q = len({r.tau_q for r in results}) > 1
    v = len({r.tau_v for r in results}) > 1
    return "both" if q and v else "tau_v" if v else "tau_q"


def _limits(curves: list[np.ndarray]) -> tuple[float, float] | None:
    vals = np.concatenate([c[np.isfinite(c)] for c in curves]) if curves else np.zeros(0)
    if vals.size == 0:
        return None
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.15 * max(hi - lo, 1e-12)
    return lo - pad, hi + pad


def _set_range(ax, calm: list[np.ndarray], wild: list[np.ndarray]) -> None:
    """Linear axis unless unstable lines span more than 4× the stable lines' range; then
    a symmetric log axis, linear over the stable lines' range, so that both the stable
    lines and the growth of the unstable ones stay readable."""
    if not wild:
        return
    calm_lim = _limits(calm) if calm else None
    all_lim = _limits(calm + wild)
    if all_lim is None:  # no finite value at all: nothing to scale
        return
    if calm_lim is not None and all_lim[1] - all_lim[0] <= 4 * (calm_lim[1] - calm_lim[0]):
        return
    linthresh = 0.1 if calm_lim is None else max(abs(calm_lim[0]), abs(calm_lim[1]))
    ax.set_yscale("symlog", linthresh=linthresh)
    top = max(abs(all_lim[0]), abs(all_lim[1]))
    decades = 10.0 ** np.arange(math.ceil(math.log10(linthresh)), math.ceil(math.log10(top)) + 1)
    ax.set_yticks(np.concatenate([-decades[::-1], [0.0], decades]))  # no ticks crowding the linear band
    ax.minorticks_off()
    ax.axhspan(-linthresh, linthresh, color="0.92", zorder=0, lw=0)
    ax.text(0.005, 0.01, f"linear for |·| < {linthresh:.2g}, logarithmic beyond", transform=ax.transAxes,
            fontsize=7, color="0.4", va="bottom")


def plot_simulation(results: Sequence, path=None, *, panels: Sequence[str] = PANELS, title: str | None = None,
                    dpi: int = 100, ax=None):
    """Draw simulation results as in Joo (2024), Figs. 2–6; save to ``path`` if given.

    Parameters
    ----------
    results : sequence of SimulationResult
        One line per result. The nominal output and the output without DOB are taken
        from the first result (they are the same for runs that share τ_v, signals and
        plant; with τ_v varying, the output without DOB shown is the first run's).
    path : str or path-like, optional
        Where to save (format from the suffix, e.g. ``.png``).
    panels : sequence of {"outputs", "errors", "effort"}
        Which panels, top to bottom.
    title : str, optional
        Figure title; default names the signals and the fixed τ.
    dpi : int
        Resolution for saving (100 keeps PNGs small).
    ax : matplotlib Axes or sequence of Axes, optional
        Draw there (one Axes per panel) instead of on a new figure.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    MissingMatplotlib
        If matplotlib is not installed.
    ValueError
        If ``results`` is empty, a panel name is unknown, or ``ax`` does not match the panels.
    """
    results = list(results)
    if not results:
        raise ValueError("plot_simulation needs at least one SimulationResult")
    bad = [p for p in panels if p not in PANELS]
    if bad or not panels:
        raise ValueError(f"unknown panel(s) {bad}; choose from {PANELS}")
    if ax is None:
        fig = require_matplotlib()(figsize=(7.5, 3.2 * len(panels)), layout="constrained")
        axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    else:
        axes = list(ax) if isinstance(ax, (list, tuple, np.ndarray)) else [ax]
        if len(axes) != len(panels):
            raise ValueError(f"{len(panels)} panel(s) need as many Axes, got {len(axes)}")
        fig = axes[0].figure
    vary = _varying(results)
    first = results[0]
    for ax, panel in zip(axes, panels):
        calm: list[np.ndarray] = []  # curves of eigenvalue-stable runs / of unstable or diverged ones
        wild: list[np.ndarray] = []
        if panel == "outputs":
            ax.plot(first.t, first.y_nominal, color="c", ls=":", lw=2.2, label="Nominal", zorder=5)
            calm.append(first.y_nominal)
        if panel != "errors" and vary != "tau_v":
            label = "w/o DOB" + ("" if first.stable_without_dob else " (unstable)")
            curve = first.y_without_dob if panel == "outputs" else first.u_without_dob
            ax.plot(first.t, curve, color="tab:green", lw=1.4, label=label)
            ok = first.stable_without_dob and not first.diverged_without_dob
            (calm if ok else wild).append(curve)
        for i, r in enumerate(results):
            color, ls = _RUN_STYLES[i % len(_RUN_STYLES)]
            curve = {"outputs": r.y, "errors": r.error, "effort": r.u}[panel]
            ax.plot(r.t, curve, color=color, ls=ls, lw=1.3, label=_label(r, vary))
            (calm if r.stable and not r.diverged else wild).append(curve)
        _set_range(ax, calm, wild)
        ax.set_ylabel(_YLABELS[panel])
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("time t (s)")
    t_end = first.t[-1]
    if all(r.diverged for r in results):  # nothing to see after the last run stopped
        t_end = min(t_end, 1.15 * max(r.t_stop for r in results))
    axes[-1].set_xlim(first.t[0], t_end)
    if title is None:
        fixed = f"τ_v = {first.tau_v:g} s" if vary == "tau_q" else f"τ_q = {first.tau_q:g} s" if vary == "tau_v" else ""
        title = f"y_r = {first.reference}, d = {first.disturbance}" + (f", {fixed}" if fixed else "")
    if ax is None:
        fig.suptitle(title, fontsize=10)
    else:
        axes[0].set_title(title, fontsize=10)
    return save(fig, path, dpi)


def plot_sweep(sweep, path=None, *, dpi: int = 100, ax=None):
    """Log-log plot of a :class:`~dobcert.systems.simulation.TailSweep`: measured tail error, the
    fitted line, and a √τ_q line (Theorem 2's scaling) through the first point.

    Parameters
    ----------
    sweep : TailSweep
    path : str or path-like, optional
    dpi : int
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    MissingMatplotlib
        If matplotlib is not installed.
    """
    fig, ax = new_axes(ax, figsize=(5.5, 4.0))
    tq, e = sweep.tau_q, sweep.max_error_tail
    ax.loglog(tq, e, "o", color="tab:blue", label="simulated max |e| over last 20 %")
    ax.loglog(tq, np.exp(sweep.log_intercept) * tq ** sweep.slope, "-", color="tab:blue",
              label=f"fit: slope {sweep.slope:.3f}")
    ax.loglog(tq, e[0] * (tq / tq[0]) ** sweep.paper_exponent, "--", color="gray",
              label=f"∝ τ_q^{sweep.paper_exponent:g} (Theorem 2 bound scaling)")
    ax.set_xlabel("τ_q (s)")
    ax.set_ylabel("tail error")
    ax.set_title(f"tail error vs τ_q (τ_v = {sweep.tau_v:g} s)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path, dpi)
