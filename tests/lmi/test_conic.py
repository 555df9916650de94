"""The direct Clarabel backend (lmi.conic) against the cvxpy path and the independent check.

* The conic data, read back at a random point, are the LMIs of docs/theory.md §5 built
  here from the block formulas (p_matrix, pe_scaled) and M(u) by plain numpy.
* Both backends certify the same cells of the paper example; on drawn loops the new path
  certifies every cell the old one does.
* Every certificate of the fast path (direct solve, reuse of a neighbour's P, common
  before pdlf, constraint generation) passes ``verify`` (all vertices, stated bound) and
  its cell has no unstable sample of the exact loop.
"""

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dobcert
from dobcert.certificates.certifier import Certifier, CertifyOptions, verify
from dobcert.lmi.conic import ConicProgram
from dobcert.lmi.solvers import SolveOutcome, SolverStatus
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structure import LoopData, p_matrix, pe_scaled, u_vertices
from dobcert.model.examples import synthetic
from dobcert.model.loop import spectral_abscissa

from strategies import box_samples, loops

OLD = CertifyOptions(backend="cvxpy", cheap_first=False, reuse=False)
NEW_PLAIN = CertifyOptions(backend="clarabel", cheap_first=False, reuse=False, box_from=10 ** 9)  # vertex programs only


def unsvec(v: np.ndarray) -> np.ndarray:
    """Clarabel's scaled upper-triangle vector (column by column, off-diagonals × √2) → matrix."""
    n = int(round((np.sqrt(8 * len(v) + 1) - 1) / 2))
    out, r = np.zeros((n, n)), 0
    for j in range(n):
        for i in range(j + 1):
            out[i, j] = out[j, i] = v[r] / (1.0 if i == j else np.sqrt(2.0))
            r += 1
    return out


def no_unstable_sample(loop, cert, n_random=6, n_tv=6, n_tq=5, seed=0) -> bool:
    """Largest exact closed-loop spectral abscissa over box vertices and random points,
    a τ_q grid on the cell and a τ_v grid on (0, τ̄_v], is negative."""
    rng = np.random.default_rng(seed)
    a, b = cert.tau_q
    plants = box_samples(loop, n_random, rng)
    return all(spectral_abscissa(dobcert.closed_loop(loop, tq, tv, pl)) < 0
               for pl in plants for tq in np.geomspace(a, b, n_tq)
               for tv in np.linspace(cert.tau_v_max / n_tv, cert.tau_v_max, n_tv))


LOOPS = {"paper": dobcert.examples.paper,
         "synthetic": lambda: synthetic(seed=1, nu=2, nz=1, nz_bar=1, h=1, l=3, m=2, n_uncertain=3)}


