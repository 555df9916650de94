"""Which solver runs on which formulation, in which order: the solver registry and the plan.

Every solver dobcert knows is one :class:`SolverEntry` in one registry (:func:`register_solver`):
its name (what ``CertifyOptions.solvers`` lists), the class that solves the conic program
of :mod:`dobcert.lmi.conic` through its own API (``native``; ``None``: cvxpy only), whether
it is installed, and whether it is a dense-Schur method that the plan runs where it suits
(:func:`dense_suits`). Each solver class carries its own status map, default options and
retries (:mod:`dobcert.lmi.solvers`, :mod:`dobcert.lmi.conic_solvers`), as cvxpy's
``conic_solvers`` classes carry their ``STATUS_MAP``. A name that is not registered is a
cvxpy solver (:class:`~dobcert.lmi.solvers.CvxpySolver`).

:func:`build_plan` orders the (solver, formulation) pairs as :class:`PlanStep` objects; a
step's :attr:`PlanStep.run` says whether it runs always, only where the program suits a
dense solver, or only where it does not (the dense solver as the fallback). The
:class:`~dobcert.certificates.certifier.Certifier` walks the plan; a ``solver_error`` inserts that
solver's retries as steps that always run.

Examples
--------
>>> [e.name for e in solver_entries()]
['CLARABEL', 'CVXOPT', 'SCS']
>>> [type(s).__name__ for s in make_solvers(("CLARABEL", "SCS"), native=True)]
['ClarabelSolver', 'CvxpySolver']
>>> steps = build_plan(make_solvers(("CLARABEL", "SCS"), native=True), ("balanced", "plain"))
>>> [(s.solver.label, s.formulation, s.run.value) for s in steps]
[('CLARABEL', 'balanced', 'always'), ('CLARABEL', 'plain', 'always'), ('SCS', 'balanced', 'always')]
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Callable, Sequence

from dobcert.lmi.conic_solvers import ClarabelSolver, CvxoptSolver, cvxopt_available
from dobcert.lmi.solvers import CvxpySolver, Solver, as_solver

__all__ = ["Run", "PlanStep", "SolverEntry", "register_solver", "unregister_solver", "solver_entry", "solver_entries",
           "make_solvers", "dense_solvers", "build_plan", "dense_suits", "measured_order"]


class Run(str, Enum):
    """When a plan step runs."""

    ALWAYS = "always"
    WHERE_SUITS = "where_suits"  # a dense solver first, on a program it suits
    WHERE_UNSUITED = "where_unsuited"  # the same dense solver as the fallback, where it did not run first


def dense_suits(hint: tuple[int, int], dense_from: int) -> bool:
    """A dense solver (CVXOPT) before Clarabel for a program whose largest PSD block has
    ``hint[0]`` rows and which has ``hint[1]`` blocks: big blocks, and not many more blocks than rows.

    Measured (benchmarks/README.md, section 5; Clarabel time / CVXOPT time on the same
    program): 24 rows, 21 blocks: 9.5; 16 rows, 44 blocks: 2.4; 12 rows, 21 blocks: 1.8;
    8 rows, 21 blocks: 0.4; 14 rows, 69 blocks: 0.6; 14 rows, 261 blocks: 0.4; 14 rows,
    600 blocks: 0.2. CVXOPT's dense Schur complement costs per block; Clarabel's sparse
    factorisation fills in when the blocks are few and large.

    Examples
    --------
    >>> dense_suits((24, 21), 12), dense_suits((14, 261), 12), dense_suits((8, 21), 12)
    (True, False, False)
    """
    rows, blocks = hint
    return rows >= dense_from and blocks <= 3 * rows


@dataclass(frozen=True)
class PlanStep:
    """One (solver, formulation) pair of the plan and when it runs."""

    solver: Solver
    formulation: str
    run: Run = Run.ALWAYS

    def __post_init__(self) -> None:
        if not isinstance(self.run, Run):
            raise ValueError(f"run must be a Run, got {self.run!r}")

    def runs(self, size_hint: Callable[[], tuple[int, int]], dense_from: int) -> bool:
        """Whether the step runs on a program of this size (``size_hint`` is called only for a dense step)."""
        if self.run is Run.ALWAYS:
            return True
        suits = dense_suits(size_hint(), dense_from)
        return suits if self.run is Run.WHERE_SUITS else not suits


@dataclass(frozen=True)
class SolverEntry:
    """A registered solver.

    Attributes
    ----------
    name : str
        Upper case, as ``CertifyOptions.solvers`` names it.
    native : callable or None
        Builds the solver of the conic program (no cvxpy); ``None``: through cvxpy only.
    available : callable
        Whether it is installed.
    dense : bool
        A dense-Schur method: with a native first solver, the plan runs it first where
        :func:`dense_suits`, else once as the fallback after the first formulation.
    """

    name: str
    native: Callable[[], Solver] | None = None
    available: Callable[[], bool] = lambda: True
    dense: bool = False

    def __post_init__(self) -> None:
        if not self.name or self.name != self.name.upper():
            raise ValueError(f"a solver entry's name is upper case and not empty, got {self.name!r}")


_SOLVERS: dict[str, SolverEntry] = {}


def register_solver(entry: SolverEntry) -> SolverEntry:
    """Add the entry of a solver name (a built-in name is replaced only by an equal entry).

    Raises
    ------
    ValueError
        If a different entry already has the name.
    """
    have = _SOLVERS.get(entry.name)
    if have is not None and have != entry:
        raise ValueError(f"a different solver is already registered as {entry.name!r}")
    _SOLVERS[entry.name] = entry
    return entry


def unregister_solver(name: str) -> None:
    """Remove a registered solver (for tests; the built-in ones stay).

    Raises
    ------
    ValueError
        For a built-in solver, or a name not registered.
    """
    key = str(name).upper()
    if key in _BUILTIN:
        raise ValueError(f"{key!r} is a built-in solver and cannot be removed")
    if key not in _SOLVERS:
        raise ValueError(f"no solver {key!r} is registered")
    del _SOLVERS[key]


def solver_entry(name: str) -> SolverEntry | None:
    """The entry of a name (any case); ``None``: not registered, a plain cvxpy solver name."""
    return _SOLVERS.get(str(name).upper())


def solver_entries() -> tuple[SolverEntry, ...]:
    return tuple(_SOLVERS.values())


def make_solvers(names: Sequence[str], native: bool) -> tuple[Solver, ...]:
    """The solvers of ``names``: the native class of a registered solver with ``native``, else cvxpy's."""
    out = []
    for name in names:
        entry = solver_entry(name)
        out.append(entry.native() if native and entry is not None and entry.native is not None else CvxpySolver(name))
    return tuple(as_solver(s) for s in out)


