"""Verification outside the solver: soundness against exact eigenvalues, tampering,
the floating-point bound against high-precision eigenvalues, and the exact mode."""

import dataclasses
import json
from fractions import Fraction

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import dobcert
from dobcert.certificates.certifier import Certificate, Certifier, certify, verify
from dobcert.lmi.check import check_solution, fp_bound
from dobcert.lmi.rational import exact_check, is_positive_definite, sqrt_bounds
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structure import LoopData, LyapunovSolution
from dobcert.model.examples import synthetic
from dobcert.model.loop import PlantBox, spectral_abscissa

from strategies import box_samples


def sampled_worst(loop, cell, tau_v_max, seed=0, n_random=6, n_tq=5, n_tv=6):
    """Largest closed-loop spectral abscissa over samples of a certified cell.

    Samples (the sampled exact analysis of the issue): τ_q at both cell ends and random
    points inside; τ_v at τ̄_v, τ̄_v·1e-3 and random points of (0, τ̄_v]; every box vertex
    and random box points. The implementable realization (6)–(9) is used, which is
    independent of the descriptor form the LMI was written for.
    """
    rng = np.random.default_rng(seed)
    plants = box_samples(loop, n_random, rng)
    tqs = np.concatenate([cell, rng.uniform(*cell, size=max(0, n_tq - 2))])
    tvs = np.concatenate([[tau_v_max, tau_v_max * 1e-3], rng.uniform(0, tau_v_max, size=max(0, n_tv - 2))])
    tvs = tvs[tvs > 0]
    return max(spectral_abscissa(dobcert.closed_loop(loop, tq, tv, p)) for tq in tqs for tv in tvs for p in plants)


# ----------------------------------------------------------------------------- soundness

PAPER_CELLS = [(0.0536, 0.0537), (0.0537, 0.054), (0.056, 0.058), (0.06, 0.065), (0.1, 0.12), (0.3, 0.4), (1.0, 1.5)]


@pytest.fixture(scope="module")
def paper_pdlf(paper_loop):
    return Certifier(paper_loop, "pdlf")


@pytest.fixture(scope="module")
def paper_cert(paper_pdlf):
    return paper_pdlf.certify((0.06, 0.065))


def test_paper_certified_cells_have_no_unstable_sample(paper_loop, paper_pdlf):
    """Every certified cell of the paper example, sampled exactly: one unstable sample fails."""
    certified = 0
    for cell in PAPER_CELLS:
        cert = paper_pdlf.certify(cell)
        if cert.status is CellStatus.CERTIFIED:
            certified += 1
            # strict < 0: a certified cell must be robustly stable at every sample
            assert sampled_worst(paper_loop, cell, cert.tau_v_max) < 0, cell
    assert certified >= 5  # the check is not vacuous (measured: all 7 cells certify)


@pytest.mark.slow
def test_cells_below_the_sampled_boundary_are_never_certified(paper_loop, paper_pdlf):
    """τ_q = 0.05 is unstable (Fig. 4 and the sampled analysis): no cell containing it may certify."""
    for cell in [(0.05, 0.0536), (0.045, 0.05), (0.0534, 0.0535)]:
        assert sampled_worst(paper_loop, cell, 0.02, n_tq=3) > 0  # the cell holds an unstable sample
        assert paper_pdlf.certify(cell).status is not CellStatus.CERTIFIED


small_loops = st.builds(
    lambda seed, nu, nz, nz_bar, h, k, m, n_unc: synthetic(seed=seed, nu=nu, nz=nz, nz_bar=nz_bar, h=h, k=k,
                                                          l=nu + k, m=m, n_uncertain=n_unc),
    seed=st.integers(0, 2**31 - 1), nu=st.integers(1, 2), nz=st.integers(0, 1), nz_bar=st.integers(0, 1),
    h=st.integers(0, 1), k=st.integers(0, 1), m=st.integers(1, 2), n_unc=st.integers(1, 2))


