"""Driver-logic tests of dobcert.search.intervals with TEST-DOUBLE certifiers.

These tests check the cell bookkeeping of :func:`dobcert.bisect` and
:func:`dobcert.bisect_tau_v` (splitting, merging, edge tolerance, budget and deadline,
the three statuses never mixed) against certifiers whose truth is defined here. They say
nothing about the loop's stability: the integration tests with the real
``dobcert.certificates.certifier.Certifier`` are in tests/integration/test_lmi_vs_analytic.py
and tests/search/test_intervals_soundness.py.
"""

import hashlib
import math
from dataclasses import replace
from types import SimpleNamespace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dobcert
from dobcert.core.exceptions import ModelError, SolverFailure, VerificationError
from dobcert.lmi.status import CellStatus
from dobcert.search.intervals import BisectOptions, Cell, NotSolved, Refuter, _CellSearch, _coarse, bisect, merge
from dobcert.search.tau_v import bisect_tau_v

from doubles import SimpleCertificate


class TruthDouble:
    """Test double. Truth: a cell [a, b] is CERTIFIED iff it lies inside one of ``certifiable``
    and (if ``max_ratio``) b/a <= max_ratio (one Lyapunov matrix cannot cover a wide cell);
    INCONCLUSIVE if it meets the open band ``inconclusive``; raises ``SolverFailure`` if it
    meets ``failing``; INFEASIBLE otherwise. Certification also needs tau_v_max <= tv_limit."""

    method = "double"

    def __init__(self, certifiable=((0.05, 10.0),), max_ratio=None, inconclusive=None, failing=None,
                 tv_limit=math.inf):
        self.certifiable, self.max_ratio = certifiable, max_ratio
        self.inconclusive, self.failing, self.tv_limit = inconclusive, failing, tv_limit
        self.calls = []

    def truth(self, cell, tau_v_max):
        a, b = cell
        if self.inconclusive and a < self.inconclusive[1] and b > self.inconclusive[0]:
            return CellStatus.INCONCLUSIVE
        inside = any(lo <= a and b <= hi for lo, hi in self.certifiable)
        narrow = self.max_ratio is None or b / a <= self.max_ratio
        ok = inside and narrow and tau_v_max <= self.tv_limit
        return CellStatus.CERTIFIED if ok else CellStatus.INFEASIBLE

    def certify(self, tau_q, tau_v_max=None):
        self.calls.append((tuple(tau_q), tau_v_max))
        a, b = tau_q
        if self.failing and a < self.failing[1] and b > self.failing[0]:
            raise SolverFailure("double: solver failed on purpose")
        return SimpleCertificate(tuple(tau_q), self.truth(tau_q, tau_v_max), tau_v_max)


@pytest.fixture(scope="module")
def loop():
    return dobcert.examples.paper()


def check_partition(result):
    """Leaves are contiguous, cover the range, and certified intervals are merged leaves."""
    cells = result.cells
    assert cells[0].lo == result.tau_q_range[0] and cells[-1].hi == result.tau_q_range[1]
    for left, right in zip(cells, cells[1:]):
        assert left.hi == right.lo and left.lo < left.hi
    # the intervals, without merge(): every certified leaf lies in one, every interval is a
    # run of certified leaves (its ends are leaf ends), and the leaves beside it are not certified
    certified = [c for c in cells if c.certified]
    assert all(any(lo <= c.lo and c.hi <= hi for lo, hi in result.intervals) for c in certified)
    for lo, hi in result.intervals:
        inside = [c for c in cells if lo <= c.lo and c.hi <= hi]
        assert inside and inside[0].lo == lo and inside[-1].hi == hi and all(c.certified for c in inside)
        assert not any(c.certified and (c.hi == lo or c.lo == hi) for c in cells)


def check_never_mixed(result, double):
    """Every solved leaf carries exactly the double's answer for that cell; unsolved leaves
    carry a NotSolved label and no certificate."""
    for c in result.cells:
        if c.solved:
            assert c.certificate is not None or c.note
            if c.note:  # solver failure → inconclusive
                assert c.status is CellStatus.INCONCLUSIVE
            else:
                assert c.status is double.truth(c.tau_q, result.tau_v_max)
        else:
            assert isinstance(c.status, NotSolved) and c.certificate is None


