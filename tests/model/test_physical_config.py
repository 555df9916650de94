"""``[parameters]`` configs (dobcert/model/physical_config.py), with a num/den or a normal-form
``[plant]``: bad input is one line naming the file and the key, exit status 2."""

import pytest

from dobcert.cli import main
from dobcert.model.examples import config_path

from .test_physical import BAD as TF_BAD
from .test_physical import GOOD as TF_GOOD

NF = 'nu = 2\ng = "1/J"\nF2 = [0.0, "-b/J"]'
TF = 'num = [1.0]\nden = ["J", "b", 0.0]'


def _text():
    text = config_path("dc_motor").read_text()
    assert TF in text
    return text.replace(TF, NF)


NF_BAD = [
    ('g = "1/J"', 'g = "1/q"', "plant.g", "unknown name 'q'"),
    ('g = "1/J"', 'g = "-1/J"', "plant.g", "must be positive"),
    ('g = "1/J"', 'g = [0.8, 1.2]', "plant.g", "declare a parameter"),
    ('"-b/J"]', '"-b/(J - 1)"]', "plant.F2[1]", "contains 0"),
    ('"-b/J"]', '"-b/J(1)"]', "plant.F2[1]", "got a call"),
    ('F2 = [0.0, "-b/J"]', 'F2 = ["-b/J"]', "plant.F2", "length nu = 2"),
    ('F2 = [0.0, "-b/J"]', 'F2 = [0.0, "-b/J"]\nF1 = ["J"]\nG = [1.0]\nS = [["-J"]]', "plant.S[0][0]",
     "S must be numbers"),
    ('F2 = [0.0, "-b/J"]', 'F2 = [0.0, "-b/J"]\nnum = [1.0]', "plant.F2", "cannot be mixed"),
    ('F2 = [0.0, "-b/J"]', 'F2 = [0.0, "-b/J"]\nA = 1', "plant.A", "unknown key"),
    ('F2 = [0.0, "-b/J"]', '', "plant.F2", "required key"),
    ("nu = 2", 'nu = "2"', "plant.nu", "must be an integer"),
    ('"-b/J"]', '0.0]', "parameters.b", "declared but the plant does not use it"),
]


@pytest.mark.parametrize("good,old,new,field,words", [(TF_GOOD, *row) for row in TF_BAD] +
                         [(_text(), *row) for row in NF_BAD])
def test_bad_physical_configs_are_one_line_exit_2(tmp_path, capsys, good, old, new, field, words):
    assert old in good
    path = tmp_path / "motor.toml"
    path.write_text(good.replace(old, new, 1))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.count(f"{path}: {field}:") == 1, err
    assert words in err, err


def test_good_normal_form_config_and_expressions_without_parameters(tmp_path, capsys):
    path = tmp_path / "motor.toml"
    path.write_text(_text())
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "J in [0.8, 1.2], b in [0.05, 0.2]" in out and "enclosure       g in [0.833333, 1.25]" in out
    text = _text()
    plain = text.replace(text[text.index("[parameters]"):text.index("[plant]")], "")
    path.write_text(plain.replace("J = 1.0\nb = 0.1", "g = 1.0\nF2 = [0.0, -0.1]"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: plant.g:" in err and "needs a [parameters] table" in err
