"""The words of the reports follow from the numbers beside them (issue 24, items 1 and 4)."""

import pytest

from dobcert.core.text import format_number, format_plant
from dobcert.lmi.status import CellStatus
from dobcert.references.sampled import Witness
from dobcert.report.answers import bisect_next, condition_lines, format_witness
from dobcert.report.tables import bisection_table
from dobcert.search.comparison import Comparison, interval_ratios
from dobcert.search.results import BisectionResult, Cell, NotSolved


def _result(intervals, sampled, cells=()):
    comp = Comparison(None, "empty", tuple(sampled), 100, 0.0, 0.0)
    return BisectionResult("demo", "pdlf", (0.01, 10.0), 0.02, 0.01, tuple(intervals), tuple(cells), (), "complete",
                           3, 1.0, 0.1, 0.5, comp)


def _rows(table):
    cols = [list(c.cells) for c in table.columns]
    return {cols[0][i]: [col[i] for col in cols[1:]] for i in range(len(cols[0]))}


def test_a_union_gets_one_ratio_per_interval():
    """Two certified intervals inside two sampled ones: lo/sampled is lo_i / sampled_lo_i for each."""
    r = _result([(0.011, 0.019), (0.06, 10.0)], [(0.01, 0.02), (0.05, 10.0)])
    row = _rows(bisection_table([r]))["certified (pdlf)"]
    assert row[1] == f"{0.011 / 0.01:.4f}, {0.06 / 0.05:.4f}"
    assert row[2] == f"{0.019 / 0.02:.4f}, {1.0:.4f}"
    assert [p[0] for p in interval_ratios(r.intervals, r.comparison)] == pytest.approx([1.1, 1.2])
    assert [d["lower"] for d in r.to_dict()["interval_ratios"]] == pytest.approx([1.1, 1.2])


def test_an_empty_set_never_gets_a_ratio():
    rows = _rows(bisection_table([_result([], [])]))
    assert rows["certified (pdlf)"][:3] == ["none", "–", "–"]
    assert rows["sampled exact (necessary)"][:3] == ["none", "–", "–"]
    assert interval_ratios((), None) == ()


def test_an_interval_outside_every_sampled_one_has_no_ratio():
    row = _rows(bisection_table([_result([(0.011, 0.019)], [(0.05, 10.0)])]))["certified (pdlf)"]
    assert row[1:3] == ["–", "–"]


def test_the_witness_line_carries_the_witness_numbers():
    w = Witness(0.04, 0.02, {"g": 4.0, "F1": [], "F2": [0.0, -2.0], "G": []}, 1.4417)
    text = format_witness(w)
    assert text.startswith("g = 4, F2 = [0, -2] at tau_q = 0.04 s, tau_v = 0.02 s") and "+1.442 1/s (unstable)" in text
    assert "(stable)" in format_witness(Witness(0.1, 0.02, w.plant, -0.5))


def test_hints_only_when_nothing_is_certified():
    w = Witness(0.05, 0.02, {"g": 4.0, "F2": [0.0, -2.0]}, 0.3)
    refuted = _result([], [(0.0536, 10.0)], [Cell(0.04, 0.06, NotSolved.REFUTED, witness=w),
                                             Cell(0.06, 10.0, CellStatus.INCONCLUSIVE)])
    lines = bisect_next(refuted, "loop.toml")
    assert "1 of 2 cells hold an unstable sampled plant" in lines[1] and format_witness(w) in lines[2]
    assert "narrower range inside it" in lines[3]      # a sampled stable set exists: a narrower range may help
    assert any("dobcert bisect loop.toml --over tau-v --tau-q 0.04 0.06" in x for x in lines)
    assert bisect_next(_result([(0.06, 10.0)], [(0.0536, 10.0)])) == []


def test_plain_words_by_default_raw_margins_under_verbose():
    from dobcert.lmi.check import Condition

    conds = [Condition("curvature", -7.4e-16, float("-inf"), 0.0, 4, ""), Condition("decay", 1.6e-3, 6.4e-14, 0.0, 8, ""),
             Condition("pe", -1e-3, 1e-14, 0.0, 8, "")]
    plain = condition_lines(conds)
    assert len(plain) == 2 and not any("curvature" in x or "charged" in x for x in plain)
    assert "decreases at every vertex: yes" in plain[0] and "positive definite: NO" in plain[1]
    raw = condition_lines(conds, verbose=1)
    assert raw[0].startswith("margin curvature") and "charged to decay" in raw[0]


def test_numbers_in_text_have_six_significant_digits():
    assert format_number(-0.041669999999999985) == "-0.04167" and format_number(-0.0) == "0"
    assert format_plant({"g": 4.0, "F1": [], "F2": [0.0, -0.041669999999999985], "G": []}) == "g = 4, F2 = [0, -0.04167]"
