"""`dobcert map` on local processes: rows against the main job, the checkpoint, the plot.

The map is small (3 rows, tau_q in [0.04, 0.4], rtol 0.1) so each row is about a second.
Rows are compared with `dobcert.bisect` run in this process at the same tau_v_max (the
same algorithm in another process must give the same cells: Clarabel and the seeded
sampler are deterministic on one machine) and with the sampled exact set (a necessary
condition the certified set may never leave).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import dobcert
from dobcert.batch.jobs import CellRecord, JobRow, JobStatus, RunStats
from dobcert.batch.maps import MapResult
from dobcert.cli import main

ARGS = ["--tau-q-range", "0.04", "0.4", "--tau-v-range", "0.005", "0.03", "--rows", "3", "--rtol", "0.1"]
SAME = ("tau_v_max", "certified", "sampled_stable", "analytic", "status_counts", "status", "key")
ROOT = Path(__file__).resolve().parents[2]


def run_map(capsys, *argv):
    code = main(["map", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def same_rows(rows):
    return [{k: r[k] for k in SAME} for r in rows]


@pytest.fixture(scope="module")
def small_map(tmp_path_factory):
    d = tmp_path_factory.mktemp("map")
    ck, png = d / "ck.jsonl", d / "map.png"
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["map", *ARGS, "--workers", "1", "--json", "--checkpoint", str(ck), "--plot", str(png)])
    assert code == 0
    return json.loads(out.getvalue()), ck, png


def test_map_json_has_the_issue_keys_and_one_row_per_tau_v(small_map):
    m, _, _ = small_map
    assert {"rows", "wall_time", "workers"} <= set(m) and m["workers"] == 1
    tvs = [r["tau_v_max"] for r in m["rows"]]
    assert tvs[0] == 0.005 and tvs[-1] == 0.03
    assert math.isclose(tvs[1] ** 2, tvs[0] * tvs[2], rel_tol=1e-12)  # geometric
    for r in m["rows"]:
        assert {"tau_v_max", "certified", "sampled_stable", "analytic", "status_counts"} <= set(r)
        assert set(r["analytic"]) == {"interval", "reason"} and r["status"] == "done"
        assert r["rechecked"] == r["status_counts"].get("certified", 0)  # every certified cell re-verified here


def test_each_row_is_the_main_job_at_its_tau_v(small_map, paper_loop):
    m, _, _ = small_map
    for row in m["rows"]:  # in a worker process, against the main job in this process (serial)
        direct = dobcert.bisect(paper_loop.with_tau_v_max(row["tau_v_max"]), (0.04, 0.4), rtol=0.1)
        assert row["certified"] == [list(iv) for iv in direct.intervals]
        assert row["sampled_stable"] == [list(iv) for iv in direct.comparison.sampled_stable]
        assert row["status_counts"] == direct.to_dict()["status_counts"]
    # at tau_v_max = 0.03 the sampled boundary 0.0898 lies inside: not the whole range
    assert m["rows"][-1]["certified"][0][0] > 0.0898


def test_certified_never_leaves_the_sampled_stable_set(small_map):
    m, _, _ = small_map
    for r in m["rows"]:
        for lo, hi in r["certified"]:
            # sampled ends are known to sampled_stability's rtol 1e-3
            assert any(s_lo / (1 + 1e-3) <= lo and hi <= s_hi * (1 + 1e-3) for s_lo, s_hi in r["sampled_stable"])


def test_interrupted_run_resumes_without_redoing_finished_rows(small_map, tmp_path, capsys):
    m, ck, _ = small_map
    lines = ck.read_text().splitlines(keepends=True)
    assert len(lines) == 1 + 3  # header and one record per row
    cut = tmp_path / "cut.jsonl"
    cut.write_text("".join(lines[:3]) + lines[3][:200])  # two records and half of the third
    code, out, err = run_map(capsys, *ARGS, "--workers", "1", "--json", "--checkpoint", str(cut))
    again = json.loads(out)
    assert code == 0 and (again["ran"], again["resumed"]) == (1, 2)
    assert same_rows(again["rows"]) == same_rows(m["rows"])
    assert [r["resumed"] for r in again["rows"]].count(True) == 2
    # nothing is removed: the cut line is closed by a newline (and skipped when read), the redone row appended
    got = cut.read_text().splitlines()
    assert got[:4] == [ln.rstrip("\n") for ln in lines[:3]] + [lines[3][:200]]
    assert len(got) == 5 and json.loads(got[4])["key"]


def test_a_checkpoint_of_another_run_is_refused_in_one_line(small_map, capsys):
    _, ck, _ = small_map
    before = ck.read_bytes()
    code, out, err = run_map(capsys, *ARGS[:-3], "4", "--rtol", "0.1", "--checkpoint", str(ck))
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "another run" in err
    assert ck.read_bytes() == before


def test_plot_file_is_written(small_map):
    _, _, png = small_map
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_draws_each_kind_of_cell():
    from matplotlib.colors import to_rgba

    cells = (CellRecord(0.01, 0.05, "refuted", 0.02, 0.01), CellRecord(0.05, 0.1, "inconclusive"),
             CellRecord(0.1, 1.0, "certified"), CellRecord(1.0, 10.0, "certified"))
    rows = (JobRow("k1", "0.01", 0.01, JobStatus.DONE, ((0.1, 10.0),), ((0.06, 10.0),), cells=cells),
            JobRow("k2", "0.04", 0.04, JobStatus.UNRESOLVED, cells=(CellRecord(0.01, 10.0, "unresolved"),)))
    m = MapResult("demo", "pdlf", (0.01, 10.0), (0.01, 0.04), 0.01, rows, 1.0, 2, "local", RunStats(1, 0, 1, 1))
    fig = m.plot()
    ax = fig.axes[0]
    assert ax.get_xscale() == ax.get_yscale() == "log"
    faces = [p.get_facecolor() for p in ax.patches]
    assert faces.count(to_rgba("tab:green", 0.8)) == 2                      # the two certified cells
    assert sum(f[:3] == to_rgba("khaki")[:3] for f in faces) == 1           # the unresolved row
    assert sum(p.get_hatch() == "///" for p in ax.patches) == 1             # the inconclusive cell
    marks = [line for line in ax.lines if line.get_marker() == "x"]
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [0.02]         # the refuted cell's witness
    assert "unresolved" in repr(m) and "MapResult" in repr(m)


@pytest.mark.slow
def test_ctrl_c_then_the_same_command_resumes(tmp_path):
    """A real interrupt: SIGINT to the command once the first row is in the checkpoint."""
    ck = tmp_path / "ck.jsonl"
    cmd = [sys.executable, "-m", "dobcert", "map", *ARGS[:-3], "4", "--rtol", "0.1", "--workers", "1",
           "--json", "--checkpoint", str(ck)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and (not ck.exists() or len(ck.read_text().splitlines()) < 2):
            time.sleep(0.2)
        os.killpg(p.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group, workers included
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 130, err
    done_before = len(ck.read_text().splitlines()) - 1
    assert 1 <= done_before < 4
    q = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert q.returncode == 0, q.stderr
    res = json.loads(q.stdout)
    assert res["resumed"] == done_before and res["ran"] == 4 - done_before
    assert [r["status"] for r in res["rows"]] == ["done"] * 4


def test_sweep_prints_one_json_line_per_config_equal_to_the_main_job(tmp_path, capsys):
    from dobcert.model.config import load

    paper = ROOT / "dobcert" / "model" / "examples" / "paper.toml"
    slower = tmp_path / "slower_actuator.toml"
    slower.write_text(paper.read_text().replace("tau_max = 0.02", "tau_max = 0.03"))
    assert slower.read_text() != paper.read_text()
    code = main(["sweep", str(paper), str(slower), "--tau-q-range", "0.04", "0.4", "--rtol", "0.1", "--workers", "2",
                 "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = [json.loads(line) for line in out.splitlines()]
    assert [d["config"] for d in lines] == [str(paper), str(slower)]
    for d, path in zip(lines, (paper, slower)):
        direct = dobcert.bisect(load(path), (0.04, 0.4), rtol=0.1)  # in this process, at the file's tau_max
        assert d["tau_v_max"] == direct.tau_v_max
        assert d["certified"] == [list(iv) for iv in direct.intervals]
        assert d["rechecked"] == d["status_counts"]["certified"] and d["demoted"] == 0
        assert 0 < d["coverage"] <= 1 + 1e-3  # certified inside the sampled set (its ends known to 1e-3)
    # the slower actuator certifies less: the sampled boundary 0.0898 lies inside the range at 0.03
    assert lines[1]["certified"][0][0] > lines[0]["certified"][0][0]


def test_sweep_with_a_bad_config_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "dobcert" / "model" / "examples" / "paper.toml").read_text().replace("g  = [1.0, 4.0]",
                                                                                             "g  = [-1.0, 4.0]"))
    code = main(["sweep", str(bad), "--workers", "1"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "bad.toml" in err


def test_sweep_plot_is_written_and_an_unwritable_path_is_exit_2(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    paper = ROOT / "dobcert" / "model" / "examples" / "paper.toml"
    png = tmp_path / "sweep.png"
    args = ["sweep", str(paper), "--tau-q-range", "0.1", "0.2", "--rtol", "0.5", "--workers", "1"]
    assert main([*args, "--plot", str(png)]) == 0
    assert png.stat().st_size > 0 and f"plot written to {png}" in capsys.readouterr().out
    assert main([*args, "--plot", str(tmp_path / "no-such-dir" / "s.png")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--plot" in err
