"""The generated family of issue 23 (benchmarks/family/): loops nobody tuned for.

Every loop is kept twice, as a TOML file and as transfer functions that
``dobcert.from_control`` turns into the same loop in another realization
(benchmarks/family.py). These tests check, independently of the LMI machinery:

* the twins are the same loop: equal closed-loop spectra at sampled (τ_q, τ_v, plant);
* the sampled exact analysis answers the same intervals on both twins;
* every cell the main job certifies on the smallest loops has no unstable sample of the
  implementable realization (tests/soundness.py, independent of the descriptor form the
  LMIs and the sampler use), and lies inside the sampled stable set;
* ``dobcert certify`` on a cell below the sampled edge answers ``refuted`` with a witness
  that is unstable, without solving (exit 1: a negative answer).

The whole family's main jobs are under ``slow``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import dobcert
from dobcert.references.sampled import sampled_stability

from soundness import unstable_samples

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))
family = pytest.importorskip("family")
pytest.importorskip("control")

SPECS = family.load_specs()
#: The smallest loops (8 closed-loop states, 2 uncertain coefficients; the first two): for the quick suite.
SMALL = sorted(n for n, s in SPECS.items() if s["n_states"] <= 8 and s["p"] <= 2)[:2]
#: Every loop, those with many vertices (building the loop checks each) under ``slow``.
ALL = [pytest.param(n, marks=pytest.mark.slow) if s["p"] > 5 else n for n, s in sorted(SPECS.items())]


def test_the_family_spans_what_issue_23_asks():
    """The shapes span p from 2 to 10, 8 to 30 states, ν = 1, 2, 3, with and without zero
    dynamics, Q orders up to 4, first- and second-order unmodeled dynamics; the generated
    loops have the dimensions of their shape and a sampled lower edge inside [1e-3, 10]
    (recorded when the family was generated). 32 of the 34 shapes are generated so far
    (``family.py generate --resume`` adds f10 and f29), plus the DC motor."""
    from family_gen import SHAPES

    assert len(SHAPES) >= 30
    assert {s.p for s in SHAPES} >= set(range(2, 11))
    assert min(s.n_states for s in SHAPES) == 8 and max(s.n_states for s in SHAPES) == 30
    assert {s.nu for s in SHAPES} == {1, 2, 3} and {s.m for s in SHAPES} == {1, 2}
    assert {s.nz > 0 for s in SHAPES} == {True, False} and max(s.l for s in SHAPES) == 4
    assert len(SPECS) >= 33 and {s["p"] for s in SPECS.values()} >= set(range(2, 11))
    assert max(s["n_states"] for s in SPECS.values()) == 30   # f30: the issue's 2-parameter, 30-state loop
    for shape in SHAPES:
        if shape.name in SPECS:
            spec = SPECS[shape.name]
            assert (spec["p"], spec["n_states"], spec["nu"]) == (shape.p, shape.n_states, shape.nu)
            assert 1e-3 < spec["sampled_lower_edge"] < 10.0, shape.name
    assert SMALL, "no small loop for the quick suite"


@pytest.mark.parametrize("name", ALL)
def test_toml_and_from_control_twins_are_the_same_loop(name):
    """Same dimensions, same parameters, and the same closed-loop spectral abscissas, on the
    descriptor form the sampler uses (the implementable form's entries reach 1/τ_q^(l+ν) and
    leave stiff samples unresolved), at the box's corners and centre, three τ_q and two τ_v.
    The realizations differ by a similarity transform of condition number <= 4; the stiff
    samples' slow eigenvalues move by rounding of order κ·eps·‖A‖ (measured up to 2e-6
    relative), so 1e-5 relative."""
    from dobcert.systems.scan import DescriptorSpectra

    a, b = dobcert.load(family.FAMILY / f"{name}.toml"), family.build(SPECS[name])
    assert a.n_states == b.n_states and [p.name for p in a.plant.parameters] == [p.name for p in b.plant.parameters]
    assert a.tau_v_max == b.tau_v_max
    pts = [a.plant.point_from_fraction({p.name: frac for p in a.plant.parameters}) for frac in (0.0, 0.5, 1.0)]
    tvs = [a.tau_v_max, 1e-3 * a.tau_v_max]
    sa, sb = (DescriptorSpectra(x, pts, tvs).abscissae([1e-3, 0.1, 10.0]) for x in (a, b))
    assert np.array_equal(sa < 0, sb < 0)
    assert sa == pytest.approx(sb, rel=1e-5, abs=1e-9)


@pytest.mark.parametrize("name", SMALL + ["motor"])
def test_twins_answer_the_same_sampled_intervals(name):
    """The sampled exact analysis of both twins agrees to its bisection tolerance (rtol 1e-3)."""
    a, b = dobcert.load(family.FAMILY / f"{name}.toml"), family.build(SPECS[name])
    sa, sb = (sampled_stability(x, (family.TAU_LO, family.TAU_HI)) for x in (a, b))
    assert len(sa.stable_intervals) == len(sb.stable_intervals) >= 1
    for (lo_a, hi_a), (lo_b, hi_b) in zip(sa.stable_intervals, sb.stable_intervals):
        assert lo_a == pytest.approx(lo_b, rel=2e-3) and hi_a == pytest.approx(hi_b, rel=2e-3)


def _main_job_is_sound(loop):
    res = dobcert.bisect(loop, (family.TAU_LO, family.TAU_HI))
    sampled = res.comparison.sampled_stable
    for lo, hi in res.intervals:   # inside the sampled (necessary) stable set, up to its bisection tolerance
        assert any(a * (1 - 2e-3) <= lo and hi <= b * (1 + 2e-3) for a, b in sampled), (lo, hi, sampled)
    check = unstable_samples(loop, res.intervals, n_grid=6, n_random=4, n_plants=4, n_tau_v=5)
    assert not check.counterexamples, check.counterexamples[:3]
    return res


@pytest.mark.parametrize("name", SMALL)
def test_smallest_family_loops_certify_soundly(name):
    """The main job on a small family loop: every certified interval has no unstable sample of
    the implementable realization and lies inside the sampled stable set."""
    res = _main_job_is_sound(dobcert.load(family.FAMILY / f"{name}.toml"))
    assert res.finished


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SPECS))
def test_every_family_loop_certifies_soundly(name):
    """The main job on every family loop, both twins: sound, and the same certified intervals
    (to the edges' tolerance, rtol 0.01)."""
    a = _main_job_is_sound(dobcert.load(family.FAMILY / f"{name}.toml"))
    b = _main_job_is_sound(family.build(SPECS[name]))
    assert len(a.intervals) == len(b.intervals)
    for (lo_a, hi_a), (lo_b, hi_b) in zip(a.intervals, b.intervals):
        assert lo_a == pytest.approx(lo_b, rel=0.011) and hi_a == pytest.approx(hi_b, rel=0.011)


@pytest.mark.parametrize("name", SMALL[:2])
def test_certify_below_the_sampled_edge_is_refuted_without_solving(name, capsys):
    """A cell just below the sampled lower edge holds an unstable sample: ``certify`` answers
    refuted, names the witness (independently unstable in the implementable realization),
    solves nothing and exits 1."""
    from dobcert.cli import main

    path = family.FAMILY / f"{name}.toml"
    loop = dobcert.load(path)
    edge = sampled_stability(loop, (family.TAU_LO, family.TAU_HI)).stable_intervals[0][0]
    lo, hi = edge / 1.5, edge / 1.1
    code = main(["certify", str(path), "--tau-q", f"{lo!r}", f"{hi!r}", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 1 and d["status"] == "refuted" and d["n_solves"] == 0
    w = d["witness"]
    assert lo <= w["tau_q"] <= hi and 0 < w["tau_v"] <= loop.tau_v_max
    A = dobcert.closed_loop(loop, w["tau_q"], w["tau_v"], w["plant"])
    assert float(np.linalg.eigvals(A).real.max()) > 0
