"""Theorem 2's robust evaluation stops once its answer is final (issue 23: timing.analytic).

More plant points can only narrow the intersected interval (every constant is a max or a
min over the points), so an empty answer after some points is the answer over all of
them. These tests compare the early-stopped evaluation with the one over every point of
the 5^p grid, and check that a non-empty interval still sees every point.
"""

from __future__ import annotations

import dataclasses

import pytest

import dobcert
from dobcert.model.loop import PlantBox
from dobcert.references.gammas import analytic_points, spread_points
from dobcert.references.theorem2 import FIRST_CHUNK, _constants, _evaluate, _points, analytic_bounds, tau_v_threshold


def _zero_dynamics_p3():
    return dobcert.examples.zero_dynamics()   # g, F1, F2 uncertain: 125 grid points


def test_spread_points_are_the_grid_vertices_first():
    loop = _zero_dynamics_p3()
    grid = analytic_points(loop)
    spread = list(spread_points(loop))
    key = lambda p: (p.g, tuple(p.F1), tuple(p.F2))  # noqa: E731
    assert len(spread) == len(grid) == 125 and sorted(map(key, spread)) == sorted(map(key, grid))
    assert sorted(map(key, spread[:8])) == sorted(map(key, loop.plant.vertices()))
    # up to FIRST_CHUNK points: the grid's own order (the paper example's 25)
    paper = dobcert.examples.paper()
    assert [key(p) for p in spread_points(paper)] == [key(p) for p in analytic_points(paper)]


def test_an_empty_answer_stops_early_and_is_the_answer_over_every_point():
    loop = _zero_dynamics_p3()
    b = analytic_bounds(loop)
    assert b.interval is None and len(b.points) == FIRST_CHUNK < 125
    every, failed, _ = _points(loop, None, 0.0, 5)
    assert len(every) == 125 and not failed
    full = _evaluate(_constants(every), loop.tau_v_max)
    assert full["interval"] is None
    # the full grid's constants are at least as restrictive as the evaluated subset's
    sub = _constants(list(b.points))
    allc = _constants(every)
    assert all(x >= y for x, y in zip(allc.L, sub.L)) and all(x <= y for x, y in zip(allc.H, sub.H))
    assert allc.d_lo >= sub.d_lo and allc.d_hi <= sub.d_hi


def test_a_non_empty_interval_is_intersected_over_every_point():
    loop = _zero_dynamics_p3()
    tv = tau_v_threshold(loop) / 2
    b = analytic_bounds(loop, tau_v_max=tv)
    assert b.interval is not None and len(b.points) == 125
    every, _, _ = _points(loop, None, 0.0, 5)
    assert b.interval == pytest.approx(_evaluate(_constants(every), tv)["interval"], rel=1e-12)


def test_a_point_where_theorem2_fails_stops_early_with_the_reason():
    """triple's Q gives A_f non-Hurwitz for g >= 9: a box over g in [0.5, 12] with two more
    uncertain scalars (125 points) stops after the first chunk that holds such a point."""
    loop = dobcert.examples.triple()
    wide = dataclasses.replace(loop, plant=PlantBox(nu=3, g=(0.5, 12.0), F2=[(-1.2, -0.8), (-3.5, -2.5), -3.0]),
                               actual=None)
    b = analytic_bounds(wide, tau_v_max=1e-9)
    assert b.interval is None and b.reason.startswith("Theorem 2 does not apply at") and "A_f" in b.reason
    assert f"of {FIRST_CHUNK} plant points" in b.reason   # the first chunk (vertices first) settled it
