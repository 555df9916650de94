"""The sampled recovery lower bound's arithmetic (dobcert.references.recovery).

A lower bound |T(jω)| at one (plant, τ_q, τ_v) can never exceed that single loop's exact H∞
norm. On synthetic seed 2434 (ν = 3, 21 states) near τ_q ≈ 0.0131, τ_v = 1e-5 the implementable
loop's matrix reaches ‖A‖₂ ≈ 1.6e19, and the unbalanced frequency response came out 8 % high at
a lightly damped resonance (3.177 against 2.937), above the certified γ_d.
"""

import control
import mpmath
import numpy as np
import pytest

from dobcert.model.examples import synthetic
from dobcert.references.recovery import error_transfer, sampled_gains
from dobcert.systems.error import error_system
from dobcert.systems.realizations import closed_loop_system

CELL = (0.013007549243984966, 0.013007549243984966 * 1.02)


@pytest.fixture(scope="module")
def stiff():
    return synthetic(seed=2434, nu=3, nz=2, nz_bar=2, h=0, l=3, k=0, m=3, n_uncertain=1)


def _mp_response(A, b, C, w: float) -> complex:
    """C (jωI − A)⁻¹ b / (jω) of the same float matrices, in 60-digit arithmetic."""
    with mpmath.workdps(60):
        n = A.shape[0]
        K = mpmath.matrix([[(mpmath.mpc(0, w) if i == j else 0) - mpmath.mpf(float(A[i, j])) for j in range(n)]
                           for i in range(n)])
        x = mpmath.lu_solve(K, mpmath.matrix([mpmath.mpf(float(v)) for v in b]))
        g = sum(mpmath.mpf(float(C[0, i])) * x[i] for i in range(n)) / mpmath.mpc(0, w)
        return complex(g)


def test_stiff_loop_response_matches_high_precision_and_descriptor(stiff):
    pt = stiff.point({"g": float(error_system(stiff).lo[0])})  # the box vertex g = lo (the only interval)
    tq, tv = 0.013136980782561408, 1e-5
    A, B, C = closed_loop_system(stiff, tq, tv, pt)
    assert np.linalg.norm(A, 2) > 1e18  # the stiffness this test is about
    es = error_system(stiff)
    k = [c.name for c in es.channels].index("d_dot")
    T = error_transfer(stiff, "d_dot", tq, tv, pt.to_dict())
    ws = np.linspace(0.8680, 0.8695, 7)  # across the resonance, damping ≈ 8e-4
    got = T(ws)
    want = np.array([_mp_response(A, B[:, 1], C, w) for w in ws])
    other = es.transfer(k, stiff.plant.theta(pt), tq, tv, ws)
    np.testing.assert_allclose(got, want, rtol=1e-4)
    np.testing.assert_allclose(other, want, rtol=1e-4)


def test_sampled_bound_never_above_the_exact_norm_at_its_argmax(stiff):
    s = sampled_gains(stiff, CELL, stiff.unmodeled.tau_max, n_random=2, n_tau_v=3, channels=("d_dot",))["d_dot"]
    es = error_system(stiff)
    d, ch = es.descriptor, es.channel("d_dot")
    theta = stiff.plant.theta(stiff.point(s.plant))
    A = d.M(theta) / d.e_diag(s.tau_q, s.tau_v)[:, None]
    exact = control.system_norm(control.ss(A, -ch.z_ss[:, None], es.C, 0), p="inf", method="scipy", tol=1e-10,
                                print_warning=False)
    assert s.value <= exact * (1 + 1e-6), (s.value, exact)
    assert s.value >= 0.99 * exact  # and the sampled peak found the resonance
