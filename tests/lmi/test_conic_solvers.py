"""CVXOPT on the conic program (issue 17, states) and the vectorised vertex check.

* The CVXOPT form of a program is the same constraint set as Clarabel's rows: at a random
  point, every PSD slack read back from CVXOPT's full column-major blocks equals the
  matrix rebuilt from Clarabel's scaled upper triangle by plain loops (``unsvec``).
* CVXOPT and Clarabel certify the same cells, each certificate passes ``verify`` and has
  no unstable sample; a big loop puts CVXOPT first, and without CVXOPT the certifier
  falls back to Clarabel alone.
* The batched check gives the margins of a vertex-by-vertex reference written here from
  the block formulas, and finds a vertex where one was broken.
"""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

import dobcert
from dobcert.certificates.certifier import Certifier, CertifyOptions, verify
from dobcert.lmi import plan as plan_module
from dobcert.lmi.check import check_solution, normalise
from dobcert.lmi.conic import ConicProgram
from dobcert.lmi.conic_solvers import ClarabelSolver, ConicProblem, CvxoptSolver, _cvxopt_form
from dobcert.lmi.solvers import SolverStatus
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structure import LoopData, pe_scaled, tau_vertices, u_vertices
from dobcert.model.examples import synthetic

from .test_conic import no_unstable_sample, unsvec

#: 16 closed-loop states, 2 parameters (benchmarks/scale.py's third state point).
BIG = dict(seed=7, nu=2, nz=2, nz_bar=2, h=2, l=3, m=2, n_uncertain=2, tau_max=0.005)


def test_the_cvxopt_rows_are_clarabels_rows():
    data = LoopData.from_loop(synthetic(**SMALL))
    prog = ConicProgram(data, "pdlf")
    prog.set_cell((0.2, 0.25), 0.01, 1e-5)
    prob = prog.assemble(prog.all_vertices())
    x = np.random.default_rng(0).normal(size=prob.A.shape[1])
    slack = prob.b - prob.A @ x
    G, h, Aeq, _, dims = _cvxopt_form(prob)
    s = h - G.tocsr() @ x
    assert Aeq is None and dims["l"] == 0 and dims["q"] == []
    r = c = 0
    for kind, n in prob.cones:
        assert kind == "psd"
        k = n * (n + 1) // 2
        S = s[c:c + n * n].reshape(n, n, order="F")
        assert np.allclose(S, unsvec(slack[r:r + k]), rtol=1e-13, atol=1e-12 * np.abs(slack).max())
        r, c = r + k, c + n * n
    assert dims["s"] == [n for _, n in prob.cones] and c == len(h)


def test_cvxopt_statuses_are_mapped():
    # x >= 1 and -x >= 0: infeasible; min x s.t. x >= 1: optimal at 1; an equality row too
    infeasible = ConicProblem(sp.csc_matrix((1, 1)), np.zeros(1), sp.csc_matrix([[-1.0], [1.0]]),
                              np.array([-1.0, 0.0]), (("nonneg", 2),))
    assert CvxoptSolver().solve(infeasible).status is SolverStatus.INFEASIBLE
    eq = ConicProblem(sp.csc_matrix((2, 2)), np.array([1.0, 1.0]), sp.csc_matrix([[1.0, 1.0], [-1.0, 0.0],
                      [0.0, -1.0]]), np.array([2.0, 0.0, 0.0]), (("zero", 1), ("nonneg", 2)))
    out = CvxoptSolver().solve(eq)
    assert out.status is SolverStatus.OPTIMAL and abs(out.x.sum() - 2.0) < 1e-7 and out.x.min() > -1e-7
    quadratic = dataclasses.replace(eq, P=sp.identity(2, format="csc"))
    assert CvxoptSolver().solve(quadratic).status is SolverStatus.RAISED  # conelp has no quadratic term


SMALL = dict(seed=1, nu=2, nz=1, nz_bar=1, h=1, l=3, m=2, n_uncertain=3)


@pytest.mark.parametrize("name, method, cells", [
    ("paper", "pdlf", [(0.06, 0.07), (0.2, 0.25), (1.0, 1.3)]),
    ("synthetic", "common", [(0.2, 0.25), (0.5, 0.6)]),
])
def test_cvxopt_and_clarabel_certify_the_same_cells(name, method, cells):
    loop = dobcert.examples.paper() if name == "paper" else synthetic(**SMALL)
    opts = CertifyOptions(cheap_first=False, reuse=False, formulations=("balanced",))
    for cell in cells:
        certs = [Certifier(loop, method, options=opts, solver=s).certify(cell) for s in (ClarabelSolver(), CvxoptSolver())]
        assert [c.status for c in certs] == [CellStatus.CERTIFIED] * 2, cell
        for cert in certs:
            assert verify(cert, loop).ok and no_unstable_sample(loop, cert, n_random=3)
    if name == "paper":
        below = Certifier(loop, method, options=opts, solver=CvxoptSolver()).certify((0.03, 0.035))
        assert below.status is not CellStatus.CERTIFIED  # under the exact boundary (0.0505): never


