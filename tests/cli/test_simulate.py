"""``dobcert simulate``: presets of the paper's figures, JSON, plots, sweep and errors."""

import json
import sys

import numpy as np
import pytest

from dobcert.cli import main

FAST = ["--t-final", "20", "--dt", "0.01"]   # exact discretisation: a coarse grid keeps stability verdicts


def strict_json(text):
    """json.loads that refuses NaN / Infinity tokens (the output must be strict JSON)."""
    def refuse(token):
        raise AssertionError(f"non-strict JSON token {token}")
    return json.loads(text, parse_constant=refuse)


def run_json(capsys, argv):
    assert main(["simulate", *argv, "--json"]) == 0
    return strict_json(capsys.readouterr().out)


def test_figure_2_json(capsys):
    # Joo 2024, Figs. 2–3 settings.
    out = run_json(capsys, ["--figure", "2", *FAST])
    runs = out["runs"]
    assert [r["tau_q"] for r in runs] == [0.1, 0.2, 0.3]
    assert all(r["stable"] and not r["diverged"] for r in runs)
    tails = [r["max_error_tail"] for r in runs]
    assert tails == sorted(tails)
    assert out["without_dob"]["stable"] and out["without_dob"]["max_error_tail"] > 5 * tails[-1]
    assert set(runs[0]) >= {"tau_q", "stable", "max_error_tail", "rms_error"}
    assert out["settings"]["disturbance"] == "1 + 0.5*sin(t)"


def test_figure_6_json_has_no_nan_or_inf(capsys):
    # Joo 2024, Fig. 6 as printed: every run diverges; its metrics become the string "inf".
    out = run_json(capsys, ["--figure", "6", *FAST])
    assert [r["tau_v"] for r in out["runs"]] == [0.04, 0.035, 0.03]
    assert all(not r["stable"] and r["diverged"] and r["max_error_tail"] == "inf" for r in out["runs"])
    assert out["without_dob"]["tau_v"] == 0.04 and out["without_dob"]["stable"]
    assert [w["tau_v"] for w in out["without_dob_per_tau_v"]] == [0.04, 0.035, 0.03]
    assert [s["tau_v"] for s in out["stable_tau_q"]] == [0.04, 0.035, 0.03]


def test_explicit_options_override_the_figure_preset(capsys):
    out = run_json(capsys, ["--figure", "6", "--tau-q", "0.1", *FAST])
    assert [r["stable"] for r in out["runs"]] == [False, False, True]


def test_text_output_and_expressions(capsys):
    assert main(["simulate", "--tau-q", "0.1", "--reference", "1 - exp(-t)", "--disturbance", "0.2*cos(2*t)",
                 "--plant", "g=2", "--plant", "F2=0,-2.5", *FAST]) == 0
    out = capsys.readouterr().out
    assert "y_r = 1 - exp(-t)" in out and "plant g = 2" in out and "stable" in out


@pytest.mark.parametrize("argv, fragment", [
    (["--tau-q", "0.1", "--disturbance", "sin(t"], "disturbance: bad expression 'sin(t'"),
    (["--tau-q", "0.1", "--reference", "open('x')"], "reference: bad expression"),
    (["--tau-q", "-1"], "--tau-q"),
    ([], "give at least one tau_q"),
    (["--tau-q", "0.1", "--plant", "g"], "--plant"),
    (["--sweep", "--tau-q", "0.1", "0.2", "0.3"], "two ends"),
])
def test_errors_are_one_line_and_exit_2(capsys, argv, fragment):
    assert main(["simulate", *argv]) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1


def test_sweep_json(capsys):
    out = run_json(capsys, ["--sweep", "--sweep-points", "4", "--dt", "0.005"])["sweep"]
    assert len(out["tau_q"]) == 4 and out["paper_exponent"] == 0.5
    assert 0 < out["slope"] < 2   # a finite measured slope (its value is checked in tests/systems/test_simulation.py)