@pytest.mark.parametrize("rtol", [0.05, 0.01, 0.002])
def test_lower_edge_within_rtol_and_top_reached(loop, rtol):
    double = TruthDouble()
    r = bisect(loop, (0.01, 10.0), rtol=rtol, certifier=double, compare=False)
    check_partition(r)
    check_never_mixed(r, double)
    assert r.stop_reason == "complete" and r.unfinished == ()
    assert len(r.intervals) == 1
    lo, hi = r.intervals[0]
    # Sound (never below the truth) and within rtol of it: the failing neighbour of the
    # lowest certified cell was split until b/a - 1 <= rtol.
    assert 0.05 <= lo <= 0.05 * (1 + rtol)
    assert hi == 10.0


def test_wide_cells_are_split_until_they_certify(loop):
    """With b/a <= 1.3 needed to certify, nothing certifies at the coarse level; the bracket
    search must split down and the edge bisection must still find both ends."""
    double = TruthDouble(certifiable=((0.05, 2.0),), max_ratio=1.3)
    r = bisect(loop, (0.01, 10.0), rtol=0.01, certifier=double, compare=False)
    check_partition(r)
    check_never_mixed(r, double)
    assert len(r.intervals) == 1
    lo, hi = r.intervals[0]
    assert 0.05 <= lo <= 0.05 * 1.01 and 2.0 / 1.01 <= hi <= 2.0
    assert all(c.ratio <= 1.3 for c in r.cells if c.certified)


def test_certified_upper_part_needs_no_refinement(loop):
    """Once [x, 10] is certified in big cells, only the lower edge is refined: the number
    of solves is a count of cells, bounded by the depth of the lower edge (not a timing)."""
    double = TruthDouble(certifiable=((0.05, 10.0),))
    r = bisect(loop, (0.01, 10.0), rtol=0.01, certifier=double, compare=False)
    assert any(c.certified and c.ratio >= 10 ** 0.5 for c in r.cells)
    # Without the sampled set to skip unstable cells, the bracket search splits the
    # failing lowest decade down to b/a <= 2 (about 8 solves); the edge bisection then
    # needs about log2(ln 1.78 / ln 1.01) ≈ 6 levels of two cells. 40 is a loose ceiling.
    assert r.n_solves == len(double.calls) <= 40


def test_inconclusive_band_splits_the_interval(loop):
    double = TruthDouble(inconclusive=(0.2, 0.3))
    r = bisect(loop, (0.01, 10.0), rtol=0.01, certifier=double, compare=False)
    check_partition(r)
    check_never_mixed(r, double)
    assert len(r.intervals) == 2
    (a, b), (c, d) = r.intervals
    assert 0.05 <= a <= 0.0505 and 0.2 / 1.01 <= b <= 0.2 and 0.3 <= c <= 0.3 * 1.01 and d == 10.0
    band = [x for x in r.cells if x.lo < 0.3 and x.hi > 0.2]
    assert band and all(x.status is CellStatus.INCONCLUSIVE for x in band)


def test_solver_failure_is_inconclusive_with_its_message(loop):
    double = TruthDouble(failing=(0.2, 0.3))
    r = bisect(loop, (0.01, 10.0), certifier=double, compare=False)
    check_never_mixed(r, double)
    failed = [c for c in r.cells if c.note]
    assert failed and all(c.status is CellStatus.INCONCLUSIVE and "on purpose" in c.note for c in failed)
    assert all(not (lo < 0.3 and hi > 0.2) for lo, hi in r.intervals)


def test_other_certifier_errors_propagate(loop):
    class Broken:
        method = "broken"

        def certify(self, tau_q, tau_v_max=None):
            raise ZeroDivisionError("bug")

    with pytest.raises(ZeroDivisionError):
        bisect(loop, (0.01, 10.0), certifier=Broken(), compare=False)


@pytest.mark.parametrize("bad", [
    lambda cell, tv: SimpleCertificate((cell[0] * 1.1, cell[1]), CellStatus.CERTIFIED, tv),  # smaller cell
    lambda cell, tv: SimpleCertificate(cell, CellStatus.CERTIFIED, tv / 2),                  # smaller tau_v
])
def test_certificate_for_another_cell_is_refused(loop, bad):
    class Liar:
        method = "liar"

        def certify(self, tau_q, tau_v_max=None):
            return bad(tau_q, tau_v_max)

    with pytest.raises(VerificationError):
        bisect(loop, (0.01, 10.0), certifier=Liar(), compare=False)


def test_free_text_status_is_refused(loop):
    class Text:
        method = "text"

        def certify(self, tau_q, tau_v_max=None):
            return SimpleCertificate(tau_q, "certified")

    with pytest.raises(TypeError):
        bisect(loop, (0.01, 10.0), certifier=Text(), compare=False)


