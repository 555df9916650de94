"""Every result type has to_dict() (JSON-ready), a one-screen repr, and .plot(ax=None) where drawable.

The results come from real runs on the paper example (fast settings); nothing is built by hand.
"""

from __future__ import annotations

import dataclasses
import json
import re
from html.parser import HTMLParser
from types import SimpleNamespace

import pytest

import dobcert
from dobcert.batch.executors import InlineExecutor
from dobcert.systems.simulation import tail_error_sweep


@pytest.fixture(scope="module")
def results():
    loop = dobcert.examples.paper()
    cert = dobcert.certify(loop, (0.1, 0.12))
    out = {
        "loop": loop,
        "af": dobcert.af_exact(loop),
        "analytic": dobcert.analytic_bounds(loop),
        "sampled": dobcert.sampled_stability(loop, (0.03, 0.3), n_grid=8, n_random=2),
        "certificate": cert,
        "verification": dobcert.verify(cert),
        "af_certificate": dobcert.certify_af(loop),
        "bisection": dobcert.bisect(loop, (0.05, 0.2), rtol=0.05),
        "simulation": dobcert.simulate(loop, 0.1, t_final=2.0, dt=1e-2),
        "sweep": tail_error_sweep(loop, n=3, t_final=5.0, dt=1e-2),
        "map": dobcert.stability_map(loop, (0.1, 0.2), (0.005, 0.04), rows=2, rtol=0.5, executor=InlineExecutor()),
        "design_sweep": dobcert.sweep([loop], (0.1, 0.2), rtol=0.5, executor=InlineExecutor()),
    }
    out["job_row"] = out["map"].rows[-1]
    return out


NAMES = ["loop", "af", "analytic", "sampled", "certificate", "verification", "af_certificate", "bisection",
         "simulation", "sweep", "map", "design_sweep", "job_row"]


@pytest.mark.parametrize("name", NAMES)
def test_to_dict_is_strict_json(results, name):
    d = results[name].to_dict()
    assert isinstance(d, dict) and d
    json.dumps(d, allow_nan=False)  # raises on numpy types, NaN or inf left in


@pytest.mark.parametrize("name", NAMES)
def test_repr_is_one_short_line(results, name):
    text = repr(results[name])
    assert "\n" not in text and len(text) <= 300, text
    assert "array(" not in text  # no array dumps


@pytest.mark.parametrize("name", ["bisection", "simulation", "sweep", "map", "design_sweep"])
def test_plot_returns_a_figure_and_draws_on_a_given_axes(results, name):
    from matplotlib.figure import Figure

    fig = results[name].plot()
    assert isinstance(fig, Figure) and fig.axes
    target = Figure().subplots()
    assert results[name].plot(ax=target) is target.figure
    assert target.lines or target.collections  # something was drawn there


class _Balanced(HTMLParser):
    """Collects the text and checks that every tag opened is closed, in order."""

    def __init__(self):
        super().__init__()
        self.stack, self.text = [], []

    def handle_starttag(self, tag, attrs):
        self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack.pop() == tag, tag

    def handle_data(self, data):
        self.text.append(data)


def html_text(markup: str) -> str:
    """The text of ``markup`` (entities decoded), after checking it is one balanced table."""
    assert markup.startswith("<table") and markup.endswith("</table>")
    p = _Balanced()
    p.feed(markup)
    p.close()
    assert p.stack == []
    return " ".join(p.text)


@pytest.fixture(scope="module")
def more_results(results):
    """Margin, tau_v and recovery results from fast runs (the certifier doubles of their doctests)."""
    from dobcert.lmi.status import CellStatus

    loop = dobcert.examples.paper()

    def factory(lp):   # certified while g's upper end is <= 4.75 (dobcert.search.margin's doctest)
        ok = lp.plant.g[0, 1] <= 4.75
        return SimpleNamespace(method="double", certify=lambda cell, tau_v_max=None: SimpleNamespace(
            tau_q=cell, tau_v_max=tau_v_max, status=CellStatus.CERTIFIED if ok else CellStatus.INFEASIBLE))

    class Double:   # certified while tau_v_max <= 0.03 (dobcert.search.tau_v's doctest)
        method = "double"

        def certify(self, tau_q, tau_v_max=None):
            return SimpleNamespace(tau_q=tau_q, tau_v_max=tau_v_max,
                                   status=CellStatus.CERTIFIED if tau_v_max <= 0.03 else CellStatus.INFEASIBLE)

    return {**results,
            "margin": dobcert.stability_margin(loop, (0.2, 0.3), certifier_factory=factory, rtol=1e-3),
            "tau_v": dobcert.bisect_tau_v(loop, (0.1, 0.2), certifier=Double(), compare=False),
            "recovery": dobcert.recovery_gains(loop, tau_q=(0.1, 0.105), n_random=0, n_tau_v=3)}


def _key_numbers(name, r):
    """Numbers each table must show, formatted independently of dobcert.core.html (6 digits)."""
    g = lambda x: f"{x:.6g}"
    if name == "bisection":
        return [f"{r.intervals[0][0]:.4g}", g(r.tau_v_max), str(r.n_solves)]
    if name == "certificate":
        return [g(r.tau_q[0]), g(r.tau_q[1]), g(r.tau_v_max), r.status.value]
    if name == "simulation":
        return [g(r.u_peak), g(r.max_error_tail), g(r.spectral_abscissa)]
    if name in ("map", "design_sweep"):
        return [f"{iv[0]:.4g}" for row in r.rows for iv in row.certified]
    if name == "margin":
        return [g(r.certified_scale), g(r.limit.scale)]
    if name == "tau_v":
        return [g(r.tau_v_max)]
    return [g(v) for v in r.gains.values()]   # recovery


HTML_NAMES = ["bisection", "certificate", "simulation", "map", "design_sweep", "margin", "tau_v", "recovery"]


@pytest.mark.parametrize("name", HTML_NAMES)
def test_repr_html_is_a_table_with_the_key_numbers(more_results, name):
    r = more_results[name]
    text = html_text(r._repr_html_())
    for number in _key_numbers(name, r):
        assert re.search(rf"(?<![0-9.]){re.escape(number)}(?![0-9])", text), (number, text)


@pytest.mark.parametrize("name, field", [("bisection", "loop_name"), ("map", "loop_name"), ("margin", "loop_name"),
                                         ("tau_v", "loop_name"), ("simulation", "reference"),
                                         ("certificate", "source")])
def test_repr_html_escapes_names(more_results, name, field):
    evil = "<script>alert('x')</script> & <b>"
    r = dataclasses.replace(more_results[name], **{field: evil})
    markup = r._repr_html_()
    assert "<script>" not in markup and "<b>" not in markup
    assert evil in html_text(markup)   # shown as text


def test_sweep_repr_html_escapes_the_config_label(more_results):
    s = more_results["design_sweep"]
    evil = dataclasses.replace(s, rows=tuple(dataclasses.replace(r, label="a<b>.toml") for r in s.rows))
    assert "a<b>.toml" in html_text(evil._repr_html_()) and "<b>" not in evil._repr_html_()


def test_sweep_plot_labels_rows_and_units(results, tmp_path):
    s = results["design_sweep"]
    fig = s.plot()
    ax = fig.axes[0]
    assert ax.get_xlabel() == "τ_q (s)" and ax.get_xscale() == "log"
    assert [t.get_text().split("\n")[0] for t in ax.get_yticklabels()] == [r.label for r in reversed(s.rows)]
    png = tmp_path / "sweep.png"
    fig.savefig(png)
    assert png.stat().st_size > 0
