"""Soundness of the main job: every certified τ_q interval lies inside the sampled stable set.

A certificate claims stability for every plant of the box, every 0 < τ_v ≤ τ̄_v and every
τ_q of its cell, so every closed loop sampled inside a certified interval must be
Hurwitz. The samples are drawn here, independently of dobcert.references.sampled: seeded τ_q points
(both ends of each interval, a geometric grid and log-uniform random points), the box's
vertices, seeded random box points and the actual plant, and a τ_v grid in (0, τ̄_v] —
a few thousand spectra of :func:`dobcert.closed_loop` per system. A single unstable
sample fails the test and is printed as the counterexample.

Systems: the paper example (Section 5 of Joo 2024), ``zero_dynamics()`` (zero dynamics +
PI controller) and ``triple()`` (ν = 3), at their shipped τ̄_v = 0.02 and the CLI's
default range [0.01, 10].
"""

import pytest

import dobcert
from dobcert.search.intervals import BisectOptions, bisect

from soundness import unstable_samples

SYSTEMS = ["paper", "zero_dynamics", "triple"]


@pytest.fixture(scope="module", params=[(name, refute) for name in SYSTEMS for refute in (True, False)],
                ids=lambda p: f"{p[0]}-refute-{'on' if p[1] else 'off'}")
def run(request):
    """With the refuter off every cell goes to the certifier, unstable ones included."""
    name, refute = request.param
    loop = getattr(dobcert.examples, name)()
    return loop, bisect(loop, (0.01, 10.0), method="pdlf", options=BisectOptions(refute=refute))


@pytest.mark.slow
def test_certified_intervals_hold_no_unstable_sample(run):
    loop, result = run
    check = unstable_samples(loop, result.intervals)
    print(f"\n{loop.name}: certified {result.intervals}, {check.n_spectra} spectra, worst abscissa "
          f"{check.worst[0]:.3g} at {check.worst[1]}")
    assert not check.counterexamples, f"{loop.name}: certified intervals hold unstable loops: {check.counterexamples[:3]}"
    assert result.intervals, f"{loop.name}: nothing certified, so nothing was checked"
    assert check.n_spectra >= 2000


@pytest.mark.slow
def test_certified_intervals_lie_inside_the_sampled_stable_set(run):
    """The same claim against dobcert.references.sampled's sampled stable set (another sampler: its own
    plants, τ_v grid and bisected ends), computed by the run itself."""
    loop, result = run
    stable = result.comparison.sampled_stable
    for lo, hi in result.intervals:
        assert any(a <= lo and hi <= b for a, b in stable), (
            f"{loop.name}: certified [{lo:.6g}, {hi:.6g}] is not inside the sampled stable set {stable}")
    print(f"\n{loop.name}: certified {result.intervals} inside sampled {stable}; ratios {result.ratios}")


@pytest.mark.slow
def test_learned_width_certifies_the_same_on_the_gap_loop():
    """gap(): its half-decade cells fail and their halves certify, so the learned width
    (BisectOptions.presplit) runs. With the real certifier, on and off in one test: the same
    intervals and the same non-certified leaves, fewer solves with it on, every certified
    cell verified at every vertex, and no unstable sample in the intervals."""
    loop = dobcert.examples.gap()
    runs = {on: bisect(loop, (0.01, 10.0), method="pdlf", options=BisectOptions(presplit=on)) for on in (True, False)}
    assert runs[True].intervals == runs[False].intervals and runs[True].intervals
    failing = {on: {(c.lo, c.hi): c.status for c in r.cells if not c.certified} for on, r in runs.items()}
    assert failing[True] == failing[False]
    assert runs[True].n_solves < runs[False].n_solves
    for c in runs[True].cells:
        if c.certified:
            assert dobcert.verify(c.certificate, loop).ok, (c.lo, c.hi)
    check = unstable_samples(loop, runs[True].intervals)
    assert not check.counterexamples, check.counterexamples[:3]
