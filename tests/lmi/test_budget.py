"""The plan chosen from measured solve costs (dobcert.lmi.budget), the wall-clock budget's
split into per-solve time limits, and the solvers' time limits (CVXOPT's included).

Every choice is checked against an injected cost table, never against timing: the same
measurements give the same plan.
"""

import time

import numpy as np
import pytest
import scipy.sparse as sp

import dobcert
from dobcert.certificates.certifier import Certifier, CertifyOptions
from dobcert.lmi import budget as bmod
from dobcert.lmi.budget import Budget, CostTable, Measurement
from dobcert.lmi.conic_solvers import ClarabelSolver, ConicProblem, CvxoptSolver
from dobcert.lmi.plan import PlanStep, measured_order
from dobcert.lmi.solvers import CvxpySolver, SolveOutcome, SolverStatus, with_stop
from dobcert.lmi.status import CellStatus


def _table(rows):
    t = CostTable()
    for kind, solver, wall, iters, ok in rows:
        t.record(kind, solver, wall, iters, ok)
    return t


# ---- solver order


def test_solver_order_by_cost_per_iteration_not_by_wall_time():
    # CVXOPT took longer in wall time but ran three times the iterations: per iteration it is cheaper
    t = _table([("pdlf", "CLARABEL", 6.0, 20, True), ("pdlf", "CVXOPT", 9.0, 60, True)])
    assert t.solver_order("pdlf", ("CLARABEL", "CVXOPT")) == ("CVXOPT", "CLARABEL")
    assert t.solver_order("pdlf", ("CVXOPT", "CLARABEL")) == ("CVXOPT", "CLARABEL")


def test_solver_order_is_per_kind_and_unmeasured_kind_keeps_the_given_order():
    t = _table([("common", "CVXOPT", 1.0, 10, True), ("common", "CLARABEL", 5.0, 10, True)])
    assert t.solver_order("common", ("CLARABEL", "CVXOPT")) == ("CVXOPT", "CLARABEL")
    assert t.solver_order("pdlf", ("CLARABEL", "CVXOPT")) == ("CLARABEL", "CVXOPT")


def test_an_unmeasured_solver_is_measured_next_only_where_solves_are_expensive():
    slow = _table([("pdlf", "CLARABEL", 2 * bmod.STEP_FLOOR, 20, True)])
    fast = _table([("pdlf", "CLARABEL", bmod.EXPLORE_FROM / 4, 20, True)])
    assert slow.solver_order("pdlf", ("CLARABEL", "CVXOPT")) == ("CVXOPT", "CLARABEL")
    assert fast.solver_order("pdlf", ("CLARABEL", "CVXOPT")) == ("CLARABEL", "CVXOPT")
    # the measuring solve is capped at EXPLORE_FACTOR times the measured one's typical solve
    assert slow.step_cap("pdlf", "CVXOPT") == pytest.approx(bmod.EXPLORE_FACTOR * 2 * bmod.STEP_FLOOR)
    assert fast.step_cap("pdlf", "CVXOPT") == pytest.approx(bmod.STEP_FLOOR)  # never below the floor


def test_measured_order_moves_only_the_named_solvers_within_each_formulation():
    cl, cv, scs = ClarabelSolver(), CvxoptSolver(), CvxpySolver("SCS")
    steps = [PlanStep(cv, "balanced"), PlanStep(cv, "plain"), PlanStep(cl, "balanced"), PlanStep(cl, "plain"),
             PlanStep(scs, "balanced")]
    got = [(s.solver.label, s.formulation) for s in measured_order(steps, ("CLARABEL", "CVXOPT"))]
    assert got == [("CLARABEL", "balanced"), ("CVXOPT", "balanced"), ("CLARABEL", "plain"), ("CVXOPT", "plain"),
                   ("SCS", "balanced")]
    # in the order the steps already have (first appearance), nothing moves
    assert measured_order(steps, ("CVXOPT", "CLARABEL")) == steps