def test_cell_budget_stops_and_reports_unfinished(loop):
    double = TruthDouble(max_ratio=1.3)
    r = bisect(loop, (0.01, 10.0), certifier=double, compare=False, max_cells=5)
    check_partition(r)
    check_never_mixed(r, double)
    assert r.stop_reason == "max_cells" and not r.finished
    assert r.n_solves == len(double.calls) == 5
    assert r.unfinished
    for lo, hi in r.intervals:  # what was certified is still inside the truth
        assert 0.05 <= lo and hi <= 10.0


def test_deadline_stops_before_any_solve(loop):
    # A deadline of 1 ns has passed before the first solve: deterministic, no timing assertion.
    double = TruthDouble()
    r = bisect(loop, (0.01, 10.0), certifier=double, compare=False, deadline=1e-9)
    check_partition(r)
    assert r.stop_reason == "deadline" and r.n_solves == 0 and double.calls == []
    assert r.intervals == () and all(c.status is NotSolved.UNRESOLVED for c in r.cells)
    assert set(r.unfinished) == set(r.cells)


def test_tau_v_max_is_passed_to_every_cell(loop):
    double = TruthDouble()
    r = bisect(loop, (0.01, 10.0), tau_v_max=0.005, certifier=double, compare=False)
    assert r.tau_v_max == 0.005 and {tv for _, tv in double.calls} == {0.005}


@pytest.mark.parametrize("kwargs, name", [
    (dict(tau_q_range=(1.0, 0.5)), "tau_q_range"),
    (dict(tau_q_range=(0.0, 1.0)), "tau_q_range"),
    (dict(rtol=0.0), "rtol"),
    (dict(rtol=-1.0), "rtol"),
    (dict(max_cells=0), "max_cells"),
    (dict(deadline=-1.0), "deadline"),
    (dict(tau_v_max=-0.1), "unmodeled.tau_max"),
])
def test_bad_arguments_name_the_argument(loop, kwargs, name):
    kwargs = {"tau_q_range": (0.01, 10.0), **kwargs}
    with pytest.raises(ModelError) as info:
        bisect(loop, certifier=TruthDouble(), compare=False, **kwargs)
    assert info.value.field == name


def test_options_are_validated():
    with pytest.raises(ModelError):
        BisectOptions(bracket_ratio=1.0)
    with pytest.raises(ModelError):
        BisectOptions(cells_per_decade=0)


def test_merge_keeps_gaps():
    cells = [Cell(1, 2, CellStatus.CERTIFIED), Cell(2, 3, CellStatus.INCONCLUSIVE),
             Cell(3, 4, CellStatus.CERTIFIED), Cell(4, 5, CellStatus.CERTIFIED), Cell(5, 6, NotSolved.REFUTED)]
    assert merge(cells) == ((1, 2), (3, 5))


# --------------------------------------------------------------------------- refuted cells


class Witness:
    """A stand-in for dobcert.references.sampled.Witness (tau_q, tau_v, plant, abscissa)."""

    def __init__(self, tau_q, tau_v, plant, abscissa=float("nan")):
        self.tau_q, self.tau_v, self.plant, self.abscissa = tau_q, tau_v, plant, abscissa


def test_refuted_cells_are_not_solved_and_keep_their_label(loop):
    """Fig. 4 of the paper: tau_q = 0.05 with the true plant (g = 4) is unstable at tau_v = 0.02.
    A cell holding that witness is labelled refuted, is never sent to the certifier, and is
    not counted as infeasible."""
    stable = [(0.0545, 10.0)]  # roughly the sampled set of the paper example
    true_plant = {"g": 4.0, "F2": [0.0, -2.0]}
    # Stand-in for dobcert.references.sampled.worst_abscissa: the true plant at tau_v = 0.02.
    refuter = Refuter(loop, 0.02, stable, [Witness(0.05, 0.02, true_plant)],
                       find=lambda tq: Witness(tq, 0.02, true_plant))
    assert refuter.known  # the witness is re-checked with closed_loop eigenvalues
    double = TruthDouble(certifiable=((0.0545, 10.0),))
    search = _CellSearch(double, 0.02, 0.01, BisectOptions(), refuter, 100, None, None)
    search.bracket([(0.01, 0.1), (0.1, 1.0), (1.0, 10.0)])
    refuted = [c for c in search.leaves if c.status is NotSolved.REFUTED]
    assert any(c.lo <= 0.05 <= c.hi for c in refuted)
    for c in refuted:
        assert c.certificate is None and c.lo <= c.witness.tau_q <= c.hi
    assert all(not (a <= 0.05 <= b) for (a, b), _ in double.calls)
    assert all(not (c.lo <= 0.05 <= c.hi) for c in search.leaves if c.solved)