@pytest.mark.slow
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(loop=small_loops, tq=st.floats(0.01, 1.0), width=st.floats(1.01, 1.5), tv_scale=st.floats(0.5, 10.0))
def test_hypothesis_certified_cells_have_no_unstable_sample(loop, tq, width, tv_scale):
    """Random loops (≤ 12 states, ≤ 4 vertices), random cells and τ̄_v (up to 10× the loop's,
    so that some cells are unstable): whatever is certified must survive sampling."""
    assume(loop.n_states <= 12)
    tv = loop.tau_v_max * tv_scale
    cell = (tq, tq * width)
    cert = certify(loop, cell, method="pdlf", tau_v_max=tv)
    if cert.status is CellStatus.CERTIFIED:
        assert sampled_worst(loop, cell, tv, n_random=4, n_tq=4, n_tv=4) < 0


@pytest.mark.slow
def test_fixed_seed_loops_certify_and_survive_sampling():
    """Deterministic companion of the hypothesis test, asserting that cells do get certified."""
    certified = 0
    for seed in (0, 4, 7):
        loop = synthetic(seed=seed, nu=2, nz=0, nz_bar=1, h=1, m=1, n_uncertain=2)
        c = Certifier(loop, "pdlf")
        for cell in [(0.05, 0.06), (0.5, 0.6)]:
            cert = c.certify(cell)
            if cert.status is CellStatus.CERTIFIED:
                certified += 1
                assert sampled_worst(loop, cell, loop.tau_v_max) < 0
    assert certified >= 3


# ----------------------------------------------------------------------------- tampering


def test_roundtrip_file_verifies(tmp_path, paper_cert):
    path = paper_cert.to_json(tmp_path / "c.json")
    report = verify(Certificate.from_json(path))
    assert report.ok and not report.reasons


def _edit(tmp_path, cert, change):
    path = cert.to_json(tmp_path / "c.json")
    d = json.loads(path.read_text())
    change(d)
    path.write_text(json.dumps(d))
    return Certificate.from_json(path)


def test_tampered_margin_fails(tmp_path, paper_cert):
    edited = _edit(tmp_path, paper_cert, lambda d: d["margins"].update(decay=d["margins"]["decay"] * 2))
    report = verify(edited)
    assert not report.ok
    assert any("margins.decay" in r for r in report.reasons)
    # even with the digest recomputed (a careful forger), the margin no longer matches
    forged = edited.sealed()
    assert not verify(forged).ok and any("margins.decay" in r for r in verify(forged).reasons)


def test_edited_cell_fails(tmp_path, paper_cert):
    """Widening the cell in the file: digest and the recomputed conditions both object."""
    edited = _edit(tmp_path, paper_cert, lambda d: d.update(tau_q=[0.04, 0.065]))
    report = verify(edited)
    assert not report.ok
    assert any("digest" in r for r in report.reasons)
    resealed = dataclasses.replace(edited, margins={}).sealed()
    assert not verify(resealed).ok  # 0.04 is unstable: the vertex conditions cannot hold
    assert not verify(dataclasses.replace(edited, digest="")).ok  # and a missing digest is never accepted


def _with_terms(cert, terms):
    lyap = dataclasses.replace(cert.lyapunov, terms=tuple(terms))
    return dataclasses.replace(cert, lyapunov=lyap, margins={}).sealed()


def test_p_not_positive_definite_fails(paper_loop, paper_cert):
    terms = [dict(t) for t in paper_cert.lyapunov.terms]
    terms[0]["P11"] = -terms[0]["P11"]
    report = verify(_with_terms(paper_cert, terms))
    assert not report.ok
    pe = {c.name: c for c in report.conditions}["pe"]
    assert pe.margin < 0 and not pe.ok
    # The verdict must rest on pe itself, not only on the decay condition that fails with it.
    # (pe is hard to break alone: where He(P M) < 0 at a vertex whose loop is stable,
    # Lyapunov's inertia theorem makes P E > 0 there, and this loop is stable at small τ_v.
    # Measured: a P with the decay LMIs only is infeasible on the unstable cells
    # (0.02, 0.0201), (0.03, 0.0301), (0.04, 0.0401).)
    assert any(r.startswith("pe:") for r in report.reasons), report.reasons