# ---- stages and caps


def test_stage_due_follows_expected_cost():
    # box certifies every time and costs half of common: always worth it
    good = _table([("box", "CLARABEL", 1.0, 10, True), ("common", "CLARABEL", 2.0, 20, True)] * 3)
    assert all(good.stage_due("box", "common") for _ in range(20))
    # box fails every time: s = 1/(WINDOW+2) after WINDOW failures, cost 1 > s * 2: skipped,
    # then retried once after RETRY_EVERY skipped cells
    bad = _table([("box", "CLARABEL", 1.0, 10, False), ("common", "CLARABEL", 2.0, 20, True)] * bmod.WINDOW)
    due = [bad.stage_due("box", "common") for _ in range(2 * (bmod.RETRY_EVERY + 1))]
    assert due == ([False] * bmod.RETRY_EVERY + [True]) * 2
    # a failing stage that is very cheap next to the one after it is still worth its try
    cheap = _table([("box", "CLARABEL", 0.01, 10, False), ("pdlf", "CLARABEL", 20.0, 20, True)] * bmod.WINDOW)
    assert cheap.stage_due("box", "pdlf")


def test_step_cap_from_the_longest_certified_solve():
    t = _table([("pdlf", "CLARABEL", 3.0, 20, True), ("pdlf", "CLARABEL", 4.0, 22, True),
                ("pdlf", "CLARABEL", 60.0, 21, False)])
    assert t.step_cap("pdlf", "CLARABEL") == pytest.approx(bmod.STEP_FACTOR * 4.0 + bmod.STEP_FLOOR)
    assert CostTable().step_cap("pdlf", "CLARABEL") is None  # nothing measured: no cap
    assert _table([("pdlf", "CLARABEL", 60.0, 21, False)]).step_cap("pdlf", "CLARABEL") is None


def test_measurement_checks_itself():
    with pytest.raises(ValueError, match="kind"):
        Measurement("", "CLARABEL", 1.0, 1, True)
    assert Measurement("affine-test", "CLARABEL", 1.0, 1, True).kind == "affine-test"  # a registered structure
    with pytest.raises(ValueError, match="wall"):
        Measurement("box", "CLARABEL", float("nan"), 1, True)
    with pytest.raises(ValueError, match="iterations"):
        Measurement("box", "CLARABEL", 1.0, -1, True)


# ---- the budget's split


def test_budget_splits_into_solve_limits_with_a_reserve():
    b = Budget.after(200.0, now=1000.0)
    reserve = bmod.RESERVE_FRACTION * 200.0
    assert b.solve_stop(now=1000.0) == pytest.approx(1200.0 - reserve)
    assert b.solve_stop(now=1100.0, cap=5.0) == pytest.approx(1105.0)  # the cap ends first
    assert b.solve_stop(now=1100.0, cap=500.0) == pytest.approx(1200.0 - reserve)  # the budget ends first
    assert not b.exhausted(1200.0 - reserve - 1e-6) and b.exhausted(1200.0 - reserve)
    assert Budget().solve_stop(now=5.0) is None and Budget().solve_stop(now=5.0, cap=2.0) == 7.0
    assert not Budget().exhausted(1e12)
    with pytest.raises(ValueError):
        Budget(stop_at=5.0)
    with pytest.raises(ValueError):
        Budget(5.0, -1.0)


class _Counting:
    """A solver double that counts its solves and returns garbage (never certifies)."""

    name = "counting"
    backend = "cvxpy"

    def __init__(self):
        self.calls = 0

    def solve(self, problem):
        self.calls += 1
        return SolveOutcome(SolverStatus.SOLVER_ERROR, 0.0, 0.0, "double")