@pytest.mark.parametrize("method", ["common", "pdlf"])
@pytest.mark.parametrize("name", sorted(LOOPS))
def test_the_conic_data_are_the_lmis_of_the_block_formulas(name, method):
    loop = LOOPS[name]()
    prog = ConicProgram(LoopData.from_loop(loop), method, "balanced")
    a, b, tv, mu = 0.3, 0.4, 0.004, 1e-3
    prog.set_cell((a, b), tv, mu / prog.scale)
    verts = u_vertices(prog.data.p)
    prob = prog.assemble(verts)
    x = np.random.default_rng(5).normal(size=prob.A.shape[1])
    s = prob.b - prob.A @ x
    nv, p = prog.lay.nv, prog.data.p
    terms = [prog.lay.blocks(x[k * nv:(k + 1) * nv]) for k in range(prog.K)]
    ns, nf, _ = prog.data.sizes
    n = prog.data.n
    expected = []
    for i, u in enumerate(verts):
        coef = (1.0, *u)[:prog.K]
        Bu = {k: sum(c * t[k] for c, t in zip(coef, terms)) for k in terms[0]}
        M = prog.Mc + sum(uj * Mj for uj, Mj in zip(u, prog.Mt))
        for tq, tvv in [(a, 0.0), (a, tv), (b, 0.0), (b, tv)]:
            H = p_matrix(Bu, tq, tvv) @ M
            expected.append(-(H + H.T) - mu * np.eye(n))
        if method == "pdlf" or i == 0:
            for sq in (np.sqrt(a), np.sqrt(b)):
                expected.append(pe_scaled(Bu, sq, 0.0, 0.0)[:ns + nf, :ns + nf] - np.eye(ns + nf))
                sv = np.sqrt(tv)
                expected.append(pe_scaled(Bu, sq, sv, sq * sv) - np.eye(n))
            if n > ns + nf:
                expected.append(Bu["P33"] - np.eye(n - ns - nf))
    if method == "pdlf":
        for j in range(p):
            for tq, tvv in [(a, 0.0), (a, tv), (b, 0.0), (b, tv)]:
                H = p_matrix(terms[j + 1], tq, tvv) @ prog.Mt[j]
                expected.append(H + H.T)
    assert [("psd", e.shape[0]) for e in expected] == list(prob.cones)
    at = 0
    for e in expected:
        k = e.shape[0] * (e.shape[0] + 1) // 2
        np.testing.assert_allclose(unsvec(s[at:at + k]), e, rtol=1e-12, atol=1e-12 * (1 + np.abs(e).max()))
        at += k
    assert at == len(s)
    assert not prob.q.any()  # a feasibility problem; objective="trace" is tr P11 + tr P22 + tr P33 of P_0
    trace = ConicProgram(prog.data, method, "balanced", objective="trace")
    np.testing.assert_allclose(trace.q @ x, sum(np.trace(terms[0][k]) for k in ("P11", "P22", "P33")))


#: Paper cells around the sampled boundary 0.05353 (tests/certificates/test_certifier.py's sampled_boundary) and above.
PAPER_CELLS = [(0.050, 0.052), (0.0537, 0.0545), (0.06, 0.07), (0.1, 0.12), (1.0, 1.5), (5.0, 10.0)]


def compare_backends(loop, cells):
    old, new = Certifier(loop, "pdlf", options=OLD), Certifier(loop, "pdlf", options=NEW_PLAIN)
    pairs = [(old.certify(c), new.certify(c)) for c in cells]
    # certified on both or on neither (which non-certified status is the solver's business)
    assert [o.status is CellStatus.CERTIFIED for o, _ in pairs] == [n.status is CellStatus.CERTIFIED for _, n in pairs]
    for _, cert in pairs:
        if cert.status is CellStatus.CERTIFIED:
            assert cert.solver == "CLARABEL" and cert.compile_time < 1.0  # assembled, not compiled
            assert verify(cert, loop).ok and no_unstable_sample(loop, cert)
    return pairs


def test_both_backends_certify_the_boundary_cell_and_it_passes_the_checks(paper_loop):
    (old, new), = compare_backends(paper_loop, PAPER_CELLS[1:2])
    assert new.status is CellStatus.CERTIFIED


@pytest.mark.slow
def test_both_backends_certify_the_same_paper_cells(paper_loop):
    pairs = compare_backends(paper_loop, PAPER_CELLS)
    assert pairs[0][0].status is not CellStatus.CERTIFIED  # below the sampled boundary: never
    assert all(o.status is CellStatus.CERTIFIED for o, _ in pairs[1:])


