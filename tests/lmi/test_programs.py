"""The cvxpy programs: DPP (re-solve without recompiling), structure shared with the
check, balanced formulation mapped back, and the explicit solver status map."""

import cvxpy as cp
import numpy as np
import pytest
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL as CvxpyClarabel

import dobcert
from dobcert.lmi.check import check_solution
from dobcert.lmi.programs import build_program
from dobcert.lmi.solvers import CLARABEL_STATUS_MAP, STATUS_MAP, CvxpySolver, SolverStatus, map_status
from dobcert.lmi.structure import LoopData


@pytest.fixture(scope="module")
def data(paper_loop):
    return LoopData.from_loop(paper_loop)


@pytest.mark.parametrize("method,curvature,formulation",
                         [("common", "strict", "plain"), ("pdlf", "strict", "balanced"), ("pdlf", "relaxed", "plain")])
def test_programs_are_dpp(data, method, curvature, formulation):
    prog = build_program(data, method, curvature, formulation)
    assert prog.problem.is_dcp(dpp=True)
    # cell ends, tau_v_max, their square roots and the margin are Parameters
    assert len(prog.problem.parameters()) == 9


def test_resolve_uses_the_compiled_program(data):
    """A second cell changes only Parameter values: cvxpy keeps its compiled parameter
    program (problem._cache.param_prog, the DPP cache) and the solution differs."""
    prog = build_program(data, "pdlf", "strict", "balanced")
    prog.set_cell((0.1, 0.12), 0.02, 1e-5)
    prog.solve(CvxpySolver("CLARABEL"))
    cached = prog.problem._cache.param_prog
    P_first = prog.solution().terms[0]["P11"]
    prog.set_cell((0.3, 0.35), 0.02, 1e-5)
    out = prog.solve(CvxpySolver("CLARABEL"))
    assert out.status.has_solution
    assert prog.problem._cache.param_prog is cached
    assert not np.allclose(prog.solution().terms[0]["P11"], P_first)
    assert prog.solves == 2


def test_balanced_solution_is_checked_in_original_coordinates(data):
    prog = build_program(data, "pdlf", "strict", "balanced")
    assert not np.all(prog.d == 1.0)  # the paper's M is unbalanced enough to rescale
    assert np.all(np.log2(prog.d) == np.round(np.log2(prog.d)))  # powers of two: exact scaling
    prog.set_cell((0.1, 0.12), 0.02, 1e-5)
    prog.solve(CvxpySolver("CLARABEL"))
    assert check_solution(data, prog.solution(), (0.1, 0.12), 0.02).ok


def test_relaxed_curvature_contains_the_strict_program(data):
    """Λ_j = 0 is feasible for the relaxed program, so its optimum t is no larger."""
    vals = {}
    for curvature in ("strict", "relaxed"):
        prog = build_program(data, "pdlf", curvature, "balanced")
        prog.set_cell((0.06, 0.065), 0.02, 1e-5)
        assert prog.solve(CvxpySolver("CLARABEL")).status.has_solution
        vals[curvature] = prog.problem.value
        assert check_solution(data, prog.solution(), (0.06, 0.065), 0.02).ok
    # solver tolerance ~1e-8 relative on the objective (Clarabel's default gap tolerances)
    assert vals["relaxed"] <= vals["strict"] * (1 + 1e-6)


def test_every_cvxpy_status_is_mapped():
    names = [cp.settings.OPTIMAL, cp.settings.OPTIMAL_INACCURATE, cp.settings.INFEASIBLE,
             cp.settings.INFEASIBLE_INACCURATE, cp.settings.UNBOUNDED, cp.settings.UNBOUNDED_INACCURATE,
             cp.settings.INFEASIBLE_OR_UNBOUNDED, cp.settings.USER_LIMIT, cp.settings.SOLVER_ERROR]
    for s in names:
        assert map_status(s) is not SolverStatus.UNKNOWN and map_status(s).value == s
    assert set(STATUS_MAP) == set(names)
    assert [s for s in SolverStatus if s.has_solution] == [SolverStatus.OPTIMAL, SolverStatus.OPTIMAL_INACCURATE]
    assert [s for s in SolverStatus if s.proves_infeasible] == [SolverStatus.INFEASIBLE]
    assert map_status("no such status") is SolverStatus.UNKNOWN and map_status(None) is SolverStatus.UNKNOWN


def test_clarabel_map_agrees_with_cvxpys():
    """Our table of Clarabel's own statuses matches cvxpy's clarabel_conif.py STATUS_MAP."""
    theirs = {str(k): v for k, v in CvxpyClarabel.STATUS_MAP.items()}
    assert set(theirs) == set(CLARABEL_STATUS_MAP)
    for k, v in theirs.items():
        assert CLARABEL_STATUS_MAP[k] is map_status(v)


def test_unknown_names_are_errors(data):
    for kw in ({"method": "quadratic"}, {"curvature": "loose"}, {"formulation": "fancy"}):
        with pytest.raises(ValueError):
            build_program(data, **{"method": "pdlf", **kw})


def test_the_clarabel_retry_only_switches_equilibration_off():
    """solvers.SOLVER_RETRIES: the retry keeps the solver and its defaults, adds one setting."""
    base = CvxpySolver("CLARABEL")
    (retry,) = base.retries()
    assert retry.name == "CLARABEL" and retry.label == "CLARABEL[no-equilibration]"
    assert dict(retry.options) == {**dict(base.options), "equilibrate_enable": False}
    assert retry.retries() == () and CvxpySolver("SCS").retries() == ()


@pytest.mark.slow
@pytest.mark.parametrize("formulation", ["plain", "balanced"])
def test_unequilibrated_clarabel_solves_zero_dynamics_at_tau_v_7e_9(formulation):
    """Issue 4 (zero_dynamics at Theorem 2's scale, τ̄_v = τ*/2 ≈ 7.06e-9): the program solves
    with the no-equilibration retry, and P — mapped back for "balanced" — passes the check in
    the original descriptor coordinates (check_solution never sees the solver's coordinates)."""
    from dobcert.references.theorem2 import analytic_bounds, tau_v_threshold

    loop = dobcert.examples.zero_dynamics()
    tv = tau_v_threshold(loop) / 2
    cell = analytic_bounds(loop, tau_v_max=tv).interval
    d = LoopData.from_loop(loop)
    prog = build_program(d, "pdlf", "strict", formulation)
    prog.set_cell(cell, tv, 1e-5)
    (retry,) = CvxpySolver("CLARABEL").retries()
    out = prog.solve(retry)
    assert out.status.has_solution, out.message
    report = check_solution(d, prog.solution(), cell, tv)
    assert report.ok, report.reasons
    assert report.margins()["decay"] > 0 and report.margins()["pe"] > 0
