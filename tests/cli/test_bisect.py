"""`dobcert bisect`: the main job's command line (real Certifier unless said otherwise).

The acceptance run of issue 5 (`dobcert bisect --json` on the paper example) is
test_main_job_on_the_paper_example; the others check flags, errors and output shapes on
short ranges.
"""

import json
import subprocess
import sys

import pytest

import dobcert
from dobcert.cli import main
from dobcert.lmi.status import CellStatus
from dobcert.model.examples import config_path

from soundness import abscissa, boundary

STATUSES = {s.value for s in CellStatus} | {"refuted", "unresolved"}


def run_cli(capsys, *argv):
    code = main(["bisect", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_bad_key_in_config_names_file_and_key(tmp_path, capsys):
    bad = tmp_path / "loop.toml"
    bad.write_text(config_path("paper").read_text().replace("tau_max = 0.02", "tau_maxx = 0.02"))
    code, out, err = run_cli(capsys, str(bad))
    assert code == 2 and out == ""
    line = one_line(err)
    assert str(bad) in line and "tau_maxx" in line


def test_bad_key_exit_status_from_the_shell(tmp_path):
    bad = tmp_path / "loop.toml"
    bad.write_text(config_path("paper").read_text().replace("[qfilter]", "[qfilter]\nbogus = 1"))
    p = subprocess.run([sys.executable, "-m", "dobcert", "bisect", str(bad)], capture_output=True, text=True)
    assert p.returncode == 2 and p.stdout == ""
    line = one_line(p.stderr)
    assert "loop.toml" in line and "qfilter.bogus" in line


@pytest.mark.parametrize("argv, flag", [
    (["--tau-min", "1", "--tau-max", "0.5"], "--tau-min"),
    (["--tau-min", "1", "--tau-max", "1"], "--tau-min"),
    (["--tau-min", "-1"], "--tau-min"),
    (["--rtol", "0"], "--rtol"),
    (["--rtol", "-0.1"], "--rtol"),
    (["--max-cells", "0"], "--max-cells"),
    (["--deadline", "0"], "--deadline"),
    (["--tau-v-max", "-1"], "--tau-v-max"),
    (["--tau-q", "0.1", "0.2"], "--tau-q"),
    (["--over", "tau-v"], "--tau-q"),
    (["--over", "tau-v", "--tau-q", "0.2", "0.1"], "--tau-q"),
])
def test_bad_flags_are_one_line_naming_the_flag(capsys, argv, flag):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2 and out == ""
    assert flag in one_line(err)


def test_unknown_method_is_an_argparse_error(capsys):
    assert main(["bisect", "--method", "magic"]) == 2
    assert "--method" in one_line(capsys.readouterr().err)


def test_plot_without_matplotlib_is_one_clear_line(capsys, monkeypatch, tmp_path):
    # None in sys.modules makes `import matplotlib` raise ImportError, as when it is absent.
    for name in ("matplotlib", "matplotlib.figure", "matplotlib.pyplot"):
        monkeypatch.setitem(sys.modules, name, None)
    code, out, err = run_cli(capsys, "--plot", str(tmp_path / "x.png"))
    assert code == 2 and out == ""
    line = one_line(err)
    assert "matplotlib" in line and "pip install" in line
    assert not (tmp_path / "x.png").exists()


def test_json_on_a_short_range_has_the_documented_keys(capsys, tmp_path):
    pytest.importorskip("matplotlib")  # --plot needs the 'plot' extra (the 'test' extra includes it)
    png = tmp_path / "intervals.png"
    code, out, err = run_cli(capsys, "--tau-min", "0.1", "--tau-max", "0.3", "--json", "--plot", str(png))
    assert code == 0
    d = json.loads(out)
    for key in ("certified", "sampled_stable", "analytic", "method", "tau_v_max", "cells", "wall_time",
                "ratios", "unfinished", "stop_reason"):
        assert key in d
    assert d["method"] == "pdlf" and d["tau_v_max"] == 0.02 and d["tau_q_range"] == [0.1, 0.3]
    assert set(d["analytic"]) >= {"interval", "reason"}
    assert all(c["status"] in STATUSES and len(c["tau_q"]) == 2 for c in d["cells"])
    # [0.1, 0.3] lies inside the sampled stable set (Figs. 2-3: 0.1, 0.2, 0.3 stable) and
    # the pdlf certifier covers it; every certified interval lies inside a sampled one.
    assert d["sampled_stable"] == [[0.1, 0.3]]
    assert d["certified"] == [[0.1, 0.3]]
    assert png.stat().st_size > 0


def test_text_table_shows_every_answer(capsys):
    code, out, err = run_cli(capsys, "--tau-min", "0.1", "--tau-max", "0.3", "--method", "both")
    assert code == 0
    for row in ("certified (common)", "certified (pdlf)", "analytic (Theorem 2)", "sampled exact", "wall time"):
        assert row in out


def test_both_methods_json(capsys):
    code, out, _ = run_cli(capsys, "--tau-min", "0.1", "--tau-max", "0.3", "--method", "both", "--json")
    d = json.loads(out)
    assert d["method"] == "both" and set(d["runs"]) == {"common", "pdlf"}
    assert all(r["sampled_stable"] == d["sampled_stable"] for r in d["runs"].values())


def test_over_tau_v_answers_the_dual_question(capsys):
    """The largest certified tau_v_max for the cell [0.1, 0.2]; at that bound the sampled
    exact analysis (an independent necessary condition) must find the cell stable."""
    code, out, _ = run_cli(capsys, "--over", "tau-v", "--tau-q", "0.1", "0.2", "--json")
    assert code == 0
    d = json.loads(out)
    tv, failed = d["tau_v_max"], d["failed_at"]
    # the bracket is closed to the documented rtol (0.01) around the certified value
    assert tv is not None and failed is not None and tv < failed <= tv * (1 + d["rtol"])
    s = dobcert.sampled_stability(dobcert.examples.paper(), (0.1, 0.2), tau_v_max=tv)
    assert s.stable_intervals == [(0.1, 0.2)], s.witnesses
    # Independently of the run: a box vertex of the cell is unstable at τ_v = 1.05·sampled_limit
    # (the sampled limit is bisected to rtol = 0.01 and its witness re-checked), so no
    # certificate may reach it; and the run's sampled limit bounds its certified value.
    loop = dobcert.examples.paper()
    limit = d["sampled_limit"]
    assert limit is not None and limit > tv
    assert max(abscissa(loop, tq, 1.05 * limit, p) for p in loop.plant.vertices() for tq in (0.1, 0.2)) > 0


@pytest.mark.slow
def test_main_job_on_the_paper_example():
    """Issue 5's acceptance: `dobcert bisect --json` on the built-in paper example certifies
    one interval whose lower end is within 5 % of the sampled exact lower end and never below
    it, reaches the top of the default range [0.01, 10], and reports Theorem 2's interval as
    empty at tau_v_max = 0.02 with the reason."""
    p = subprocess.run([sys.executable, "-m", "dobcert", "bisect", "--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["tau_q_range"] == [0.01, 10.0] and d["tau_v_max"] == 0.02 and d["finished"]
    assert len(d["certified"]) == 1 and len(d["sampled_stable"]) == 1
    (lo, hi), (slo, shi) = d["certified"][0], d["sampled_stable"][0]
    tau_u, _ = boundary(dobcert.examples.paper(), 0.05, 0.06)  # eigenvalues, not the run's sampler
    assert tau_u < slo <= lo <= 1.05 * slo      # 5 %: the figure
    assert hi == shi == 10.0            # the top of the range
    assert d["analytic"]["interval"] is None and d["analytic"]["reason"]
    print(f"\ncertified [{lo:.5g}, {hi:g}], sampled [{slo:.5g}, {shi:g}], lower ratio {lo / slo:.4f}, "
          f"{d['n_solves']} solves, wall time {d['wall_time']:.2f} s; analytic: {d['analytic']['reason']}")


def test_nothing_certified_names_the_witness_and_the_next_questions(capsys, paper_loop):
    """Issue 24, item 1: at tau_v_max = 2 every cell of [0.01, 10] holds an unstable sampled plant.
    The empty sets get no ratio ("–", never 1); the text names a witness, whose instability the
    implementable realization (6)-(9) confirms independently of the descriptor form that found it,
    and the next questions (--over tau-v, margin); a narrower range cannot help (no stable sample)."""
    code, out, _ = run_cli(capsys, "--tau-v-max", "2")
    assert code == 0
    rows = {line.split("│")[1].strip(): [c.strip() for c in line.split("│")[2:-1]]
            for line in out.splitlines() if line.startswith("│")}
    assert rows["certified (pdlf)"][:3] == ["none", "–", "–"]
    assert rows["sampled exact (necessary)"][:3] == ["none", "–", "–"]
    assert "1" not in rows["sampled exact (necessary)"][1:3]
    assert "nothing certified in [0.01, 10] s" in out and "a narrower range will not help" in out
    assert "dobcert bisect --over tau-v --tau-q" in out and "dobcert margin --tau-q" in out
    code, js, _ = run_cli(capsys, "--tau-v-max", "2", "--json")
    d = json.loads(js)
    assert d["certified"] == [] and d["interval_ratios"] == [] and d["ratios"]["certified_lower"] is None
    w = min((c["witness"] for c in d["cells"]), key=lambda w: w["abscissa"])
    assert f"tau_q = {w['tau_q']:.4g} s" in out and "g = 4" in out  # the least unstable witness is printed
    loop = paper_loop.with_tau_v_max(2.0)
    exact = dobcert.model.loop.spectral_abscissa(dobcert.closed_loop(loop, w["tau_q"], w["tau_v"], w["plant"]))
    assert exact > 0 and exact == pytest.approx(w["abscissa"], rel=1e-6)


def test_a_certified_answer_gets_no_hints(capsys):
    code, out, _ = run_cli(capsys, "--tau-min", "0.1", "--tau-max", "0.12")
    assert code == 0 and "nothing certified" not in out and "next questions" not in out
