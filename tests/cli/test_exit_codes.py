"""Exit codes of every CLI command (EXIT_CODES: 0 success, 1 a negative answer, 2 bad input),
and `dobcert verify` on each class of tampered certificate file.

A tampered file must never verify (exit 0). It exits 1 when it is a readable certificate
that does not hold for the loop, and 2 when it is not a readable certificate at all or
belongs to another loop (`VerificationError`, a `DobcertError`).
"""

import dataclasses
import json

import numpy as np
import pytest

import dobcert
from dobcert.certificates.certifier import Certifier
from dobcert.cli import COMMANDS, main
from dobcert.model.examples import config_path
from dobcert.model.loop import PlantBox


@pytest.fixture(scope="module")
def cert_file(tmp_path_factory, paper_loop):
    cert = Certifier(paper_loop, "pdlf").certify((0.1, 0.12))
    assert cert.status.value == "certified"
    return cert.to_json(tmp_path_factory.mktemp("cert") / "c.json")


def test_the_table_covers_every_command():
    """If a command is added, it must be added to the exit-code table below."""
    assert set(COMMANDS) == {argv[0] for argv, _ in GOOD} == {argv[0] for argv, _ in BAD}


#: (argv, expected exit) on the paper example; short runs.
GOOD = [
    (["check"], 0),
    (["analytic"], 0),
    (["af"], 0),
    (["bisect", "--tau-min", "0.1", "--tau-max", "0.12"], 0),
    (["certify", "--tau-q", "0.1", "0.12"], 0),
    (["certify", "--tau-q", "0.1", "0.12", "--method", "common", "--max-boxes", "1"], 1),  # one P: not certified
    (["certify", "--tau-q", "0.04", "0.05"], 1),  # refuted: a sampled plant in the cell is unstable (issue 24)
    (["simulate", "--tau-q", "0.1", "--t-final", "5", "--dt", "0.01"], 0),
    (["verify", "FILE"], 0),
    (["map", "--tau-q-range", "0.1", "0.2", "--tau-v-range", "0.005", "0.01", "--rows", "2", "--rtol", "0.5",
      "--workers", "1"], 0),
    (["margin", "--tau-q", "0.1", "0.12", "--rtol", "0.5", "--max-solves", "4"], 0),
    (["sweep", str(config_path("paper")), "--tau-q-range", "0.1", "0.2", "--rtol", "0.5", "--workers", "1"], 0),
    (["recovery", "--tau-q", "0.1", "0.105", "--samples", "0", "--channels", "recovery"], 0),
    (["loopshape", "--tau-q", "0.1"], 0),
    (["loopshape", "--tau-q", "0.05"], 1),  # Fig. 4: the loop with the DOB is unstable, its margins describe no stable loop
    (["design", "--tau-q-range", "0.02", "0.03", "--cells", "1", "--width", "1", "--samples", "0", "--workers", "1"],
     1),  # refuted (Fig. 4's fast Q-filter): no tau_q meets the limits
]
#: (argv, what the one error line names): a missing config or file is bad input, exit 2.
BAD = [
    (["check", "/nonexistent/loop.toml"], "loop.toml"),
    (["analytic", "/nonexistent/loop.toml"], "loop.toml"),
    (["af", "/nonexistent/loop.toml"], "loop.toml"),
    (["bisect", "/nonexistent/loop.toml"], "loop.toml"),
    (["certify", "/nonexistent/loop.toml", "--tau-q", "0.1", "0.12"], "loop.toml"),
    (["simulate", "/nonexistent/loop.toml", "--tau-q", "0.1"], "loop.toml"),
    (["verify", "/nonexistent/cert.json"], "cert.json"),
    (["map", "/nonexistent/loop.toml"], "loop.toml"),
    (["margin", "/nonexistent/loop.toml", "--tau-q", "0.1", "0.12"], "loop.toml"),
    (["sweep", "/nonexistent/loop.toml"], "loop.toml"),
    (["recovery", "/nonexistent/loop.toml", "--tau-q", "0.1", "0.105"], "loop.toml"),
    (["loopshape", "/nonexistent/loop.toml"], "loop.toml"),
    (["design", "/nonexistent/loop.toml", "--tau-q-range", "0.1", "0.2"], "loop.toml"),
]


@pytest.mark.parametrize("argv, code", GOOD, ids=lambda v: " ".join(v) if isinstance(v, list) else str(v))
def test_exit_code_of_a_run(capsys, cert_file, argv, code):
    argv = [str(cert_file) if a == "FILE" else a for a in argv]
    assert main(argv) == code
    assert capsys.readouterr().out  # every run answers on stdout


@pytest.mark.parametrize("argv, name", BAD, ids=lambda v: " ".join(v) if isinstance(v, list) else str(v))
def test_exit_code_of_bad_input(capsys, argv, name):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and name in err


@pytest.mark.parametrize("argv", [["no-such-command"], ["bisect", "--no-such-flag"], ["certify"]])
def test_usage_errors_exit_2(capsys, argv):
    assert main(argv) == 2


def test_help_exits_0(capsys):
    assert main(["--help"]) == 0 and "exit status" in capsys.readouterr().out


# ------------------------------------------------------------------ verify: tampering classes


