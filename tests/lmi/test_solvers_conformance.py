"""Every registered solver runs the same small programs, and its statuses map as its class says
(issue 27, item 4; after cvxpy's ``tests/solver_test_helpers.py``).

The programs, in both forms (a cvxpy problem and a :class:`ConicProblem` written here by
hand, with Clarabel's scaled upper-triangle svec):

* a feasible Lyapunov LMI, X ⪰ I and A X + X Aᵀ ⪯ −I for a Hurwitz A: the point must
  satisfy both, checked with numpy eigenvalues (the solver's own residuals are not used);
* an infeasible one, the same for an A with an eigenvalue +1 (no X ≻ 0 has
  A X + X Aᵀ ≺ 0 then: Lyapunov's theorem): the status must say infeasible, and no point
  may be offered;
* the paper cell τ_q ∈ [0.1, 0.12] (pdlf, certified in the README's bisection) through the
  Certifier with the solver injected: a certified answer must pass the independent check
  (numpy and rational). A first-order solver (SCS) may end inconclusive, never certified
  wrongly and never infeasible.

Each solver's raw status (the outcome's ``message``) must map, through its class's
``STATUS_MAP``, to the status it returned. A test-only solver registered here (Clarabel
under another name) reaches the Certifier's plan without editing a package module.
"""

from __future__ import annotations

import dataclasses

import cvxpy as cp
import numpy as np
import pytest
import scipy.sparse as sp

import dobcert
from dobcert.certificates.certifier import Certifier, CertifyOptions, verify
from dobcert.lmi.conic_solvers import ClarabelSolver, ConicProblem
from dobcert.lmi.plan import Run, SolverEntry, register_solver, solver_entries, unregister_solver
from dobcert.lmi.solvers import CvxpySolver, SolverStatus
from dobcert.lmi.status import CellStatus

HURWITZ = np.array([[-1.0, 2.0], [0.0, -3.0]])
UNSTABLE = np.array([[1.0, 0.0], [0.0, -1.0]])
#: First-order solvers: their points are less accurate, and they may stop short.
FIRST_ORDER = {"SCS"}


def _solvers():
    """Every registered solver: its native class (conic program) and its cvxpy form, if installed."""
    out = []
    for e in solver_entries():
        if e.native is not None and e.available():
            out.append(pytest.param(e.native(), id=f"{e.name}-native"))
        if e.name in cp.installed_solvers():
            out.append(pytest.param(CvxpySolver(e.name), id=f"{e.name}-cvxpy"))
    return out


def _svec(M: np.ndarray) -> np.ndarray:
    """Clarabel's svec: upper triangle column by column, off-diagonals times √2."""
    n = M.shape[0]
    return np.array([M[i, j] * (1.0 if i == j else np.sqrt(2.0)) for j in range(n) for i in range(j + 1)])


def _basis(n: int) -> list[np.ndarray]:
    """A basis of the symmetric n × n matrices, X = Σ x_k E_k."""
    out = []
    for j in range(n):
        for i in range(j + 1):
            E = np.zeros((n, n))
            E[i, j] = E[j, i] = 1.0
            out.append(E)
    return out


def lyapunov_conic(A: np.ndarray) -> ConicProblem:
    """X − I ⪰ 0 and −(A X + X Aᵀ) − I ⪰ 0 as b − G x ∈ PSD × PSD, feasibility (q = 0)."""
    n = A.shape[0]
    E = _basis(n)
    rows, rhs = [], []
    for F in (lambda X: X, lambda X: -(A @ X + X @ A.T)):  # linear in X: F(x) − I ⪰ 0
        rows.append(np.column_stack([-_svec(F(Ek)) for Ek in E]))
        rhs.append(-_svec(np.eye(n)))
    k = len(E)
    return ConicProblem(P=sp.csc_matrix((k, k)), q=np.zeros(k), A=sp.csc_matrix(np.vstack(rows)),
                        b=np.concatenate(rhs), cones=(("psd", n), ("psd", n)))


def lyapunov_cvxpy(A: np.ndarray):
    n = A.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    cons = [X >> np.eye(n), -(A @ X + X @ A.T) >> np.eye(n)]
    return cp.Problem(cp.Minimize(0), cons), X