def test_a_stable_point_is_no_witness(loop):
    # tau_q = 0.2 is stable (Fig. 2): the re-check rejects it as a witness.
    refuter = Refuter(loop, 0.02, [(0.0545, 10.0)], [Witness(0.2, 0.02, {"g": 4.0, "F2": [0.0, -2.0]})])
    assert refuter.known == []


# --------------------------------------------------------------------------- the dual question


@pytest.mark.parametrize("limit", [0.001, 0.02, 0.3])
def test_tau_v_bisection_finds_the_limit(loop, limit):
    double = TruthDouble(tv_limit=limit)
    r = bisect_tau_v(loop, (0.1, 0.2), rtol=0.01, certifier=double, compare=False)
    assert r.stop_reason == "complete"
    assert limit / 1.01 <= r.tau_v_max <= limit < r.failed_at <= r.tau_v_max * 1.01
    assert r.failed_status is CellStatus.INFEASIBLE
    assert r.certificate.status is CellStatus.CERTIFIED and r.certificate.tau_v_max == r.tau_v_max
    for e in r.evaluations:
        assert e.status is double.truth((0.1, 0.2), e.tau_v_max)


def test_tau_v_whole_range_and_nothing_certified(loop):
    r = bisect_tau_v(loop, (0.1, 0.2), certifier=TruthDouble(), tau_v_range=(1e-4, 1.0), compare=False)
    assert r.tau_v_max == 1.0 and r.failed_at is None and r.failed_status is None
    r = bisect_tau_v(loop, (0.001, 0.002), certifier=TruthDouble(), tau_v_range=(1e-4, 1.0), compare=False)
    assert r.tau_v_max is None and r.certificate is None and r.failed_at == 1e-4


def test_tau_v_inconclusive_is_reported_as_such(loop):
    class Inconclusive(TruthDouble):
        def truth(self, cell, tau_v_max):
            return CellStatus.CERTIFIED if tau_v_max <= 0.01 else CellStatus.INCONCLUSIVE

    r = bisect_tau_v(loop, (0.1, 0.2), certifier=Inconclusive(), compare=False)
    assert r.failed_status is CellStatus.INCONCLUSIVE and r.tau_v_max <= 0.01


def test_tau_v_budget(loop):
    r = bisect_tau_v(loop, (0.1, 0.2), certifier=TruthDouble(tv_limit=0.0123), max_solves=3, compare=False)
    assert r.stop_reason == "max_solves" and len(r.evaluations) == 3
    assert r.tau_v_max is None or r.tau_v_max <= 0.0123


def test_unknown_method_names_the_argument(loop):
    with pytest.raises(ModelError) as info:
        bisect(loop, (0.01, 10.0), method="magic", compare=False)
    assert info.value.field == "method"


class TwoBandDouble(TruthDouble):
    """Truth: CERTIFIED inside [1, 10] at any width, and inside [0.1, 0.2] only for cells
    with b/a <= 1.1 (one P per cell is too little there); INFEASIBLE otherwise."""

    def truth(self, cell, tau_v_max):
        a, b = cell
        ok = (1.0 <= a and b <= 10.0) or (0.1 <= a and b <= 0.2 and b / a <= 1.1)
        return CellStatus.CERTIFIED if ok else CellStatus.INFEASIBLE


def test_a_stable_interval_no_certified_cell_touches_is_still_split(loop):
    """Issue 15, defect 1: below bracket_ratio the driver used to split only neighbours of
    certified cells, so [0.1, 0.2] (certifiable only in 10 % cells) stayed inconclusive."""
    double = TwoBandDouble()
    r = bisect(loop, (0.05, 10.0), certifier=double, rtol=0.01)
    check_partition(r)
    check_never_mixed(r, double)
    inner = [iv for iv in r.intervals if iv[1] <= 0.2 * 1.0001]
    assert inner and inner[0][0] <= 0.1 * 1.01 and inner[-1][1] >= 0.2 / 1.01   # edges to rtol
    assert any(lo <= 1.0 * 1.01 and hi == 10.0 for lo, hi in r.intervals)
    # every sampled-stable cell the run leaves uncertified and away from a certified cell is
    # listed, narrower than finest_ratio (the double's truth: (0.0536, 0.1) and (0.2, 1))
    assert r.stranded and all(c in r.unfinished for c in r.stranded)
    assert all(not c.certified and c.ratio <= BisectOptions().finest_ratio for c in r.stranded)
    assert all(0.05 <= c.lo and c.hi <= 1.0 * 1.0001 and not (0.1 <= c.lo and c.hi <= 0.2) for c in r.stranded)
    assert len(r.to_dict()["stranded"]) == len(r.stranded)
    # with finest_ratio at the bracket ratio the interval is not found: the old behaviour
    old = bisect(loop, (0.05, 10.0), certifier=TwoBandDouble(), rtol=0.01,
                 options=BisectOptions(finest_ratio=2.0))
    assert not [iv for iv in old.intervals if iv[1] <= 0.2 * 1.0001]


