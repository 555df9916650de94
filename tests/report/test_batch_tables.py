"""Every table the CLI prints is built in ``dobcert.report`` (issue 27): the CLI only prints.

The command modules import no ``rich.table``; the report functions render what the result
objects hold (Lemma 1's intervals and determinants, Theorem 2's interval and reason).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from rich.console import Console

import dobcert

CLI = Path(__file__).resolve().parents[2] / "dobcert" / "cli"


def _text(table) -> str:
    console = Console(width=200, record=True, soft_wrap=False)
    console.print(table)
    return console.export_text()


@pytest.mark.parametrize("path", sorted(CLI.glob("*.py")), ids=lambda p: p.name)
def test_cli_builds_no_table(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)} | \
        {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert "rich.table" not in imported


def test_af_table_shows_lemma1():
    from dobcert.references.lemma1 import af_exact
    from dobcert.report.reference_tables import af_table

    loop = dobcert.examples.triple()
    af = af_exact(loop)
    text = _text(af_table(af, loop.name))
    assert f"{loop.name}: Lemma 1" in text
    for lo, hi in af.g_intervals:
        assert f"({lo:.10g}, {hi:.10g})" in text
    assert len(af.minors) >= 1 and all(f"Delta_{i}(g)" in text for i in range(1, len(af.minors) + 1))
    assert ("yes" if af.box_inside else "NO") in text.split("box inside (Theorem 1)")[1].splitlines()[0]


def test_analytic_table_shows_theorem2():
    from dobcert.references.theorem2 import analytic_bounds
    from dobcert.report.reference_tables import analytic_table

    loop = dobcert.examples.paper()
    b = analytic_bounds(loop, tau_v_max=1e-8)  # small enough that the interval is non-empty
    assert b.interval is not None
    text = _text(analytic_table(b, 0.5, loop.name))
    assert f"({b.interval[0]:.6g}, {b.interval[1]:.6g})" in text
    assert f"reason: {b.reason}"[:60] in text
    assert all(f"gamma{i} " in text for i in range(1, 13))


def test_union_and_status_text():
    from dobcert.batch.jobs import JobStatus
    from dobcert.report.batch_tables import row_status, union_text

    assert union_text([(0.054907, 1.0)]) == "[0.05491, 1]"
    assert union_text(()) == "empty"

    class Row:  # the three fields row_status reads
        status, resumed, note = JobStatus.DONE, True, "from a neighbour"

    assert row_status(Row) == "done (resumed): from a neighbour"
