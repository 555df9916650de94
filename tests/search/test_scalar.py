"""The one bracket-then-bisect search (:mod:`dobcert.search.scalar`).

Drawn thresholds and monotone three-answer predicates (holds, an inconclusive band, fails)
check what the τ̄_v and margin searches rely on: the answer brackets the threshold within
``rtol``, nothing is claimed past an inconclusive point, and the number of predicate calls
is bounded by the bracket and bisection lengths. Arbitrary (non-monotone) predicates check
that the reported edge is always one the probes support. The loops that the τ̄_v and margin
searches ran before this module existed are kept here as the reference: the new search must
ask exactly the same values.
"""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dobcert.core.exceptions import ModelError
from dobcert.search.scalar import Answer, Direction, ScalarSearch, SearchStop, Step

LO, HI = 1e-3, 1e3


def band(threshold: float, width: float, direction: Direction = Direction.LARGEST):
    """Holds below ``threshold``, inconclusive on [threshold, threshold·(1 + width)), fails above
    (mirrored for SMALLEST: holds above threshold·(1 + width), inconclusive down to threshold)."""
    top = threshold * (1 + width)

    def predicate(x: float) -> Answer:
        if direction is Direction.SMALLEST:
            return Answer.HOLDS if x > top else Answer.INCONCLUSIVE if x > threshold else Answer.FAILS
        return Answer.HOLDS if x < threshold else Answer.INCONCLUSIVE if x < top else Answer.FAILS
    return predicate


def call_bound(s: ScalarSearch) -> int:
    """Calls a search may make: the bracket (start, one step per factor up to the far bound)
    and the bisection (each call halves a bracket at most one factor wide, in log or linear terms)."""
    lo = s.lo if s.lo > 0 else s.hi * s.rtol   # an assumed lo = 0: the linear bracket starts at most hi wide
    bracket = 2 + math.ceil(math.log(s.hi / lo) / math.log(s.factor))
    width = math.log(s.factor) / math.log1p(s.rtol) if s.step is Step.GEOMETRIC else (s.factor - 1) / s.rtol
    return bracket + 2 + math.ceil(math.log2(max(width, 1.0)))


def check_edge(r, direction: Direction = Direction.LARGEST) -> None:
    """What every result must satisfy, whatever the predicate: ``holds`` is a holding probe
    (or the assumed bound), ``fails`` a non-holding probe beyond it (or the assumed bound),
    and no probe beyond ``holds`` held while no held value lies beyond a non-holding one."""
    sign = 1.0 if direction is Direction.LARGEST else -1.0
    answers = {p.value: p.answer for p in r.probes}
    if r.holds is not None and r.holds in answers:
        assert answers[r.holds] is Answer.HOLDS
    if r.fails_answer is not None:
        assert answers[r.fails] is r.fails_answer is not Answer.HOLDS
    not_holding = [p.value for p in r.probes if p.answer is not Answer.HOLDS]
    if r.holds is not None:
        # never claimed past an inconclusive (or failing) point
        assert all(sign * v > sign * r.holds for v in not_holding)
        assert all(sign * p.value <= sign * r.holds for p in r.probes if p.answer is Answer.HOLDS)
    if r.holds is not None and r.fails is not None:
        assert sign * r.holds < sign * r.fails


searches = st.builds(
    ScalarSearch, lo=st.just(LO), hi=st.just(HI), rtol=st.floats(1e-4, 0.3), step=st.sampled_from(Step),
    factor=st.floats(1.5, 10.0), direction=st.sampled_from(Direction), narrow_inconclusive=st.booleans())


@settings(max_examples=300, deadline=None)
@given(s=searches, log_t=st.floats(math.log(LO) - 1, math.log(HI) + 1), width=st.sampled_from([0.0, 1e-3, 0.05, 0.5]),
       log_start=st.floats(math.log(LO), math.log(HI)))
def test_brackets_a_drawn_threshold(s, log_t, width, log_start):
    threshold = math.exp(log_t)
    top = threshold * (1 + width)
    pred = band(threshold, width, s.direction)
    r = s.run(pred, start=min(max(math.exp(log_start), LO), HI))
    check_edge(r, s.direction)
    assert r.n_calls <= call_bound(s)
    assert all(p.answer is pred(p.value) for p in r.probes)
    largest = s.direction is Direction.LARGEST
    if r.stop is SearchStop.CONVERGED:
        assert s._close(r.holds, r.fails)
        # the threshold of "holds" lies between the two ends (within rtol of each other)
        assert r.holds < threshold <= r.fails if largest else r.fails <= top < r.holds
    elif r.stop is SearchStop.HOLDS_AT_BOUND:
        assert r.holds == (HI if largest else LO) and r.fails is None
        assert (threshold > HI) if largest else (top < LO)
    elif r.stop is SearchStop.FAILS_AT_BOUND:
        assert r.holds is None and r.fails == (LO if largest else HI)
    else:   # stopped at the first inconclusive answer
        assert r.stop is SearchStop.INCONCLUSIVE and not s.narrow_inconclusive
        assert r.fails_answer is Answer.INCONCLUSIVE
        assert threshold <= r.fails < top if largest else threshold < r.fails <= top