# ------------------------------------------------------------------ the learned coarse width


def _leaf_map(r):
    """Leaves as {(lo, hi): status}."""
    return {(c.lo, c.hi): c.status for c in r.cells}


PRESPLIT_CASES = {
    "wide cells fail": dict(certifiable=((0.01, 10.0),), max_ratio=2.0),
    "upper part certified whole": dict(),
    "only 30 % cells": dict(certifiable=((0.05, 2.0),), max_ratio=1.3),
    "two intervals": dict(certifiable=((0.05, 2.0), (3.0, 10.0)), max_ratio=2.0),
    "inconclusive band": dict(certifiable=((0.01, 10.0),), max_ratio=2.0, inconclusive=(0.2, 0.3)),
    "solver failure": dict(certifiable=((0.01, 10.0),), max_ratio=2.0, failing=(0.2, 0.3)),
}


@pytest.mark.parametrize("case", PRESPLIT_CASES)
@pytest.mark.parametrize("rtol", [0.05, 0.01])
def test_presplit_keeps_the_certified_set_and_the_failing_leaves(loop, case, rtol):
    """The learned width changes which cells are solved, not the answer: the same intervals,
    and the same non-certified leaves (a certified leaf may come as its two halves)."""
    runs = {}
    for on in (True, False):
        double = TruthDouble(**PRESPLIT_CASES[case])
        runs[on] = r = bisect(loop, (0.01, 10.0), rtol=rtol, certifier=double, compare=False,
                              options=BisectOptions(presplit=on))
        check_partition(r)
        check_never_mixed(r, double)
        assert r.stop_reason == "complete" and r.n_solves == len(double.calls)
    assert runs[True].intervals == runs[False].intervals
    failing = {on: {k: s for k, s in _leaf_map(runs[on]).items() if s is not CellStatus.CERTIFIED} for on in runs}
    assert failing[True] == failing[False]
    assert runs[True].n_solves <= runs[False].n_solves + 1


def test_presplit_skips_the_refusals_of_too_wide_cells(loop):
    """Six coarse half-decade cells that fail and whose halves certify: without the learned
    width 6 refusals + 12 halves; with it, the first coarse cell and its halves, then the
    halves of the other five (1 + 2 + 10). Counts of solves, not a timing."""
    counts = {}
    for on in (True, False):
        double = TruthDouble(certifiable=((0.01, 10.0),), max_ratio=2.0)
        r = bisect(loop, (0.01, 10.0), certifier=double, compare=False, options=BisectOptions(presplit=on))
        assert r.intervals == ((0.01, 10.0),)
        counts[on] = r.n_solves
        wide = [cell for cell, _ in double.calls if cell[1] / cell[0] > 2.0]
        assert len(wide) == (1 if on else 6)
    assert counts == {True: 13, False: 18}


class WideOnlyDouble(TruthDouble):
    """TruthDouble, except that the coarse cell ``whole`` certifies while its halves do not
    (as a solver may find the wide certificate and miss the narrow ones)."""

    def __init__(self, whole, **kw):
        super().__init__(**kw)
        self.whole = whole

    def truth(self, cell, tau_v_max):
        a, b = cell
        if (a, b) == self.whole:
            return CellStatus.CERTIFIED
        if self.whole[0] <= a and b <= self.whole[1]:
            return CellStatus.INFEASIBLE
        return super().truth(cell, tau_v_max)


def test_presplit_solves_the_whole_cell_when_a_half_fails_and_then_stops(loop):
    coarse = _coarse(0.01, 10.0, BisectOptions().cells_per_decade)
    whole = coarse[2]
    runs = {}
    for on in (True, False):
        double = WideOnlyDouble(whole, certifiable=((0.01, 10.0),), max_ratio=2.0)
        runs[on] = r = bisect(loop, (0.01, 10.0), certifier=double, compare=False, options=BisectOptions(presplit=on))
        check_partition(r)
        check_never_mixed(r, double)
        assert any((c.lo, c.hi) == whole and c.certified for c in r.cells)
        if on:  # pre-split from coarse[1]; the halves of coarse[2] fail, so coarse[2] is solved whole,
            # the mode ends, and coarse[3] is solved whole (it fails) before its halves
            calls = [cell for cell, _ in double.calls]
            assert whole in calls and coarse[1] not in calls and coarse[3] in calls and coarse[4] not in calls
    assert runs[True].intervals == runs[False].intervals == ((0.01, 10.0),)