def dense_solvers(names: Sequence[str], native: bool) -> tuple[Solver, ...]:
    """The dense solvers the plan adds: only when the first solver is native and not dense itself."""
    first = solver_entry(names[0]) if names else None
    if not native or first is None or first.native is None or first.dense:
        return ()
    return tuple(e.native() for e in solver_entries() if e.dense and e.native is not None and e.available())


def build_plan(solvers: Sequence[Solver], formulations: Sequence[str], dense: Sequence[Solver] = ()
               ) -> tuple[PlanStep, ...]:
    """The plan: every formulation with the first solver, then the others with the first formulation.

    With ``dense`` solvers, their steps come first and run only on a program they suit; each
    also runs once right after the first solver's first formulation, where it did not suit.
    On the gap example's too-wide cells Clarabel ends in solver errors and inaccurate
    infeasibility (2–3 s through the whole chain); CVXOPT proves the program infeasible in
    0.3 s. Either way the plan has every step it had without them, in the same order.
    """
    first = [PlanStep(solvers[0], f) for f in formulations]
    rest = [PlanStep(s, formulations[0]) for s in solvers[1:]]
    if not dense:
        return tuple(first + rest)
    ahead = [PlanStep(d, f, Run.WHERE_SUITS) for d in dense for f in formulations]
    fallback = [PlanStep(d, formulations[0], Run.WHERE_UNSUITED) for d in dense]
    return tuple(ahead + first[:1] + fallback + first[1:] + rest)


def measured_order(steps: Sequence[PlanStep], order: Sequence[str]) -> list[PlanStep]:
    """``steps`` with those of the solvers named in ``order`` (labels) in that order within
    each formulation, formulations in the order they first appear; the other steps keep
    their places. ``order`` comes from :meth:`CostTable.solver_order
    <dobcert.lmi.budget.CostTable.solver_order>`; in the order the steps already have, nothing moves.

    Examples
    --------
    >>> from dobcert.lmi.conic_solvers import ClarabelSolver, CvxoptSolver
    >>> cl, cv, scs = ClarabelSolver(), CvxoptSolver(), CvxpySolver("SCS")
    >>> steps = [PlanStep(cl, "balanced"), PlanStep(cv, "balanced"), PlanStep(cl, "plain"), PlanStep(scs, "balanced")]
    >>> [(s.solver.label, s.formulation) for s in measured_order(steps, ("CVXOPT", "CLARABEL"))]
    [('CVXOPT', 'balanced'), ('CLARABEL', 'balanced'), ('CLARABEL', 'plain'), ('SCS', 'balanced')]
    """
    rank = {label: i for i, label in enumerate(order)}
    moving = [s for s in steps if s.solver.label in rank]
    if tuple(dict.fromkeys(s.solver.label for s in moving)) == tuple(x for x in order if x in rank):
        return list(steps)  # the solvers already come first in this order
    forms = list(dict.fromkeys(s.formulation for s in moving))
    ordered = iter(sorted(moving, key=lambda s: (forms.index(s.formulation), rank[s.solver.label])))
    return [next(ordered) if s.solver.label in rank else s for s in steps]


register_solver(SolverEntry("CLARABEL", native=ClarabelSolver))
register_solver(SolverEntry("CVXOPT", native=CvxoptSolver, available=lambda: cvxopt_available(), dense=True))
register_solver(SolverEntry("SCS"))
_BUILTIN = frozenset(_SOLVERS)