def _solve(solver, A):
    """(outcome, X or None) of the Lyapunov LMI for A with this solver."""
    if solver.backend == "conic":
        out = solver.solve(lyapunov_conic(A))
        if out.x is None:
            return out, None
        X = sum(xk * Ek for xk, Ek in zip(out.x, _basis(A.shape[0])))
        return out, X
    prob, X = lyapunov_cvxpy(A)
    out = solver.solve(prob)
    return out, (None if X.value is None else np.asarray(X.value))


def _raw_maps(solver, out) -> bool:
    key = out.message.lower() if isinstance(solver, CvxpySolver) else out.message
    return type(solver).STATUS_MAP.get(key) is out.status


@pytest.mark.parametrize("solver", _solvers())
def test_the_solver_has_everything_the_certifier_reads(solver):
    assert isinstance(solver.name, str) and isinstance(solver.label, str) and solver.backend in ("cvxpy", "conic")
    assert all(isinstance(v, SolverStatus) for v in type(solver).STATUS_MAP.values())
    assert all(r.backend == solver.backend for r in solver.retries())


@pytest.mark.parametrize("solver", _solvers())
def test_a_feasible_lmi_is_solved_and_its_point_satisfies_it(solver):
    out, X = _solve(solver, HURWITZ)
    assert out.status.has_solution and _raw_maps(solver, out), out
    assert X is not None
    # the point, checked here with numpy: X ⪰ I and He(A X) ⪯ −I up to the solver's accuracy
    # (a first-order method: 1e-3; interior point: 1e-6), so both are positive definite
    tol = 1e-3 if solver.name in FIRST_ORDER else 1e-6
    assert np.linalg.eigvalsh((X + X.T) / 2)[0] > 1 - tol
    assert np.linalg.eigvalsh(-(HURWITZ @ X + X @ HURWITZ.T))[0] > 1 - tol


@pytest.mark.parametrize("solver", _solvers())
def test_an_infeasible_lmi_is_reported_infeasible_and_offers_no_point(solver):
    out, _ = _solve(solver, UNSTABLE)
    assert not out.status.has_solution and _raw_maps(solver, out), out
    allowed = {SolverStatus.INFEASIBLE} | ({SolverStatus.INFEASIBLE_INACCURATE} if solver.name in FIRST_ORDER else set())
    assert out.status in allowed, out


@pytest.mark.parametrize("solver", _solvers())
def test_the_paper_cell_certified_by_any_solver_passes_the_independent_check(paper_loop, solver):
    cert = Certifier(paper_loop, "pdlf", solver=solver).certify((0.1, 0.12))
    assert all(a.solver.startswith(solver.name) for a in cert.attempts)
    if solver.name in FIRST_ORDER:
        assert cert.status in (CellStatus.CERTIFIED, CellStatus.INCONCLUSIVE)
    else:
        assert cert.status is CellStatus.CERTIFIED
    if cert.status is CellStatus.CERTIFIED:
        back = dobcert.Certificate.from_dict(cert.to_dict())
        assert verify(back, paper_loop).ok and verify(back, paper_loop, exact=True).ok


@dataclasses.dataclass(frozen=True)
class RenamedClarabel(ClarabelSolver):
    name: str = "CLARABEL_TEST"


@pytest.fixture
def renamed():
    entry = register_solver(SolverEntry("CLARABEL_TEST", native=RenamedClarabel))
    yield entry
    unregister_solver(entry.name)


def test_a_solver_registered_from_a_test_is_planned_and_certifies(paper_loop, renamed):
    c = Certifier(paper_loop, "pdlf", options=CertifyOptions(solvers=("CLARABEL_TEST", "SCS"), reuse=False))
    always = [(type(st.solver).__name__, st.formulation) for st in c._plan() if st.run is Run.ALWAYS]
    assert always == [("RenamedClarabel", "balanced"), ("RenamedClarabel", "plain"), ("CvxpySolver", "balanced")]
    cert = c.certify((0.1, 0.12))
    assert cert.status is CellStatus.CERTIFIED and cert.solver == "CLARABEL_TEST"
    assert verify(cert, paper_loop).ok


def test_builtin_solvers_stay_registered():
    with pytest.raises(ValueError, match="built-in"):
        unregister_solver("CLARABEL")
    with pytest.raises(ValueError, match="already registered"):
        register_solver(SolverEntry("CLARABEL"))