class StandInRefuter(Refuter):
    """The refuter's bookkeeping (may_be_stable, witness, known) over a given stable set,
    with a stand-in for the sampled search and its re-check: a point is a witness iff it
    lies in one of the bands ``unstable`` (which may cover only parts of the gaps, so that
    which witnesses are known depends on the cells asked before). Driver-logic tests only."""

    def __init__(self, stable, unstable):
        self.unstable, self.stable, self.known = list(unstable), list(stable), []
        self.find = lambda tq: SimpleNamespace(tau_q=tq)
        self.sampled, self._probe = list(stable), self.find  # no widening here: the probe never runs

    def _recheck(self, w) -> bool:
        return any(lo <= w.tau_q <= hi for lo, hi in self.unstable)


class QuickDouble(TruthDouble):
    """TruthDouble with a quick plan that never certifies (the worst a quick plan can do)."""

    supports_quick = True

    def __init__(self, **kw):
        super().__init__(**kw)
        self.quick_calls = []

    def certify(self, tau_q, tau_v_max=None, *, quick=False):
        if quick:
            self.quick_calls.append(tuple(tau_q))
            return SimpleCertificate(tuple(tau_q), CellStatus.INCONCLUSIVE, tau_v_max)
        return super().certify(tau_q, tau_v_max)


@pytest.mark.parametrize("kw", [{}, {"certifiable": ((0.05, 0.3), (0.5, 10.0))}, {"max_ratio": 1.5}])
@pytest.mark.parametrize("compare", [True, False])
def test_a_failing_quick_plan_costs_no_certified_cell(loop, kw, compare):
    """Even with a quick plan that never certifies, every leaf left failing got the whole plan
    (the full pass), every certified cell is certifiable, and each edge of the certified set
    is within one rtol of the edge of the run without the quick plan."""
    plain = bisect(loop, (0.01, 10.0), certifier=TruthDouble(**kw), compare=compare,
                   options=BisectOptions(quick=False))
    double = QuickDouble(**kw)
    quick = bisect(loop, (0.01, 10.0), certifier=double, compare=compare)
    check_partition(quick)
    assert double.quick_calls  # the quick plan was asked for
    full = {cell for cell, _ in double.calls}
    stable = quick.comparison.sampled_stable if compare else ((0.0, math.inf),)
    for c in quick.cells:
        if c.certified:
            assert double.truth(c.tau_q, loop.tau_v_max) is CellStatus.CERTIFIED
        elif c.solved and any(lo < c.hi * 1.01 and hi * 1.01 > c.lo for lo, hi in stable):
            assert c.tau_q in full   # a failing leaf that may hold stable tau_q got the whole plan
    assert len(quick.intervals) == len(plain.intervals)
    for (a, b), (c, d) in zip(quick.intervals, plain.intervals):
        assert max(a, c) / min(a, c) <= 1 + quick.rtol and max(b, d) / min(b, d) <= 1 + quick.rtol


class QuirkyDouble(TruthDouble):
    """TruthDouble that answers INCONCLUSIVE on a fixed pseudo-random subset of the cells it
    would certify (``quirk``: one in that many, 0 for none). It still answers from the cell
    alone, but not monotonically: a half may fail where the whole certifies."""

    def __init__(self, quirk=0, **kw):
        super().__init__(**kw)
        self.quirk = quirk

    def truth(self, cell, tau_v_max):
        status = super().truth(cell, tau_v_max)
        digest = int(hashlib.sha256(repr(tuple(cell)).encode()).hexdigest(), 16)
        if self.quirk and status is CellStatus.CERTIFIED and digest % self.quirk == 0:
            return CellStatus.INCONCLUSIVE
        return status


def _run(on, lo, hi, rtol, options, double_kw, sets, max_cells=10 ** 5):
    """The bisect phases by hand, to inject the stand-in refuter."""
    double = QuirkyDouble(**double_kw)
    refuter = None if sets is None else StandInRefuter(*sets)
    opts = replace(options, presplit=on)
    search = _CellSearch(double, 1.0, rtol, opts, refuter, max_cells, None, None)
    search.bracket(_coarse(lo, hi, opts.cells_per_decade))
    search.refine_edges()
    return search, merge(search.leaves)


