"""Certified measurement-noise gains n → y and n → u (issue 26, item 1; ``docs/recovery.md`` §8).

Independent methods compared:

* the noise input of the descriptor form the certificate uses (``NoiseChannel``: B(τ_q) =
  Σ τ_q^-k B_k, derived in §8) against the implementable loop (1)–(3), (5)–(9) with the
  controller and the DOB reading y + n (``noise_input``), at random plants, τ and ω;
* the certified γ (numpy check of the bounded real lemma) against the sampled lower bound
  max |T_n(jω)| of the implementable loop, and against python-control's exact H∞ norm;
* the RMS of a white-noise simulation against γ · RMS(n) (the H∞ norm bounds the RMS gain).
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

import dobcert
from dobcert.certificates.recovery_certificate import CHANNEL_NAMES, RecoveryCertificate, certify_recovery, verify_recovery
from dobcert.lmi.recovery import bernstein_weights, check_channel
from dobcert.references.recovery import noise_transfer, sampled_gains
from dobcert.references.sampled import plant_samples
from dobcert.systems.error import error_system
from dobcert.systems.realizations import closed_loop_system, effort_row, noise_input
from dobcert.systems.simulation import lsim

#: The paper's cell used throughout (the DOB loop is certified stable there).
CELL = (0.1, 0.105)
NOISE = ("n_y", "n_u")


@pytest.fixture(scope="module")
def paper_noise():
    loop = dobcert.examples.paper()
    cert = certify_recovery(loop, CELL, channels=NOISE)
    sampled = sampled_gains(loop, CELL, loop.tau_v_max, n_random=2, n_tau_v=4)
    return loop, cert, sampled


@pytest.mark.parametrize("name", ["paper", "zero_dynamics", "triple", "gap"])
def test_descriptor_noise_input_is_the_implementable_one(name):
    """Two realizations of y + n measured: the §8 derivation against the loop as built."""
    loop = getattr(dobcert.examples, name)()
    es = error_system(loop)
    w = np.array([0.0, 0.07, 0.9, 11.0, 140.0, 2e3])
    for pt in plant_samples(loop, 2, seed=3)[-3:]:
        th = loop.plant.theta(pt)
        for tq, tv in ((0.1, 0.02), (0.03, 0.05), (0.5, 0.001)):
            for ch in NOISE:
                ref = noise_transfer(loop, ch, tq, tv, pt)(w)
                got = es.noise_transfer(ch, th, tq, tv, w)
                # both are solves of well-conditioned (cond < 1e8) systems: 1e-7 relative is generous
                np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-9 * np.abs(ref).max(), err_msg=f"{name} {ch}")


def test_noise_at_dc_is_followed():
    """At DC the loop makes y + n follow the reference (integral action of the DOB): y = −n."""
    for name in ("paper", "zero_dynamics", "gap"):
        loop = getattr(dobcert.examples, name)()
        assert abs(noise_transfer(loop, "n_y", 0.2, 0.01)([0.0])[0] + 1) < 1e-9, name


def test_bernstein_control_points_hold_the_curve():
    """B(τ_q) = Σ_k τ_q^-k B_k is the Bernstein combination of the control points for every τ_q of
    the cell (weights ≥ 0 summing to 1), and the points lie in the σ box Π_k [b^-k, a^-k]."""
    from math import comb

    rng = np.random.default_rng(3)
    for ks, (a, b) in (((0, 1, 2), (0.1, 0.105)), ((0, 1, 2, 3), (0.05, 0.0525)), ((0, 1), (0.2, 0.21))):
        terms = tuple((k, rng.normal(size=5)) for k in ks)
        lo, hi, W = bernstein_weights(terms, a, b)
        nu = max(ks)
        assert W.shape == (nu + 1, len(ks)) and np.all(W >= 0) and lo <= 1 / b and hi >= 1 / a
        pts = W @ np.array([bk for _, bk in terms])
        for tau in np.linspace(a, b, 7):
            t = (1 / tau - lo) / (hi - lo)
            beta = np.array([comb(nu, i) * t ** i * (1 - t) ** (nu - i) for i in range(nu + 1)])
            exact = sum(tau ** -k * bk for k, bk in terms)
            assert 0 <= t <= 1
            np.testing.assert_allclose(beta @ pts, exact, rtol=1e-12, atol=1e-12 * np.abs(pts).max())
        for i in range(nu + 1):  # inside the σ box of the earlier program: old certificates still verify
            for j, k in enumerate(ks):
                assert b ** -k * (1 - 1e-12) <= W[i, j] <= a ** -k * (1 + 1e-12)


def test_certified_noise_gains_bound_the_sampled_and_exact_norms(paper_noise):
    import control

    loop, cert, sampled = paper_noise
    assert cert.status.value == "certified", [c.message for c in cert.channels]
    for ch in NOISE:
        g = cert.gains[ch]
        assert g >= sampled[ch].value, ch
        s = sampled[ch]
        pt = loop.point(s.plant)
        A, _, C = closed_loop_system(loop, s.tau_q, s.tau_v, pt)
        if ch == "n_u":
            C = effort_row(loop, A.shape[0])
        exact = control.system_norm(control.ss(A, noise_input(loop, s.tau_q, s.tau_v, pt)[:, None], C, 0),
                                    p="inf", method="scipy")
        # the exact norm is a lower bound too (bisection tolerance 1e-8 relative)
        assert g >= exact * (1 - 1e-6), ch
        assert exact >= s.value * (1 - 1e-6), ch
    # n → u is tight on this cell (the 1.10 target); n → y is not (docs/recovery.md §8)
    assert cert.gains["n_u"] <= 1.10 * sampled["n_u"].value


def test_noise_certificate_file_verifies_and_fails_when_edited(paper_noise, tmp_path):
    loop, cert, _ = paper_noise
    pair = certify_recovery(loop, CELL, channels=("d_dot", "yr_dot"))
    assert verify_recovery(pair).ok  # the two-channel files of before the noise channels still verify
    whole = replace(cert, channels=pair.channels + cert.channels).sealed()
    path = whole.to_json(tmp_path / "c.json")
    back = RecoveryCertificate.from_json(path)
    assert sorted(back.gains) == sorted(CHANNEL_NAMES)
    assert verify_recovery(back).ok
    # a γ below the checked γ² of n_u: refused
    d = json.loads(path.read_text())
    i = [c["channel"] for c in d["channels"]].index("n_u")
    d["channels"][i]["solution"]["gamma2"] *= 0.9
    d["channels"][i]["gamma"] *= 0.95
    d["gains"]["n_u"] = d["channels"][i]["gamma"]
    bad = replace(RecoveryCertificate.from_dict(d), digest="").sealed()
    assert not verify_recovery(bad).ok
    # the noise channels alone are not a complete certificate
    assert not verify_recovery(cert).ok
    assert any("channels: expected" in r for r in verify_recovery(cert).reasons)


def test_noise_check_refuses_a_lifted_form(paper_noise):
    loop, cert, _ = paper_noise
    es = error_system(loop)
    sol = cert.channel("n_u").solution
    n = sol.lyapunov.terms[0]["P11"].shape[0] + sol.lyapunov.terms[0]["P22"].shape[0] + sol.lyapunov.terms[0]["P33"].shape[0]
    lifted = replace(sol, form="lifted", R1=np.zeros((n, n)), R2=np.zeros((n, n)))
    rep = check_channel(es, lifted, CELL, loop.tau_v_max)
    assert not rep.ok and any("no steady state" in r for r in rep.reasons)


def test_noise_check_fails_below_the_sampled_gain(paper_noise):
    loop, cert, sampled = paper_noise
    es = error_system(loop)
    sol = cert.channel("n_u").solution
    low = replace(sol, gamma2=(0.99 * sampled["n_u"].value) ** 2)
    assert not check_channel(es, low, CELL, loop.tau_v_max).ok


def test_white_noise_rms_is_under_the_certified_gain(paper_noise):
    """RMS(y), RMS(u) after the transient ≤ γ · RMS(n) for zero-order-held white noise.

    Held noise is a power signal; for a stable LTI system the output's RMS is at most
    ‖T‖∞ times the input's (Parseval). 20 s at dt = 1e-3 after a 5 s transient (the loop's
    slowest mode decays in < 1 s at this τ_q).
    """
    loop, cert, _ = paper_noise
    tq = CELL[0]
    A, _, C = closed_loop_system(loop, tq, loop.tau_v_max)
    b = noise_input(loop, tq, loop.tau_v_max)
    n = 0.01 * np.random.default_rng(7).standard_normal(25001)
    tr = lsim(A, b[:, None], np.vstack([C, effort_row(loop, A.shape[0])]), n[:, None], 1e-3, hold="zoh")
    tail = slice(5000, None)
    rms = lambda x: float(np.sqrt(np.mean(x[tail] ** 2)))
    assert rms(tr.outputs[:, 0]) <= cert.gains["n_y"] * rms(n)
    assert rms(tr.outputs[:, 1]) <= cert.gains["n_u"] * rms(n)


def test_noise_check_charges_the_rounding_of_b(paper_noise, monkeypatch):
    """The required brl margin includes 2‖|P| e_B‖_F: with e_B set to zero it is smaller."""
    import dobcert.lmi.recovery as rec

    loop, cert, _ = paper_noise
    es = error_system(loop)
    sol = cert.channel("n_u").solution
    charged = next(c for c in check_channel(es, sol, CELL, loop.tau_v_max).conditions if c.name == "brl")
    real = rec._inputs
    monkeypatch.setattr(rec, "_inputs", lambda *a: [(B, absB, 0 * err) for B, absB, err in real(*a)])
    free = next(c for c in check_channel(es, sol, CELL, loop.tau_v_max).conditions if c.name == "brl")
    assert charged.required > free.required


def test_a_solution_of_the_sigma_box_program_passes_the_bernstein_check(monkeypatch):
    """Files written before the Bernstein points were solved with B_n at the 2^ν corners of the
    σ_k = τ_q^-k box; the control points lie in that box and F is affine in B_n, so such a P
    passes today's check (old four-channel files still verify)."""
    import itertools

    from dobcert.lmi import recovery as rec
    from dobcert.systems.error import error_system

    loop = dobcert.examples.paper()
    es = error_system(loop)
    cell, tv = (0.4, 0.42), loop.tau_v_max

    def corners(es_, channel, cell_, tq, tvv):
        ch = es_.noise_channel(channel)
        a, b = cell_
        ks = [k for k, _ in ch.terms if k > 0]
        out = []
        for ends in itertools.product(*[(b ** -k, a ** -k) for k in ks]):
            sig = {0: 1.0, **dict(zip(ks, ends))}
            B = sum(sig[k] * bk for k, bk in ch.terms)
            out.append((B[:, None], np.abs(B)[:, None], np.zeros((B.size, 1))))
        return out

    with monkeypatch.context() as m:
        m.setattr(rec, "_inputs", corners)
        sol, _ = rec.solve_channel(es, "n_u", cell, tv, "pdlf", decay=rec.RETRY_DECAY)
    assert len(rec._inputs(es, "n_u", cell, 0.4, tv)) == 3  # today's check: ν + 1 = 3 control points
    sol, report = rec.certified_solution(es, sol, cell, tv)
    assert report.ok, report.reasons