@settings(max_examples=200, deadline=None)
@given(s=searches, answers=st.lists(st.sampled_from(Answer), min_size=1, max_size=64),
       log_start=st.floats(math.log(LO), math.log(HI)), max_calls=st.one_of(st.none(), st.integers(1, 12)))
def test_any_predicate_gets_an_edge_its_probes_support(s, answers, log_start, max_calls):
    """A non-monotone predicate (answers drawn per call): the edge is still supported."""
    s = dataclasses.replace(s, max_calls=max_calls)
    calls = iter(answers * 100)
    r = s.run(lambda x: next(calls), start=math.exp(log_start))
    check_edge(r, s.direction)
    assert r.n_calls <= call_bound(s)
    if max_calls is not None:
        assert r.n_calls <= max_calls
    if r.stop is SearchStop.BUDGET:
        assert r.n_calls == max_calls


def test_budget_keeps_the_edge_found_so_far():
    s = ScalarSearch(lo=LO, hi=HI, rtol=1e-6, max_calls=5)
    r = s.run(band(0.3, 0.0), start=1.0)
    assert r.stop is SearchStop.BUDGET and r.n_calls == 5
    # 1 fails, 1/4 holds, then three bisections of [1/4, 1] in log terms
    assert [p.value for p in r.probes[:2]] == [1.0, 0.25]
    assert r.holds < 0.3 <= r.fails and r.fails_answer is Answer.FAILS
    check_edge(r)


def test_deadline_is_read_from_the_injected_clock():
    ticks = iter(range(100))
    s = ScalarSearch(lo=LO, hi=HI, rtol=1e-6, deadline=3.5)
    r = s.run(band(0.3, 0.0), start=1.0, clock=lambda: float(next(ticks)))
    # t0 = 0, then one reading before each call: 1, 2, 3 pass, 4 stops
    assert r.stop is SearchStop.DEADLINE and r.n_calls == 3
    check_edge(r)


def test_assumed_bounds_are_never_asked():
    asked = []

    def pred(x):
        asked.append(x)
        return x <= 0.3

    r = ScalarSearch(lo=0.0, hi=2.0, rtol=1e-3, step=Step.ARITHMETIC, assume_holds=True, assume_fails=True).run(pred)
    assert 0.0 not in asked and 2.0 not in asked and asked[0] == 1.0
    assert r.holds <= 0.3 < r.fails and r.fails - r.holds <= 1e-3 * r.fails
    nothing = ScalarSearch(lo=0.0, hi=2.0, step=Step.ARITHMETIC, assume_holds=True, assume_fails=True).run(lambda x: False)
    assert nothing.holds == 0.0 and nothing.fails_answer is Answer.FAILS and nothing.stop is SearchStop.CONVERGED
    everything = ScalarSearch(lo=0.0, hi=2.0, step=Step.ARITHMETIC, assume_holds=True, assume_fails=True,
                              rtol=0.01).run(lambda x: True, start=1.0)
    assert everything.fails == 2.0 and everything.fails_answer is None and everything.holds >= 2.0 * 0.99


def test_bad_options_name_the_field():
    for kw, field in [(dict(lo=1.0, hi=1.0), "search range"), (dict(lo=0.0, hi=1.0), "search range"),
                      (dict(lo=1.0, hi=math.inf), "search range"), (dict(lo=1.0, hi=2.0, factor=1.0), "factor"),
                      (dict(lo=1.0, hi=2.0, rtol=0.0), "rtol"), (dict(lo=1.0, hi=2.0, max_calls=0), "max_calls"),
                      (dict(lo=1.0, hi=2.0, deadline=-1.0), "deadline"), (dict(lo="a", hi=2.0), "search range"),
                      (dict(lo=1.0, hi=2.0, step="geometric"), "search step")]:
        with pytest.raises(ModelError, match=field):
            ScalarSearch(**kw)
    s = ScalarSearch(lo=1.0, hi=2.0)
    with pytest.raises(ModelError, match="start"):
        s.run(lambda x: True, start=3.0)
    with pytest.raises(ModelError, match="start"):
        s.run(lambda x: True)
    with pytest.raises(ModelError, match="start"):   # stepping down toward an asked lo = 0 never ends
        ScalarSearch(lo=0.0, hi=2.0, step=Step.ARITHMETIC).run(lambda x: False, start=1.0)
    with pytest.raises(TypeError, match="Answer or a bool"):
        s.run(lambda x: "yes", start=1.5)


