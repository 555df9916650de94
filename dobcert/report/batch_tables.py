"""Tables of the batch runs: ``dobcert map`` (one row per τ̄_v) and ``dobcert sweep`` (one row per config).

Each function takes the run's result object (:class:`~dobcert.batch.maps.MapResult`,
:class:`~dobcert.batch.sweeps.SweepResult`) and only formats what it holds; the CLI
prints what these return.

Examples
--------
>>> union_text([(0.05, 1.0), (2.0, 3.0)]), union_text([])
('[0.05, 1] ∪ [2, 3]', 'empty')
"""

from __future__ import annotations

__all__ = ["union_text", "row_status", "map_table", "sweep_table", "batch_summary"]


def union_text(intervals) -> str:
    """A union of τ_q intervals as ``[a, b] ∪ [c, d]`` (4 significant digits), ``empty`` when empty."""
    return " ∪ ".join(f"[{a:.4g}, {b:.4g}]" for a, b in intervals) or "empty"


def row_status(row) -> str:
    """A job row's status, ``(resumed)`` when it came from the checkpoint, and its note."""
    return row.status.value + (" (resumed)" if row.resumed else "") + (f": {row.note}" if row.note else "")


def map_table(result):
    """A rich Table of a stability map: per τ̄_v, the certified, sampled stable and analytic sets,
    the cells by status, the row's time and status."""
    from rich.table import Table

    t = Table(title=f"{result.loop_name}: certified tau_q ({result.method}) over tau_v_max")
    for col in ("tau_v_max", "certified", "sampled stable", "analytic (Thm 2)", "cells", "time", "status"):
        t.add_column(col, justify="right" if col in ("tau_v_max", "time") else "left")
    for r in result.rows:
        counts = ", ".join(f"{n} {k}" for k, n in sorted(r.status_counts.items()))
        an = "empty" if r.analytic_interval is None else union_text([r.analytic_interval])
        t.add_row(f"{r.tau_v_max:.4g}", union_text(r.certified), union_text(r.sampled_stable), an, counts,
                  f"{r.elapsed:.1f} s", row_status(r))
    return t


def sweep_table(result):
    """A rich Table of a sweep: per config, its τ̄_v, the certified and sampled stable sets, the
    coverage (:func:`dobcert.batch.sweeps.coverage`), the job's time and status."""
    from rich.table import Table

    from dobcert.batch.sweeps import coverage

    lo, hi = result.tau_q_range
    t = Table(title=f"sweep: certified tau_q ({result.method}) in [{lo:g}, {hi:g}]")
    for col in ("config", "tau_v_max", "certified", "sampled stable", "coverage", "time", "status"):
        t.add_column(col)
    for r in result.rows:
        cov = coverage(r)
        t.add_row(r.label, f"{r.tau_v_max:.4g}", union_text(r.certified), union_text(r.sampled_stable),
                  "-" if cov is None else f"{cov:.3f}", f"{r.elapsed:.1f} s", row_status(r))
    return t


def batch_summary(result, unit: str, plot=None) -> str:
    """One line under a map or sweep table: ``unit`` (rows, configs) run, resumed, unresolved and
    rejected, the wall time and the workers; the plot's file when one was written."""
    s = result.stats
    return (f"{len(result.rows)} {unit} in {result.wall_time:.1f} s on {result.workers} {result.executor} workers: "
            f"{s.ran} run, {s.resumed} from the checkpoint, {s.unresolved} unresolved"
            + (f", {s.rejected} checkpoint record(s) rejected and run again" if s.rejected else "")
            + (f"; plot written to {plot}" if plot else ""))
