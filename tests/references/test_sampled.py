"""Sampled exact stability (dobcert.references.sampled): a necessary condition, checked against the
implementable closed loop, an independent root finder and the paper's Fig. 4."""


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

import dobcert
from dobcert.core.exceptions import ModelError
from dobcert.model.loop import spectral_abscissa
from dobcert.references.sampled import plant_samples, sampled_stability, tau_v_grid, worst_abscissa

from soundness import abscissa
from strategies import loops


def test_figure_4_actual_plant_at_tau_v_002(paper_loop):
    """Joo (2024) Fig. 4: τ_v = 0.02, the true plant (g = 4, F2 = [0, −2]): τ_q = 0.05 is
    unstable, 0.06 (and 0.12) stable. n_tau_v = 1 samples τ_v = τ̄_v = 0.02 only."""
    s = sampled_stability(paper_loop, (0.03, 0.3), plants=[paper_loop.actual], n_tau_v=1)
    assert not s.is_stable(0.05) and s.is_stable(0.06) and s.is_stable(0.12)
    assert len(s.witnesses) == 1 and s.witnesses[0].abscissa > 0


def test_box_robust_boundary_at_tau_v_max_002(paper_loop):
    """Box-robust over 0 < τ_v ≤ 0.02: the same verdicts as Fig. 4, and the lower end equals
    the true plant's boundary at τ_v = 0.02 found independently: brentq on the abscissa of
    the implementable realization dobcert.closed_loop (not the descriptor form)."""
    s = sampled_stability(paper_loop, (0.01, 10.0))
    assert not s.is_stable(0.05) and s.is_stable(0.06)
    assert len(s.stable_intervals) == 1
    lo, hi = s.stable_intervals[0]
    assert hi == 10.0  # reaches the end of the range, keeps it
    f = lambda t: spectral_abscissa(dobcert.closed_loop(paper_loop, t, 0.02))  # noqa: E731
    root = brentq(f, 0.05, 0.06, xtol=1e-12)
    # the bisected end is on the stable side, within a factor 1 + rtol of the boundary
    assert root <= lo <= root * (1 + s.rtol)
    assert f"{root:.4g}" == "0.05353"  # reported in the closing note


def test_refined_ends_are_within_rtol(paper_loop):
    """Every inner end is stable and a point a factor (1 + rtol) outside it is not."""
    s = sampled_stability(paper_loop, (0.01, 10.0), n_random=4)
    # checked with another sampler (not dobcert.references.sampled): the box vertices, the
    # actual plant and 16 geometric τ_v values, eigenvalues of dobcert.closed_loop. The
    # paper's instability appears first at a vertex, so both samplers see the same ends.
    plants = [*paper_loop.plant.vertices(), paper_loop.actual]
    tvs = paper_loop.tau_v_max * np.geomspace(1e-3, 1, 16)
    worst = lambda tq: max(abscissa(paper_loop, tq, tv, p) for p in plants for tv in tvs)
    assert len(s.stable_intervals) == 1 and s.stable_intervals[0][0] > s.tau_q_range[0]
    for lo, _hi in s.stable_intervals:
        assert worst(lo) < 0
        assert worst(lo / (1 + s.rtol)) > 0


def test_witness_is_reproduced_by_closed_loop(paper_loop):
    """A witness names (τ_q, τ_v, plant): dobcert.closed_loop there has that abscissa."""
    s = sampled_stability(paper_loop, (0.01, 10.0))
    assert s.witnesses
    for w in s.witnesses:
        a = spectral_abscissa(dobcert.closed_loop(paper_loop, w.tau_q, w.tau_v, w.plant))
        # implementable vs descriptor realization: same eigenvalues up to rounding of
        # matrices with entries up to 1/τ_q^l (τ_q ≥ 0.01, l = 2: 1e4); 1e-6 relative is ample
        assert a > 0 and a == pytest.approx(w.abscissa, rel=1e-6)
    assert "not a certificate" in s.kind


@settings(max_examples=25, deadline=None)
@given(loop=loops(max_uncertain=3), tq=st.floats(0.05, 2.0))
def test_worst_abscissa_is_the_max_over_closed_loop_samples(loop, tq):
    """Brute force over dobcert.closed_loop (implementable form (6)–(9)), plant by plant."""
    plants = plant_samples(loop, n_random=2, seed=3)
    tvs = tau_v_grid(loop.tau_v_max, 4)
    mats = [dobcert.closed_loop(loop, tq, tv, p) for p in plants for tv in tvs]
    brute = max(spectral_abscissa(A) for A in mats)
    radius = max(np.abs(np.linalg.eigvals(A)).max() for A in mats)
    w = worst_abscissa(loop, tq, plants=plants, n_tau_v=4)
    # same spectra: tests/systems/test_realizations.py bounds the difference of the two realizations'
    # eigenvalues by 1e-7 relative to the spectral radius (which grows like 1/τ_v here)
    assert abs(w.abscissa - brute) <= 1e-7 * max(1.0, radius)