def test_plot_is_written(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    path = tmp_path / "fig.png"
    assert main(["simulate", "--figure", "4", *FAST, "--plot", str(path)]) == 0
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    sweep = tmp_path / "sweep.png"
    assert main(["simulate", "--sweep", "--sweep-points", "3", "--dt", "0.01", "--plot", str(sweep)]) == 0
    assert sweep.stat().st_size > 0


def test_plot_without_matplotlib_exits_2(tmp_path, capsys, monkeypatch):
    # A None entry in sys.modules makes `import matplotlib...` raise ImportError.
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    path = tmp_path / "fig.png"
    assert main(["simulate", "--figure", "2", *FAST, "--plot", str(path)]) == 2
    err = capsys.readouterr().err
    assert "matplotlib" in err and "dobcert[plot]" in err and err.count("\n") == 1
    assert not path.exists()


def test_plot_axes_stay_readable_when_runs_diverge(paper_loop):
    """Linear axes for the stable Figs. 2–3 runs; a symmetric-log error axis when an
    unstable run outgrows the stable ones 4× (Fig. 6 settings at τ_q = 0.1); the time
    axis cut after the last stop when every run diverged (Fig. 6 as printed)."""
    pytest.importorskip("matplotlib")
    from dobcert.systems.plots import plot_simulation
    from dobcert.systems.simulation import simulate

    fig2 = [simulate(paper_loop, tq, 0.02, t_final=20.0, dt=1e-2) for tq in (0.1, 0.3)]
    assert [ax.get_yscale() for ax in plot_simulation(fig2).axes] == ["linear"] * 3   # outputs, errors, effort
    at_01 = [simulate(paper_loop, 0.1, tv, disturbance="0.5sin", t_final=20.0, dt=1e-2) for tv in (0.04, 0.03)]
    (ax,) = plot_simulation(at_01, panels=("errors",)).axes
    assert ax.get_yscale() == "symlog"
    printed = [simulate(paper_loop, 0.01, tv, disturbance="0.5sin", t_final=20.0, dt=1e-2) for tv in (0.04, 0.03)]
    (ax,) = plot_simulation(printed, panels=("errors",)).axes
    assert ax.get_xlim()[1] < 2.0 and "diverged" in ax.get_legend().get_texts()[0].get_text()


def test_the_simulation_column_follows_from_the_eigenvalues(capsys):
    """Issue 24, item 2: a run of an unstable loop is never "bounded" (it was "within bound").
    Fig. 6's settings at tau_q = 0.1: tau_v = 0.04, 0.035 unstable, 0.03 stable (docs/simulation.md)."""
    assert main(["simulate", "--figure", "6", "--tau-q", "0.1", *FAST]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines() if line.strip().startswith("0.1 ")]
    assert len(rows) == 3
    for row in rows:
        unstable, abscissa = row[2] == "UNSTABLE", float(row[3])
        assert unstable == (abscissa >= 0)
        label = " ".join(row[4:-3])   # the last three columns: max|e| tail, rms e, max|u|
        assert label in ("growing (unstable)", "bounded") or label.startswith("diverged at")
        assert (label == "bounded") == (not unstable), row
    out = run_json(capsys, ["--figure", "6", "--tau-q", "0.1", *FAST])
    assert [r["outcome"] for r in out["runs"]] == ["growing", "growing", "bounded"]


def test_control_effort_in_json_text_and_plot(capsys, tmp_path, paper_loop):
    """Issue 24, item 8: u's peak is in the JSON (run and without DOB), the table and the figure."""
    png = tmp_path / "sim.png"
    out = run_json(capsys, ["--tau-q", "0.1", "--plot", str(png), *FAST])
    from dobcert.systems.simulation import simulate

    r = simulate(paper_loop, 0.1, t_final=20.0, dt=0.01)
    assert out["runs"][0]["u_peak"] == r.u_peak == float(np.max(np.abs(r.u)))
    assert out["without_dob"]["u_peak"] == r.u_peak_without_dob
    assert png.stat().st_size > 0
    assert main(["simulate", "--tau-q", "0.1", *FAST]) == 0
    text = capsys.readouterr().out
    assert "max|u|" in text and f"{r.u_peak:.4g}" in text


def test_effort_panel_is_labelled(paper_loop):
    pytest.importorskip("matplotlib")
    from dobcert.systems.plots import plot_simulation
    from dobcert.systems.simulation import simulate

    fig = plot_simulation([simulate(paper_loop, 0.1, t_final=5.0, dt=0.01)])
    assert [ax.get_ylabel() for ax in fig.axes][-1] == "control effort u = C_v v"
    assert fig.axes[-1].get_xlabel() == "time t (s)"
