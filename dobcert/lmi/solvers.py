"""Convex solvers behind one small interface, with every status mapped explicitly.

A solver is anything with a ``name`` and ``solve(problem) -> SolveOutcome`` (the
:class:`Solver` protocol); :class:`CvxpySolver` wraps an installed cvxpy solver
(Clarabel by default, SCS as the alternative). Tests inject solvers that raise or that
return garbage, and the certificate must then come out ``inconclusive``.

The cvxpy status strings are mapped to :class:`SolverStatus` by :data:`STATUS_MAP`, in
the manner of cvxpy's ``reductions/solvers/conic_solvers/clarabel_conif.py`` STATUS_MAP
(which maps Clarabel's own statuses — Solved, AlmostSolved, PrimalInfeasible,
AlmostPrimalInfeasible, DualInfeasible, MaxIterations, MaxTime, NumericalError,
InsufficientProgress — onto the cvxpy strings below). An unknown string maps to
``UNKNOWN``, never to a success. A solver status is only a hint: the certificate's
status is decided by :mod:`dobcert.lmi.check`.

Examples
--------
>>> map_status("optimal_inaccurate")
<SolverStatus.OPTIMAL_INACCURATE: 'optimal_inaccurate'>
>>> map_status("something new")
<SolverStatus.UNKNOWN: 'unknown'>
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from enum import Enum
from typing import Any, ClassVar, Protocol, runtime_checkable

from dobcert.core.exceptions import SolverFailure

__all__ = ["SolverStatus", "STATUS_MAP", "CLARABEL_STATUS_MAP", "map_status", "SolveOutcome", "Attempt", "Solver",
           "CvxpySolver", "CVXOPT_STATUS_MAP", "SOLVER_DEFAULTS", "SOLVER_RETRIES", "captured_output", "as_solver",
           "with_stop", "seconds_left", "check_stop", "TIME_LIMIT_OPTIONS"]


class SolverStatus(str, Enum):
    """What the solver said, mapped from cvxpy's status strings."""

    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    INFEASIBLE = "infeasible"
    INFEASIBLE_INACCURATE = "infeasible_inaccurate"
    UNBOUNDED = "unbounded"
    UNBOUNDED_INACCURATE = "unbounded_inaccurate"
    INFEASIBLE_OR_UNBOUNDED = "infeasible_or_unbounded"
    USER_LIMIT = "user_limit"
    SOLVER_ERROR = "solver_error"
    RAISED = "raised"  # the solver raised an exception
    REUSED = "reused"  # no solve: the P of a neighbouring certified cell was re-checked here
    UNKNOWN = "unknown"

    def __str__(self) -> str:  # pragma: no cover - trivial
        return self.value

    @property
    def has_solution(self) -> bool:
        """A primal point worth verifying was returned."""
        return self in (SolverStatus.OPTIMAL, SolverStatus.OPTIMAL_INACCURATE)

    @property
    def proves_infeasible(self) -> bool:
        """The solver returned an (accurate) certificate of primal infeasibility."""
        return self is SolverStatus.INFEASIBLE


#: cvxpy status string → SolverStatus (cvxpy/settings.py names every one of these).
STATUS_MAP = {
    "optimal": SolverStatus.OPTIMAL,
    "optimal_inaccurate": SolverStatus.OPTIMAL_INACCURATE,
    "infeasible": SolverStatus.INFEASIBLE,
    "infeasible_inaccurate": SolverStatus.INFEASIBLE_INACCURATE,
    "unbounded": SolverStatus.UNBOUNDED,
    "unbounded_inaccurate": SolverStatus.UNBOUNDED_INACCURATE,
    "infeasible_or_unbounded": SolverStatus.INFEASIBLE_OR_UNBOUNDED,
    "user_limit": SolverStatus.USER_LIMIT,
    "solver_error": SolverStatus.SOLVER_ERROR,
}

#: Clarabel's own statuses (clarabel.SolverStatus names) → SolverStatus, through the cvxpy
#: strings of clarabel_conif.py; kept here so that a raw Clarabel result maps the same way.
CLARABEL_STATUS_MAP = {
    "Solved": SolverStatus.OPTIMAL,
    "AlmostSolved": SolverStatus.OPTIMAL_INACCURATE,
    "PrimalInfeasible": SolverStatus.INFEASIBLE,
    "AlmostPrimalInfeasible": SolverStatus.INFEASIBLE_INACCURATE,
    "DualInfeasible": SolverStatus.UNBOUNDED,
    "AlmostDualInfeasible": SolverStatus.UNBOUNDED_INACCURATE,
    "MaxIterations": SolverStatus.USER_LIMIT,
    "MaxTime": SolverStatus.USER_LIMIT,
    "NumericalError": SolverStatus.SOLVER_ERROR,
    "InsufficientProgress": SolverStatus.SOLVER_ERROR,
    "Unsolved": SolverStatus.SOLVER_ERROR,
}


