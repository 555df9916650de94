"""``dobcert recovery``'s refinement flags (dobcert/cli/recovery.py): bad input exits 2, naming the flag
on its last line (argparse prints its usage line first), before anything is solved."""

from __future__ import annotations

import pytest

from dobcert.cli import main


@pytest.mark.parametrize("argv,words", [
    (["--refine", "0"], "--refine"),
    (["--refine", "4", "--target", "1"], "--target"),
    (["--refine", "4", "--target", "nan"], "--target"),
    (["--refine", "4", "--sweep"], "--refine"),
])
def test_bad_refinement_flags_exit_2_naming_the_flag(argv, words, capsys):
    assert main(["recovery", "--tau-q", "0.1", "0.105", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and words in err[-1] and "Traceback" not in "\n".join(err), err
