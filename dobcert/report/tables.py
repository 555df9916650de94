"""Reports of the main job: JSON dicts and rich text tables from result objects.

Everything here takes the result objects of :mod:`dobcert.search.intervals`
(:class:`~dobcert.search.intervals.BisectionResult`, :class:`~dobcert.search.tau_v.TauVResult`) and
never recomputes an answer. The three kinds of answer keep their names: *certified*
(verified LMI certificates), *sampled* (exact eigenvalues at samples: a necessary
condition) and *analytic* (Theorem 2).

Examples
--------
>>> from dobcert.core.text import format_intervals
>>> format_intervals([(0.0538, 10.0)])
'[0.0538, 10]'
"""

from __future__ import annotations

from typing import Sequence

from dobcert.core.text import format_intervals
from dobcert.report.answers import sampled_ratio_text
from dobcert.search.comparison import interval_ratios

__all__ = ["both_dict", "bisection_table", "tau_v_table",
           "format_intervals", "print_table", "tau_v_summary"]


def both_dict(results: Sequence, wall_time: float) -> dict:
    """JSON object of ``--method both``: one ``BisectionResult.to_dict()`` per method under ``runs``,
    with the shared comparison (taken from the first run) at the top level."""
    first = results[0].to_dict()
    return {"method": "both", "tau_q_range": first["tau_q_range"], "tau_v_max": first["tau_v_max"],
            "sampled_stable": first["sampled_stable"], "analytic": first["analytic"],
            "runs": {r.method: r.to_dict() for r in results}, "wall_time": wall_time}


def _ratio(x) -> str:
    return "–" if x is None else f"{x:.4f}"


def _ratios(pairs, which: int) -> str:
    """One ratio per interval of a union (lower ends: which = 0, upper: 1); "–" for an empty set."""
    return ", ".join(_ratio(p[which]) for p in pairs) or "–"


def bisection_table(results: Sequence, title: str | None = None):
    """A rich Table, one row per answer: certified (one row per method), analytic, sampled.

    The ratio columns are lower end / sampled lower end and upper end / sampled upper end
    (≥ 1 and ≤ 1 when the answers agree; an end at the range edge is the range's, not a
    stability boundary).
    """
    from rich.console import JustifyMethod
    from rich.table import Table

    results = list(results)
    r0 = results[0]
    lo, hi = r0.tau_q_range
    table = Table(title=title or f"{r0.loop_name}: tau_q in [{lo:g}, {hi:g}] s, tau_v_max = {r0.tau_v_max:g} s")
    columns: tuple[tuple[str, JustifyMethod], ...] = (
        ("answer", "left"), ("tau_q set (s)", "left"), ("lo/sampled", "right"),
        ("hi/sampled", "right"), ("solved", "right"), ("time", "right"))
    for col, just in columns:
        table.add_column(col, justify=just, overflow="fold")
    notes = ["lo/sampled, hi/sampled: ends over the sampled exact ends, one per interval "
             "(an end at the range edge is the range's)"]
    for r in results:
        extra = "" if r.finished else f" ({r.stop_reason}: {len(r.unfinished)} unfinished)"
        pairs = interval_ratios(r.intervals, r.comparison)
        table.add_row(f"certified ({r.method})", format_intervals(r.intervals) + extra,
                      _ratios(pairs, 0), _ratios(pairs, 1), str(r.n_solves), f"{r.wall_time:.2f} s")
    comp = r0.comparison
    if comp is not None:
        a = comp.analytic_interval
        if a is None:
            notes.append(f"analytic interval empty: {comp.analytic_reason}")
        table.add_row("analytic (Theorem 2)", format_intervals([a]) if a else "empty (see below)",
                      _ratio(r0.ratios.get("analytic_lower")), _ratio(r0.ratios.get("analytic_upper")),
                      "", f"{comp.analytic_time:.2f} s")
        table.add_row("sampled exact (necessary)", format_intervals(comp.sampled_stable),
                      sampled_ratio_text(comp.sampled_stable), sampled_ratio_text(comp.sampled_stable),
                      f"{comp.n_spectra} spectra", f"{comp.sampled_time:.2f} s")
    table.caption = "\n".join(notes)
    table.caption_justify = "left"
    return table


def tau_v_table(result):
    """A rich Table of the τ̄_v bisection: the answer and every evaluation."""
    from rich.table import Table

    a, b = result.tau_q
    table = Table(title=f"{result.loop_name}: largest tau_v_max certified for tau_q in [{a:g}, {b:g}] s ({result.method})")
    table.add_column("tau_v_max (s)", justify="right")
    table.add_column("status")
    for e in sorted(result.evaluations, key=lambda e: e.tau_v_max):
        table.add_row(f"{e.tau_v_max:.5g}", e.status.value)
    return table


def tau_v_summary(result) -> str:
    """One line: the largest certified τ̄_v, the first failure above it, the stop reason and time."""
    ans = "nothing in range" if result.tau_v_max is None else f"tau_v_max <= {result.tau_v_max:.5g} s"
    nxt = "the top of the range is certified" if result.failed_at is None else \
        f"not certified at {result.failed_at:.5g} s ({result.failed_status.value})"
    samp = "" if result.sampled_limit is None else \
        f"; sampled exact: unstable from tau_v_max = {result.sampled_limit:.5g} s"
    return (f"{result.method}: certified for {ans}; {nxt}{samp}; {result.stop_reason}; "
            f"wall time {result.wall_time:.2f} s")


def print_table(table, file=None) -> None:
    """Print a rich renderable to ``file`` (default stdout). Off a terminal (a pipe, a file)
    the width is 160 columns, so that cells are not folded."""
    from rich.console import Console

    console = Console(file=file, soft_wrap=False)
    if not console.is_terminal:
        console = Console(file=file, soft_wrap=False, width=160)
    console.print(table)