def test_a_spent_budget_stops_the_plan_before_any_solve():
    solver = _Counting()
    c = Certifier(dobcert.examples.paper(), "pdlf", solver=solver)
    c.set_budget(Budget(time.perf_counter() - 1.0, 10.0))
    cert = c.certify((0.1, 0.12))
    assert solver.calls == 0
    assert cert.status is CellStatus.INCONCLUSIVE
    assert [a.status for a in cert.attempts] == [SolverStatus.USER_LIMIT]
    c.set_budget(Budget())
    c.certify((0.1, 0.12))
    assert solver.calls > 0
    with pytest.raises(TypeError):
        c.set_budget(10.0)


def test_bisect_hands_the_deadline_to_the_certifier_and_lifts_it():
    seen = []

    class Double:
        method = "double"

        def set_budget(self, b):
            seen.append(b)

        def certify(self, tau_q, tau_v_max=None):
            from types import SimpleNamespace

            return SimpleNamespace(tau_q=tau_q, status=CellStatus.CERTIFIED)

    t0 = time.perf_counter()
    dobcert.bisect(dobcert.examples.paper(), (0.05, 0.5), certifier=Double(), compare=False, deadline=50.0)
    assert len(seen) == 2 and seen[0].total == 50.0 and t0 <= seen[0].stop_at - 50.0 <= time.perf_counter()
    assert not seen[1].limited


def test_the_certifier_orders_its_plan_from_an_injected_table():
    loop = dobcert.examples.gap()  # 11 states: no dense solver first by dense_from = 12 ...
    small = Certifier(loop, "pdlf")
    small.costs = _table([("pdlf", "CLARABEL", 10.0, 10, True), ("pdlf", "CVXOPT", 1.0, 10, True)])
    assert small._ordered(small._plan(), "pdlf", False)[0].solver.label == "CLARABEL"  # ... nor measured
    c = Certifier(loop, "pdlf", options=CertifyOptions(dense_from=11))
    labels = lambda: [(s.solver.label, s.formulation) for s in c._ordered(c._plan(), "pdlf", False)]
    before = labels()
    first = before[0][0]
    other = "CVXOPT" if first == "CLARABEL" else "CLARABEL"
    assert before[0][1] == "balanced" and (other, "balanced") in before
    c.costs = _table([("pdlf", first, 10.0, 10, True), ("pdlf", other, 1.0, 10, True)])
    after = labels()
    assert after[0] == (other, "balanced") and sorted(after) == sorted(before)
    off = Certifier(loop, "pdlf", options=CertifyOptions(measured=False, dense_from=11))
    off.costs = c.costs
    assert [(s.solver.label, s.formulation) for s in off._ordered(off._plan(), "pdlf", False)] == before


# ---- the solvers' own time limits


def _small_sdp(n=6):
    """min tr X s.t. X - I >= 0 as one PSD block (svec, Clarabel's scaling): X = I."""
    iu = [(i, j) for j in range(n) for i in range(j + 1)]
    k = len(iu)
    A = -sp.identity(k, format="csc")
    b = -np.array([1.0 if i == j else 0.0 for i, j in iu])  # s = b - A x = x - svec(I)
    q = np.array([1.0 if i == j else 0.0 for i, j in iu])
    return ConicProblem(sp.csc_matrix((k, k)), q, A, b, (("psd", n),))


def _paper_program():
    from dobcert.lmi.conic import ConicProgram
    from dobcert.lmi.structure import LoopData

    prog = ConicProgram(LoopData.from_loop(dobcert.examples.paper()), "pdlf")
    prog.set_cell((0.1, 0.12), 0.02, 1e-5)
    return prog.assemble(prog.all_vertices())


def test_cvxopt_stops_at_its_time_limit_by_a_clock_not_a_guess(monkeypatch):
    import dobcert.lmi.conic_solvers as cs

    prob = _paper_program()
    free = CvxoptSolver().solve(prob)
    assert free.status is SolverStatus.OPTIMAL and free.iterations > 6
    clock = iter(range(10 ** 6))  # a fake clock: one second per reading
    monkeypatch.setattr(cs.time, "perf_counter", lambda: float(next(clock)))
    out = CvxoptSolver(stop_at=6.0).solve(prob)
    assert out.status is SolverStatus.USER_LIMIT and out.x is None
    assert 0 < out.iterations < free.iterations  # stopped at a factorisation, after a few