def _tampered(cert_file, tmp_path, change):
    d = json.loads(cert_file.read_text())
    change(d)
    path = tmp_path / "t.json"
    path.write_text(json.dumps(d))
    return path


def _scale_p(d, factor):
    for t in d["lyapunov"]["terms"]:
        t["P33"] = (np.array(t["P33"]) * factor).tolist()


def _unsign(d):
    """A careful forger: drop the digest and the recorded margins, so only the conditions judge."""
    d["digest"] = ""
    d["margins"] = {}


TAMPERING = [
    # (class, change, exit code, a word the reasons must contain)
    ("content edited (digest)", lambda d: d.update(solver="SCS"), 1, "digest"),
    ("recorded margin edited", lambda d: d["margins"].update(decay=2 * d["margins"]["decay"]), 1, "margins.decay"),
    ("cell widened into the unstable range", lambda d: (d.update(tau_q=[0.04, 0.12]), _unsign(d)), 1, "decay"),
    ("tau_v_max raised past the sampled limit", lambda d: (d.update(tau_v_max=0.2), _unsign(d)), 1, "decay"),
    ("P scaled out of the LMIs", lambda d: (_scale_p(d, 1e-3), _unsign(d)), 1, "margin"),
    ("P block asymmetric", lambda d: (d["lyapunov"]["terms"][0]["P11"][0].__setitem__(
        1, d["lyapunov"]["terms"][0]["P11"][0][1] + 1e-9), _unsign(d)), 1, "symmetric"),
    ("P removed", lambda d: (d.update(lyapunov=None), _unsign(d)), 1, "no P"),
    ("method changed", lambda d: (d.update(method="common"), _unsign(d)), 1, "method"),
    ("status lowered to infeasible", lambda d: (d.update(status="infeasible"), _unsign(d)), 1, "status"),
    ("wrong block shape", lambda d: (d["lyapunov"]["terms"][0].update(P11=[[1.0]]), _unsign(d)), 1, "shape"),
    ("format tag changed", lambda d: d.update(format="other/1"), 2, None),
    ("a field removed", lambda d: d.pop("tau_q"), 2, None),
    # issue 11: the loop is embedded, so `source` is a label that is never opened; only the digest notices it
    ("source pointing nowhere", lambda d: d.update(source="builtin:nonexistent"), 1, "digest"),
    ("fingerprint of another loop", lambda d: d.update(fingerprint="0" * 64), 1, "fingerprint"),
]


@pytest.mark.parametrize("name, change, code, word", TAMPERING, ids=[t[0] for t in TAMPERING])
def test_verify_exit_code_per_tampering_class(capsys, tmp_path, cert_file, name, change, code, word):
    path = _tampered(cert_file, tmp_path, change)
    assert main(["verify", str(path), "--json"] if code == 1 else ["verify", str(path)]) == code
    out, err = capsys.readouterr()
    if code == 1:
        report = json.loads(out)
        assert report["ok"] is False and any(word in r for r in report["reasons"]), report["reasons"]
    else:
        assert out == "" and len(err.strip().splitlines()) == 1


def test_verify_against_another_loop_config_exits_1(capsys, tmp_path, cert_file):
    """--config of another loop (zero_dynamics): the certificate does not cover it (issue 11: exit 1, a reason)."""
    assert main(["verify", str(cert_file), "--config", str(config_path("zero_dynamics"))]) == 1
    assert "does not cover" in capsys.readouterr().out


def test_verify_a_transplanted_p_exits_1(capsys, tmp_path, cert_file, paper_loop):
    """The P of another box (g in [0.5, 3]) written into the paper's certificate."""
    other = dataclasses.replace(paper_loop, plant=PlantBox(nu=2, g=(0.5, 3.0), F2=(0.0, (-3.5, -2.5))), actual=None)
    theirs = Certifier(other, "pdlf").certify((0.1, 0.12))
    assert theirs.status.value == "certified"
    lyap = dobcert.core.serial.jsonable(theirs.lyapunov.to_dict())
    path = _tampered(cert_file, tmp_path, lambda d: (d.update(lyapunov=lyap), _unsign(d)))
    assert main(["verify", str(path)]) == 1


@pytest.mark.parametrize("argv", [["certify", "--tau-q", "0.1", "0.12"], ["bisect"], ["verify", "c.json"]],
                         ids=lambda a: a[0])
def test_an_internal_error_exits_3_with_one_line(argv, monkeypatch, capsys):
    """Issue 22: a bug (here a KeyError raised inside the command, as the partition's 'theta' crash
    did) must exit 3, which is never a verdict, not 1 (a negative answer) with a traceback."""
    import importlib

    def broken(args):
        raise KeyError("theta")

    command = argv[0]
    monkeypatch.setattr(importlib.import_module(COMMANDS[command]), "run", broken)
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error" in err and "KeyError" in err and "Traceback" not in err
    import logging

    log = logging.getLogger("dobcert")
    try:
        assert main([*argv, "-v"]) == 3
    finally:  # -v gave the dobcert logger a handler on this test's (captured) stderr
        for h in [h for h in log.handlers if not isinstance(h, logging.NullHandler)]:
            log.removeHandler(h)
        log.setLevel(logging.NOTSET)
    assert "Traceback" in capsys.readouterr().err   # -v keeps the traceback for the report
