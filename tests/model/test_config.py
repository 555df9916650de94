"""TOML configs: the documented layout, round trips, and errors naming file and key."""

import subprocess
import sys

import pytest

import dobcert
from dobcert.core.exceptions import ConfigError
from dobcert.model.config import dumps, loads
from dobcert.model.examples import BUILTIN, config_path

LAYOUT = '''
name = "paper example"
[plant]
nu = 2
g  = [1.0, 4.0]
F1 = []
F2 = [0.0, [-3.0, -2.0]]
G  = []
S  = []
[plant.actual]
g = 4.0
F2 = [0.0, -2.0]
[nominal]
g = 1.0
F1 = []
F2 = [0.0, -3.0]
G = []
S = []
[controller]
D = 3.0
H = 3.0
[qfilter]
a = [1.0, 2.0]
c = [1.0]
[unmodeled]
A = [[0.0, 1.0], [-1.0, -2.0]]
B = [0.0, 1.0]
C = [1.0, 0.0]
tau_max = 0.02
'''


def test_issue_layout_is_the_builtin_paper_example():
    """The layout printed in issue 2 parses to the same matrices as examples.paper()."""
    assert loads(LAYOUT).fingerprint() == dobcert.examples.paper().fingerprint()


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_builtin_examples_round_trip(name, tmp_path):
    loop = BUILTIN[name]()
    path = tmp_path / f"{name}.toml"
    path.write_text(dumps(loop))
    again = dobcert.load(path)
    assert again.fingerprint() == loop.fingerprint()
    assert again.source == str(path)
    assert dobcert.load(config_path(name)).fingerprint() == loop.fingerprint()


def test_config_error_names_file_and_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(LAYOUT.replace("g  = [1.0, 4.0]", "g  = [1.0, -4.0]"))
    with pytest.raises(ConfigError) as info:
        dobcert.load(bad)
    assert str(info.value).startswith(f"{bad}: plant.g:")


def test_toml_syntax_error(tmp_path):
    bad = tmp_path / "syntax.toml"
    bad.write_text("[plant\nnu = 2\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        dobcert.load(bad)


def test_missing_file():
    with pytest.raises(ConfigError, match="cannot read"):
        dobcert.load("/nonexistent/loop.toml")


@pytest.mark.parametrize("argv", [["BAD"], ["check", "BAD"], ["bisect", "BAD"]])
def test_cli_bad_config_prints_one_line_and_exits_2(tmp_path, argv):
    bad = tmp_path / "bad.toml"
    bad.write_text(LAYOUT.replace("tau_max = 0.02", "tau_max = -1.0"))
    argv = [str(bad) if a == "BAD" else a for a in argv]
    proc = subprocess.run([sys.executable, "-m", "dobcert", *argv], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert str(bad) in lines[0] and "unmodeled.tau_max" in lines[0]
    assert "Traceback" not in proc.stderr


def test_cli_check_json():
    import json

    proc = subprocess.run([sys.executable, "-m", "dobcert", "check", "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["dimensions"]["states"] == 8 and out["vertices"] == 4