def test_time_limit_passed_before_the_solve_starts():
    past = time.perf_counter() - 1.0
    for s in (ClarabelSolver(stop_at=past), CvxoptSolver(stop_at=past)):
        out = s.solve(_small_sdp())
        assert out.status is SolverStatus.USER_LIMIT and out.x is None


def test_clarabel_gets_the_time_left_as_its_time_limit(monkeypatch):
    import clarabel

    seen = []
    real = clarabel.DefaultSolver

    def spy(P, q, A, b, cones, settings):
        seen.append(settings.time_limit)
        return real(P, q, A, b, cones, settings)

    monkeypatch.setattr(clarabel, "DefaultSolver", spy)
    ClarabelSolver(stop_at=time.perf_counter() + 100.0).solve(_small_sdp())
    ClarabelSolver().solve(_small_sdp())
    assert 0 < seen[0] <= 100.0 and seen[1] == float("inf")


def test_with_stop_and_retries_keep_the_limit():
    s = with_stop(ClarabelSolver(), 12.5)
    assert s.stop_at == 12.5 and all(r.stop_at == 12.5 for r in s.retries())
    assert with_stop(CvxpySolver("CLARABEL"), 3.0).retries()[0].stop_at == 3.0
    double = _Counting()
    assert with_stop(double, 1.0) is double
    with pytest.raises(ValueError):
        ClarabelSolver(stop_at=float("nan"))
    with pytest.raises(ValueError):
        CvxoptSolver(stop_at=True)


def test_step_due_skips_a_fallback_that_settled_nothing_and_retries_it():
    t = CostTable()
    for _ in range(bmod.FALLBACK_WINDOW - 1):
        t.record("pdlf", "SCS", 5.0, 2000, False, "balanced")
    assert t.step_due("pdlf", "SCS", "balanced")  # fewer than FALLBACK_WINDOW tries: still measured
    t.record("pdlf", "SCS", 5.0, 2000, False, "balanced")
    due = [t.step_due("pdlf", "SCS", "balanced") for _ in range(bmod.RETRY_EVERY + 1)]
    assert due == [False] * bmod.RETRY_EVERY + [True]
    assert t.step_due("pdlf", "SCS", "plain") and t.step_due("common", "SCS", "balanced")  # other keys
    # a proof of infeasibility settles a cell (it ends the plan): such a step stays
    proof = CostTable()
    for i in range(2 * bmod.FALLBACK_WINDOW):
        proof.record("pdlf", "CVXOPT", 0.3, 12, False, "balanced", infeasible=(i == bmod.FALLBACK_WINDOW))
    assert all(proof.step_due("pdlf", "CVXOPT", "balanced") for _ in range(3))


def test_the_search_stops_where_the_solves_stop_so_no_cell_is_answered_unsolved():
    """With a deadline, the search asks no cell once the certifier's solve budget (the
    deadline less its reserve) is spent: cells left are 'unresolved', never answered
    'inconclusive' without a solve. The assertion is the ordering, not a duration."""
    from types import SimpleNamespace

    class Slow:
        method = "double"
        budget = None
        late = 0

        def set_budget(self, b):
            self.budget = self.budget or b  # the run's budget (the second call lifts it)

        def certify(self, tau_q, tau_v_max=None):
            self.late += self.budget.exhausted(time.perf_counter())
            time.sleep(0.02)  # something to spend the budget on
            return SimpleNamespace(tau_q=tau_q, status=CellStatus.INCONCLUSIVE)

    d = Slow()
    # a reserve of 50 ms: without the search stopping there, two or so calls would come late
    r = dobcert.bisect(dobcert.examples.paper(), (0.01, 10.0), certifier=d, compare=False, deadline=1.0)
    assert r.stop_reason == "deadline" and d.late == 0
