"""Tables of the paper's closed-form references: Theorem 2 (``dobcert analytic``) and Lemma 1 (``dobcert af``).

Each function takes the reference's result object
(:class:`~dobcert.references.theorem2.AnalyticBounds`,
:class:`~dobcert.references.lemma1.AfSymbolic`) and only formats what it holds; the CLI
prints what these return.
"""

from __future__ import annotations

__all__ = ["analytic_table", "af_table"]


def analytic_table(bounds, threshold: float, loop_name: str):
    """A rich Table of Theorem 2: γ1 … γ12, the δ range and δ, the τ_lo and τ_hi terms (the active
    ones marked, ties said), the interval and the τ̄_v below which it is non-empty
    (``threshold``, :func:`dobcert.references.theorem2.tau_v_threshold`); the reason as caption."""
    from rich.table import Table

    b = bounds
    where = "at one plant" if not b.robust else f"robust over {len(b.points)} box points" if b.over == "box" else \
        f"robust over {len(b.points)} points of the {b.over}"
    table = Table(title=f"{loop_name}: Theorem 2 at tau_v_max = {b.tau_v_max:g} ({where})")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("note")
    for i in range(1, 13):
        note = "corrected form (docs/theory.md)" if i == 9 else ("from signal bound" if i in (6, 12) else "")
        table.add_row(f"gamma{i}", f"{b.gammas[i]:.6g}", note)
    dlo, dhi = b.delta_range
    table.add_row("delta range", f"[{dlo:.6g}, {dhi:.6g}]", "EMPTY" if dlo > dhi else "")
    table.add_row("delta", f"{b.delta:.6g}", "maximises tau_hi/tau_lo" if dlo <= dhi else "range empty")
    table.add_row("1/(16 gamma11)", f"{b.gamma11_bound:.6g}", "ok" if b.tau_v_max <= b.gamma11_bound else "< tau_v_max")
    for side, terms, active, extreme in (("tau_lo", b.tau_lo_terms, b.tau_lo_active, "max"),
                                         ("tau_hi", b.tau_hi_terms, b.tau_hi_active, "min")):
        tie = ", tied" if len(active) > 1 else ""
        for name, v in terms.items():
            table.add_row(f"{side}: {name}", f"{v:.6g}", f"active ({extreme}{tie})" if name in active else "")
    iv = "empty" if b.interval is None else f"({b.interval[0]:.6g}, {b.interval[1]:.6g})"
    table.add_row("interval", iv, "")
    table.add_row("non-empty below tau_v_max", f"{threshold:.6g}", "")
    table.caption = f"reason: {b.reason}"
    table.caption_justify = "left"
    return table


def _interval_text(lo: float, hi: float) -> str:
    return f"({lo:.10g}, {hi:.10g})"


def af_table(af, loop_name: str):
    """A rich Table of Lemma 1: the intervals of g > 0 with A_f Hurwitz, the Hurwitz determinants,
    their critical points, the g-box and whether it lies inside (Theorem 1's condition)."""
    from rich.table import Table

    table = Table(title=f"{loop_name}: Lemma 1, g > 0 with A_f Hurwitz (exact)")
    table.add_column("quantity")
    table.add_column("value", overflow="fold")
    sets = ", ".join(_interval_text(lo, hi) for lo, hi in af.g_intervals) or "empty"
    table.add_row("g intervals", sets)
    for i, m in enumerate(af.minors, 1):
        table.add_row(f"Hurwitz det. Delta_{i}(g)", m)
    table.add_row("critical points", ", ".join(f"{c:.10g}" for c in af.critical_points) or "none")
    table.add_row("g-box", f"[{af.g_box[0]:g}, {af.g_box[1]:g}]  (g_n = {af.g_n:g})")
    table.add_row("box inside (Theorem 1)", "yes" if af.box_inside else "NO")
    return table
