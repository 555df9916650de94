"""README.md stays true: its two set-up commands, its Python example runs as written, its python-control
section passes as a doctest."""

import doctest
import math
import os
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_opens_with_the_two_commands():
    text = README.read_text(encoding="utf-8")
    block = re.match(r"```sh\n(.*?)```", text, re.S)
    assert block, "README.md must start with the set-up commands"
    lines = [line for line in block.group(1).splitlines() if line.strip()]
    assert lines == ["pip install . && dobcert bisect", "pip install '.[test]' && python -m pytest -m \"not slow\""]
    ci = (README.parent / ".ci" / "run").read_text(encoding="utf-8")
    assert lines[1] in ci, ".ci/run must run exactly the README's test command"


@pytest.mark.slow
def test_python_example_runs_and_its_comments_hold(tmp_path):
    text = README.read_text(encoding="utf-8")
    code = re.search(r"## Python API\n\n```python\n(.*?)```", text, re.S).group(1)
    cwd = os.getcwd()
    os.chdir(tmp_path)  # the example writes cell.json
    try:
        ns: dict = {}
        exec(compile(code, "README.md", "exec"), ns)
    finally:
        os.chdir(cwd)
    # The values the README's comments state (paper example, tau_v_max = 0.02):
    (lo, hi), = ns["res"].intervals
    assert math.isclose(lo, 0.05376, rel_tol=1e-3) and hi == 10.0
    assert ns["cert"].status.value == "certified"
    assert (tmp_path / "cell.json").is_file()


@pytest.mark.slow
def test_python_control_section_is_a_passing_doctest(tmp_path):
    pytest.importorskip("control")
    text = README.read_text(encoding="utf-8")
    code = re.search(r"## From python-control\n.*?```pycon\n(.*?)```", text, re.S).group(1)
    test = doctest.DocTestParser().get_doctest(code, {}, "README.md: From python-control", "README.md", 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    cwd = os.getcwd()
    os.chdir(tmp_path)  # the example writes my_loop.toml
    try:
        runner.run(test)
    finally:
        os.chdir(cwd)
    result = runner.summarize(verbose=False)
    assert result.attempted >= 10 and result.failed == 0


def test_the_docs_give_the_box_programs_threshold_the_code_uses():
    """Issue 22, item 5: theory.md §5 said the box program starts at 8 parameters while the code used 6."""
    from dobcert.certificates.certifier import CertifyOptions

    n = CertifyOptions().box_from
    docs = README.parent / "docs"
    assert f"`CertifyOptions.box_from` ({n}) parameters on" in (docs / "theory.md").read_text(encoding="utf-8")
    assert f"(option `box_from`, {n})" in (docs / "design.md").read_text(encoding="utf-8")
    assert f"With {n} or more uncertain parameters, each cell first tries a **box certificate**" in \
        README.read_text(encoding="utf-8")


def _block_after(text: str, prompt: str) -> list[str]:
    block = re.search(r"```\n\$ " + re.escape(prompt) + r"\n(.*?)```", text, re.S)
    assert block, f"README has no block for `{prompt}`"
    return [line for line in block.group(1).splitlines() if line.strip() and line != "..."]


def test_the_empty_answer_block_is_the_real_output(capsys):
    """README's `dobcert bisect --tau-v-max 2` lines (after the elided table) are printed as written:
    seeded sampling, no solve, so they reproduce digit for digit."""
    from dobcert.cli import main

    lines = _block_after(README.read_text(encoding="utf-8"), "dobcert bisect --tau-v-max 2")
    assert main(["bisect", "--tau-v-max", "2"]) == 0
    out = [line.rstrip() for line in capsys.readouterr().out.splitlines()]
    start = out.index(lines[0])
    assert out[start:start + len(lines)] == lines


def test_the_refuted_cell_sentence_is_the_real_output(capsys):
    from dobcert.cli import main

    assert main(["certify", "--tau-q", "0.04", "0.05"]) == 1
    out = capsys.readouterr().out
    assert "witness         g = 4, F2 = [0, -2] at tau_q = 0.04 s, tau_v = 0.02 s: closed-loop spectral abscissa " \
           "+1.442 1/s (unstable)" in out
    text = " ".join(README.read_text(encoding="utf-8").split())
    assert "g = 4, F2 = [0, -2] at τ_q = 0.04 s, τ_v = 0.02 s has abscissa +1.442 1/s" in text


def _own_loop(tmp_path, monkeypatch) -> str:
    """Write the walkthrough's TOML block to my_motor.toml in a temporary directory and go there."""
    section = re.search(r"## Your own loop\n(.*?)\n## ", README.read_text(encoding="utf-8"), re.S).group(1)
    (tmp_path / "my_motor.toml").write_text(re.search(r"```toml\n(.*?)```", section, re.S).group(1), encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    return section


def _shown_lines_match(section: str, prompt: str, out: list[str]) -> None:
    """Every line README shows for ``prompt`` is printed: whole lines in order, or, ending in ' ...', a line's start."""
    lines = [line for line in _block_after(section, prompt) if not line.endswith(" ...")]
    start = out.index(lines[0])
    assert out[start:start + len(lines)] == lines
    for line in _block_after(section, prompt):
        if line.endswith(" ..."):
            assert any(o.startswith(line[:-4]) for o in out), line


def test_own_loop_walkthrough_check_and_certify_print_what_readme_shows(tmp_path, monkeypatch, capsys):
    """Issue 24, item 6: a transfer-function plant and a PID, from TOML to a certified cell."""
    from dobcert.cli import main

    section = _own_loop(tmp_path, monkeypatch)
    for argv, code in ((["check", "my_motor.toml"], 0), (["certify", "my_motor.toml", "--tau-q", "0.1", "0.12"], 0)):
        assert main(argv) == code
        out = [line.rstrip() for line in capsys.readouterr().out.splitlines()]
        _shown_lines_match(section, "dobcert " + " ".join(argv), out)


@pytest.mark.slow
def test_own_loop_walkthrough_bisect_prints_the_interval_readme_states(tmp_path, monkeypatch, capsys):
    from dobcert.cli import main

    section = _own_loop(tmp_path, monkeypatch)
    argv = ["bisect", "my_motor.toml", "--tau-min", "0.05", "--tau-max", "0.2"]
    assert main(argv) == 0
    out = [line.rstrip() for line in capsys.readouterr().out.splitlines()]
    for line in _block_after(section, "dobcert " + " ".join(argv)):
        assert any(o.startswith(line[:-4]) for o in out), line
    text = " ".join(section.split())
    assert "Every τ_q in [0.05663, 0.2] s is certified" in text and "boundary is 0.05647 s" in text
