"""The robust stability margin: a certified lower bound, a sampled upper bound, the g limit.

Independent checks: the certificate at the certified scale is re-verified with numpy
against the scaled loop (dobcert.verify, no solver); the witness is re-evaluated from
the closed-loop matrix and shown to lie in the box at the refuted scale; the scale limit
is compared with the interval arithmetic done by hand.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

import dobcert
from dobcert.cli import main
from dobcert.core.exceptions import ModelError
from dobcert.references.sampled import plant_samples, worst_abscissa
from dobcert.search.margin import LimitKind, MarginStatus, scaled_loop, stability_margin


def _witness_is_real(loop, r):
    """The witness is a plant of the box scaled by refuted_scale, and its closed loop is unstable."""
    w = r.witness
    pt = dobcert.PlantPoint(**w.plant)
    assert scaled_loop(loop, r.refuted_scale).plant.contains(pt) is None
    ev = np.linalg.eigvals(dobcert.closed_loop(loop, w.tau_q, w.tau_v, pt))
    # the witness's abscissa was computed from the descriptor form; the implementable
    # realization at tau_q >= 0.06 agrees to ~1e-9 (README, known limits)
    assert math.isclose(ev.real.max(), w.abscissa, abs_tol=1e-7)
    assert ev.real.max() > 0


@pytest.mark.slow
def test_paper_margin_on_the_issue_cell_is_tight_and_sound():
    """The issue's requirement: on [0.06, 0.08] certified <= sampled and within 5 %."""
    loop = dobcert.examples.paper()
    r = stability_margin(loop, (0.06, 0.08))
    assert r.status is MarginStatus.BRACKETED
    assert "\n" not in repr(r) and len(repr(r)) <= 300
    assert 0 < r.certified_scale <= r.refuted_scale
    assert r.certified_scale >= 0.95 * r.refuted_scale
    # the certificate is re-checked without the solver, on the loop with the scaled box
    report = dobcert.verify(r.certificate, scaled_loop(loop, r.certified_scale))
    assert report.ok
    _witness_is_real(loop, r)
    # the scaled box at the certified scale is stable on a finer grid than the search sampled
    lp = scaled_loop(loop, r.certified_scale)
    plants = plant_samples(lp, n_random=32, seed=7)
    worst = max(worst_abscissa(lp, t, plants=plants, n_tau_v=24).abscissa for t in np.linspace(0.06, 0.08, 15))
    assert worst < 0


@pytest.mark.slow
def test_paper_margin_at_large_tau_q_stops_at_the_g_limit():
    """On [1, 2] no sampled plant is unstable before g's lower end reaches 0 (k = 5/3): the answer is
    that limit, not an upper bound; the certified scale lies below it and its certificate re-checks."""
    loop = dobcert.examples.paper()
    r = stability_margin(loop, (1.0, 2.0), rtol=0.03)
    assert r.status is MarginStatus.LIMIT and r.refuted_scale is None and r.witness is None
    assert r.limit.kind is LimitKind.G_POSITIVE and math.isclose(r.limit.scale, 5 / 3, rel_tol=1e-15)
    assert 1.0 <= r.certified_scale < r.limit.scale
    assert dobcert.verify(r.certificate, scaled_loop(loop, r.certified_scale)).ok
    d = r.to_dict()
    assert d["refuted_scale"] is None and d["limit"]["kind"] == "g reaches 0"