@st.composite
def driver_cases(draw):
    """A range, options, a double's truth and (mostly) a sampled stable set around it,
    with witnesses in all of its gaps or only in bands of them."""
    lo = 10 ** draw(st.floats(-2.5, -1.0))
    hi = lo * 10 ** draw(st.floats(0.3, 3.0))
    u = lambda: math.exp(draw(st.floats(math.log(lo), math.log(hi))))
    starts = [u() for _ in range(draw(st.integers(1, 3)))]
    stable = sorted((a, min(a * 10 ** draw(st.floats(0.05, 1.5)), hi * 1.01)) for a in starts)
    certifiable = [(a * 10 ** draw(st.floats(0, 0.2)), b / 10 ** draw(st.floats(0, 0.2))) for a, b in stable]
    options = BisectOptions(cells_per_decade=draw(st.sampled_from([0.2, 0.5, 1.0, 2.0, 3.0, 3 / math.log10(8)])),
                            bracket_ratio=draw(st.sampled_from([1.2, 1.5, 2.0, 3.0])),
                            search_ratio=draw(st.sampled_from([1.1, 1.25, 2.5])),
                            finest_ratio=draw(st.sampled_from([1.1, 1.3, 2.0])))
    coarse = 10 ** (1 / options.cells_per_decade)  # about the coarse ratio: max_ratio between it and its halves'
    double_kw = dict(certifiable=[(a, b) for a, b in certifiable if b > a],
                     max_ratio=draw(st.sampled_from([None, 1.3, 2.0, math.sqrt(coarse) * 1.01, coarse * 0.99])),
                     quirk=draw(st.sampled_from([0, 0, 2, 3, 5])))
    if draw(st.booleans()):
        a = u()
        double_kw["inconclusive"] = (a, a * 1.3)
    if draw(st.booleans()):
        a = u()
        double_kw["failing"] = (a, a * 10 ** draw(st.floats(0.01, 0.5)))
    gaps, x = [], lo / 2
    for a, b in stable:
        if a > x:
            gaps.append((x, a))
        x = max(x, b)
    gaps.append((x, hi * 2))
    unstable = []
    for g0, g1 in gaps:
        if draw(st.booleans()):  # the whole gap, or nothing (a re-check that fails)
            unstable += [(g0, g1)] if draw(st.integers(0, 4)) else []
        else:  # bands of it
            for _ in range(draw(st.integers(0, 3))):
                c, w = math.exp(draw(st.floats(math.log(g0), math.log(g1)))), 10 ** draw(st.floats(-3, -0.5))
                unstable.append((max(g0, c / (1 + w)), min(g1, c * (1 + w))))
    sets = (stable, unstable) if draw(st.integers(0, 3)) else None
    rtol = draw(st.sampled_from([0.01, 0.05, 0.3, 1.5]))
    return lo, hi, rtol, options, double_kw, sets


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(driver_cases())
def test_presplit_changes_no_answer_on_drawn_cases(case):
    """Differential, over ranges, options, truths (non-monotone ones, solver failures) and
    refuters (witness bands, so the order of questions matters): presplit on and off give
    the same intervals, the same non-certified leaves with their labels, and the same
    stranded and unfinished cells (budget not hit)."""
    lo, hi, rtol, options, double_kw, sets = case
    (s1, i1), (s0, i0) = (_run(on, lo, hi, rtol, options, double_kw, sets) for on in (True, False))
    assert s1.stop_reason == s0.stop_reason == "complete"
    assert i1 == i0
    failing = [{(c.lo, c.hi): c.status for c in s.leaves if not c.certified} for s in (s1, s0)]
    assert failing[0] == failing[1]
    for part in ("stranded", "unfinished"):
        cells = [{(c.lo, c.hi) for c in (s.unfinished() if part == "unfinished" else [s.leaves[k] for k in s.stranded()])}
                 for s in (s1, s0)]
        assert cells[0] == cells[1], part


