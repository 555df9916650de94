"""`dobcert af` and `dobcert analytic`: JSON keys and values match the API, readable
text, and bad input gives one line and exit status 2."""

import json

import pytest

import dobcert
from dobcert.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_af_json_matches_api(capsys):
    code, out, _ = run(capsys, "af", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["g_intervals"] == [[0.0, "inf"]] and d["box_inside"] is True


def test_af_on_the_triple_config(capsys):
    path = str(dobcert.examples.config_path("triple"))
    code, out, _ = run(capsys, "af", path, "--json")
    d = json.loads(out)
    assert code == 0 and d["g_intervals"] == [[0.0, 9.0]] and d["box_inside"] is True
    code, out, _ = run(capsys, "af", path)
    assert code == 0 and "(0, 9)" in out and "box inside" in out


def test_analytic_json_keys_and_values(capsys):
    code, out, _ = run(capsys, "analytic", "--json")
    assert code == 0
    d = json.loads(out)
    for key in ("gammas", "delta", "interval", "reason"):
        assert key in d
    assert sorted(d["gammas"], key=int) == [str(i) for i in range(1, 13)]
    b = dobcert.analytic_bounds(dobcert.examples.paper())
    assert d["interval"] is None and d["reason"] == b.reason
    assert d["gammas"]["1"] == pytest.approx(b.gammas[1], rel=1e-15)
    assert d["tau_v_max_nonempty_below"] == pytest.approx(5.02e-8, rel=1e-3)


def test_analytic_tau_v_max_flag(capsys):
    code, out, _ = run(capsys, "analytic", "--tau-v-max", "1e-8", "--json")
    d = json.loads(out)
    b = dobcert.analytic_bounds(dobcert.examples.paper(), tau_v_max=1e-8)
    assert code == 0 and d["interval"] == pytest.approx(list(b.interval), rel=1e-15)
    assert d["reason"] == "all conditions hold"


def test_analytic_text_table(capsys):
    code, out, _ = run(capsys, "analytic")
    assert code == 0
    for word in ("gamma1", "gamma9", "delta range", "EMPTY", "interval", "reason: delta range empty"):
        assert word in out


def test_analytic_on_a_physical_loop_says_it_is_over_the_enclosure(capsys):
    """The DC motor in (J, b): the points are those of its rigorous enclosure, and both the
    JSON and the table's title say so."""
    path = str(dobcert.examples.config_path("dc_motor"))
    code, out, _ = run(capsys, "analytic", path, "--json")
    d = json.loads(out)
    b = dobcert.analytic_bounds(dobcert.examples.dc_motor())
    assert code == 0 and d["over"] == b.over and d["over"].startswith("normal-form box g in [0.833333, 1.25]")
    assert d["n_points"] == 25 and d["reason"] == b.reason
    code, out, _ = run(capsys, "analytic", path)
    assert code == 0 and "robust over 25 points of the normal-form box" in " ".join(out.split())


@pytest.mark.parametrize("argv", [["analytic", "--tau-v-max", "0"], ["analytic", "missing.toml"],
                                  ["af", "missing.toml"]])
def test_bad_input_is_one_line_and_status_2(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
