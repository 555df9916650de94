"""Worst-case search (dobcert.references.worst_case) against a dense plant grid, on the
``gap`` example where the seeded samples miss the thin unstable g band of Lemma 1's gap.

The dense grid is an independent reference: 801 g values over the whole box (step 0.005)
times 24 τ_v values, the same rounding-safe abscissa, no optimiser.
"""

import numpy as np
import pytest

import dobcert
from dobcert.references.lemma1 import af_exact
from dobcert.references.sampled import sampled_stability, worst_abscissa
from dobcert.references.worst_case import search_edges, worst_case

RANGE = (1e-4, 10.0)


@pytest.fixture(scope="module")
def gap():
    return dobcert.examples.gap()


@pytest.fixture(scope="module")
def dense(gap):
    (p,) = gap.plant.parameters
    return [{"g": float(g)} for g in np.linspace(p.lo, p.hi, 801)]


@pytest.fixture(scope="module")
def searched(gap):
    seeded = sampled_stability(gap, RANGE)
    return seeded, *search_edges(gap, seeded)


@pytest.mark.slow
def test_the_search_moves_the_edge_to_the_dense_grid(gap, dense, searched):
    seeded, moved, moves = searched
    (lo_seeded, _), (lo, hi) = seeded.stable_intervals[0], moved.stable_intervals[0]
    assert len(moved.stable_intervals) == 1 and hi == RANGE[1]
    # the seeded samples were optimistic by more than 5 % ...
    assert lo > 1.05 * lo_seeded
    # ... and the searched edge is where the dense grid puts it, to 0.5 %
    assert worst_abscissa(gap, lo / 1.005, plants=dense, n_tau_v=24).abscissa > 0
    assert worst_abscissa(gap, lo * 1.005, plants=dense, n_tau_v=24).abscissa < 0
    # the witness is unstable, next to the edge, and its g lies in Lemma 1's gap (A_f unstable)
    (m,) = moves
    assert m.side == "lower" and m.sampled == lo_seeded and m.searched == lo
    assert m.witness.abscissa > 0 and lo / 1.01 < m.witness.tau_q < lo
    assert not af_exact(gap).contains(m.witness.plant["g"])
    assert m.to_dict()["kind"].startswith("worst-case search (necessary condition")


def test_never_below_the_samples_it_starts_from():
    loop = dobcert.examples.zero_dynamics()
    for tq in (0.02, 0.0226, 0.05):
        assert worst_case(loop, tq).abscissa >= worst_abscissa(loop, tq).abscissa
