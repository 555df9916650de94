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


def test_a_cell_with_an_unstable_sample_is_refuted_without_solving(tmp_path, capsys, paper_loop):
    """Issue 24, item 1: [0.04, 0.05] lies below the sampled boundary 0.05356; certify answers
    refuted (exit 1, README: a negative answer), names the witness, writes no file. The witness is
    confirmed unstable by the implementable realization, independently of the descriptor form."""
    import dobcert

    out = tmp_path / "c.json"
    assert main(["certify", "--tau-q", "0.04", "0.05", "--out", str(out)]) == 1
    text = capsys.readouterr().out
    assert text.startswith("status          refuted") and "witness         g = 4" in text and "nothing was solved" in text
    assert "dobcert bisect --over tau-v --tau-q 0.04 0.05" in text and not out.exists()
    assert main(["certify", "--tau-q", "0.04", "0.05", "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["status"] == "refuted" and d["n_solves"] == 0 and d["method"] == "pdlf" and d["source"] == "builtin:paper"
    w = d["witness"]
    assert 0.04 <= w["tau_q"] <= 0.05 and 0 < w["tau_v"] <= 0.02 and w["abscissa"] > 0
    assert f"tau_q = {w['tau_q']:.4g} s" in text
    exact = dobcert.model.loop.spectral_abscissa(dobcert.closed_loop(paper_loop, w["tau_q"], w["tau_v"], w["plant"]))
    assert exact > 0


def test_plain_words_by_default_and_the_detail_under_verbose(capsys):
    assert main(["certify", "--tau-q", "0.1", "0.12"]) == 0
    text = capsys.readouterr().out
    assert "curvature" not in text and "balanced" not in text and "margin pe" not in text
    assert "is positive definite: yes" in text and "tau_q in [0.1, 0.12] s" in text
    import logging

    try:
        assert main(["certify", "--tau-q", "0.1", "0.12", "-v"]) == 0
    finally:  # -v attaches a stderr handler to the dobcert logger; leave the logger as it was
        log = logging.getLogger("dobcert")
        for h in [h for h in log.handlers if not isinstance(h, logging.NullHandler)]:
            log.removeHandler(h)
        log.setLevel(logging.NOTSET)
    text = capsys.readouterr().out
    assert "margin curvature" in text and "margin pe" in text and "curvature strict" in text
