"""Short text for reprs and tables: intervals and numbers, one line each.

Examples
--------
>>> format_intervals([(0.0538, 10.0), (20, 30)])
'[0.0538, 10] ∪ [20, 30]'
>>> format_intervals([])
'none'
"""

from __future__ import annotations

__all__ = ["format_intervals"]


def format_intervals(intervals, digits: int = 4) -> str:
    """Intervals as text, e.g. ``[0.0538, 10] ∪ [20, 30]``; ``none`` when empty."""
    if not intervals:
        return "none"
    return " ∪ ".join(f"[{lo:.{digits}g}, {hi:.{digits}g}]" for lo, hi in intervals)