#: CVXOPT's ``conelp`` statuses → SolverStatus, as cvxpy's cvxopt_conif.py maps them.
#: "unknown" (iteration limit or a numerical stall) is a solver error: its point is not
#: trusted enough to be worth the check, and the next solver of the plan runs.
CVXOPT_STATUS_MAP = {
    "optimal": SolverStatus.OPTIMAL,
    "primal infeasible": SolverStatus.INFEASIBLE,
    "dual infeasible": SolverStatus.UNBOUNDED,
    "unknown": SolverStatus.SOLVER_ERROR,
}


def map_status(status: str | None) -> SolverStatus:
    """Map a cvxpy status string; anything unrecognised is ``UNKNOWN``."""
    if status is None:
        return SolverStatus.UNKNOWN
    return STATUS_MAP.get(str(status).lower(), SolverStatus.UNKNOWN)


@dataclass(frozen=True)
class SolveOutcome:
    """What one solve returned (the solution itself is left in the problem's variables)."""

    status: SolverStatus
    solve_time: float | None = None  # the solver's own time (problem.solver_stats.solve_time)
    wall_time: float = 0.0
    message: str = ""
    output: str = ""  # what the solver wrote to stdout/stderr (captured, never shown)
    iterations: int | None = None
    x: object = None  # the primal point, for solvers that do not write into a cvxpy problem


@dataclass(frozen=True)
class Attempt:
    """One thing tried for a cell: solver, formulation, status, times, verified or not.

    ``output`` is the text the solver's own C code wrote to stdout or stderr during the
    solve (e.g. SCS's "KKT matrix has < n positive eigenvalues"), captured by
    :func:`captured_output` so that it never reaches the user's stdout.
    """

    solver: str
    formulation: str
    status: SolverStatus
    wall_time: float
    solve_time: float | None = None
    verified: bool | None = None
    message: str = ""
    output: str = ""

    def to_dict(self) -> dict:
        return {"solver": self.solver, "formulation": self.formulation, "status": self.status.value,
                "wall_time": self.wall_time, "solve_time": self.solve_time, "verified": self.verified,
                "message": self.message, "output": self.output}

    @classmethod
    def from_dict(cls, d: dict) -> "Attempt":
        try:
            status = SolverStatus(d["status"])
        except ValueError:
            status = SolverStatus.UNKNOWN
        return cls(solver=str(d["solver"]), formulation=str(d["formulation"]), status=status,
                   wall_time=float(d["wall_time"]),
                   solve_time=d.get("solve_time"), verified=d.get("verified"), message=str(d.get("message", "")),
                   output=str(d.get("output", "")))


#: Most captured solver text kept per attempt (characters; the rest is cut).
OUTPUT_LIMIT = 4000


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)  # the C library's stdout buffer, written by the solver
    except (OSError, AttributeError):  # pragma: no cover - no C library to flush
        pass


