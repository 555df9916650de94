"""The dobcert logger: silent by default, records the search's stops, and -v shows them."""

from __future__ import annotations

import logging

import dobcert
from dobcert.cli import main
from dobcert.lmi.status import CellStatus

from doubles import SimpleCertificate


class _Refuses:
    method = "double"

    def certify(self, tau_q, tau_v_max=None):
        return SimpleCertificate(tuple(tau_q), CellStatus.INCONCLUSIVE, tau_v_max)


def test_a_stopped_search_is_logged_as_a_warning(paper_loop, caplog):
    with caplog.at_level(logging.DEBUG, logger="dobcert"):
        r = dobcert.bisect(paper_loop, (0.05, 0.2), certifier=_Refuses(), max_cells=2, compare=False)
    assert r.stop_reason == "max_cells"
    stops = [rec for rec in caplog.records if rec.levelno == logging.WARNING and "max_cells" in rec.getMessage()]
    assert len(stops) == 1 and stops[0].name == "dobcert.search.intervals"
    cells = [rec for rec in caplog.records if rec.levelno == logging.DEBUG and "inconclusive" in rec.getMessage()]
    assert len(cells) == 2                      # one line per solved cell


def test_the_library_prints_nothing_without_configuration(paper_loop, capsys):
    dobcert.bisect(paper_loop, (0.05, 0.2), certifier=_Refuses(), max_cells=2, compare=False)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""
    assert any(isinstance(h, logging.NullHandler) for h in logging.getLogger("dobcert").handlers)


def test_cli_verbose_sends_the_log_to_stderr(capsys):
    try:
        code = main(["bisect", "-v", "--method", "common", "--tau-min", "0.05", "--tau-max", "0.2", "--max-cells", "1"])
    finally:
        log = logging.getLogger("dobcert")
        for h in [h for h in log.handlers if not isinstance(h, logging.NullHandler)]:
            log.removeHandler(h)
        log.setLevel(logging.NOTSET)
    assert code == 0
    err = capsys.readouterr().err
    assert "dobcert.search.intervals: WARNING: search stopped (max_cells) after 1 solves" in err
