"""Every result type has to_dict() (JSON-ready), a one-screen repr, and .plot(ax=None) where drawable.

The results come from real runs on the paper example (fast settings); nothing is built by hand.
"""

from __future__ import annotations

import json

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


@pytest.mark.parametrize("name", ["bisection", "simulation", "sweep", "map"])
def test_plot_returns_a_figure_and_draws_on_a_given_axes(results, name):
    from matplotlib.figure import Figure

    fig = results[name].plot()
    assert isinstance(fig, Figure) and fig.axes
    target = Figure().subplots()
    assert results[name].plot(ax=target) is target.figure
    assert target.lines or target.collections  # something was drawn there
