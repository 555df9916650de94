"""matplotlib, optionally: one way to get a Figure and one error when it is missing.

Every drawable result has ``.plot(ax=None)``, as python-control's response objects do:
with ``ax`` it draws there and returns ``ax.figure``; without, it makes a new
:class:`matplotlib.figure.Figure` (never pyplot, so no GUI backend and no global state)
and returns it. matplotlib is the optional ``plot`` extra and is imported only here,
only when a plot is drawn.

Examples
--------
>>> fig, ax = new_axes(figsize=(3, 2))
>>> type(fig).__name__, ax.figure is fig
('Figure', True)
>>> new_axes(ax)[1] is ax
True
"""

from __future__ import annotations

from typing import Any

from dobcert.core.exceptions import DobcertError

__all__ = ["MissingMatplotlib", "require_matplotlib", "new_axes", "save"]


class MissingMatplotlib(DobcertError, ImportError):
    """matplotlib is not installed (it is the optional ``plot`` extra)."""


def require_matplotlib() -> Any:
    """matplotlib's ``Figure`` class, or :class:`MissingMatplotlib` with the fix in one line."""
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise MissingMatplotlib("plotting needs matplotlib, which is not installed; "
                                "install the plot extra: pip install 'dobcert[plot]'") from exc
    return Figure


def new_axes(ax: Any = None, *, figsize: tuple[float, float] = (7.0, 4.0)) -> tuple[Any, Any]:
    """``(figure, axes)``: ``ax`` and its figure when given, else a new constrained-layout Figure."""
    if ax is not None:
        return ax.figure, ax
    fig = require_matplotlib()(figsize=figsize, layout="constrained")
    return fig, fig.subplots()


def save(fig: Any, path: Any, dpi: int = 100) -> Any:
    """Save ``fig`` to ``path`` (format from the suffix) when ``path`` is given; return ``fig``.

    Written whole or not at all (:func:`dobcert.core.files.write_atomic`).
    """
    if path is not None:
        from dobcert.core.files import write_atomic

        write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=dpi))
    return fig
