"""Progress on long runs (issue 24, item 3): a line on stderr when stderr is a terminal (a real
pseudo-terminal here), nothing at all on stderr when it is piped or under --json; the searches
report their steps through a callback, counted against their budget or total."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
from pathlib import Path
from types import SimpleNamespace

import pytest

import dobcert
from dobcert.core.progress import ProgressStep
from dobcert.lmi.status import CellStatus

ROOT = Path(__file__).resolve().parents[2]
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def _env() -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), TERM="xterm-256color")
    for k in ("NO_COLOR", "FORCE_COLOR", "TTY_COMPATIBLE", "TTY_INTERACTIVE", "COLUMNS", "LINES"):
        env.pop(k, None)
    return env


def _on_a_terminal(*argv: str) -> tuple[int, str, str]:
    """Run ``python -m dobcert ARGV`` with stderr on a pseudo-terminal (160 columns) and stdout
    on a pipe: (exit status, stdout, what the terminal received, escape sequences removed)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 160, 0, 0))
    p = subprocess.Popen([sys.executable, "-m", "dobcert", *argv], cwd=ROOT, env=_env(), stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    received = []
    try:
        while True:
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    chunk = os.read(master, 65536)
                except OSError:  # the child closed its end
                    break
                if not chunk:
                    break
                received.append(chunk)
            elif p.poll() is not None:
                break
        out = p.stdout.read().decode()
        p.wait(timeout=120)
    finally:
        os.close(master)
    return p.returncode, out, ANSI.sub("", b"".join(received).decode(errors="replace"))


def _piped(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dobcert", *argv], cwd=ROOT, env=_env(), capture_output=True,
                          text=True, timeout=120)


CELL = ("certify", "--tau-q", "0.1", "0.12")


def test_certify_shows_its_stages_on_a_terminal_and_prints_the_same_answer():
    code, out, terminal = _on_a_terminal(*CELL)
    assert code == 0 and out.startswith("status          certified")
    assert "sampling the cell for an unstable plant" in terminal and "solving the LMI for the whole box" in terminal
    assert re.search(r"\d:\d\d:\d\d", terminal), "the elapsed time is shown"
    assert "status" not in terminal, "the answer goes to stdout, not to the progress line"


def test_certify_piped_writes_nothing_to_stderr():
    p = _piped(*CELL)
    assert p.returncode == 0 and p.stdout.startswith("status          certified") and p.stderr == ""


def test_json_on_a_terminal_writes_nothing_to_the_terminal():
    code, out, terminal = _on_a_terminal(*CELL, "--json")
    assert code == 0 and '"status": "certified"' in out and terminal == ""


def test_bisect_shows_cells_solved_of_the_budget():
    code, out, terminal = _on_a_terminal("bisect", "--tau-min", "0.1", "--tau-max", "0.12", "--max-cells", "7")
    assert code == 0 and "certified (pdlf)" in out
    assert "pdlf: sampling spectra" in terminal
    assert re.search(r"pdlf cells solved .*\d of max 7", terminal), terminal[-2000:]


def _double(loop):
    """A certifier double (as in dobcert.search.margin's example): certified while g's upper end <= 4.75."""
    ok = loop.plant.g[0, 1] <= 4.75
    return SimpleNamespace(method="double", certify=lambda cell, tau_v_max=None: SimpleNamespace(
        tau_q=cell, tau_v_max=tau_v_max, status=CellStatus.CERTIFIED if ok else CellStatus.INFEASIBLE))


def test_margin_reports_every_sample_and_every_solve_of_its_budget():
    steps: list[ProgressStep] = []
    r = dobcert.stability_margin(dobcert.examples.paper(), (0.2, 0.3), certifier_factory=_double, rtol=1e-2,
                                 max_solves=5, progress=steps.append)
    samples = [s for s in steps if s.stage == "sampled box scales" and s.done]
    solves = [s for s in steps if s.stage == "LMI solves"]
    assert [s.done for s in samples] == list(range(1, len(samples) + 1))
    assert [s.done for s in solves] == list(range(1, r.n_solves + 1)) and r.n_solves == 5
    assert all(s.budget == 5 and s.total is None for s in solves)
    assert len(samples) + len(solves) == len(r.steps)   # one report per evaluation the result records
    assert solves[-1].count == "5 of max 5"


def test_partition_reports_each_sub_box_solve_within_its_budget():
    from dobcert.certificates.partition import PartitionCertifier

    steps: list[ProgressStep] = []
    cert = PartitionCertifier(dobcert.examples.paper(), "common", max_boxes=4).partition((0.1, 0.12),
                                                                                       progress=steps.append)
    assert [s.done for s in steps] == list(range(1, cert.n_solves + 1))
    assert all(s.budget == 7 for s in steps) and cert.n_solves <= 7


@pytest.mark.parametrize("kw, words", [(dict(done=-1), "done"), (dict(done=1, total=2, budget=3), "not both"),
                                       (dict(done=1, total=-2), "total")])
def test_a_bad_progress_step_is_refused(kw, words):
    with pytest.raises(ValueError, match=words):
        ProgressStep("x", **kw)


def test_the_progress_line_is_off_the_terminal_when_quiet():
    from dobcert.cli.progress import ProgressLine

    with ProgressLine(SimpleNamespace(json=True)) as line:
        line(ProgressStep("x", 1, total=2))
    assert not line.enabled


def test_map_shows_rows_of_the_total_on_a_terminal_and_nothing_under_json():
    argv = ("map", "--rows", "1", "--tau-q-range", "0.1", "0.12", "--workers", "1")
    code, out, terminal = _on_a_terminal(*argv)
    assert code == 0 and "map rows" in terminal and "0/1" in terminal
    code, out, terminal = _on_a_terminal(*argv, "--json")
    assert code == 0 and out.lstrip().startswith("{") and terminal == ""