def test_result_to_dict_is_json_and_repr_is_short():
    r = ScalarSearch(lo=LO, hi=HI).run(band(0.3, 0.1), start=1.0)
    d = json.loads(json.dumps(r.to_dict()))
    assert d["holds"] == r.holds and d["fails_answer"] == r.fails_answer.value and len(d["probes"]) == r.n_calls
    assert d["search"]["step"] == "geometric" and d["stop"] == "converged"
    assert repr(r).startswith("ScalarSearchResult(holds=") and len(repr(r)) < 120


# ---------------------------------------------------------------- the loops this module replaced


def _old_tau_v(ask, lo, hi, start, rtol, factor=4.0):
    """search/tau_v.py before: _bracket_tau_v then _bisect_geometric."""
    if ask(start):
        good, bad = start, None
        while good < hi:
            x = min(good * factor, hi)
            if not ask(x):
                bad = x
                break
            good = x
    else:
        good, bad = None, start
        while bad > lo:
            x = max(bad / factor, lo)
            if ask(x):
                good = x
                break
            bad = x
    if good is not None and bad is not None:
        while bad / good - 1.0 > rtol:
            m = math.sqrt(good * bad)
            if ask(m):
                good = m
            else:
                bad = m
    return good, bad


def _old_margin_sampled(unstable, cap, rtol):
    """search/margin.py before: double k from 1 to the cap, then halve (arithmetic)."""
    good_s, bad_s, k = 0.0, None, min(1.0, cap)
    while True:
        if unstable(k):
            bad_s = k
            break
        good_s = k
        if k >= cap:
            break
        k = min(2 * k, cap)
    if bad_s is not None:
        while bad_s - good_s > rtol * bad_s:
            m = (good_s + bad_s) / 2
            if unstable(m):
                bad_s = m
            else:
                good_s = m
    return bad_s


def _old_margin_certified(certify, hi_c, rtol, max_solves):
    """search/margin.py before: probe k = 1, then halve [0, hi_bound] under a budget."""
    lo_c, n, budget_hit = 0.0, 0, False
    probes = [1.0] if 1.0 < hi_c else []
    while hi_c - lo_c > rtol * hi_c:
        if n >= max_solves:
            budget_hit = True
            break
        m = probes.pop() if probes else (lo_c + hi_c) / 2
        n += 1
        if certify(m):
            lo_c = m
        else:
            hi_c = m
    return lo_c, budget_hit


def _recording(pred):
    asked = []

    def ask(x):
        asked.append(x)
        return pred(x)
    return asked, ask


@settings(max_examples=200, deadline=None)
@given(log_t=st.floats(math.log(1e-5), math.log(10.0)), rtol=st.floats(1e-4, 0.2),
       log_start=st.floats(math.log(1e-4), math.log(1.0)))
def test_asks_what_the_tau_v_loops_asked(log_t, rtol, log_start):
    t, lo, hi = math.exp(log_t), 1e-4, 1.0
    start = math.exp(log_start)
    old_asked, old_ask = _recording(lambda x: x <= t)
    new_asked, new_ask = _recording(lambda x: x <= t)
    good, bad = _old_tau_v(old_ask, lo, hi, start, rtol)
    r = ScalarSearch(lo=lo, hi=hi, rtol=rtol, step=Step.GEOMETRIC, factor=4.0).run(new_ask, start=start)
    assert new_asked == old_asked and (r.holds, r.fails) == (good, bad)


@settings(max_examples=200, deadline=None)
@given(t=st.floats(1e-3, 50.0), cap=st.floats(0.05, 40.0), rtol=st.floats(1e-4, 0.2), max_solves=st.integers(1, 30))
def test_asks_what_the_margin_loops_asked(t, cap, rtol, max_solves):
    old_asked, old_unstable = _recording(lambda k: k >= t)
    new_asked, new_stable = _recording(lambda k: k < t)
    bad_s = _old_margin_sampled(old_unstable, cap, rtol)
    r = ScalarSearch(lo=0.0, hi=cap, rtol=rtol, step=Step.ARITHMETIC, factor=2.0, assume_holds=True,
                     narrow_inconclusive=False).run(new_stable, start=min(1.0, cap))
    assert new_asked == old_asked and r.fails == bad_s

    hi_bound = bad_s if bad_s is not None else cap
    old_asked, old_certify = _recording(lambda k: k <= 0.9 * t)
    new_asked, new_certify = _recording(lambda k: k <= 0.9 * t)
    lo_c, budget_hit = _old_margin_certified(old_certify, hi_bound, rtol, max_solves)
    c = ScalarSearch(lo=0.0, hi=hi_bound, rtol=rtol, step=Step.ARITHMETIC, assume_holds=True, assume_fails=True,
                     max_calls=max_solves).run(new_certify, start=1.0 if 1.0 < hi_bound else None)
    assert new_asked == old_asked and (c.holds, c.stop is SearchStop.BUDGET) == (lo_c, budget_hit)
