"""README.md stays true: its two set-up commands, its Python example runs as written, its python-control
section passes as a doctest."""

import doctest
import math
import os
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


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
    from dobcert.lmi.certificate import CertifyOptions

    n = CertifyOptions().box_from
    docs = README.parent / "docs"
    assert f"`CertifyOptions.box_from` ({n}) parameters on" in (docs / "theory.md").read_text(encoding="utf-8")
    assert f"(option `box_from`, {n})" in (docs / "design.md").read_text(encoding="utf-8")
    assert f"With {n} or more uncertain parameters, each cell first tries a **box certificate**" in \
        README.read_text(encoding="utf-8")