def test_the_scaled_noise_program_is_the_congruent_form_of_the_unscaled_one():
    """input_scale's program, F(B/s, γ²/s²) ⪯ −μ Tᵀ T with T = diag(I, 1/s), is Tᵀ (F(B, γ²) ⪯ −μ I) T
    matrix by matrix (the same feasible set), evaluated at random P blocks; s is a power of two."""
    from dobcert.lmi import recovery as rec
    from dobcert.lmi.structure import BLOCKS, SYMMETRIC
    from dobcert.lmi.structures import get_structure

    es = error_system(dobcert.examples.paper())
    data = rec.loop_data(es)
    structure = get_structure("pdlf")
    rng = np.random.default_rng(5)
    shapes = data.block_shapes()
    terms = []
    for _ in range(structure.n_terms(data.p)):
        blk = {k: rng.normal(size=shapes[k]) for k in BLOCKS}
        terms.append({k: (v + v.T) / 2 if k in SYMMETRIC else v for k, v in blk.items()})
    cell, tv, mu, g = (0.0649, 0.0682), 0.02, 7.9e-6, 2.93
    s = rec.input_scale(es, "n_u", cell)
    ch = es.noise_channel("n_u")
    top = float(np.abs(bernstein_weights(ch.terms, *cell)[2] @ np.array([b for _, b in ch.terms])).max())
    assert np.frexp(s)[0] == 0.5 and s / 2 < top <= s and s == 1024  # the power of two above max |c_i| ≈ 3/a²
    scaled = rec._program(es, "n_u", cell, tv, structure, terms, None, None, g, mu, np.block, s)
    plain = rec._program(es, "n_u", cell, tv, structure, terms, None, None, g * s * s, mu, np.block)
    assert len(scaled) == len(plain)
    n_brl = 0
    for Gs, G in zip(scaled, plain):
        assert Gs.shape == G.shape
        if G.shape[0] == data.n + 1:  # a vertex of −F − μ I
            T = np.diag(np.r_[np.ones(data.n), 1 / s])
            np.testing.assert_allclose(Gs, T @ G @ T, rtol=1e-13, atol=1e-13 * np.abs(T @ G @ T).max())
            n_brl += 1
        else:  # Q − margin and curvature: untouched
            np.testing.assert_array_equal(Gs, G)
    assert n_brl == 2 ** data.p * 4 * 3  # u vertices × τ vertices × ν + 1 control points


def test_noise_gains_on_the_paper_cell_lost_to_conditioning_are_certified():
    """[0.0649, 0.0682]: B reaches 3/τ_q² ≈ 712 and γ_n→u² ≈ 3.1e6; the unscaled program's point missed
    its own margin by 3.6e-5 and neither channel was certified (issue 26). Scaled, both are, at a γ
    that bounds the sampled gain of the implementable loop (an independent method) from above."""
    loop = dobcert.examples.paper()
    cell = (0.0649, 0.0682)
    cert = certify_recovery(loop, cell, channels=NOISE)
    sampled = sampled_gains(loop, cell, loop.tau_v_max, n_random=2, n_tau_v=4, channels=NOISE)
    for ch in NOISE:
        c = cert.channel(ch)
        assert c.status.value == "certified", (ch, c.message, c.verification and c.verification.reasons)
        assert cert.gains[ch] >= sampled[ch].value, ch
    # n → u is tight here (within the 1.10 target), as on [0.1, 0.105]
    assert cert.gains["n_u"] <= 1.10 * sampled["n_u"].value