def test_defective_pole_near_the_axis_is_not_called_unstable(paper_loop):
    """At the nominal plant (g = g_n, F2 = F̄2) the closed loop keeps the Q-filter's
    double pole −1/τ_q, a Jordan block. With τ_q = 1e4 it sits at −1e-4, inside the band
    √eps·‖A‖_F ≈ 2e-3 (τ_v down to 2e-5), so the bounds decide: stable, at −1e-4."""
    nominal = {"g": 1.0, "F2": [0.0, -3.0]}
    w = worst_abscissa(paper_loop, 1e4, plants=[nominal])
    assert w.abscissa < 0
    # −1/τ_q up to the O(τ_v/τ_q) coupling to the actuator (τ_v ≤ 0.02: relative ≤ 2e-6)
    # and the refinement's own error; 1e-3 relative is loose but enough to tell the sign
    assert w.abscissa == pytest.approx(-1e-4, rel=1e-3)


def exact_nonnormal_matrix(sign, seed=1, n=8):
    """S T S⁻¹ with T upper triangular (a Jordan pair at sign·2⁻²⁰, then −1 … −(n−2), and
    integer couplings up to 64) and S unit lower triangular with small integers. Every
    entry is computed in rationals and is exactly a float, so the float matrix's exact
    eigenvalues are the diagonal of T."""
    import sympy

    rng = np.random.default_rng(seed)
    U = np.triu(rng.integers(-64, 65, (n, n)), 1)
    L = np.tril(rng.integers(-2, 3, (n, n)), -1)
    d = [sympy.Rational(sign, 2**20)] * 2 + [sympy.Integer(-k) for k in range(1, n - 1)]
    T = sympy.Matrix(n, n, lambda i, j: d[i] if i == j else int(U[i, j]))
    S = sympy.eye(n) + sympy.Matrix(L)
    A = S * T * S.inv()
    Af = np.array(A.tolist(), dtype=float)
    assert all(sympy.Rational(float(Af[i, j])) == A[i, j] for i in range(n) for j in range(n))
    return Af


@pytest.mark.parametrize("sign", [-1, 1])
def test_spectral_abscissae_against_an_exactly_known_defective_matrix(sign):
    """The true abscissa is sign·2⁻²⁰ (exactly). For sign = −1 float64 eigvals returns a
    spurious +0.013 (the Jordan pair is split by √(eps·coupling)); the decided value must
    have the right sign and, from the extended-precision step, be 2⁻²⁰ to ~1e-8 relative
    (40 digits resolve a defective pair to ~√(1e-40)·‖A‖ ~ 1e-16 absolute)."""
    from dobcert.references.sampled import spectral_abscissae

    A = exact_nonnormal_matrix(sign)
    if sign < 0:
        assert np.linalg.eigvals(A).real.max() > 1e-3  # what float64 alone would say
    r = spectral_abscissae(A[None])
    assert r.values[0] == pytest.approx(sign * 2.0**-20, rel=1e-6)
    assert r.n_extended == 1 and r.n_marginal == 0


def test_plant_samples(paper_loop):
    pts = plant_samples(paper_loop, n_random=5, seed=7)
    assert len(pts) == 4 + 5 + 1
    assert {(p.g, p.F2[1]) for p in pts[:4]} == {(1.0, -3.0), (1.0, -2.0), (4.0, -3.0), (4.0, -2.0)}
    assert all(paper_loop.plant.contains(p) is None for p in pts)
    assert pts[-1] is paper_loop.actual
    again = plant_samples(paper_loop, n_random=5, seed=7)
    assert [p.g for p in again] == [p.g for p in pts]  # seeded


def test_tau_v_grid_reaches_tau_v_max_and_near_zero():
    g = tau_v_grid(0.02, 12)
    assert g[-1] == 0.02 and g[0] == pytest.approx(2e-5) and np.all(np.diff(g) > 0)


def test_every_sample_counted(paper_loop):
    s = sampled_stability(paper_loop, (0.01, 10.0), n_random=4, n_tau_v=5, n_grid=10)
    per_tau_q = s.n_plants * s.n_tau_v
    assert s.n_plants == 4 + 4 + 1 and s.n_tau_v == 5
    assert s.n_spectra % per_tau_q == 0 and s.n_spectra >= 10 * per_tau_q


@pytest.mark.parametrize("kw, field", [(dict(tau_q_range=(1.0, 0.5)), "tau_q_range"),
                                       (dict(tau_q_range=(0.0, 1.0)), "tau_q_range"),
                                       (dict(rtol=0.0), "rtol"), (dict(tau_v_max=-1.0), "tau_v_max"),
                                       (dict(n_grid=1), "n_grid"), (dict(n_random=-1), "n_random")])
def test_bad_arguments_name_the_field(paper_loop, kw, field):
    with pytest.raises(ModelError) as e:
        sampled_stability(paper_loop, **kw)
    assert e.value.field == field


def test_fully_stable_range_has_no_witness(paper_loop):
    s = sampled_stability(paper_loop, (0.1, 1.0))
    assert s.stable_intervals == [(0.1, 1.0)] and s.witnesses == [] and s.n_marginal == 0
    assert s.tau_v_max == paper_loop.tau_v_max and s.tau_q_range == (0.1, 1.0)