def test_a_big_loop_is_solved_by_cvxopt_first_and_certified():
    loop = synthetic(**BIG)
    c = Certifier(loop, "pdlf", options=CertifyOptions(reuse=False))
    plan = [(type(st.solver).__name__, st.formulation) for st in c._plan()]
    assert c.data.n == 16 and plan[:2] == [("CvxoptSolver", "balanced"), ("CvxoptSolver", "plain")]
    # without CVXOPT's pairs, the plan of a certifier without CVXOPT, in the same order
    assert [x for x in plan if x[0] != "CvxoptSolver"] == [("ClarabelSolver", "balanced"),
                                                          ("ClarabelSolver", "plain"), ("CvxpySolver", "balanced")]
    cert = c.certify((0.5, 0.6))
    assert cert.status is CellStatus.CERTIFIED and cert.solver == "CVXOPT"
    assert verify(cert, loop).ok and no_unstable_sample(loop, cert, n_random=3, n_tv=3, n_tq=3)
    small = Certifier(dobcert.examples.paper(), "pdlf", options=CertifyOptions(reuse=False))
    assert small.certify((0.2, 0.25)).attempts[0].solver == "CLARABEL"  # 8 states: below dense_from


def test_without_cvxopt_the_certifier_uses_clarabel(monkeypatch):
    monkeypatch.setattr(plan_module, "cvxopt_available", lambda: False)
    c = Certifier(synthetic(**BIG), "pdlf")
    assert type(c._plan()[0].solver) is ClarabelSolver
    with pytest.raises(ValueError, match="dense_from"):
        CertifyOptions(dense_from=-1)


def reference_margins(data, sol, a, b, tv):
    """min over vertices of −λ_max(He(P M)) and of λ_min(Q), one vertex at a time."""
    decay, pe = np.inf, np.inf
    for u in u_vertices(data.p):
        M = data.M(u)
        for tq, tvv in tau_vertices(a, b, tv):
            H = sol.P(u, tq, tvv) @ M
            decay = min(decay, -np.linalg.eigvalsh(H + H.T)[-1])
        for s in [(np.sqrt(a), 0.0, 0.0), (np.sqrt(a), np.sqrt(tv), np.sqrt(a * tv)),
                  (np.sqrt(b), 0.0, 0.0), (np.sqrt(b), np.sqrt(tv), np.sqrt(b * tv))]:
            coef = (1.0, *u)[:len(sol.terms)]
            Q = sum(c * pe_scaled(t, *s) for c, t in zip(coef, sol.terms))
            pe = min(pe, np.linalg.eigvalsh((Q + Q.T) / 2)[0])
    return decay, pe


@pytest.mark.parametrize("method", ["common", "pdlf"])
def test_the_batched_check_has_the_margins_of_a_vertex_by_vertex_check(method):
    loop = synthetic(**SMALL)
    cell, tv = (0.5, 0.6), loop.tau_v_max
    cert = Certifier(loop, method, options=CertifyOptions(cheap_first=False, reuse=False)).certify(cell)
    assert cert.status is CellStatus.CERTIFIED
    data = LoopData.from_loop(loop)
    report = check_solution(data, cert.lyapunov, cell, tv)
    decay, pe = reference_margins(data, normalise(cert.lyapunov)[0], *cell, tv)  # margins are of the normalised P
    got = {c.name: c for c in report.conditions}
    if method == "common":  # pdlf's check charges the curvature Λ_j to the decay matrix
        assert got["decay"].margin == pytest.approx(decay, rel=1e-9)
    assert got["pe"].margin == pytest.approx(pe, rel=1e-9)
    assert got["decay"].vertices == got["pe"].vertices == 4 * 2 ** 3
    # break the certificate at box vertices: the batched check must find one and name it
    if method == "common":  # one P for the box: widen one parameter's channel instead
        wide = dataclasses.replace(data, Mt=tuple(m * (60.0 if i == 0 else 1.0) for i, m in enumerate(data.Mt)))
        bad = check_solution(wide, cert.lyapunov, cell, tv)
    else:  # P_1 += 50·max|P11|·I on its P11 block: Q and He(P M) break where u_1 = −1
        bent = [dict(t) for t in cert.lyapunov.terms]
        bent[1]["P11"] = bent[1]["P11"] + 50.0 * np.abs(bent[0]["P11"]).max() * np.eye(bent[1]["P11"].shape[0])
        bad = check_solution(data, dataclasses.replace(cert.lyapunov, terms=tuple(bent)), cell, tv)
    assert not bad.ok and "u=(" in bad.reasons[0]