@contextlib.contextmanager
def captured_output():
    """Redirect file descriptors 1 and 2 to a temporary file; yields a list that receives the text.

    Solvers print from C (SCS's warnings, Clarabel's banner when verbose), below Python's
    ``sys.stdout``, so only a descriptor-level redirect (``os.dup2``) keeps their text off
    the user's stdout (``--json`` prints exactly one JSON object). The descriptors are
    restored in ``finally``. The redirect is process-wide: text another thread writes
    meanwhile is captured too.

    Examples
    --------
    >>> with captured_output() as out:
    ...     _ = os.write(1, b"from C\\n")
    >>> out
    ['from C\\n']
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    text: list = []
    with tempfile.TemporaryFile() as tmp:
        saved = (os.dup(1), os.dup(2))
        try:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            yield text
        finally:
            _flush_c_stdio()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            tmp.seek(0)
            raw = tmp.read(OUTPUT_LIMIT + 1).decode("utf-8", errors="replace")
            text.append(raw if len(raw) <= OUTPUT_LIMIT else raw[:OUTPUT_LIMIT] + "...")


#: Default options per solver name. SCS is a first-order method: on the paper example it
#: returned optimal_inaccurate points that failed verification even after 10 000
#: iterations (~5 s per cell), so it is capped to keep a failed fallback cheap.
SOLVER_DEFAULTS = {"SCS": (("max_iters", 2000),)}

#: Named retries of a solver with other settings, run on the *same* compiled program
#: right after it reports ``solver_error`` (:meth:`CvxpySolver.retries`).
#:
#: Clarabel: its Ruiz equilibration (on by default; ``equilibrate_max_iter`` = 10,
#: scalings in [1e-4, 1e4]) breaks the full-loop programs at τ̄_v ≲ 1e-8, where the
#: τ_v-scaled coefficients (τ̄_v × entries of M, down to ~3e-9) sit next to O(1) ones:
#: Clarabel stops with NumericalError at its first iteration (step length 0) in both
#: formulations (zero_dynamics: at every τ_q tried). The same program with ``equilibrate_enable=False``
#: solves (30–45 iterations on zero_dynamics' Theorem 2 cell) and its P verifies.
#: Measured on pdlf cells [τ, 2τ], τ = 1e-1 … 1e-5, τ̄_v = 1e-2 … 1e-10: with
#: equilibration 10 of 10 zero_dynamics and 8 of 10 paper cells with τ̄_v ≤ 1e-8 failed;
#: without it every cell solved and verified. Milder equilibration
#: (``equilibrate_max_iter=1``, or scalings in [1e-2, 1e2]) reached only
#: optimal_inaccurate there; 3 iterations or [1e-6, 1e6] failed again. The default keeps
#: equilibration (the normal case never hits this), so the retry costs one re-solve, only
#: where the default already failed. A state congruence diag(I, σ_q I, σ_v I) as a
#: formulation does not help: it commutes with E, so τ_v still multiplies the same
#: blocks of M (tried: σ from the cell's τ, default settings still failed).
SOLVER_RETRIES = {"CLARABEL": (("no-equilibration", (("equilibrate_enable", False),)),)}


@runtime_checkable
class Solver(Protocol):
    """What the :class:`~dobcert.certificates.certifier.Certifier` reads of a solver, all of it.

    ``backend`` is ``"cvxpy"`` (``solve`` takes a cvxpy problem and writes the solution
    into its variables) or ``"conic"`` (``solve`` takes a
    :class:`~dobcert.lmi.conic_solvers.ConicProblem` and returns the point in
    ``SolveOutcome.x``). ``label`` is what attempts record; ``retries()`` are the same
    solver with other settings, tried on the same program after a ``solver_error``.
    Each class maps its own statuses (its ``STATUS_MAP``) and has its default options.
    """

    @property
    def name(self) -> str: ...  # read-only, so that frozen dataclasses (CvxpySolver) satisfy it

    @property
    def label(self) -> str: ...

    @property
    def backend(self) -> str: ...

    def retries(self) -> tuple: ...

    def solve(self, problem) -> SolveOutcome: ...


@dataclass(frozen=True, eq=False)
class _Completed:
    """A solver with only ``name`` and ``solve`` (an injected test double), given the rest of
    :class:`Solver`: label = name, the cvxpy backend unless it says otherwise, no retries."""

    inner: Any

    @property
    def name(self) -> str:
        return str(getattr(self.inner, "name", type(self.inner).__name__))

    @property
    def label(self) -> str:
        return str(getattr(self.inner, "label", None) or self.name)

    @property
    def backend(self) -> str:
        return str(getattr(self.inner, "backend", "cvxpy"))

    def retries(self) -> tuple:
        more = getattr(self.inner, "retries", None)
        return tuple(as_solver(r) for r in more()) if more is not None else ()

    def solve(self, problem) -> SolveOutcome:
        return self.inner.solve(problem)


def as_solver(solver: Any) -> Solver:
    """``solver`` itself if it has all of :class:`Solver`, else it with the defaults filled in.

    Raises
    ------
    TypeError
        If it has no ``solve`` method.

    Examples
    --------
    >>> class Minimal:
    ...     name = "minimal"
    ...     def solve(self, problem): ...
    >>> s = as_solver(Minimal())
    >>> s.label, s.backend, s.retries()
    ('minimal', 'cvxpy', ())
    >>> as_solver(CvxpySolver("SCS")) == CvxpySolver("SCS")
    True
    """
    if not callable(getattr(solver, "solve", None)):
        raise TypeError(f"a solver needs a solve(problem) method, got {type(solver).__name__}")
    return solver if isinstance(solver, Solver) else _Completed(solver)


def check_stop(stop_at: float | None) -> None:
    """A solver's ``stop_at`` is ``None`` or a finite :func:`time.perf_counter` reading.

    Raises
    ------
    ValueError
        Otherwise.
    """
    if stop_at is not None and (isinstance(stop_at, bool) or not isinstance(stop_at, (int, float))
                                or stop_at != stop_at or stop_at in (float("inf"), float("-inf"))):
        raise ValueError(f"stop_at must be None or a finite time.perf_counter() reading, got {stop_at!r}")


def seconds_left(stop_at: float | None) -> float | None:
    """Seconds until ``stop_at`` (a :func:`time.perf_counter` reading; never negative), ``None`` for no limit."""
    return None if stop_at is None else max(0.0, float(stop_at) - time.perf_counter())


def with_stop(solver: Any, stop_at: float | None) -> Any:
    """``solver`` with its time limit set to end at ``stop_at`` (a :func:`time.perf_counter`
    reading), when it has a ``stop_at`` field (the built-in solvers); else ``solver`` itself
    (an injected double: it is never slow on purpose).

    Examples
    --------
    >>> s = with_stop(CvxpySolver("SCS"), 5.0)
    >>> s.stop_at, s.name
    (5.0, 'SCS')
    >>> with_stop(s, None).stop_at is None
    True
    """
    if not hasattr(solver, "stop_at") or not hasattr(solver, "__dataclass_fields__"):
        return solver
    from dataclasses import replace

    return replace(solver, stop_at=stop_at)


#: How a time limit in seconds is passed to each cvxpy solver (its own option name).
TIME_LIMIT_OPTIONS = {"CLARABEL": "time_limit", "SCS": "time_limit_secs"}


@dataclass(frozen=True)
class CvxpySolver:
    """An installed cvxpy solver by name (``"CLARABEL"``, ``"SCS"``, ...), with options.

    Examples
    --------
    >>> CvxpySolver("CLARABEL").name
    'CLARABEL'
    """

    name: str = "CLARABEL"
    options: tuple | None = None  # (key, value) pairs for problem.solve; None: SOLVER_DEFAULTS
    variant: str = ""  # names a retry of SOLVER_RETRIES; "" for the default settings
    stop_at: float | None = None  # time.perf_counter() reading the solve must end by (TIME_LIMIT_OPTIONS)
    backend: ClassVar[str] = "cvxpy"
    #: cvxpy's status strings (every solver through cvxpy reports them).
    STATUS_MAP: ClassVar[dict] = STATUS_MAP
    #: Default options and retries per cvxpy solver name (one class wraps them all).
    DEFAULTS: ClassVar[dict] = SOLVER_DEFAULTS
    RETRIES: ClassVar[dict] = SOLVER_RETRIES

    def __post_init__(self):
        if self.options is None:
            object.__setattr__(self, "options", self.DEFAULTS.get(self.name.upper(), ()))
        check_stop(self.stop_at)

    @property
    def label(self) -> str:
        """``name``, or ``name[variant]`` for a retry (what attempts record)."""
        return f"{self.name}[{self.variant}]" if self.variant else self.name

    def retries(self) -> tuple:
        """The :data:`SOLVER_RETRIES` of this solver, as solvers (none for a retry itself).

        Examples
        --------
        >>> [r.label for r in CvxpySolver("CLARABEL").retries()]
        ['CLARABEL[no-equilibration]']
        >>> CvxpySolver("SCS").retries()
        ()
        """
        if self.variant:
            return ()
        return tuple(CvxpySolver(self.name, tuple(self.options or ()) + tuple(extra), variant, self.stop_at)
                     for variant, extra in self.RETRIES.get(self.name.upper(), ()))

    def solve(self, problem) -> SolveOutcome:
        import cvxpy as cp

        t0 = time.perf_counter()
        out: list = []
        opts = dict(self.options or ())  # never None: __post_init__ fills it
        left, key = seconds_left(self.stop_at), TIME_LIMIT_OPTIONS.get(self.name.upper())
        if left is not None and left <= 0:
            return SolveOutcome(SolverStatus.USER_LIMIT, 0.0, 0.0, "time limit reached before the solve")
        if left is not None and key is not None:
            opts[key] = left
        try:
            with captured_output() as out, warnings.catch_warnings():  # "inaccurate": the status says so
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=self.name, **opts)
        except cp.error.SolverError as exc:
            return SolveOutcome(SolverStatus.SOLVER_ERROR, None, time.perf_counter() - t0,
                                (str(exc).splitlines() or [""])[0], "".join(out))
        except (ArithmeticError, ValueError, RuntimeError, SolverFailure) as exc:
            return SolveOutcome(SolverStatus.RAISED, None, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}",
                                "".join(out))
        wall = time.perf_counter() - t0
        stats = getattr(problem, "solver_stats", None)
        st = getattr(stats, "solve_time", None) if stats is not None else None
        it = getattr(stats, "num_iters", None) if stats is not None else None
        status = SolverStatus.UNKNOWN if problem.status is None else self.STATUS_MAP.get(
            str(problem.status).lower(), SolverStatus.UNKNOWN)
        return SolveOutcome(status, None if st is None else float(st), wall, str(problem.status),
                            "".join(out), iterations=None if it is None else int(it))
