"""Certificates for one τ_q cell: solve the LMI program, verify outside the solver, save.

A :class:`Certificate` claims: for every plant in the box (constant parameters), every
τ_v in (0, τ̄_v] and every τ_q in the cell [a, b], the DOB loop (27) is exponentially
stable, because ``V = Zᵀ P E Z`` (structure in :mod:`dobcert.lmi.check`) is a
Lyapunov function. Its status is

* ``certified`` only when :func:`dobcert.lmi.check.check_solution` (numpy, stated
  floating-point bound) — and with ``rational=True`` the rational re-check — passed;
* ``infeasible`` when the solver *proved* the LMI program infeasible. **This is not a
  claim of instability**: another Lyapunov structure, cell or margin may succeed, and
  the loop may well be stable;
* ``inconclusive`` otherwise (solver error, garbage, inaccurate and unverifiable).

:class:`Certifier` builds the cvxpy program once per loop and structure (DPP) and
re-solves it per cell; it satisfies :class:`dobcert.search.common.CellCertifier`.
The saved certificate and its check, :class:`Certificate` and :func:`verify`, live in
:mod:`dobcert.certificates.certificate` and are re-exported here.

Examples
--------
>>> import dobcert
>>> cert = dobcert.certify(dobcert.examples.paper(), tau_q=(0.1, 0.12), method="pdlf")
>>> cert.status.value, cert.verification.ok
('certified', True)
>>> dobcert.verify(cert).ok
True
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, ClassVar, Sequence

import numpy as np

from dobcert.certificates.certificate import FORMAT, Certificate, _embedded, embedded_loop, verify, write_json
from dobcert.certificates.shortcuts import Shortcuts, screen_passes
from dobcert.core.exceptions import DobcertError, ModelError
from dobcert.core.log import get_logger
from dobcert.core.validate import check_cell, check_positive
from dobcert.lmi.budget import Budget, CostTable
from dobcert.lmi.check import VerificationReport, check_solution
from dobcert.lmi.plan import PlanStep, build_plan, dense_solvers, dense_suits, make_solvers, measured_order
from dobcert.lmi.solvers import Attempt, Solver, SolverStatus, as_solver, with_stop
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structure import LoopData, LyapunovSolution
from dobcert.lmi.structures import COMMON, get_structure, structure_names
from dobcert.model.physical import coefficient_loop

if TYPE_CHECKING:
    from dobcert.lmi.programs import Program
    from dobcert.model.loop import DOBLoop

__all__ = ["CertifyOptions", "Certifier", "Certificate", "certify", "verify", "FORMAT", "embedded_loop", "write_json",
           "dense_suits"]

_log = get_logger(__name__)

#: How Clarabel is called (CertifyOptions.backend).
BACKENDS = ("clarabel", "cvxpy")


@dataclass(frozen=True)
class _CertifyFields:
    """The fields of :class:`CertifyOptions`, with their checks (``dataclass`` builds ``__init__`` here)."""

    decay_margin: float = 1e-5
    curvature: str = "strict"
    solvers: tuple = ("CLARABEL", "SCS")
    formulations: tuple = ("balanced", "plain")
    rational: bool = False
    backend: str = "clarabel"
    cheap_first: bool = True
    reuse: bool = True
    dense_from: int = 12
    box_from: int = 4
    measured: bool = True

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        if not (np.isfinite(self.decay_margin) and self.decay_margin > 0):
            raise ValueError(f"decay_margin must be a positive number, got {self.decay_margin!r}")
        for name in ("dense_from", "box_from"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name} must be a non-negative whole number, got {v!r}")
        if not self.solvers or not self.formulations:
            raise ValueError("solvers and formulations must each name at least one entry")


class CertifyOptions(_CertifyFields):
    """Options of :class:`Certifier` (immutable).

    Parameters
    ----------
    decay_margin : float
        μ / scale: He(P M) ⪯ −μ I with scale = ‖M_c‖₂ + Σ‖M̃_j‖₂ (default 1e-5).
    curvature : {"strict", "relaxed"}
        pdlf multiconvexity (see :mod:`dobcert.lmi.programs`).
    solvers : tuple of str
        cvxpy solver names, tried in order (Clarabel, then SCS).
    formulations : tuple of str
        "balanced" and/or "plain", tried in order with the first solver. When a solver
        reports ``solver_error``, its :data:`~dobcert.lmi.solvers.SOLVER_RETRIES` (Clarabel:
        equilibration off) are tried on the same program before the next formulation.
    rational : bool
        Also re-check in rational arithmetic (:func:`dobcert.lmi.rational.rational_check`)
        before calling a cell certified.
    exact : bool, optional
        The documented older name of ``rational`` (``CertifyOptions(exact=True)``,
        ``certify(..., exact=True)`` and ``options.exact`` keep working); when given, it
        sets ``rational``.
    backend : {"clarabel", "cvxpy"}
        How "CLARABEL" is called: ``"clarabel"`` assembles the conic program directly
        (:mod:`dobcert.lmi.conic`: no compile, no Q ⪯ tI blocks, constraint generation
        for many parameters); ``"cvxpy"`` is the DPP cvxpy program of
        :mod:`dobcert.lmi.programs`. Other solvers (SCS) always go through cvxpy, and so
        does ``curvature="relaxed"``.
    cheap_first : bool
        pdlf only: try a common P (one third of the cost) before the pdlf program on
        each cell; a common P is a pdlf P with P_j = 0 and is stored and checked as one.
    reuse : bool
        Before solving, check the P of the nearest certified cells of this certifier on
        the new cell (:data:`dobcert.certificates.shortcuts.REUSE_TRIES`; a check costs milliseconds).
    dense_from : int
        From this many closed-loop states on, the native backend tries CVXOPT
        (:class:`~dobcert.lmi.conic_solvers.CvxoptSolver`, a dense Schur-complement
        interior-point method) before Clarabel on the same conic program, when the first
        solver is "CLARABEL", CVXOPT is installed, and the program has its largest block
        of at least this many rows and at most three blocks per row (:func:`~dobcert.lmi.plan.dense_suits`:
        few large blocks, where Clarabel's factorisation fills in). A huge number: never.
    box_from : int
        From this many uncertain parameters on (default 4), the box
        program (:mod:`dobcert.lmi.box_program`: one P, S-procedure multipliers, blocks of
        size n + p, no box vertices) is a candidate, tried first with the first conic solver
        where the measured costs say it pays (:meth:`CostTable.stage_due
        <dobcert.lmi.budget.CostTable.stage_due>`). It is a sufficient condition (more
        conservative than the vertex program, never less sound): when its P fails, the
        vertex programs run as before. A huge number turns it off. Below 4 parameters the
        vertex programs have at most 8 box vertices; the default keeps the built-in
        examples (p ≤ 3) on them, as their documented certificates are.
    measured : bool
        On loops of ``dense_from`` closed-loop states or more, choose from the measured
        solves (:mod:`dobcert.lmi.budget`): the conic solver that runs first on each
        program, whether the box program and the common P are tried first, which
        fallbacks still run, and a time limit per solve from the longest certified one.
        Off, and on smaller loops (whose solves take milliseconds to a second, and whose
        plan should not depend on the machine's load): the fixed order of ``dense_from``
        and the common-first patience of :mod:`dobcert.certificates.shortcuts`. A
        wall-clock budget (:meth:`Certifier.set_budget`) limits every solve either way.
    """

    def __init__(self, *args: Any, exact: bool | None = None, **kw: Any) -> None:
        # ``exact`` is the older name of ``rational``, a keyword of __init__ only (not a field), so
        # dataclasses.replace(options, rational=...) never sees a stale copy of it; when given it
        # sets ``rational`` (replace(options, exact=...) passes the old ``rational`` beside it)
        if exact is not None:
            kw["rational"] = bool(exact)
        super().__init__(*args, **kw)

    @property
    def exact(self) -> bool:
        """The older name of :attr:`rational` (the rational re-check)."""
        return self.rational


class Certifier:
    """Certify τ_q cells of one loop with one Lyapunov structure; the program is built once.

    Parameters
    ----------
    loop : DOBLoop
    method : {"pdlf", "common"}
    options : CertifyOptions, optional
    solver : Solver or sequence of Solver, optional
        Replaces ``options.solvers`` (for tests: a solver that raises, or returns garbage).

    Examples
    --------
    >>> import dobcert
    >>> c = Certifier(dobcert.examples.paper(), "pdlf")
    >>> [c.certify(cell).status.value for cell in [(0.1, 0.12), (0.2, 0.25)]]
    ['certified', 'certified']
    """

    def __init__(self, loop: DOBLoop, method: str = "pdlf", *, options: CertifyOptions | None = None,
                 solver: Solver | list[Solver] | tuple[Solver, ...] | None = None):
        if method not in structure_names():
            raise ModelError("method", f"must be one of {structure_names()}, got {method!r}")
        # A physical plant is certified over its normal-form enclosure: the certificate is for
        # that box (which contains every plant of the physical box), and says so in its loop.
        loop = coefficient_loop(loop)
        self.loop = loop
        self.method = method
        self.structure = get_structure(method)
        self.options = options or CertifyOptions()
        self.solvers: tuple[Solver, ...]
        native = self.options.backend == "clarabel" and self.options.curvature == "strict"
        if solver is None:
            self.solvers = make_solvers(self.options.solvers, native)
        else:
            self.solvers = tuple(as_solver(s) for s in (solver if isinstance(solver, (list, tuple)) else (solver,)))
        # the strategies (reuse, common first, dense solvers) only with the certifier's own
        # solvers, so that an injected solver sees exactly the plan it is given
        self._strategies = solver is None
        self.data = LoopData.from_loop(loop)
        dense = dense_solvers(self.options.solvers, native) if self._strategies else ()
        self._steps = build_plan(self.solvers, self.options.formulations, dense)
        self._programs: dict[tuple, Any] = {}
        self._fingerprint = loop.fingerprint()
        self._shortcuts = Shortcuts()
        self._loop_dict = _embedded(loop)
        #: every solve of this certifier, for the choices of :mod:`dobcert.lmi.budget`
        self.costs = CostTable()
        self.budget = Budget()
        # measured choices only with the certifier's own solvers, and only on programs of
        # dense_from states or more: below, solves take milliseconds to a second, the fixed
        # plan is as cheap, and it does not depend on the machine's load
        self._measured = self._strategies and self.options.measured and self.data.n >= self.options.dense_from

    def set_budget(self, budget: Budget) -> None:
        """Solve within ``budget`` from now on (each solve's time limit: :meth:`Budget.solve_stop
        <dobcert.lmi.budget.Budget.solve_stop>`); ``Budget()`` lifts it."""
        if not isinstance(budget, Budget):
            raise TypeError(f"budget must be a Budget, got {type(budget).__name__}")
        self.budget = budget

    def program(self, formulation: str, solver_name: str = "CLARABEL", method: str | None = None) -> Program:
        """The (cached) cvxpy program for a formulation and solver.

        One program per solver too: a cvxpy Problem keeps the compiled parameter program
        of the last solver only, so sharing one between Clarabel and SCS would recompile
        on every switch.
        """
        from dobcert.lmi.programs import build_program

        method = self.method if method is None else method
        key = (formulation, str(solver_name)) + (() if method == self.method else (method,))
        if key not in self._programs:
            self._programs[key] = build_program(self.data, method, self.options.curvature, formulation)
        return self._programs[key]

    def _program_for(self, solver: Any, formulation: str, method: str, box: bool = False) -> Any:
        """The conic program (:mod:`dobcert.lmi.conic`) for a conic solver, else the cvxpy one;
        with ``box``, the box program (one P, S-procedure multipliers) for a conic solver."""
        if solver.backend != "conic":
            return self.program(formulation, solver.name, method)
        from dobcert.lmi.box_program import BoxProgram
        from dobcert.lmi.conic import ConicProgram

        key = ("conic", formulation, method) + (("box",) if box else ())
        if key not in self._programs:
            self._programs[key] = (BoxProgram(self.data, formulation, base=self._program_for(solver, formulation, COMMON.name))
                                   if box else ConicProgram(self.data, method, formulation))
        return self._programs[key]

    def _plan(self) -> list[PlanStep]:
        """The steps of the plan, in order (:func:`dobcert.lmi.plan.build_plan`); a
        solver_error inserts the solver's retries."""
        return list(self._steps)

    def _runs(self, step: PlanStep, method: str, box: bool = False) -> bool:
        """Whether a step of the plan runs on the ``method`` program (:meth:`PlanStep.runs
        <dobcert.lmi.plan.PlanStep.runs>`: a dense solver first only where it suits, as the
        fallback only where it did not run first)."""
        return step.runs(lambda: self._program_for(step.solver, step.formulation, method, box).size_hint(),
                         self.options.dense_from)

    #: :meth:`certify` takes ``quick`` (the search asks for it on cells it splits anyway on failure).
    supports_quick: ClassVar[bool] = True

    def certify(self, tau_q: Sequence[float], tau_v_max: float | None = None, *, quick: bool = False) -> Certificate:
        """Certify the cell ``tau_q = (a, b)``; the certificate embeds the loop and is sealed (digest).

        ``quick`` cuts the plan after its first step (and that step's retries after a
        solver error): for a cell that the caller splits anyway when it fails, the rest of
        the plan would only decide whether to split. What is certified is checked as always.
        See :meth:`_certify_cell` for the returns and errors.
        """
        return self._certify_cell(tau_q, tau_v_max, quick=quick).sealed()

    def _certify_cell(self, tau_q: Sequence[float], tau_v_max: float | None = None, quick: bool = False) -> Certificate:
        """Certify the cell ``tau_q = (a, b)`` for τ_v in (0, τ̄_v] (default: the loop's τ̄_v).

        In order, cheapest first (each only with the certifier's own solvers and when
        :class:`CertifyOptions` enables it): the P of the nearest certified cells, re-checked
        here; for a parameter-dependent structure (pdlf), a common P; the full plan. Whatever produced P, the cell is
        certified only by :func:`~dobcert.lmi.check.check_solution` at every vertex.

        Returns
        -------
        Certificate
            CERTIFIED only after verification; INFEASIBLE if a solver proved the program
            infeasible; INCONCLUSIVE otherwise.

        Raises
        ------
        ModelError
            If the cell is not 0 < a <= b or τ̄_v is not positive.
        """
        a, b = check_cell("tau_q", tau_q)
        tv = self.loop.tau_v_max if tau_v_max is None else check_positive("tau_v_max", tau_v_max)
        earlier: list = []
        if self._strategies and self.options.reuse:
            cert = self._reuse(a, b, tv, earlier)
            if cert is not None:
                return cert
        common_first = self._strategies and self.options.cheap_first and self.structure.parameter_dependent
        if (self._strategies and 0 < self.data.p and self.data.p >= self.options.box_from
                and self._due("box", COMMON.name if common_first else self.method)):
            cert = self._cheap(a, b, tv, earlier, box=True)
            if cert.status is CellStatus.CERTIFIED:
                return self._remember(cert)
            earlier = list(cert.attempts)
        if common_first and (self._due(COMMON.name, self.method) if self._measured
                             else self._shortcuts.common_due()):
            cert = self._cheap(a, b, tv, earlier)
            self._shortcuts.common_result(cert.status is CellStatus.CERTIFIED)
            if cert.status is CellStatus.CERTIFIED:
                return self._remember(cert)
            earlier = list(cert.attempts)  # then the pdlf plan, never less than without the common try
        return self._remember(self._solve(a, b, tv, self.method, self._plan(), earlier, steps=1 if quick else None))

    def _cheap(self, a: float, b: float, tv: float, earlier: list, box: bool = False) -> Certificate:
        """One P for the box, by the box program (``box``, first conic solver) or the common
        vertex program (first solver); as the certifier's structure (for pdlf, P_j = 0).
        Only CERTIFIED counts: the cheap program failing proves nothing."""
        kind = "box" if box else COMMON.name
        plan = self._ordered([st for st in self._plan() if not box or st.solver.backend == "conic"], COMMON.name, box)
        cert = self._solve(a, b, tv, COMMON.name, plan[:1], earlier, box)
        ours = [replace(x, formulation=f"{x.formulation}/{kind}") for x in cert.attempts[len(earlier):]]
        cert = replace(cert, attempts=tuple(earlier) + tuple(ours))
        if cert.status is CellStatus.CERTIFIED and cert.method != self.method:
            cert = self._embed(cert, kind)
        elif cert.status is CellStatus.CERTIFIED:
            cert = replace(cert, formulation=f"{cert.formulation}/{kind}")
        return cert

    def _ordered(self, plan: Sequence[PlanStep], method: str, box: bool) -> list[PlanStep]:
        """The steps that run on this program (a dense solver only where it suits, once), the
        conic solvers in the measured order (:func:`~dobcert.lmi.plan.measured_order`)."""
        steps = [st for st in plan if self._runs(st, method, box)]
        if not self._measured:
            return steps
        labels = tuple(dict.fromkeys(st.solver.label for st in steps if st.solver.backend == "conic"))
        return measured_order(steps, self.costs.solver_order("box" if box else method, labels))

    def _due(self, kind: str, then: str) -> bool:
        """Whether the cheaper program ``kind`` runs before ``then`` on this cell (measured:
        :meth:`CostTable.stage_due <dobcert.lmi.budget.CostTable.stage_due>`; else always)."""
        return not self._measured or self.costs.stage_due(kind, then)

    def _remember(self, cert: Certificate) -> Certificate:
        if cert.status is CellStatus.CERTIFIED and self._strategies and cert.lyapunov is not None:
            self._shortcuts.remember(cert.tau_q, cert.tau_v_max, cert.lyapunov)
        return cert

    def _embed(self, cert: Certificate, kind: str = "common") -> Certificate:
        """A certified common P as the certifier's structure's P (pdlf: (P_0, 0, ..., 0)), checked again as such."""
        if cert.lyapunov is None:  # a certified cell always has its P
            return replace(cert, status=CellStatus.INCONCLUSIVE)
        sol = self.structure.embed(cert.lyapunov, self.data.p)
        t0 = time.perf_counter()
        report = self._check(sol, cert.tau_q, cert.tau_v_max)
        if not report.ok:  # cannot happen for a passing common P (zero curvature terms); never certify on it
            return replace(cert, status=CellStatus.INCONCLUSIVE, verification=report)
        return replace(cert, method=self.method, lyapunov=sol, verification=report, margins=report.margins(),
                       verify_time=cert.verify_time + time.perf_counter() - t0,
                       curvature=self.structure.curvature(self.options.curvature),
                       formulation=f"{cert.formulation}/{kind}")

    def _reuse(self, a: float, b: float, tv: float, attempts: list) -> Certificate | None:
        """Check the P of the REUSE_TRIES nearest certified cells on [a, b]; certified or None."""
        for ca, cb, ctv, sol in self._shortcuts.nearest(a, b, tv):
            t0 = time.perf_counter()
            if self.data.p >= 8 and not sol.multipliers and not screen_passes(self.data, sol, (a, b), tv):
                continue  # the batched screen rules it out before the per-vertex check
            report = self._check(sol, (a, b), tv)
            vt = time.perf_counter() - t0
            label = f"reuse of [{ca:.6g}, {cb:.6g}] at tau_v_max {ctv:.6g}"
            attempts.append(Attempt("reuse", label, SolverStatus.REUSED, vt, None, report.ok, ""))
            if report.ok:
                return Certificate(status=CellStatus.CERTIFIED, tau_q=(a, b), tau_v_max=tv, method=self.method,
                                   fingerprint=self._fingerprint, source=self.loop.source, loop=self._loop_dict,
                                   lyapunov=sol, solver="reuse", solver_status=SolverStatus.REUSED, formulation=label,
                                   curvature=self.structure.curvature(self.options.curvature),
                                   attempts=tuple(attempts), verify_time=vt, verification=report,
                                   margins=report.margins())
        return None

    def _check(self, sol: LyapunovSolution, tau_q: Sequence[float], tv: float) -> VerificationReport:
        """The check every certified cell passes, whatever produced P: numpy at every vertex,
        and with ``options.rational`` the rational re-check too."""
        report = check_solution(self.data, sol, tau_q, tv)
        if report.ok and self.options.rational:
            from dobcert.lmi.rational import rational_check

            report = replace(report, exact=rational_check(self.data, sol, tau_q, tv).ok)
            if not report.exact:
                report = replace(report, ok=False, reasons=("exact rational check failed",))
        return report

    def _solve(self, a: float, b: float, tv: float, method: str, plan: list, earlier: list,
               box: bool = False, steps: int | None = None) -> Certificate:
        """Run ``plan`` on the ``method`` program (``box``: the box program) until a point passes
        the check; ``steps``: only the first so many steps of the ordered plan (with their retries)."""
        attempts, decided = list(earlier), None
        infeasible = None
        kind = "box" if box else method
        plan = self._ordered(plan, method, box)[:steps]
        first = True
        while plan:
            step = plan.pop(0)
            solver, formulation = step.solver, step.formulation
            measured = self._measured
            if measured and not first and not self.costs.step_due(kind, solver.label, formulation):
                _log.debug("cell (%g, %g): %s (%s) skipped: it settled none of its last tries on this loop", a, b,
                           solver.label, formulation)
                continue
            first = False
            prog = self._program_for(solver, formulation, method, box)
            now = time.perf_counter()
            if self.budget.exhausted(now):
                attempts.append(Attempt(solver.label, formulation, SolverStatus.USER_LIMIT, 0.0,
                                        message="not run: the wall-clock budget is spent"))
                break
            cap = self.costs.step_cap(kind, solver.label) if measured else None
            solver = with_stop(solver, self.budget.solve_stop(now, cap))
            prog.set_cell((a, b), tv, self.options.decay_margin)
            t0 = time.perf_counter()
            try:
                out = prog.solve(solver)
            except Exception as exc:  # an injected or broken solver: never certified
                attempts.append(Attempt(solver.label, formulation, SolverStatus.RAISED, time.perf_counter() - t0,
                                        message=f"{type(exc).__name__}: {exc}"))
                _log.warning("cell (%g, %g): %s (%s) raised %s; trying the next solver", a, b,
                             attempts[-1].solver, formulation, attempts[-1].message)
                continue
            name = solver.label
            if out.status is SolverStatus.SOLVER_ERROR:
                # same program, other settings (the solver's RETRIES), before the next formulation
                plan[:0] = [PlanStep(as_solver(r), formulation) for r in solver.retries()]
            if out.status.proves_infeasible:
                attempts.append(Attempt(name, formulation, out.status, out.wall_time, out.solve_time, None, out.message,
                                        out.output))
                self.costs.record(kind, name, out.wall_time, out.iterations, False, formulation, infeasible=True)
                infeasible = (name, formulation, out, prog.compile_time)
                break
            sol, report, vt, msg = None, None, 0.0, out.message
            if out.status not in (SolverStatus.RAISED, SolverStatus.SOLVER_ERROR, SolverStatus.INFEASIBLE_INACCURATE,
                                  SolverStatus.UNBOUNDED, SolverStatus.INFEASIBLE_OR_UNBOUNDED):
                try:
                    sol = prog.solution()
                    t1 = time.perf_counter()
                    report = self._check(sol, (a, b), tv)
                    vt = time.perf_counter() - t1
                except DobcertError as exc:
                    msg = str(exc)
            attempts.append(Attempt(name, formulation, out.status, out.wall_time, out.solve_time,
                                    None if report is None else report.ok, msg, out.output))
            self.costs.record(kind, name, out.wall_time, out.iterations, report is not None and report.ok, formulation)
            if report is None or not report.ok:
                _log.info("cell (%g, %g): %s (%s) gave %s, %s; falling back", a, b, name, formulation, out.status.value,
                          "no point to check" if report is None else "its point failed verification")
            if report is not None and (report.ok or decided is None):
                decided = (name, formulation, out, prog.compile_time, sol, report, vt)
            if report is not None and report.ok:
                break
        common: dict[str, Any] = dict(tau_q=(a, b), tau_v_max=tv, method=method,
                                      fingerprint=self._fingerprint,
                                      source=self.loop.source, attempts=tuple(attempts), loop=self._loop_dict,
                                      curvature=get_structure(method).curvature(self.options.curvature))
        if decided is not None and decided[5].ok:
            name, formulation, out, ct, sol, report, vt = decided
            return Certificate(status=CellStatus.CERTIFIED, lyapunov=sol, solver=name, solver_status=out.status,
                               formulation=formulation, compile_time=ct, solve_time=out.solve_time,
                               verify_time=vt, verification=report, margins=report.margins(), **common)
        if infeasible is not None:
            name, formulation, out, ct = infeasible
            return Certificate(status=CellStatus.INFEASIBLE, lyapunov=None, solver=name, solver_status=out.status,
                               formulation=formulation, compile_time=ct, solve_time=out.solve_time, **common)
        if decided is not None:
            name, formulation, out, ct, sol, report, vt = decided
            return Certificate(status=CellStatus.INCONCLUSIVE, lyapunov=sol, solver=name, solver_status=out.status,
                               formulation=formulation, compile_time=ct, solve_time=out.solve_time,
                               verify_time=vt, verification=report, margins=report.margins(), **common)
        if not attempts:  # nothing ran (an empty plan): inconclusive, never certified
            return Certificate(status=CellStatus.INCONCLUSIVE, lyapunov=None, solver="none",
                               solver_status=SolverStatus.UNKNOWN, formulation="", **common)
        last = attempts[-1]
        return Certificate(status=CellStatus.INCONCLUSIVE, lyapunov=None, solver=last.solver,
                           solver_status=last.status, formulation=last.formulation, **common)


def certify(loop: DOBLoop, tau_q: Sequence[float], method: str = "pdlf", *, tau_v_max: float | None = None,
            options: CertifyOptions | None = None, solver: Solver | list[Solver] | tuple[Solver, ...] | None = None,
            **kw: Any) -> Certificate:
    """One-shot :class:`Certifier`: certify the cell ``tau_q = (a, b)``.

    Extra keywords are :class:`CertifyOptions` fields, e.g. ``rational=True`` (or its older name ``exact=True``).

    Examples
    --------
    >>> import dobcert
    >>> certify(dobcert.examples.paper(), (0.1, 0.12), method="common").status.value
    'infeasible'
    """
    if kw:
        options = replace(options or CertifyOptions(), **kw)
    return Certifier(loop, method, options=options, solver=solver).certify(tau_q, tau_v_max)

