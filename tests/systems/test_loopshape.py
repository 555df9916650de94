"""The loop broken at the plant input: L, S, T, classical margins, ``dobcert loopshape``.

Independent checks (docs/theory.md §1.1): L against the classical transfer-function
algebra evaluated from python-control's own transfer functions (L = V P C without the
DOB, L = V P (C + Q/P_n)/(1 − Q) with it), for the paper's plant written by hand and for
a loop with zero dynamics and a PI controller; the closed loop of ``to_control`` against
``control.feedback`` of the broken loop; S + T = 1 and d → y = P S; the margins of
``control.stability_margins`` against a root search on a direct frequency sweep.
"""

import json
import math

import numpy as np
import pytest

control = pytest.importorskip("control")
pytest.importorskip("matplotlib")

import dobcert  # noqa: E402
from dobcert.cli import main  # noqa: E402
from dobcert.core.exceptions import ModelError  # noqa: E402
from dobcert.core.spectra import spectral_abscissa  # noqa: E402
from dobcert.references.loopshape import loopshape  # noqa: E402
from dobcert.references.sampled import plant_samples  # noqa: E402
from dobcert.systems.control import broken_at_input, from_control, input_loop, to_control  # noqa: E402
from dobcert.systems.loopshape import margins  # noqa: E402
from dobcert.systems.realizations import closed_loop  # noqa: E402

s = control.tf("s")
W = np.logspace(-2, 3, 11)     # rad/s, across the crossovers of both loops
JW = 1j * W
#: Two realizations of one rational function agree to rounding (~1e-13 seen); 1e-9 leaves
#: room for the conditioning of the larger DOB realization at 1e3 rad/s.
RTOL = 1e-9


def paper_tfs(g=4.0, f=-2.0, tau_q=0.1, tau_v=0.02):
    """Joo (2024), Section 5, by hand: P = g/(s(s − f)), P_n = 1/(s(s + 3)), C = 3,
    Q = 1/(τ_q s + 1)², V = 1/(τ_v s + 1)² (the actuator (3) of paper.toml)."""
    return (g / (JW * (JW - f)), 1 / (JW * (JW + 3)), 3.0, 1 / (tau_q * JW + 1) ** 2, 1 / (tau_v * JW + 1) ** 2)


def dob_loop_transfer(P, Pn, C, Q, V):
    """u_v = (u_r + Q u_v − Q P_n⁻¹ y), u_r = −C y, y = P V u_v: L = V P (C + Q/P_n)/(1 − Q)."""
    return V * P * (C + Q / Pn) / (1 - Q)


@pytest.mark.parametrize("point", [None, {"g": 1.0, "F2": [0.0, -3.0]}, {"g": 2.5, "F2": [0.0, -2.2]}])
def test_paper_loop_transfer_matches_the_hand_written_algebra(point):
    loop = dobcert.examples.paper()
    g, f = (4.0, -2.0) if point is None else (point["g"], point["F2"][1])
    P, Pn, C, Q, V = paper_tfs(g, f)
    without = input_loop(loop, point, dob=False).L(JW)
    np.testing.assert_allclose(without, P * V * C, rtol=RTOL)
    with_dob = input_loop(loop, point, tau_q=0.1).L(JW)
    np.testing.assert_allclose(with_dob, dob_loop_transfer(P, Pn, C, Q, V), rtol=RTOL)


def test_zero_dynamics_pi_loop_matches_python_control_algebra():
    P, Pn, C = (2 * s + 3) / (s**2 + 3 * s + 1), (s + 2) / (s**2 + 2 * s + 1), (2 * s + 1) / s
    loop = from_control(P, Pn, C, 1 / (s + 1) ** 2, 1 / (s + 1), tau_max=0.02)
    tq, tv = 0.05, 0.01
    Q, V = 1 / (tq * JW + 1) ** 2, 1 / (tv * JW + 1)
    np.testing.assert_allclose(input_loop(loop, dob=False, tau_v=tv).L(JW), P(JW) * V * C(JW), rtol=RTOL)
    np.testing.assert_allclose(input_loop(loop, tau_q=tq, tau_v=tv).L(JW),
                               dob_loop_transfer(P(JW), Pn(JW), C(JW), Q, V), rtol=RTOL)


@pytest.mark.parametrize("tau_q", [0.1, 0.05])   # stable, and Fig. 4's unstable loop
def test_to_control_is_the_feedback_of_the_broken_loop(tau_q):
    loop = dobcert.examples.paper()
    G = broken_at_input(loop, tau_q=tau_q)
    closed = control.feedback(G, np.array([[0.0, 0.0], [0.0, 1.0]]), sign=1)   # u = u_ret + d, y_r unchanged
    ref = to_control(loop, tau_q=tau_q)
    for i in (0, 1):   # (y_r, d) → y
        np.testing.assert_allclose(closed[0, i](JW), ref[0, i](JW), rtol=RTOL)
    assert math.isclose(spectral_abscissa(np.asarray(closed.A)), spectral_abscissa(closed_loop(loop, tau_q, 0.02)),
                        rel_tol=1e-9, abs_tol=1e-9)