def test_strategies_certify_only_through_the_check(paper_loop):
    """Reuse of a neighbour's P and common-before-pdlf yield certificates that pass verify."""
    narrow = dataclasses.replace(paper_loop, plant=dobcert.PlantBox(nu=2, g=(2.0, 4.0), F2=(0.0, (-3.0, -2.0))))
    c = Certifier(narrow, "pdlf", options=CertifyOptions(exact=True))  # strategies on (default)
    first, second = c.certify((0.1, 0.12)), c.certify((0.105, 0.115))  # a sub-cell: covered
    assert first.status is CellStatus.CERTIFIED and first.formulation.endswith("/common")
    assert all(np.abs(t[k]).max() == 0 for t in first.blocks[1:] for k in t)  # P_j = 0: one P
    assert second.status is CellStatus.CERTIFIED and second.solver == "reuse"
    assert second.solver_status is SolverStatus.REUSED and second.solve_time is None
    for cert in (first, second):
        assert cert.verification.exact is True  # a shortcut skips no check: the rational one ran too
        assert verify(cert, narrow).ok and no_unstable_sample(narrow, cert)
    # a cell a reused P does not cover is solved (or refused), never certified on the old P
    far = c.certify((0.03, 0.04))  # below the narrow box's boundary too
    assert far.status is not CellStatus.CERTIFIED or (verify(far, narrow).ok and no_unstable_sample(narrow, far))


class GarbageConic:
    """A conic solver that claims optimal with a random point."""

    name = label = "garbage"
    backend = "conic"

    def solve(self, problem):
        x = np.random.default_rng(0).normal(size=problem.A.shape[1])
        return SolveOutcome(SolverStatus.OPTIMAL, 0.0, 0.0, "optimal", iterations=1, x=x)

    def retries(self):
        return ()


def test_a_conic_solver_claiming_optimal_with_garbage_is_never_certified(paper_loop):
    cert = Certifier(paper_loop, "pdlf", solver=GarbageConic()).certify((0.1, 0.12))
    assert cert.status is CellStatus.INCONCLUSIVE
    assert all(a.verified is False for a in cert.attempts)


@pytest.mark.slow
@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(loop=loops(max_l=3, max_uncertain=3), method=st.sampled_from(["common", "pdlf"]),
       lo=st.sampled_from([0.05, 0.2, 1.0]))
def test_on_drawn_loops_the_new_path_certifies_whatever_the_old_one_does(loop, method, lo):
    cell = (lo, 1.2 * lo)
    old = Certifier(loop, method, options=OLD).certify(cell)
    new = Certifier(loop, method).certify(cell)  # default: direct Clarabel and strategies
    if old.status is CellStatus.CERTIFIED:
        assert new.status is CellStatus.CERTIFIED
    if new.status is CellStatus.CERTIFIED:
        assert verify(new, loop).ok and no_unstable_sample(loop, new)


@pytest.mark.slow
def test_constraint_generation_certifies_checked_at_every_vertex():
    """p = 8: the program is solved on a working set of box vertices; the certificate is
    still checked at all 2^8 vertices, and the full-program solve certifies the same cell."""
    loop = synthetic(seed=3, nu=2, nz=3, nz_bar=0, h=0, l=2, m=1, n_uncertain=8, tau_max=0.005)
    c = Certifier(loop, "common", options=NEW_PLAIN)
    cert = c.certify((0.5, 0.6))
    prog = c._programs[("conic", "balanced", "common")]
    assert cert.status is CellStatus.CERTIFIED
    assert prog.stats["vertices"] == 256 and prog.stats["working_set"] < 256
    report = verify(cert, loop)
    assert report.ok and no_unstable_sample(loop, cert, n_random=4, n_tv=3, n_tq=3)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(dobcert.examples.BUILTIN))
def test_the_main_job_certifies_as_much_on_the_new_path(name):
    """dobcert.bisect with the default certifier (direct Clarabel, shortcuts) against the cvxpy
    path without shortcuts: every interval of the old path is covered by the new path's
    intervals up to the bisection tolerance rtol, and every new cell passes verify."""
    loop = dobcert.examples.BUILTIN[name]()
    old = dobcert.bisect(loop, certifier=Certifier(loop, "pdlf", options=OLD))
    new = dobcert.bisect(loop)
    for lo, hi in old.intervals:
        assert any(nlo <= lo * (1 + old.rtol) and nhi >= hi / (1 + old.rtol) for nlo, nhi in new.intervals)
    for cell in new.cells:
        if cell.status is CellStatus.CERTIFIED:
            assert verify(cell.certificate, loop).ok