def test_asymmetric_diagonal_block_fails(paper_cert, paper_loop):
    """P11 must be exactly symmetric, otherwise P E is not and V = Zᵀ P E Z proves nothing."""
    terms = [dict(t) for t in paper_cert.lyapunov.terms]
    terms[0]["P22"] = terms[0]["P22"].copy()
    terms[0]["P22"][0, 1] += 1e-9
    sol = dataclasses.replace(paper_cert.lyapunov, terms=tuple(terms))
    data = LoopData.from_loop(paper_loop)
    assert not check_solution(data, sol, paper_cert.tau_q, 0.02).ok
    assert not exact_check(data, sol, paper_cert.tau_q, 0.02).ok


def test_perturbed_p_fails(paper_cert):
    """A P changed after the fact: digest/margins mismatch; a large change breaks the LMIs."""
    rng = np.random.default_rng(3)
    noise = lambda v: 1e-6 * np.abs(v).max() * rng.standard_normal(v.shape)
    symm = lambda v, k: (v + v.T) / 2 if k in ("P11", "P22", "P33") else v
    terms = [{k: symm(v + noise(v), k) for k, v in t.items()} for t in paper_cert.lyapunov.terms]
    lyap = dataclasses.replace(paper_cert.lyapunov, terms=tuple(terms))
    assert not verify(dataclasses.replace(paper_cert, lyapunov=lyap)).ok  # margins recorded ≠ recomputed
    big = [{k: symm(v * (1 + rng.standard_normal(v.shape)), k) for k, v in t.items()} for t in paper_cert.lyapunov.terms]
    assert not verify(_with_terms(paper_cert, big)).ok


def test_p_from_another_loop_fails(paper_loop, paper_cert):
    """Same dimensions, other box (g in [0.5, 3]): its P does not certify the paper loop, and
    the paper's certificate refuses to be checked against the other loop."""
    other = dataclasses.replace(paper_loop, plant=PlantBox(nu=2, g=(0.5, 3.0), F2=(0.0, (-3.5, -2.5))), actual=None)
    theirs = Certifier(other, "pdlf").certify((0.1, 0.12))
    assert theirs.status is CellStatus.CERTIFIED
    transplanted = dataclasses.replace(paper_cert, lyapunov=theirs.lyapunov, tau_q=(0.06, 0.065), margins={}).sealed()
    assert not verify(transplanted).ok
    report = verify(paper_cert, other)  # the paper's certificate does not cover the other box
    assert not report.ok and any("not inside the certificate's box" in r for r in report.reasons)


def test_garbage_shapes_are_reported_not_raised(paper_loop):
    data = LoopData.from_loop(paper_loop)
    bad = LyapunovSolution("pdlf", ({k: np.zeros((1, 1)) for k in data.block_shapes()},))
    report = check_solution(data, bad, (0.1, 0.2), 0.02)
    assert not report.ok and report.reasons


# ----------------------------------------------------------------------------- the bounds


@settings(max_examples=200, deadline=None)
@given(alpha=st.floats(-10, 10), beta=st.floats(-10, 10), gamma=st.floats(-5, 5), slack=st.floats(0, 2),
       t=st.floats(-1, 1))
def test_curvature_deficit_bound(alpha, beta, gamma, slack, t):
    """The 1-D fact behind the relaxed multiconvexity: f = α + βt + γt² on [−1, 1] with
    γ ≥ −c satisfies f(t) ≤ max(f(−1), f(1)) + c (module docstring of verification)."""
    c = max(0.0, -gamma) + slack
    f = lambda x: alpha + beta * x + gamma * x * x
    assert f(t) <= max(f(-1.0), f(1.0)) + c + 1e-9 * (1 + abs(alpha) + abs(beta) + abs(gamma))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(2, 12), spread=st.floats(0, 8))
def test_fp_bound_covers_high_precision_eigenvalues(seed, n, spread):
    """The stated bound against 60-digit eigenvalues of the exactly computed He(P M)."""
    rng = np.random.default_rng(seed)
    P = rng.standard_normal((n, n)) * 10 ** rng.uniform(-spread, spread, (n, n))
    M = rng.standard_normal((n, n)) * 10 ** rng.uniform(-spread / 2, spread / 2, (n, n))
    H = P @ M
    H = H + H.T
    lam = np.linalg.eigvalsh(H)
    bound = fp_bound(n, 1, 2 * np.abs(P) @ np.abs(M), H)
    with mpmath.workdps(60):  # restores the global precision afterwards
        Pm, Mm = mpmath.matrix(P.tolist()), mpmath.matrix(M.tolist())
        Hm = Pm * Mm
        Hm = Hm + Hm.T
        exact = sorted(float(x) for x in mpmath.eigsy(Hm, eigvals_only=True))
    assert np.max(np.abs(np.array(exact) - lam)) <= bound


