"""Issues 11 and 28's hostile inputs (tests/hostile.py), each run in-process against its promise.

Bad input: exit 2 and exactly one printable line on stderr, naming the file for
``verify``. A certificate that fails or does not cover the loop: exit 1 with a reason.
A valid one (also P rescaled by a power of two): exit 0. ``--json``: stdout is exactly
one JSON object with the documented keys.
"""

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dobcert.core.text import safe

from hostile import CASES, CASES_28, RECOVERY_CASES, Work, assert_one_line_error, run_cli

ALL_CASES = [c for c in CASES if c.bullet != "11 stdout"] + CASES_28 + \
    [pytest.param(c, marks=pytest.mark.slow) for c in RECOVERY_CASES]  # their base certificate takes ~20 s


@pytest.mark.parametrize("case", ALL_CASES, ids=lambda c: c.name)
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


# ----------------------------------------------------------------------------- issue 28: files and the API


def test_a_failed_write_leaves_no_half_file(tmp_path):
    """A write that fails midway (ENOSPC, as on /dev/full) leaves the old file as it was and no
    temporary file; a target that is a FIFO or device is refused by the writer itself."""
    import errno
    import os

    from dobcert.core.files import write_atomic

    target = tmp_path / "c.json"
    target.write_text("old certificate\n")

    def half(tmp):
        with open(tmp, "w") as fh:
            fh.write("{\"format\": ")  # half a certificate, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError, match="No space"):
        write_atomic(target, half)
    assert target.read_text() == "old certificate\n" and os.listdir(tmp_path) == ["c.json"]
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(OSError, match="not a regular file"):
        write_atomic(fifo, lambda tmp: open(tmp, "w").write("x"))
    assert sorted(os.listdir(tmp_path)) == ["c.json", "fifo"]


def test_out_through_a_symlink_replaces_the_target_not_the_link(tmp_path):
    from dobcert.core.files import write_atomic

    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    write_atomic(link, lambda tmp: open(tmp, "w").write("new"))
    assert link.is_symlink() and real.read_text() == "new"


def test_margin_accepts_a_point_cell():
    """``--help`` says 0 < A <= B: a point cell is a cell. With a stand-in certifier (certified
    while g's upper end is <= 4.75, as in the module's doctest) the margin is found on it."""
    from types import SimpleNamespace

    import dobcert
    from dobcert.lmi.status import CellStatus
    from dobcert.search.margin import stability_margin

    def factory(loop):
        ok = loop.plant.g[0, 1] <= 4.75
        return SimpleNamespace(method="double", certify=lambda cell, tau_v_max=None: SimpleNamespace(
            tau_q=cell, tau_v_max=tau_v_max, status=CellStatus.CERTIFIED if ok else CellStatus.INFEASIBLE))

    r = stability_margin(dobcert.examples.paper(), (0.25, 0.25), certifier_factory=factory, rtol=1e-3)
    assert r.tau_q == (0.25, 0.25) and 1.5 * (1 - 1e-3) <= r.certified_scale <= 1.5  # g_hi = 2.5 + 1.5 k <= 4.75


def test_margin_on_an_unstable_centre_answers_without_solving():
    """At tau_q = 0.01 the paper loop is unstable at the box centre (Fig. 4 region): no scale can
    be certified, and the answer says so at k = 0 with that witness, without an LMI solve."""
    import dobcert
    from dobcert.references.sampled import worst_abscissa
    from dobcert.search.margin import MarginStatus, stability_margin

    loop = dobcert.examples.paper()
    r = stability_margin(loop, (0.01, 0.012), certifier_factory=lambda lp: pytest.fail("no solve is needed"))
    assert r.status is MarginStatus.NOTHING_CERTIFIED and r.refuted_scale == 0.0 and r.ratio is None
    # the witness is the centre plant, and its abscissa is the independent eigenvalue computation's
    assert r.witness.plant == loop.plant.center().to_dict()
    again = worst_abscissa(loop, r.witness.tau_q, tau_v_max=0.02, plants=[loop.plant.center()])
    assert again.abscissa > 0


def _loop_parts():
    import control

    from dobcert.model.transfer import UncertainTF

    s = control.tf("s")
    return (UncertainTF(num=[[1, 4]], den=[1, [2, 3], 0]), 1 / (s**2 + 3 * s), control.tf(3, 1),
            1 / (s + 1) ** 2, 1 / (s + 1) ** 2)


def test_api_refuses_wrong_types_with_dobcert_errors():
    """python-control objects as coefficients, a non-loop given to to_control, a bool as tau_max,
    an overflowing tau_q: each a dobcert error (ValueError or TypeError) naming the argument."""
    import control

    import dobcert
    from dobcert.core.exceptions import DobcertError
    from dobcert.model.transfer import UncertainTF
    from dobcert.systems.control import from_control, to_control

    s = control.tf("s")
    with pytest.raises(DobcertError, match=r"plant\.num\[0\]"):
        UncertainTF(num=[s], den=[1, 2, 0])
    with pytest.raises(DobcertError, match=r"plant\.den"):
        UncertainTF(num=[1], den=control.tf([1], [1, 2]))
    for bad in ("paper", None, 1 / (s + 1)):
        with pytest.raises(TypeError, match="loop: must be a DOBLoop"):
            to_control(bad, tau_q=0.1)
    with pytest.raises(DobcertError, match="unmodeled.tau_max"):
        from_control(*_loop_parts(), tau_max=True)
    loop = dobcert.examples.paper()
    for tau in (1e-300, 1e-100, 1e300):
        with pytest.raises(ValueError, match="tau_q"):
            to_control(loop, tau_q=tau)
    # at the limits the realization is finite (the limit is where the model's numbers stay representable)
    import numpy as np

    for tau in (1e-12, 1e6):
        A = to_control(loop, tau_q=tau).A
        assert np.all(np.isfinite(A))




NAMES = st.one_of(st.text(max_size=250), st.sampled_from(['say "hi"', "back\\slash", "new\nline", "tab\there",
                                                        "'''triple", 'x = 1\n[plant]', "\u00fc\u540d", "\x1b[2J"]))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=NAMES, tau_max=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(1e-12, 1e6),
                                     st.booleans()),
       gain=st.floats(1.0, 1e9))
def test_to_toml_round_trips_or_the_loop_is_refused(name, tau_max, gain):
    """Any name, tau_max and controller gain: from_control refuses the loop with a dobcert error
    naming the field, or to_toml() refuses a number a config cannot hold (naming it), or the
    text loads back to the same loop (fingerprint and name)."""
    import control

    from dobcert.core.exceptions import DobcertError, ModelError
    from dobcert.model.config import loads
    from dobcert.systems.control import from_control

    plant, nominal, _, qf, um = _loop_parts()
    try:
        loop = from_control(plant, nominal, control.tf(gain, 1), qf, um, tau_max=tau_max, name=name)
    except DobcertError as exc:
        assert exc.field.split(".")[0] in ("name", "unmodeled", "controller"), exc
        return
    try:
        text = loop.to_toml()
    except ModelError as exc:
        assert exc.field.startswith("controller.") and gain > 1e6, exc
        return
    back = loads(text)
    assert back.name == loop.name and back.fingerprint() == loop.fingerprint()