def test_sensitivities():
    loop = dobcert.examples.paper()
    lp = input_loop(loop, tau_q=0.1)
    np.testing.assert_allclose(lp.S(JW) + lp.T(JW), 1.0, rtol=0, atol=1e-9)
    P = paper_tfs()[0]
    np.testing.assert_allclose(to_control(loop, tau_q=0.1)[0, 1](JW), P * lp.S(JW), rtol=RTOL)  # d → y = P S


def test_dob_needs_tau_q():
    with pytest.raises(ModelError, match="tau_q"):
        broken_at_input(dobcert.examples.paper())


def _crossing(fun, lo, hi):
    from scipy.optimize import brentq

    return 10 ** brentq(lambda x: fun(10 ** x), math.log10(lo), math.log10(hi), xtol=1e-14)


@pytest.mark.parametrize("dob", [True, False])
def test_margins_agree_with_a_direct_frequency_sweep(dob):
    lp = input_loop(dobcert.examples.paper(), tau_q=0.1, dob=dob)
    m = margins(lp, "x")
    w = np.logspace(-1, 3, 20001)
    mag, ph = np.abs(lp.L(1j * w)), np.unwrap(np.angle(lp.L(1j * w)))
    k = int(np.flatnonzero(np.diff(np.sign(mag - 1)))[0])   # |L| = 1 crosses once on this loop
    wgc = _crossing(lambda x: abs(lp.L(1j * x)) - 1, w[k], w[k + 1])
    j = int(np.flatnonzero(np.diff(np.sign(ph + np.pi)))[-1])  # the last crossing of −180°
    wpc = w[j] if abs(ph[j] + np.pi) < 1e-12 else _crossing(
        lambda x: np.angle(lp.L(1j * x) * np.exp(1j * np.pi / 2)) + np.pi / 2, w[j], w[j + 1])
    assert math.isclose(m.gain_crossover, wgc, rel_tol=1e-6)
    assert math.isclose(m.phase_margin_deg, 180 + math.degrees(ph[k] + (np.angle(lp.L(1j * wgc)) - np.angle(lp.L(1j * w[k])))),
                        rel_tol=1e-4)
    assert math.isclose(m.phase_crossover, wpc, rel_tol=1e-6)
    assert math.isclose(m.gain_margin, 1 / abs(lp.L(1j * wpc)), rel_tol=1e-6)
    S = np.abs(lp.S(1j * w))
    assert S.max() <= m.peak_s * (1 + 1e-12) and m.peak_s <= S.max() * (1 + 1e-3)   # the grid is 1/5000 decade
    assert m.stable


def test_loopshape_worst_sampled_plant_is_the_largest_abscissa():
    loop = dobcert.examples.paper()
    r = loopshape(loop, 0.06, 0.02)
    alphas = [max(np.linalg.eigvals(closed_loop(loop, 0.06, 0.02, p)).real) for p in plant_samples(loop)]
    assert math.isclose(r.worst_abscissa, max(alphas), rel_tol=1e-6, abs_tol=1e-9)
    assert [m.label for m in r.margins] == ["actual plant, with DOB", "actual plant, without DOB",
                                           "worst sampled plant, with DOB", "worst sampled plant, without DOB"]
    html = r._repr_html_()
    assert html.startswith("<table") and html.endswith("</table>") and "0.06" in html


def test_cli_loopshape_json_and_plot(capsys, tmp_path):
    png = tmp_path / "ls.png"
    assert main(["loopshape", "--tau-q", "0.1", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert png.stat().st_size > 0
    first = out["margins"][0]
    assert first["label"] == "actual plant, with DOB" and first["closed_loop_stable"] is True
    ref = margins(input_loop(dobcert.examples.paper(), tau_q=0.1), "ref")
    assert math.isclose(first["phase_margin_deg"], ref.phase_margin_deg, rel_tol=1e-12)
    assert math.isclose(first["gain_margin_db"], 20 * math.log10(ref.gain_margin), rel_tol=1e-12)
    assert set(first) >= {"gain_crossover_rad_s", "phase_crossover_rad_s", "peak_S", "peak_T"}


def test_cli_loopshape_text_and_unstable_exit(capsys):
    assert main(["loopshape", "--tau-q", "0.05"]) == 1   # Fig. 4: the loop with the DOB is unstable
    out = capsys.readouterr().out
    assert "UNSTABLE" in out and "rad/s" in out and "deg" in out


def test_plot_axes_say_their_units():
    fig = loopshape(dobcert.examples.paper(), 0.1).plot()
    labels = [ax.get_ylabel() for ax in fig.axes] + [ax.get_xlabel() for ax in fig.axes]
    assert sum("(dB)" in t for t in labels) == 3 and any("degrees" in t for t in labels)
    assert sum("rad/s" in t for t in labels) == 2
