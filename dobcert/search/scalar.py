"""One bracket-then-bisect search for the edge of a monotone predicate of a scalar.

Every scalar question of dobcert has one shape: a predicate of a positive number x (the
cell holds a verified certificate at τ̄_v = x; the plant box scaled by k = x samples
stable) holds on one side of an unknown threshold x* and not on the other.
:class:`ScalarSearch` finds x* in two separate stages (CONTRIBUTING, style 4):

1. a **bracket search** steps from a start value by a factor, toward the bound on the
   failing side while the predicate holds, toward the other bound while it does not,
   until the answer changes or a bound is reached;
2. a **bisection** halves that bracket (at √(ab) or (a + b)/2) until it is within ``rtol``.

The predicate has three answers (:class:`Answer`). ``INCONCLUSIVE`` is neither holding
nor failing: it never counts as holding, so the search never claims the predicate past
it, and the result says which of the two stopped it (``fails_answer``).

Examples
--------
The largest x ≤ 100 at which ``x <= 0.7`` holds, from x = 1 by steps of 4:

>>> r = ScalarSearch(lo=0.01, hi=100.0, rtol=0.01).run(lambda x: x <= 0.7, start=1.0)
>>> r
ScalarSearchResult(holds=0.6995, fails=0.7033 (fails), stop=converged, 10 calls)
>>> r.holds <= 0.7 < r.fails and r.fails / r.holds - 1 <= 0.01
True
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass
from typing import Callable, Union

from dobcert.core.exceptions import ModelError
from dobcert.core.validate import check_count, check_positive, check_rtol

__all__ = ["Answer", "Step", "Direction", "SearchStop", "Probe", "ScalarSearch", "ScalarSearchResult", "Predicate"]


class Answer(enum.Enum):
    """What the predicate said at one value."""

    HOLDS = "holds"                 #: e.g. certified, sampled stable
    FAILS = "fails"                 #: e.g. infeasible, sampled unstable
    INCONCLUSIVE = "inconclusive"   #: neither: never counted as holding, reported apart from FAILS

    @classmethod
    def of(cls, value: Answer | bool) -> Answer:
        """An :class:`Answer`, or a bool read as HOLDS (True) / FAILS (False)."""
        if isinstance(value, Answer):
            return value
        if isinstance(value, bool):
            return cls.HOLDS if value else cls.FAILS
        raise TypeError(f"a search predicate must return an Answer or a bool, got {value!r}")


#: A predicate of one value: an :class:`Answer`, or a bool (True holds, False fails).
Predicate = Callable[[float], Union[Answer, bool]]


class Step(enum.Enum):
    """Where the bisection cuts a bracket [a, b], and when it is narrow enough."""

    GEOMETRIC = "geometric"     #: at √(ab); done when max/min − 1 ≤ rtol (needs lo > 0)
    ARITHMETIC = "arithmetic"   #: at (a + b)/2; done when |b − a| ≤ rtol · max(|a|, |b|)


class Direction(enum.Enum):
    """Which edge is sought."""

    LARGEST = "largest"     #: the predicate holds below the threshold: the largest value where it holds
    SMALLEST = "smallest"   #: it holds above: the smallest value where it holds


class SearchStop(enum.Enum):
    """Why :meth:`ScalarSearch.run` stopped."""

    CONVERGED = "converged"             #: the bracket is within rtol
    HOLDS_AT_BOUND = "holds at bound"   #: held at the bound on the failing side: no edge in range
    FAILS_AT_BOUND = "fails at bound"   #: did not hold even at the bound on the holding side
    INCONCLUSIVE = "inconclusive"       #: an inconclusive answer with ``narrow_inconclusive=False``
    BUDGET = "budget"                   #: ``max_calls`` predicate calls were made
    DEADLINE = "deadline"               #: ``deadline`` seconds had passed


@dataclass(frozen=True)
class Probe:
    """One predicate call: the value asked and the answer."""

    value: float
    answer: Answer


class _Stopped(Exception):
    def __init__(self, reason: SearchStop):
        super().__init__(reason.value)
        self.reason = reason


@dataclass(frozen=True)
class ScalarSearch:
    """A bracket-then-bisect search for the edge of a monotone predicate on [lo, hi].

    Parameters
    ----------
    lo, hi : float
        The search range, lo < hi (lo > 0 for geometric steps, and whenever the bracket
        may step down to lo).
    rtol : float
        Relative width at which the bisection stops (see :class:`Step`).
    step : Step
        Geometric or arithmetic bisection.
    factor : float
        The bracket multiplies (toward hi) or divides (toward lo) by this, > 1, clamped
        to the bound, which is then asked.
    direction : Direction
        ``LARGEST`` (holds below the threshold; the holding side is lo) or ``SMALLEST``.
    assume_holds, assume_fails : bool
        Take the bound on the holding side to hold, or the bound on the failing side to
        fail (a known refutation or limit), without asking it. The bracket then ends at
        that bound at once instead of stepping toward it.
    narrow_inconclusive : bool
        True: an inconclusive value ends the bracket like a failure and the bisection
        narrows toward it. False: the search stops at the first inconclusive answer.
    max_calls : int, optional
        Budget of predicate calls.
    deadline : float, optional
        Seconds after the start of :meth:`run` at which no further call is made.

    Raises
    ------
    ModelError
        On a bad range, tolerance, factor, budget or deadline, naming it.

    Examples
    --------
    A predicate with an inconclusive band [0.5, 0.6): the search never claims past it.

    >>> from dobcert.search.scalar import Answer
    >>> def pred(x):
    ...     return Answer.HOLDS if x < 0.5 else Answer.INCONCLUSIVE if x < 0.6 else Answer.FAILS
    >>> r = ScalarSearch(lo=0.01, hi=10.0, rtol=0.01, step=Step.ARITHMETIC, factor=2.0).run(pred, start=1.0)
    >>> r.holds < 0.5 <= r.fails, r.fails_answer.value
    (True, 'inconclusive')
    """

    lo: float
    hi: float
    rtol: float = 0.01
    step: Step = Step.GEOMETRIC
    factor: float = 4.0
    direction: Direction = Direction.LARGEST
    assume_holds: bool = False
    assume_fails: bool = False
    narrow_inconclusive: bool = True
    max_calls: int | None = None
    deadline: float | None = None

    def __post_init__(self) -> None:
        try:
            lo, hi = float(self.lo), float(self.hi)
        except (TypeError, ValueError) as exc:
            raise ModelError("search range", f"must be two numbers, got ({self.lo!r}, {self.hi!r})") from exc
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ModelError("search range", f"must satisfy lo < hi, both finite, got ({self.lo!r}, {self.hi!r})")
        if not isinstance(self.step, Step) or not isinstance(self.direction, Direction):
            raise ModelError("search step", f"step must be a Step and direction a Direction, got "
                                            f"{self.step!r}, {self.direction!r}")
        if self.step is Step.GEOMETRIC and not lo > 0:
            raise ModelError("search range", f"a geometric search needs lo > 0, got {lo:g}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "rtol", check_rtol(self.rtol))
        factor = check_positive("factor", self.factor)
        if not factor > 1:
            raise ModelError("factor", f"must be > 1, got {factor:g}")
        object.__setattr__(self, "factor", factor)
        if self.max_calls is not None:
            object.__setattr__(self, "max_calls", check_count("max_calls", self.max_calls, 1))
        if self.deadline is not None:
            object.__setattr__(self, "deadline", check_positive("deadline", self.deadline))

    # ------------------------------------------------------------------ geometry of the direction
    @property
    def _hold_bound(self) -> float:
        return self.lo if self.direction is Direction.LARGEST else self.hi

    @property
    def _fail_bound(self) -> float:
        return self.hi if self.direction is Direction.LARGEST else self.lo

    def _toward(self, x: float, bound: float) -> float:
        """One bracket step from x toward ``bound``, clamped to it."""
        return min(x * self.factor, bound) if bound > x else max(x / self.factor, bound)

    def _mid(self, a: float, b: float) -> float:
        return math.sqrt(a * b) if self.step is Step.GEOMETRIC else (a + b) / 2

    def _close(self, a: float, b: float) -> bool:
        if self.step is Step.GEOMETRIC:
            return max(a, b) / min(a, b) - 1.0 <= self.rtol
        return abs(b - a) <= self.rtol * max(abs(a), abs(b))

    # ------------------------------------------------------------------ the search
    def run(self, predicate: Predicate, start: float | None = None, *,
            clock: Callable[[], float] = time.monotonic) -> ScalarSearchResult:
        """Search the edge of ``predicate``.

        Parameters
        ----------
        predicate : callable
            ``predicate(x) -> Answer | bool``, monotone in x on [lo, hi].
        start : float, optional
            Where the bracket search starts, in [lo, hi]. Without it, both bounds must be
            assumed and the bisection starts on [lo, hi].
        clock : callable
            Seconds, for ``deadline`` (default :func:`time.monotonic`).

        Returns
        -------
        ScalarSearchResult

        Raises
        ------
        ModelError
            If ``start`` is outside [lo, hi], missing while a bound is not assumed, or not
            > 0 while the bracket may step toward a bound.
        TypeError
            If the predicate returns something other than an Answer or a bool.
        """
        if start is None:
            if not (self.assume_holds and self.assume_fails):
                raise ModelError("start", "is needed unless both bounds are assumed (assume_holds, assume_fails)")
        else:
            start = float(start)
            if not self.lo <= start <= self.hi:
                raise ModelError("start", f"must lie in [{self.lo:g}, {self.hi:g}], got {start:g}")
            stepping_down = (self.lo == self._hold_bound and not self.assume_holds) or \
                            (self.lo == self._fail_bound and not self.assume_fails)
            if not start > 0 or (stepping_down and not self.lo > 0):
                raise ModelError("start", "bracket steps multiply and divide: start and an asked lo must be > 0")
        probes: list[Probe] = []
        t0 = clock()

        def ask(x: float) -> Answer:
            if self.max_calls is not None and len(probes) >= self.max_calls:
                raise _Stopped(SearchStop.BUDGET)
            if self.deadline is not None and clock() - t0 >= self.deadline:
                raise _Stopped(SearchStop.DEADLINE)
            answer = Answer.of(predicate(x))
            probes.append(Probe(x, answer))
            return answer

        good = self._hold_bound if self.assume_holds else None
        bad = self._fail_bound if self.assume_fails else None
        bad_answer: Answer | None = None
        try:
            known = good is not None and bad is not None and self._close(good, bad)
            if start is not None and not known:   # both ends assumed and within rtol: nothing to ask
                good, bad, bad_answer = self._bracket(ask, start, good, bad)
            stop = self._stop_of(good, bad, bad_answer)
            if stop is SearchStop.CONVERGED and good is not None and bad is not None:
                good, bad, bad_answer, stop = self._bisect(ask, good, bad, bad_answer)
        except _Stopped as stopped:
            stop = stopped.reason
            good, bad, bad_answer = _edges(probes, self, self._hold_bound if self.assume_holds else None,
                                           self._fail_bound if self.assume_fails else None)
        return ScalarSearchResult(holds=good, fails=bad, fails_answer=bad_answer, stop=stop,
                                  probes=tuple(probes), search=self)

    def _bracket(self, ask: Callable[[float], Answer], start: float, good: float | None,
                 bad: float | None) -> tuple[float | None, float | None, Answer | None]:
        """Step from ``start`` until the answer changes; a bound assumed ends the bracket at once."""
        answer = ask(start)
        if answer is Answer.HOLDS:
            good = start
            while bad is None and good != self._fail_bound:
                x = self._toward(good, self._fail_bound)
                answer = ask(x)
                if answer is not Answer.HOLDS:
                    return good, x, answer
                good = x
            return good, bad, None
        bad_answer = answer
        bad = start
        while good is None and bad != self._hold_bound and self._goes_on(bad_answer):
            x = self._toward(bad, self._hold_bound)
            answer = ask(x)
            if answer is Answer.HOLDS:
                return x, bad, bad_answer
            bad, bad_answer = x, answer
        return good, bad, bad_answer

    def _goes_on(self, answer: Answer | None) -> bool:
        return answer is not Answer.INCONCLUSIVE or self.narrow_inconclusive

    def _stop_of(self, good: float | None, bad: float | None, bad_answer: Answer | None) -> SearchStop:
        if not self._goes_on(bad_answer):
            return SearchStop.INCONCLUSIVE
        if good is None:
            return SearchStop.FAILS_AT_BOUND
        if bad is None:
            return SearchStop.HOLDS_AT_BOUND
        return SearchStop.CONVERGED

    def _bisect(self, ask: Callable[[float], Answer], good: float, bad: float,
                bad_answer: Answer | None) -> tuple[float, float, Answer | None, SearchStop]:
        """Halve the bracket (holds at ``good``, not at ``bad``) until it is within rtol."""
        while not self._close(good, bad):
            m = self._mid(good, bad)
            answer = ask(m)
            if answer is Answer.HOLDS:
                good = m
            else:
                bad, bad_answer = m, answer
                if not self._goes_on(answer):
                    return good, bad, bad_answer, SearchStop.INCONCLUSIVE
        return good, bad, bad_answer, SearchStop.CONVERGED


def _edges(probes: list[Probe], search: ScalarSearch, good: float | None,
           bad: float | None) -> tuple[float | None, float | None, Answer | None]:
    """The edge found so far by ``probes`` when a search stops early: the held value
    nearest the failing side (or the assumed ``good``), and the nearest non-holding
    value beyond it (or the assumed ``bad``)."""
    sign = 1.0 if search.direction is Direction.LARGEST else -1.0
    held = [p.value for p in probes if p.answer is Answer.HOLDS]
    if held:
        good = max(held, key=lambda v: sign * v)
    beyond = [p for p in probes if p.answer is not Answer.HOLDS and (good is None or sign * p.value > sign * good)]
    if beyond:
        nearest = min(beyond, key=lambda p: sign * p.value)
        return good, nearest.value, nearest.answer
    return good, bad, None


@dataclass(frozen=True)
class ScalarSearchResult:
    """Outcome of :meth:`ScalarSearch.run`.

    Attributes
    ----------
    holds : float or None
        The value nearest the threshold at which the predicate held (asked, or the
        holding bound if assumed); None when it held nowhere it was asked.
    fails : float or None
        The value nearest beyond ``holds`` at which it did not hold (asked, or the
        failing bound if assumed); None when it held at the failing bound.
    fails_answer : Answer or None
        ``FAILS`` or ``INCONCLUSIVE`` at ``fails``; None when ``fails`` was not asked.
    stop : SearchStop
    probes : tuple of Probe
        Every call, in order.
    search : ScalarSearch
        The options.
    """

    holds: float | None
    fails: float | None
    fails_answer: Answer | None
    stop: SearchStop
    probes: tuple[Probe, ...]
    search: ScalarSearch

    @property
    def n_calls(self) -> int:
        return len(self.probes)

    def __repr__(self) -> str:
        fmt = lambda v: "None" if v is None else f"{v:.4g}"   # noqa: E731
        answer = "" if self.fails_answer is None else f" ({self.fails_answer.value})"
        return (f"ScalarSearchResult(holds={fmt(self.holds)}, fails={fmt(self.fails)}{answer}, "
                f"stop={self.stop.value}, {self.n_calls} calls)")

    def to_dict(self) -> dict:
        """JSON-ready: the edge, the stop reason, every probe and the options."""
        s = self.search
        return {
            "holds": self.holds, "fails": self.fails,
            "fails_answer": None if self.fails_answer is None else self.fails_answer.value,
            "stop": self.stop.value, "n_calls": self.n_calls,
            "probes": [{"value": p.value, "answer": p.answer.value} for p in self.probes],
            "search": {"lo": s.lo, "hi": s.hi, "rtol": s.rtol, "step": s.step.value, "factor": s.factor,
                       "direction": s.direction.value, "assume_holds": s.assume_holds,
                       "assume_fails": s.assume_fails, "narrow_inconclusive": s.narrow_inconclusive,
                       "max_calls": s.max_calls, "deadline": s.deadline},
        }
