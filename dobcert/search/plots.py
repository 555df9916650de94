"""Plots of the main job's answers (matplotlib, the optional ``plot`` extra).

:func:`plot_intervals` draws, on a log τ_q axis, one row per answer: analytic (Theorem 2),
certified by each method (common / pdlf), and the sampled stable set. It takes
:class:`~dobcert.search.intervals.BisectionResult` objects and recomputes nothing.

matplotlib is imported lazily (:mod:`dobcert.core.figures`); without it
:func:`plot_intervals` raises :class:`~dobcert.core.figures.MissingMatplotlib` with the fix.
``BisectionResult.plot(ax=None)`` calls it.
"""

from __future__ import annotations

from typing import Sequence

from dobcert.core.figures import new_axes, save
from dobcert.references.theorem2 import short_reason

__all__ = ["plot_intervals", "ROW_ORDER"]

#: Rows from top to bottom.
ROW_ORDER = ("analytic", "common", "pdlf", "sampled")


def plot_intervals(results, path=None, *, ax=None):
    """Draw the τ_q intervals of one or more bisection results; save to ``path`` if given.

    Parameters
    ----------
    results : BisectionResult or sequence of BisectionResult
        One per method; the analytic interval and the sampled set come from the first
        result that has a comparison.
    path : str or Path, optional
        Where to save (png, pdf, svg…).
    ax : matplotlib Axes, optional
        Draw there instead of on a new figure.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    MissingMatplotlib
        When matplotlib is not installed.

    Examples
    --------
    >>> import dobcert, tempfile, pathlib
    >>> from dobcert.search.intervals import BisectionResult, Comparison
    >>> comp = Comparison(None, "tau_v_max > 1/(16 gamma11)", ((0.0536, 10.0),), 100, 0.0, 0.0)
    >>> r = BisectionResult("demo", "pdlf", (0.01, 10.0), 0.02, 0.01, ((0.0538, 10.0),), (), (), "complete",
    ...                     7, 1.0, 0.5, 0.8, comp)
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "intervals.png"
    >>> fig = plot_intervals(r, out)
    >>> out.stat().st_size > 0, len(fig.axes)
    (True, 1)
    """
    results = [results] if not isinstance(results, Sequence) else list(results)
    comp = next((r.comparison for r in results if r.comparison is not None), None)
    rows: list[tuple[str, list, str]] = []  # (label, intervals, note)
    if comp is not None:
        a = comp.analytic_interval
        rows.append(("analytic (Thm 2)", [a] if a else [], "" if a else f"empty: {short_reason(comp.analytic_reason)}"))
    order = {m: i for i, m in enumerate(ROW_ORDER)}
    for r in sorted(results, key=lambda r: order.get(r.method, len(order))):
        note = "" if r.intervals else "nothing certified"
        rows.append((f"certified ({r.method})", list(r.intervals), note))
    if comp is not None:
        rows.append(("sampled exact", list(comp.sampled_stable), "" if comp.sampled_stable else "no stable sample"))

    lo, hi = results[0].tau_q_range
    fig, ax = new_axes(ax, figsize=(8, 0.6 * len(rows) + 1.2))
    colors = {"analytic": "tab:orange", "certified": "tab:green", "sampled": "tab:blue"}
    for i, (label, intervals, note) in enumerate(rows):
        y = len(rows) - 1 - i
        color = colors[label.split()[0]]
        for a, b in intervals:
            ax.plot([a, b], [y, y], color=color, linewidth=8, solid_capstyle="butt")
            ax.plot([a, b], [y, y], "|", color="k", markersize=14)
        if note:
            ax.text((lo * hi) ** 0.5, y, note, ha="center", va="center", fontsize=8, color="0.3")
    ax.set_xscale("log")
    ax.set_xlim(lo, hi)
    ax.set_ylim(-0.7, len(rows) - 0.3)
    ax.set_yticks(range(len(rows)), [label for label, _, _ in reversed(rows)])
    ax.set_xlabel(r"$\tau_q$ (s)")
    ax.set_title(f"{results[0].loop_name}: $\\tau_q$ intervals, $\\bar\\tau_v$ = {results[0].tau_v_max:g} s")
    ax.grid(True, axis="x", which="both", alpha=0.3)
    return save(fig, path)
