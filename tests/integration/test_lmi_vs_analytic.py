"""LMI certificates against Theorem 2's analytic interval, with the sampled exact set as referee.

Theorem 2 (Joo 2024; docs/theory.md §4) gives an interval only for very small τ̄_v: on the
shipped examples it is empty at τ̄_v = 0.02, and non-empty below a threshold τ* of order
1e-8 (:func:`dobcert.references.theorem2.tau_v_threshold`). At τ̄_v = τ*/2 the interval spans a factor
of two in τ_q. There, on each system:

* the certified set (driver + real pdlf Certifier over [τ_lo/2, 2 τ_hi]) contains the
  analytic interval — the LMI test is at most as conservative as the theorem;
* the sampled exact stable set contradicts neither: it contains the analytic interval and
  every certified interval (both claim stability; sampling can only refute).

The three answers are printed side by side (visible with ``-s`` or in ``-rA`` output).
Systems: the paper example, ``zero_dynamics()`` (zero dynamics + PI controller) and
``triple()`` (ν = 3).
"""

import pytest

import dobcert
from dobcert.references.theorem2 import analytic_bounds, tau_v_threshold
from dobcert.report.tables import format_intervals
from dobcert.search.intervals import bisect

from soundness import unstable_samples

SYSTEMS = ["paper", "zero_dynamics", "triple"]


def contains(outer, inner) -> bool:
    return outer[0] <= inner[0] and inner[1] <= outer[1]


@pytest.mark.slow
@pytest.mark.parametrize("name", SYSTEMS)
def test_certified_set_contains_the_analytic_interval(name):
    loop = getattr(dobcert.examples, name)()
    tv = tau_v_threshold(loop) / 2
    ab = analytic_bounds(loop, tau_v_max=tv)
    assert ab.interval is not None, ab.reason
    lo, hi = ab.interval
    # The budget only bounds a failing run: paper and triple need 2 cells here. (No wall-clock
    # deadline: the answer must not depend on the machine's speed.)
    r = bisect(loop, (lo / 2, 2 * hi), tau_v_max=tv, method="pdlf", max_cells=6)
    sampled = r.comparison.sampled_stable
    print(f"\n{loop.name} at tau_v_max = {tv:.4g}:\n"
          f"  analytic (Theorem 2): {format_intervals([ab.interval], 6)}\n"
          f"  certified (pdlf):     {format_intervals(r.intervals, 6)}  ({r.n_solves} cells, {r.stop_reason})\n"
          f"  sampled exact:        {format_intervals(sampled, 6)}  ({r.comparison.n_spectra} spectra)")
    assert r.comparison.analytic_interval == ab.interval  # the run reports the same theorem
    # Neither answer is contradicted by sampling. (The run's sampled set is the whole search
    # range here, so "contained in it" would assert nothing: sample the claims themselves,
    # with tests/soundness.py's own sampler, at this τ̄_v.)
    claims = [ab.interval, *r.intervals]
    check = unstable_samples(loop, claims, tau_v_max=tv, n_grid=6, n_random=4, n_plants=4, n_tau_v=5)
    assert not check.counterexamples, check.counterexamples[:3]
    # The certified set contains the analytic interval.
    assert any(contains(iv, ab.interval) for iv in r.intervals), (
        f"certified {r.intervals} does not contain the analytic interval {ab.interval}; "
        f"cells: {[(c.tau_q, c.status.value) for c in r.cells]}")
