"""Small HTML tables for Jupyter: the ``_repr_html_`` of the result objects.

Jupyter shows an object through its ``_repr_html_`` method when it has one, as
python-control's systems do. :func:`html_table` renders a title and (name, value) rows;
every piece of text is escaped (:func:`html.escape`), so a loop named ``<b>`` prints as
text, not markup. Floats are shown with 6 significant digits.

Examples
--------
>>> t = html_table("Result <x>", [("tau_q (s)", 0.1), ("status", "certified")])
>>> t.startswith('<table class="dobcert"><caption>Result &lt;x&gt;</caption>'), "<td " in t, t.count("<tr>")
(True, True, 2)
>>> html_value(0.123456789), html_value((0.1, 2)), html_value("a<b")
('0.123457', '[0.1, 2]', 'a&lt;b')
"""

from __future__ import annotations

import html
import numbers
from typing import Sequence

__all__ = ["html_table", "html_value"]


def html_value(value: object) -> str:
    """``value`` as escaped text: reals with 6 significant digits, intervals as [a, b]."""
    if isinstance(value, bool) or value is None:
        text = str(value)
    elif isinstance(value, numbers.Integral):
        text = str(int(value))
    elif isinstance(value, numbers.Real):
        text = f"{float(value):.6g}"
    elif isinstance(value, (tuple, list)) and len(value) == 2 and all(isinstance(v, numbers.Real) for v in value):
        return f"[{html_value(value[0])}, {html_value(value[1])}]"
    else:
        text = str(value)
    return html.escape(text)


def html_table(title: str, rows: Sequence[tuple[str, object]]) -> str:
    """An HTML table with caption ``title`` and one (name, value) row per pair, all escaped."""
    cell = 'style="text-align:left"'
    body = "".join(f"<tr><th {cell}>{html.escape(str(k))}</th><td {cell}>{html_value(v)}</td></tr>" for k, v in rows)
    return f'<table class="dobcert"><caption>{html.escape(title)}</caption><tbody>{body}</tbody></table>'