def test_presplit_needs_every_coarse_cell_wider_than_bracket_ratio(loop):
    """Ratio-2 cells at bracket_ratio 2: rounding makes the edges' ratios 2 ± 4e-16, and
    splitting the one slightly above 2 early would make 'found' true before the first round,
    which then would not split the other two (a lost interval). Off for the whole grid."""
    options = BisectOptions(cells_per_decade=3 / math.log10(8))
    ratios = [b / a for a, b in _coarse(0.01, 0.08, options.cells_per_decade)]
    assert len(ratios) == 3 and max(ratios) > 2.0 >= min(ratios)  # the rounding this is about
    kw = dict(certifiable=((0.01, 0.0200001), (0.0399999, 0.08)), max_ratio=1.5)
    runs = {on: bisect(loop, (0.01, 0.08), rtol=0.05, compare=False, certifier=TruthDouble(**kw),
                       options=replace(options, presplit=on)) for on in (True, False)}
    assert runs[True].intervals == runs[False].intervals and len(runs[True].intervals) == 2


def test_presplit_keeps_a_solved_cell_when_the_budget_ends(loop):
    """With one solve allowed, the first coarse cell stays a solved leaf, not two unresolved halves."""
    double = TruthDouble(certifiable=((0.01, 10.0),), max_ratio=2.0)
    r = bisect(loop, (0.01, 10.0), certifier=double, compare=False, max_cells=1)
    assert r.cells[0].tau_q == _coarse(0.01, 10.0, 2.0)[0] and r.cells[0].status is CellStatus.INFEASIBLE
    assert all(c.status is NotSolved.UNRESOLVED for c in r.cells[1:])


def test_presplit_splits_refuted_coarse_cells_in_the_same_round(loop):
    """Found by review: if the coarse pass split only solved cells early, a refuted but
    possibly stable neighbour would be split a round later, the search_ratio cut-off (while
    nothing is certified) would fall at another depth, and (0.0109, 0.0118) was lost."""
    lo, hi = 0.004135082281769719, 0.038107548962438065
    options = BisectOptions(cells_per_decade=2.0, bracket_ratio=2.0, search_ratio=1.1, finest_ratio=1.3)
    kw = dict(certifiable=[(0.0109, 0.0118), (0.023055103059698157, 0.027674387247449955)])
    sets = ([(0.010318009801564719, 0.014964425914289353), (0.014646388472431422, 0.03848862445206245)],
            [(0.0020675411408848593, 0.010318009801564719), (0.03848862445206245, 0.07621509792487613)])
    (s1, i1), (s0, i0) = (_run(on, lo, hi, 0.05, options, kw, sets) for on in (True, False))
    assert len(i0) == 2 and i1 == i0
    assert any(c.status is NotSolved.REFUTED for c in s1.leaves)


def test_presplit_asks_the_whole_cell_for_a_witness_first(loop):
    """Found by review: the refuter tries the midpoint of a cell's largest unstable part,
    and a known witness refutes every cell holding it. Here only (0.0564, 0.0568) re-checks
    as unstable: the whole coarse cell (0.0562, 0.1) finds it, its lower half alone does not.
    Solving the halves first would send that half to the certifier instead of refuting it."""
    options = BisectOptions(cells_per_decade=2.0, bracket_ratio=2.0, search_ratio=1.25, finest_ratio=2.0)
    kw = dict(certifiable=((0.01, 0.04),), max_ratio=2.0)
    sets = ([(0.01, 0.04), (0.08, 10.0)], [(0.0564, 0.0568)])
    runs = {on: _run(on, 0.01, 10.0, 0.05, options, kw, sets) for on in (True, False)}
    labels = {on: {(c.lo, c.hi): c.status for c in s.leaves if 0.05 < c.lo < 0.06} for on, (s, _) in runs.items()}
    assert labels[True] == labels[False] and NotSolved.REFUTED in labels[True].values()
    assert runs[True][0].n_solves == runs[False][0].n_solves
    assert runs[True][1] == runs[False][1]


def test_presplit_leaves_a_cell_without_stable_samples_whole(loop):
    """A coarse cell the sampled set calls unstable, whose witness fails its re-check, is
    solved whole and not split (it may hold no stable τ_q): in presplit mode too."""
    options = BisectOptions()
    kw = dict(certifiable=((0.01, 0.1), (1.0, 10.0)), max_ratio=2.0)
    sets = ([(0.01, 0.1), (1.0, 10.0)], [])  # no witness re-checks anywhere
    runs = {on: _run(on, 0.01, 10.0, 0.01, options, kw, sets) for on in (True, False)}
    band = _coarse(0.01, 10.0, options.cells_per_decade)[2]  # (0.1, 0.316): no stable sample
    for on, (s, _) in runs.items():
        assert [(c.lo, c.hi) for c in s.leaves if band[0] <= c.lo < band[1]] == [band], on
    assert runs[True][1] == runs[False][1] == ((0.01, 0.1), (1.0, 10.0))
    assert runs[True][0].n_solves < runs[False][0].n_solves