def test_curvature_deficit_is_charged_to_decay(paper_loop, paper_cert):
    """Make He(P_1 M̃_1) visibly indefinite: the deficit grows and the decay requirement with it."""
    data = LoopData.from_loop(paper_loop)
    terms = [dict(t) for t in paper_cert.lyapunov.terms]
    terms[1]["P11"] = terms[1]["P11"] + 1e-7 * np.eye(terms[1]["P11"].shape[0])
    sol = dataclasses.replace(paper_cert.lyapunov, terms=tuple(terms))
    report = check_solution(data, sol, paper_cert.tau_q, paper_cert.tau_v_max)
    base = paper_cert.verification
    assert report.curvature_deficit[0] > base.curvature_deficit[0]
    decay = {c.name: c for c in report.conditions}["decay"]
    assert decay.required >= sum(report.curvature_deficit)


# ----------------------------------------------------------------------------- exact mode


def test_exact_mode_accepts_a_real_certificate_and_rejects_tampering(paper_loop, paper_cert):
    data = LoopData.from_loop(paper_loop)
    good = exact_check(data, paper_cert.lyapunov, paper_cert.tau_q, paper_cert.tau_v_max)
    assert good.ok and good.checked == 2 * 4 + 16 + 16 + 2  # curvature, decay, pe counts for p = 2
    assert verify(paper_cert, exact=True).exact is True
    terms = [dict(t) for t in paper_cert.lyapunov.terms]
    terms[0]["P33"] = terms[0]["P33"] * 0.01
    bad = exact_check(data, dataclasses.replace(paper_cert.lyapunov, terms=tuple(terms)), paper_cert.tau_q, 0.02)
    assert not bad.ok and bad.failures


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(1, 6), shift=st.floats(-3, 3))
def test_exact_pd_agrees_with_eigenvalues_away_from_zero(seed, n, shift):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    S = A @ A.T / n + shift * np.eye(n)
    lam = np.linalg.eigvalsh(S)[0]
    if abs(lam) > 1e-8:  # far from singular, floating point decides reliably
        assert is_positive_definite([[Fraction(float(x)) for x in row] for row in S]) == (lam > 0)


def test_exact_pd_decides_what_floating_point_cannot():
    tiny = Fraction(1, 2**80)
    assert is_positive_definite([[1, 1], [1, 1 + tiny]])       # det = 2^-80 > 0
    assert not is_positive_definite([[1, 1], [1, 1]])          # singular
    assert not is_positive_definite([[1, 1], [1, 1 - tiny]])   # det < 0
    lo, hi = sqrt_bounds(Fraction(2))
    assert lo * lo <= 2 <= hi * hi and hi - lo < Fraction(1, 2**58)


def test_a_certificate_for_0_06_to_0_065_presented_for_0_06_to_10_is_refused(paper_loop):
    """Issue 22, item 6: the certificate-path tests widened cells only downwards, so a numpy check
    that read only the lower end a of the cell [a, b] went unseen. A P certified on [0.06, 0.065],
    claimed (digest recomputed) for [0.06, 10], shares the lower end and must fail at the upper one."""
    cert = certify(paper_loop, (0.06, 0.065))
    assert cert.status is CellStatus.CERTIFIED and verify(cert).ok
    wide = dataclasses.replace(cert, tau_q=(0.06, 10.0)).sealed()
    r = verify(wide)
    assert not r.ok
    decay = next(c for c in r.conditions if c.name == "decay")
    assert not decay.ok and "tau=(10," in decay.worst_vertex      # refused at the upper end, b = 10
    assert any("decay" in x and "tau=(10," in x for x in r.reasons), r.reasons
    # the same check, called directly on the P: fine on its own cell, not on the wider one
    data = LoopData.from_loop(paper_loop)
    assert check_solution(data, cert.lyapunov, (0.06, 0.065), 0.02).ok
    assert not check_solution(data, cert.lyapunov, (0.06, 10.0), 0.02).ok
