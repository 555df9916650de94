"""`dobcert certify` and `dobcert verify`: exit status 0 / 1 / 2 and files."""

import json

from dobcert.cli import main
from dobcert.model.examples import config_path


def test_certify_writes_a_file_that_verifies(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["certify", "--tau-q", "0.1", "0.12", "--out", str(out)]) == 0
    assert "certified" in capsys.readouterr().out
    assert main(["verify", str(out)]) == 0
    assert main(["verify", str(out), "--exact"]) == 0
    assert "exact           passed" in capsys.readouterr().out


def test_certify_json_and_not_certified_exit_1(capsys):
    # one common P (no box partition) is proved infeasible on the paper's box
    assert main(["certify", "--tau-q", "0.1", "0.12", "--method", "common", "--max-boxes", "1", "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["status"] != "certified" and d["method"] == "common" and d["source"] == "builtin:paper"
    # by default the failing cell's box is partitioned (issue 15), and the sub-boxes certify
    assert main(["certify", "--tau-q", "0.1", "0.12", "--method", "common", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["format"] == "dobcert-partition/2" and d["status"] == "certified" and d["n_boxes"] >= 2


def test_config_argument_is_recorded_and_used(tmp_path, capsys):
    out = tmp_path / "c.json"
    cfg = str(config_path("zero_dynamics"))
    assert main(["certify", cfg, "--tau-q", "0.1", "0.12", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["source"] == cfg
    assert main(["verify", str(out)]) == 0                       # the loop embedded in the certificate
    assert main(["verify", str(out), "--config", cfg]) == 0


def test_edited_file_exit_1(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["certify", "--tau-q", "0.1", "0.12", "--out", str(out)]) == 0
    d = json.loads(out.read_text())
    d["margins"]["pe"] *= 3
    out.write_text(json.dumps(d))
    assert main(["verify", str(out)]) == 1
    assert "margins.pe" in capsys.readouterr().out


def test_bad_input_exit_2(tmp_path, capsys):
    assert main(["certify", "--tau-q", "0.2", "0.1"]) == 2
    assert main(["verify", str(tmp_path / "missing.json")]) == 2
    (tmp_path / "junk.json").write_text("{not json")
    assert main(["verify", str(tmp_path / "junk.json")]) == 2
    out = tmp_path / "c.json"
    assert main(["certify", "--tau-q", "0.1", "0.12", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 3  # one line per error
    # a certificate made for the paper loop, checked against another loop: it does not cover it
    assert main(["verify", str(out), "--config", str(config_path("triple"))]) == 1
    assert "does not cover this loop" in capsys.readouterr().out
