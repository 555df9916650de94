"""Issue 11's hostile inputs (tests/hostile.py), each run in-process against its promise.

Bad input: exit 2 and exactly one printable line on stderr, naming the file for
``verify``. A certificate that fails or does not cover the loop: exit 1 with a reason.
A valid one (also P rescaled by a power of two): exit 0. ``--json``: stdout is exactly
one JSON object with the documented keys.
"""

import json

import pytest

from dobcert.core.text import safe

from hostile import CASES, Work, assert_one_line_error, run_cli


@pytest.mark.parametrize("case", [c for c in CASES if c.bullet != "11 stdout"], ids=lambda c: c.name)
def test_hostile_input_keeps_its_promise(case, tmp_path):
    argv = case.build(Work(tmp_path))
    rc, out, err = run_cli(argv)
    if case.kind == "error":
        # verify errors name the file; config errors name the file too (or the flag for CLI misuse)
        file_arg = next((a for a in argv[1:] if "/" in str(a)), None)
        assert_one_line_error(rc, out, err, names=None if file_arg is None else safe(file_arg))
        assert out == ""
    elif case.kind == "clean":
        assert rc == case.expect, (rc, err)
        assert all(line.isprintable() for line in out.splitlines()), out
    elif case.kind == "json":
        assert rc == case.expect, (rc, err)
        obj = json.loads(out)  # exactly one JSON object, nothing else on stdout
        assert isinstance(obj, dict) and set(case.keys) <= set(obj)
    else:
        assert rc == case.expect, (rc, out, err)
        if rc == 1:
            assert any(line.startswith("reason") for line in out.splitlines()), out


def test_flag_errors_name_the_flag_not_the_internal_name():
    rc, out, err = run_cli(["analytic", "--tau-v-max", "-1"])
    assert_one_line_error(rc, out, err, names="--tau-v-max")
    assert "tau_v_max" not in err


def test_control_characters_in_keys_are_escaped(tmp_path):
    from hostile import PAPER, edit

    path = tmp_path / "loop.toml"
    path.write_text(edit(PAPER, "plant", '"a\\nb\\u001b[2Jc"', "1.0"), encoding="utf-8")
    rc, out, err = run_cli(["check", path])
    assert_one_line_error(rc, out, err, names=str(path))
    assert "\x1b" not in err and "a\\nb\\x1b[2Jc" in err


def test_solver_text_from_c_never_reaches_stdout(capfd):
    """Text printed by C code (as SCS prints its KKT warnings) is captured at the descriptor
    level into the attempt record; nothing reaches the process's stdout or stderr."""
    import ctypes

    from dobcert.lmi.solvers import captured_output

    libc = ctypes.CDLL(None)
    with captured_output() as text:
        libc.printf(b"KKT matrix has < n positive eigenvalues\n")  # buffered C stdio, flushed on exit
        libc.fputs(b"to stderr\n", ctypes.c_void_p.in_dll(libc, "stderr"))
    seen = capfd.readouterr()
    assert seen.out == "" and seen.err == ""
    assert "KKT matrix has < n positive eigenvalues" in "".join(text)
    assert "to stderr" in "".join(text)


AT_THE_LIMIT = [("controller", "H", "1e6"), ("plant", "g", "[1e-6, 1e6]"),
                pytest.param("controller", "D", "1e6", marks=pytest.mark.slow),
                pytest.param("unmodeled", "tau_max", "1e6", marks=pytest.mark.slow),
                pytest.param("unmodeled", "tau_max", "1e-12", marks=pytest.mark.slow)]


@pytest.mark.parametrize("section, key, value", AT_THE_LIMIT)
def test_a_config_check_accepts_crashes_no_other_command(section, key, value, tmp_path):
    """Magnitudes at the documented limit (MAX_MAGNITUDE, MIN_TAU_MAX): accepted by check, and
    every other command answers (0) or refuses in one line (2); none raises."""
    from hostile import PAPER, edit

    path = tmp_path / "loop.toml"
    path.write_text(edit(PAPER, section, key, value), encoding="utf-8")
    assert run_cli(["check", path])[0] == 0
    for argv in (["analytic", path], ["af", path], ["simulate", path, "--tau-q", "0.1", "--t-final", "1", "--dt", "0.01"]):
        rc, out, err = run_cli(argv)
        if rc == 2:
            assert_one_line_error(rc, out, err)
        else:
            assert rc == 0 and all(line.isprintable() for line in out.splitlines()), (argv, rc, err)
