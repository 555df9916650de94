"""The command line starts without the heavy libraries (structure only; the times are in
benchmarks/startup.py, never in a test).

``import dobcert`` loads no numerical library at all, ``dobcert --help`` and
``dobcert --version`` load no command module, and ``dobcert CMD --help`` loads that
command's module only, without sympy, scipy.signal, cvxpy, matplotlib, rich or dask.
Each check runs in a fresh interpreter and reads its ``sys.modules``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from dobcert.cli import COMMANDS, REGISTRY, Command

ROOT = Path(__file__).resolve().parents[2]

#: Loaded by a command only when it runs (or, for numpy and scipy, by `import dobcert` never).
HEAVY = ("sympy", "scipy.signal", "cvxpy", "matplotlib", "rich", "dask", "clarabel", "cvxopt")
#: Command modules that import another command's module (issue 27 moves what they share to
#: cli/common.py or report/; until then they are listed here, so that no new one appears).
SHARED: dict[str, set[str]] = {}


def _modules(code: str) -> tuple[set[str], str]:
    """The modules a fresh interpreter has loaded after ``code``, and what it printed."""
    probe = ("import sys, json, atexit; atexit.register(lambda: sys.__stderr__.write("
             "'\\nMODULES ' + json.dumps(sorted(sys.modules)) + '\\n')); ")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.run([sys.executable, "-c", probe + code], env=env, cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    line = [x for x in p.stderr.splitlines() if x.startswith("MODULES ")][-1]
    return set(json.loads(line[len("MODULES "):])), p.stdout


def _cli(*argv: str) -> str:
    return f"from dobcert.cli import main; raise SystemExit(main({list(argv)!r}))"


def test_the_probe_sees_a_heavy_import():
    """Not vacuous: the same probe does see sympy once Lemma 1's module is imported."""
    mods, _ = _modules("import dobcert.references.lemma1")
    assert "sympy" in mods and "numpy" in mods


def test_import_dobcert_loads_no_numerical_library():
    """Every public name is lazy (dobcert._LAZY), so `import dobcert` costs about nothing."""
    mods, _ = _modules("import dobcert")
    assert not {m for m in mods if m.split(".")[0] in ("numpy", "scipy")} | (mods & set(HEAVY))
    assert not [m for m in mods if m.startswith("dobcert.") and not m.startswith("dobcert.core")]


@pytest.mark.parametrize("argv", [("--help",), ("--version",)])
def test_top_level_help_and_version_load_no_command(argv):
    mods, out = _modules(_cli(*argv))
    assert not [m for m in mods if m in set(COMMANDS.values())]  # helpers (common, suggest) are not commands
    assert not mods & set(HEAVY) and "numpy" not in mods
    if argv == ("--help",):  # still every command, with its one-line help
        flat = " ".join(out.split())
        for name, cmd in REGISTRY.items():
            assert f"{name} {cmd.help}" in flat, name


@pytest.mark.parametrize("name", list(COMMANDS))
def test_command_help_loads_that_command_only(name):
    mods, out = _modules(_cli(name, "--help"))
    commands = {m for m in mods if m in set(COMMANDS.values())}
    assert commands == {COMMANDS[name]} | SHARED.get(name, set())
    assert not mods & set(HEAVY), sorted(mods & set(HEAVY))
    assert REGISTRY[name].help in " ".join(out.split())


@pytest.mark.parametrize("name", list(COMMANDS))
def test_the_registry_repeats_each_module_help(name):
    """The light registry and the module's own HELP (CONTRIBUTING.md's contract) agree."""
    mod = REGISTRY[name].load()
    assert REGISTRY[name].help == mod.HELP
    assert callable(mod.add_arguments) and callable(mod.run)


def test_a_command_is_checked_when_registered():
    with pytest.raises(ValueError):
        Command("dobcert.cli.x", "two\nlines")
    with pytest.raises(ValueError):
        Command("os.path", "not a command module")
