"""Theorem 2 (dobcert.references.theorem2): each γ against an independent numpy evaluation of its
definition (docs/theory.md §4), the δ choice against brute force, the emptiness threshold
against a closed form, and soundness against the sampled exact analysis."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dobcert
from dobcert.core.exceptions import ModelError
from dobcert.core.validate import MIN_TIME_CONSTANT
from dobcert.references.sampled import sampled_stability
from dobcert.references.theorem2 import analytic_bounds, analytic_points, gammas_at, tau_v_threshold

from strategies import loops

# Tolerance of γ comparisons: both sides solve 2×2 … 4×4 Lyapunov equations and take
# 2-norms of products of O(10) matrices with condition numbers below ~1e3 (F_s, A_f, A_v
# of the paper example have distinct or double eigenvalues of size 0.5 … 3); 1e-9
# relative is far above the ~1e-13 rounding and far below any wrong sign or factor.
GAMMA_RTOL = 1e-9


def lyap_kron(F):
    """P with P F + Fᵀ P = −2I by the Kronecker form (not scipy's Bartels–Stewart)."""
    n = F.shape[0]
    K = np.kron(np.eye(n), F.T) + np.kron(F.T, np.eye(n))
    P = np.linalg.solve(K, -2 * np.eye(n).reshape(-1)).reshape(n, n)
    return (P + P.T) / 2


def norm2(M):
    return float(np.linalg.svd(M, compute_uv=False)[0]) if M.size else 0.0


def paper_gammas(g, f, theta_sup=0.0):
    """γ1 … γ12 of the paper example at (g, F2 = [0, f]) built from the closed forms of
    docs/theory.md (§3 reduced matrices, §4 Theorem 2), independently of dobcert.reduced.
    h = 0 and n = n̄ = ν = 2, so X = x; Z1 = [ξ; ζ]; Z2 = v."""
    g_n, H, D = 1.0, 3.0, 3.0
    F2, F2n = np.array([[0.0, f]]), np.array([[0.0, -3.0]])
    A = np.array([[0.0, 1.0], [0.0, 0.0]]); B = np.array([[0.0], [1.0]]); C = np.array([[1.0, 0.0]])
    Axi = np.array([[0.0, 1.0], [-1.0, -2.0]]); Bxi = np.array([[0.0], [1.0]]); Cxi = np.array([[1.0, 0.0]])
    Av = np.array([[0.0, 1.0], [-1.0, -2.0]]); Bv = np.array([[0.0], [1.0]]); Cv = np.array([[1.0, 0.0]])
    r = g / g_n
    A_f = np.block([[Axi - r * Bxi @ Cxi, r * Bxi @ Cxi], [-Bxi @ Cxi, Axi + Bxi @ Cxi]])      # (24)
    A_qx = np.vstack([Bxi @ (F2 - F2n - g * H * C) / g_n, -Bxi * H @ C])
    A_xq = g * B @ np.hstack([-Cxi, Cxi])
    A_s = A + B @ (F2 - g * H * C)
    A_xv = g * B @ Cv
    A_qv = np.vstack([r * Bxi @ Cv, np.zeros((2, 2))])
    A_vx = -Bv * H @ C
    A_vq = np.hstack([-Bv @ Cxi, Bv @ Cxi])
    B_q = np.block([[r * Bxi * D, r * Bxi], [Bxi * D, np.zeros((2, 1))]])
    B_x = np.hstack([g * B * D, g * B])
    Bb_v = np.hstack([Bv * D, np.zeros((2, 1))])
    Afi, Avi = np.linalg.inv(A_f), np.linalg.inv(Av)
    F_s = A_s - A_xq @ Afi @ A_qx                                                              # (23)
    F_q, F_v = Afi @ A_qx @ F_s, Avi @ A_vx @ F_s
    mid = B_x - A_xq @ Afi @ B_q
    B_r = np.hstack([F_q, Afi @ A_qx @ mid, Afi @ B_q])
    Bb_r = np.hstack([F_v, Avi @ A_vx @ mid, Avi @ Bb_v])
    Ps, Pf, Pv = lyap_kron(F_s), lyap_kron(A_f), lyap_kron(Av)
    return {
        1: norm2(Ps @ A_xq + F_q.T @ Pf), 2: norm2(Ps @ A_xv), 3: norm2(Pf @ Afi @ A_qx @ A_xq),
        4: norm2(Pf @ A_qv), 5: norm2(Pf @ Afi @ A_qx @ A_xv), 6: norm2(Pf @ B_r) * theta_sup,
        7: norm2(F_v.T @ Pv), 8: norm2(Pv @ Avi @ A_vq @ A_f),
        9: norm2(Pv @ Avi @ A_vx @ A_xq),          # γ9 as corrected in docs/theory.md §4
        10: norm2(Pv @ Avi @ A_vq @ A_qv), 11: norm2(Pv @ Avi @ A_vx @ A_xv), 12: norm2(Pv @ Bb_r) * theta_sup,
    }, (Ps, Pf, Pv, F_s, A_f, Av)


PAPER_POINTS = [(1.0, -3.0), (1.0, -2.0), (4.0, -3.0), (4.0, -2.0), (2.5, -2.5)]


@pytest.mark.parametrize("g, f", PAPER_POINTS)
def test_each_gamma_against_its_definition(paper_loop, g, f):
    ref, (Ps, Pf, Pv, F_s, A_f, Av) = paper_gammas(g, f, theta_sup=2.0)
    pg = gammas_at(paper_loop, {"g": g, "F2": [0.0, f]}, theta_sup=2.0)
    for i in range(1, 13):
        assert pg.gammas[i] == pytest.approx(ref[i], rel=GAMMA_RTOL, abs=1e-12), f"gamma{i}"
    # Structural zeros of the paper example (not coincidences):
    # γ9 = ‖P_v A_v⁻¹ A_vx A_xq‖: A_vx A_xq = −g H_η B_v (C B) [−C_ξ, C_ξ] and C B = 0 (ν = 2).
    # γ11 = ‖P_v A_v⁻¹ A_vx A_xv‖: A_vx A_xv = −g H_η B_v (C B) C_v = 0 for the same reason.
    # γ10 = ‖P_v A_v⁻¹ A_vq A_qv‖: A_vq A_qv = −(g/g_n) B_v (C_ξ B_ξ) C_v and C_ξ B_ξ = 0
    #       because Q has relative degree l − k = 2 ≥ 2.
    assert pg.gammas[9] == pg.gammas[10] == pg.gammas[11] == 0.0
    if f == -3.0:
        # F2 = F̄2: A_qx's x-column is B_ξ(F2 − F̄2 − g H C)/g_n and (F2 − F̄2) B = 0, C B = 0,
        # so A_qx A_xv = 0 and A_qx A_xq = 0: γ5 = γ3 = 0.
        assert pg.gammas[5] == pg.gammas[3] == 0.0
    # the Lyapunov matrices
    for P, F in ((pg.P_s, F_s), (pg.P_f, A_f), (pg.P_v, Av)):
        assert np.allclose(P @ F + F.T @ P, -2 * np.eye(F.shape[0]), atol=1e-10)
        assert np.linalg.eigvalsh(P).min() > 0
    assert np.allclose(pg.P_s, Ps, rtol=1e-9, atol=1e-12) and np.allclose(pg.P_f, Pf, rtol=1e-9, atol=1e-12)


def test_signal_gammas_vanish_without_signals(paper_loop):
    """γ6 and γ12 carry sup‖θ(t)‖; with y_r = d = 0 (the default) they are 0."""
    # at τ̄_v = 1e-8 (below the box threshold 5.02e-8) the interval exists, so the comparison
    # of the two intervals is not None == None
    b = analytic_bounds(paper_loop, plant=paper_loop.actual, tau_v_max=1e-8)
    assert b.gammas[6] == b.gammas[12] == 0.0 and b.interval is not None
    b2 = analytic_bounds(paper_loop, plant=paper_loop.actual, signal_bounds=2.0, tau_v_max=1e-8)
    assert b2.gammas[6] > 0 and b2.gammas[12] > 0 and b2.interval == b.interval  # no effect on the interval


def closed_form_threshold(points):
    """The τ̄_v below which the intersected interval is non-empty, by hand, when
    γ9 = γ10 = γ11 = 0 (the paper example). With t = τ̄_v, L1 = max 64γ4², L2 = max 64γ8²,
    H0 = min 1/(8(2γ1²+γ3)), H1 = min 1/(64γ5²), d_lo = max 32γ2², d_hi = min 1/(32γ7²):
    some δ satisfies d_lo t ≤ δ ≤ d_hi/t, L1 t/δ < H0, L2 t δ < H0, L1 t/δ < H1 δ/t and
    L2 t δ < H1 δ/t iff t² < min(d_hi, H0/L2) / max(d_lo, L1/H0, √(L1/H1)) and t² < H1/L2."""
    G = [p for p in points]
    L1 = max(64 * p[4] ** 2 for p in G); L2 = max(64 * p[8] ** 2 for p in G)
    H0 = min(1 / (8 * (2 * p[1] ** 2 + p[3])) for p in G); H1 = min(1 / (64 * p[5] ** 2) for p in G if p[5] > 0)
    dlo = max(32 * p[2] ** 2 for p in G); dhi = min(1 / (32 * p[7] ** 2) for p in G)
    t2 = min(min(dhi, H0 / L2) / max(dlo, L1 / H0, math.sqrt(L1 / H1)), H1 / L2)
    return math.sqrt(t2)


def test_paper_example_at_002_is_empty_and_the_threshold(paper_loop):
    """At τ̄_v = 0.02 the interval is empty (the δ range is empty and τ_lo ≥ τ_hi);
    it becomes non-empty below τ̄_v ≈ 5.02e-8, as the closed form (γ's from the
    independent evaluation above, on the same 5 × 5 grid of the box) says."""
    b = analytic_bounds(paper_loop)
    assert b.interval is None and b.robust and len(b.points) == 25
    assert b.reason.startswith("delta range empty: 32 gamma2^2 tau_v") and "tau_lo >= tau_hi" in b.reason
    assert b.delta_range[0] > b.delta_range[1]
    pts = [paper_gammas(p.g, p.F2[1])[0] for p in analytic_points(paper_loop)]
    ref = closed_form_threshold(pts)
    t = tau_v_threshold(paper_loop)
    assert t == pytest.approx(ref, rel=1e-8)   # bisection to rtol 1e-9
    assert f"{t:.3g}" == "5.02e-08"            # reported in the closing note
    assert analytic_bounds(paper_loop, tau_v_max=t).interval is not None
    assert analytic_bounds(paper_loop, tau_v_max=t * (1 + 1e-6)).interval is None


def test_gamma11_condition_is_reported(paper_loop):
    """zero_dynamics has ν = 1, so C B ≠ 0 and γ11 > 0: at τ̄_v = 0.02 > 1/(16 γ11) the
    reason names that condition first."""
    b = analytic_bounds(dobcert.examples.zero_dynamics())
    assert b.gammas[11] > 0 and b.tau_v_max > b.gamma11_bound
    assert b.reason.startswith("tau_v_max > 1/(16*gamma11)")


def log_ratio(points, tv, delta):
    lo = max(max(16 * p[10] * tv, 64 * p[4] ** 2 * tv / delta, 64 * p[8] ** 2 * delta * tv) for p in points)
    his = []
    for p in points:
        h = [1 / (8 * (2 * p[1] ** 2 + p[3])) if (p[1] or p[3]) else math.inf,
             delta / (64 * p[5] ** 2 * tv) if p[5] else math.inf,
             1 / (64 * delta * p[9] ** 2 * tv) if p[9] else math.inf]
        his.append(min(h))
    return math.log(min(his)) - math.log(lo)


@settings(max_examples=20, deadline=None)
@given(loop=loops(max_uncertain=2), frac=st.floats(0.05, 0.9))
def test_delta_choice_beats_a_fine_grid(loop, frac):
    """The δ of analytic_bounds maximises log(τ_hi/τ_lo) of the intersected interval:
    no δ of a 4001-point geometric grid over the admissible range does better."""
    t = tau_v_threshold(loop, n_grid=3)
    if t == 0.0:  # A_f not Hurwitz somewhere in the box: Theorem 2 does not apply
        return
    tv = frac * t
    if tv < MIN_TIME_CONSTANT:  # below the time constants the model can mean: refused, naming the argument
        with pytest.raises(ModelError, match="tau_v_max"):
            analytic_bounds(loop, tau_v_max=tv, n_grid=3)
        return
    b = analytic_bounds(loop, tau_v_max=tv, n_grid=3)
    assert b.interval is not None
    pts = [p.gammas for p in b.points]
    lo, hi = b.delta_range
    assert lo <= b.delta * (1 + 1e-12) and b.delta <= hi * (1 + 1e-12)
    ours = log_ratio(pts, tv, b.delta)
    assert ours == pytest.approx(math.log(b.interval[1] / b.interval[0]), rel=1e-9, abs=1e-12)
    grid = max(log_ratio(pts, tv, d) for d in np.geomspace(max(lo, 1e-300), hi, 4001))
    assert ours >= grid - 1e-9


def test_robust_interval_lies_in_every_point_interval(paper_loop):
    tv = 1e-8
    b = analytic_bounds(paper_loop, tau_v_max=tv)
    assert b.interval is not None
    for g, f in PAPER_POINTS:
        one = analytic_bounds(paper_loop, tau_v_max=tv, plant={"g": g, "F2": [0.0, f]})
        assert one.interval is not None
        assert one.interval[0] <= b.interval[0] * (1 + 1e-12) and b.interval[1] <= one.interval[1] * (1 + 1e-12)


@pytest.mark.parametrize("factory", [dobcert.examples.paper, dobcert.examples.zero_dynamics, dobcert.examples.triple])
def test_theorem2_is_sound_against_sampled_exact(factory):
    """Where Theorem 2's interval is non-empty (τ̄_v a tenth of its threshold), the sampled
    exact analysis finds no instability inside it: every sample (vertices, random box
    points, the actual plant, 12 τ_v values in (0, τ̄_v]) on a 16-point τ_q grid is stable."""
    loop = factory()
    tv = tau_v_threshold(loop) / 10
    b = analytic_bounds(loop, tau_v_max=tv)
    assert b.interval is not None
    s = sampled_stability(loop.with_tau_v_max(tv), b.interval, n_grid=16)
    assert s.stable_intervals == [b.interval] and s.witnesses == [] and s.n_marginal == 0


def test_af_not_hurwitz_means_no_interval():
    """triple: p_b = s³ + 3s² + 3s + g is not Hurwitz for g ≥ 9 (Lemma 1): Theorem 2 does
    not apply there, so no interval, and the reason says why."""
    with pytest.raises(ModelError, match="A_f"):
        gammas_at(dobcert.examples.triple(), {"g": 10.0})
    b = analytic_bounds(dobcert.examples.triple(), tau_v_max=1e-9, plant={"g": 10.0})
    assert b.interval is None and b.reason.startswith("Theorem 2 does not apply at 1 of 1") and "A_f" in b.reason
    # a box reaching past g = 9: the points with g ≥ 9 fail, the others still give γ's
    import dataclasses

    from dobcert.model.loop import PlantBox
    loop = dobcert.examples.triple()
    wide = dataclasses.replace(loop, plant=PlantBox(nu=3, g=(0.5, 12.0), F2=[-1.0, (-3.5, -2.5), -3.0]), actual=None)
    b = analytic_bounds(wide, tau_v_max=1e-9)
    assert b.interval is None and b.reason.startswith("Theorem 2 does not apply at 10 of 25")
    assert len(b.points) == 15 and tau_v_threshold(wide) == 0.0


@pytest.mark.parametrize("kw", [dict(tau_v_max=-1.0), dict(tau_v_max=math.inf), dict(signal_bounds=-1.0)])
def test_bad_arguments(paper_loop, kw):
    with pytest.raises(ModelError):
        analytic_bounds(paper_loop, **kw)


def test_terms_equal_to_rounding_are_reported_as_a_tie(paper_loop):
    """At g = 1, f = −3, τ̄_v = 1e-4 the best δ is the kink where 64γ4²τ̄_v/δ = 64γ8²δτ̄_v
    (δ = γ4/γ8, by hand from the γ's): the two τ_lo terms are equal up to rounding,
    so both are reported, in Theorem 2's order, whichever of them rounding makes larger."""
    from dobcert.references.theorem2 import TAU_LO_TERMS, TIE_RTOL, _attaining

    b = analytic_bounds(paper_loop, plant={"g": 1.0, "F2": [0.0, -3.0]}, tau_v_max=1e-4)
    g = b.gammas
    assert b.delta == pytest.approx(g[4] / g[8], rel=1e-12)
    lo = [b.tau_lo_terms[k] for k in TAU_LO_TERMS]
    assert lo[1] == pytest.approx(lo[2], rel=1e-14) and lo[0] < lo[1]
    assert b.tau_lo_active == TAU_LO_TERMS[1:]
    assert b.to_dict()["tau_lo_active"] == list(TAU_LO_TERMS[1:])
    x = lo[1]
    for near in (np.nextafter(x, 0), np.nextafter(x, 1), x * (1 + TIE_RTOL / 2)):  # either one rounding up wins
        assert _attaining([0.0, x, near], largest=True) == (1, 2)
        assert _attaining([0.0, near, x], largest=True) == (1, 2)
    assert _attaining([0.0, x, x * (1 + 4 * TIE_RTOL)], largest=True) == (2,)   # a real difference is no tie
    assert _attaining([x, x * (1 + TIE_RTOL / 2), math.inf], largest=False) == (0, 1)
    assert _attaining([math.inf, math.inf], largest=False) == (0, 1)           # two removed terms


def test_a_physical_loop_is_evaluated_over_its_enclosure():
    """Theorem 2 on loops in physical parameters: the points are the grid of the rigorous
    enclosure (a normal-form box holding every plant of the physical box), so the answer is
    the enclosure's, and ``over`` says so (empty on the DC motor at its tau_v_max, non-empty
    on the two-mass drive below its threshold)."""
    from dobcert.model.physical import coefficient_loop

    for loop, tv, n_grid in ((dobcert.examples.dc_motor(), None, 5), (dobcert.examples.two_mass(), 1e-9, 2)):
        box = coefficient_loop(loop)
        phys, coef = analytic_bounds(loop, tau_v_max=tv, n_grid=n_grid), analytic_bounds(box, tau_v_max=tv, n_grid=n_grid)
        assert phys.gammas == coef.gammas and phys.interval == coef.interval and phys.reason == coef.reason
        assert [p.plant for p in phys.points] == [p.plant for p in coef.points]
        enc = box.plant
        assert phys.over.startswith(f"normal-form box g in [{enc.g[0, 0]:.6g}, {enc.g[0, 1]:.6g}]")
        assert f"{loop.plant.declared[0].name} in [" in phys.over
        assert coef.over == "box" and phys.to_dict()["over"] == phys.over
        gs = {p.plant["g"] for p in phys.points}
        assert min(gs) == enc.g[0, 0] and max(gs) == enc.g[0, 1]   # the enclosure's corners
        assert tau_v_threshold(loop, n_grid=n_grid) == tau_v_threshold(box, n_grid=n_grid)
    assert phys.interval is not None
    assert analytic_bounds(loop, plant={"J1": 1.0}).over == "one plant"
