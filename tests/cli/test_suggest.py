"""A mistyped flag gets the closest valid one of that command, as a mistyped command does (issue 24, item 5)."""

import pytest

from dobcert.cli import main


@pytest.mark.parametrize("argv, flag", [
    (["bisect", "--tau-mn", "0.1"], "--tau-min"),
    (["bisect", "--rtl=0.1"], "--rtol"),
    (["certify", "--tau-q", "0.1", "0.2", "--jsn"], "--json"),
    (["simulate", "--tau-q", "0.1", "--t-finl", "2"], "--t-final"),
])
def test_a_flag_typo_names_the_closest_flag_and_exits_2(capsys, argv, flag):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert f"did you mean {flag}?" in err


def test_the_suggestion_is_a_flag_of_the_command_typed(capsys):
    """--tau-q-rnge is close to map's --tau-q-range; bisect has no such flag, so it is not suggested there."""
    assert main(["map", "--tau-q-rnge", "0.1", "0.2"]) == 2
    assert "did you mean --tau-q-range?" in capsys.readouterr().err
    assert main(["bisect", "--tau-q-rnge", "0.1", "0.2"]) == 2
    assert "--tau-q-range" not in capsys.readouterr().err


def test_nothing_close_gets_no_suggestion(capsys):
    assert main(["bisect", "--zzzzzz"]) == 2
    err = capsys.readouterr().err
    assert "unrecognized arguments: --zzzzzz" in err and "did you mean" not in err