def test_cli_margin_json_keys_and_bounds(capsys, tmp_path):
    """Coarse settings (rtol 0.5, one solve): the keys the issue names, certified <= refuted; the result
    object's to_dict is strict JSON, its repr one line, its plot a file."""
    pytest.importorskip("matplotlib")
    png = tmp_path / "m.png"
    assert main(["margin", "--tau-q", "0.06", "0.08", "--rtol", "0.5", "--max-solves", "1", "--json",
                 "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    d = json.loads(text)
    json.dumps(d, allow_nan=False)
    assert png.stat().st_size > 0
    for key in ("certified_scale", "refuted_scale", "witness", "limit", "tau_q", "tau_v_max"):
        assert key in d
    assert d["tau_q"] == [0.06, 0.08] and d["tau_v_max"] == 0.02
    assert d["certified_scale"] == 1.0 and d["status"] == "bracketed"   # the paper's own box is certified here
    assert d["certified_scale"] <= d["refuted_scale"] < 5 / 3 and d["limit"] is None
    assert d["witness"]["abscissa"] >= 0 and d["witness"]["scale"] == d["refuted_scale"]
    assert [s["kind"] for s in d["steps"]].count("certify") == d["n_solves"] == 1


def test_scale_limit_is_where_g_reaches_zero():
    """g in [1, 4]: centre 2.5, radius 1.5, so g_lo = 2.5 − 1.5 k reaches 0 at k = 5/3, both box kinds."""
    paper = dobcert.examples.paper()
    control = pytest.importorskip("control")
    s = control.tf("s")
    tf_loop = dobcert.from_control(dobcert.UncertainTF(num=[[1, 4]], den=[1, [2, 3], 0]), 1 / (s**2 + 3 * s), 3,
                                   1 / (s + 1) ** 2, 1 / (s + 1) ** 2, tau_max=0.02)
    for loop in (paper, tf_loop):
        assert math.isclose(loop.plant.scale_limit(), 5 / 3, rel_tol=1e-15)
        half = scaled_loop(loop, 0.5).plant
        assert np.allclose(half.g, [[1.75, 3.25]]) and np.allclose(np.sort(half.F2[1]), [-2.75, -2.25])
        with pytest.raises(ModelError, match="plant.g"):
            scaled_loop(loop, 5 / 3 * (1 + 1e-9))


def test_bad_arguments_name_the_field(capsys):
    loop = dobcert.examples.paper()
    for kw, field in [(dict(rtol=0), "rtol"), (dict(max_solves=0), "max_solves"), (dict(k_max=math.inf), "k_max"),
                      (dict(n_tau_q=1), "n_tau_q")]:
        with pytest.raises(ModelError) as err:
            stability_margin(loop, (0.06, 0.08), **kw)
        assert err.value.field == field
    with pytest.raises(ModelError, match="tau_q"):
        stability_margin(loop, (0.08, 0.06))
    fixed = dataclasses.replace(loop, plant=dobcert.PlantBox(nu=2, g=2.0, F2=[0.0, -2.5]), actual=None)
    with pytest.raises(ModelError, match="no uncertain parameter"):
        stability_margin(fixed, (0.06, 0.08))
    assert main(["margin", "--tau-q", "0.08", "0.06"]) == 2
    assert main(["margin", "--tau-q", "0.06", "0.08", "--rtol", "-1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "Traceback" not in err and "rtol" in err


def test_a_scaled_transfer_function_box_keeps_its_config_form():
    """The margin scales the family; a certificate embeds its loop, so the scaled family
    must still be written as num/den: the scaled TF's box is the scaled box, exactly."""
    from dobcert.model.transfer import UncertainTF

    tf = UncertainTF(num=[[1, 2], [2, 4]], den=[1, [2, 3], [1, 2]])
    for k in (0.5, 1.0, 1.7):
        a, b = tf.to_box().scaled(k), tf.scaled(k).to_box()
        assert a.names == b.names
        for f in ("base", "directions", "lo", "hi"):
            np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-15)
        assert a.origin is not None and a.origin.to_config() == b.origin.to_config()


@pytest.mark.slow
def test_cli_nothing_certified_prints_the_witness_without_a_ratio(capsys):
    """The cell's centre plant is unstable at tau_q = 0.01 (k = 0): no scale is certified, so there is no
    certified/refuted ratio; the text used to crash formatting it (issue 24)."""
    from dobcert.cli import main

    assert main(["margin", "--tau-q", "0.01", "0.012", "--max-solves", "1"]) == 1
    out = capsys.readouterr().out
    assert "no scale was certified" in out and "sampled         unstable at k = 0:" in out and "ratio" not in out
