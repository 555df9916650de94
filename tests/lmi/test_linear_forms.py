"""Matrices affine in decision variables (dobcert/lmi/linear_forms.py) against plain numpy.

The conic program of the recovery and noise channels is built by passing
:class:`~dobcert.lmi.linear_forms.Linear` matrices through the same builders the numpy
check evaluates; at any point x its matrices must be the builders' numpy values at the
blocks x encodes (an independent evaluation), and its svec layout must be Clarabel's.
"""

from __future__ import annotations

import numpy as np
import pytest

import dobcert
from dobcert.lmi.conic_solvers import ClarabelSolver
from dobcert.lmi.linear_forms import Linear, bmat, conic_problem, variables
from dobcert.lmi.recovery import DECAY, _program, loop_data
from dobcert.lmi.structure import BLOCKS, SYMMETRIC
from dobcert.lmi.structures import get_structure
from dobcert.systems.error import error_system


@pytest.mark.parametrize("example,channel", [("paper", "n_y"), ("paper", "d_dot"), ("zero_dynamics", "yr_dot")])
def test_program_at_a_point_is_the_numpy_program(example, channel):
    es = error_system(getattr(dobcert.examples, example)())
    data = loop_data(es)
    structure = get_structure("pdlf")
    K = structure.n_terms(data.p)
    lifted = channel == "yr_dot" and not es.channel(channel).theta_free
    shapes = data.block_shapes()
    spec = [(*shapes[k], k in SYMMETRIC) for _ in range(K) for k in BLOCKS] + ([(data.n, data.n, False)] * 2
                                                                              if lifted else [])
    vs = variables(spec, extra=1)
    nv = vs[-1].coef.shape[0] - 1
    x = np.random.default_rng(7).normal(size=nv)
    at = lambda v: v.value(x)
    terms_l = [dict(zip(BLOCKS, vs[i * 6:(i + 1) * 6])) for i in range(K)]
    terms_n = [{k: at(v) for k, v in t.items()} for t in terms_l]
    for t in terms_n:  # a symmetric block's scalars fill both triangles
        assert all(np.array_equal(t[k], t[k].T) for k in SYMMETRIC)
    R = (vs[K * 6], vs[K * 6 + 1]) if lifted else (None, None)
    Rn = tuple(None if r is None else at(r) for r in R)
    mu = DECAY * data.scale
    lin = _program(es, channel, (0.1, 0.105), 0.02, structure, terms_l, *R, vs[-1], mu, bmat)
    num = _program(es, channel, (0.1, 0.105), 0.02, structure, terms_n, *Rn, at(vs[-1]), mu, np.block)
    assert len(lin) == len(num) > 0
    for G, H in zip(lin, num):
        assert isinstance(G, Linear)
        np.testing.assert_allclose(G.value(x), H, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(H).max())))


def test_conic_problem_solves_a_known_sdp():
    """min x s.t. [[x, 1], [1, x]] ⪰ 0 and x ≥ 0: x = 1 (Clarabel's svec, off-diagonals × √2)."""
    (x,) = variables([], extra=1)
    G = bmat([[x, np.ones((1, 1))], [np.ones((1, 1)), x]])
    out = ClarabelSolver().solve(conic_problem([G], np.array([1.0]), nonneg=(0,)))
    assert out.status.has_solution and abs(float(out.x[0]) - 1.0) < 1e-6


def test_products_of_variables_are_refused():
    X, Y = variables([(2, 2, False), (2, 2, False)])
    with pytest.raises(TypeError):
        X @ Y
