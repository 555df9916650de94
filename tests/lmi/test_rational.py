"""Exact mode against the floating-point check: `verify(exact=True)` and `Certifier(exact=True)`.

Construction. Take a certified pdlf P of the paper example (decay margin m = −λ_max of
He(P M) at the worst vertex) and give it curvature matrices Λ_j = −c I with c = 0.6 m.
Both checks charge the curvature deficit δ_j (the least δ with Λ_j + δ_j I ⪰ 0, here c) to
the decay condition, which the Λ_j improved by the same amount, so the certificate is
valid. The float check (dobcert.lmi.check) and the rational re-check (dobcert.lmi.rational,
whose deficit is the least dyadic δ found by exact bisection) must both accept it. An
earlier rational check used a factor-2 hint, 2c, and rejected it: that was a completeness
defect, and the first test pins its fix.

A float check passing where the exact one fails would mean the stated floating-point
bound is wrong; the tests below therefore ask the two to agree, on a valid P and on a P
whose cell was widened into the unstable region (0.04 is unstable on the paper example).
"""

import dataclasses

import numpy as np
import pytest

from dobcert.certificates.certifier import Certifier, CertifyOptions, verify
from dobcert.lmi.check import check_solution
from dobcert.lmi.rational import exact_check
from dobcert.lmi.solvers import SolveOutcome, SolverStatus
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structure import LoopData

CELL = (0.1, 0.12)


@pytest.fixture(scope="module")
def base(paper_loop):
    cert = Certifier(paper_loop, "pdlf").certify(CELL)
    assert cert.status is CellStatus.CERTIFIED
    return cert


@pytest.fixture(scope="module")
def disputed(paper_loop, base):
    data = LoopData.from_loop(paper_loop)
    m = {c.name: c for c in base.verification.conditions}["decay"].margin
    lam = tuple(-0.6 * m * np.eye(data.n) for _ in range(data.p))
    return dataclasses.replace(base.lyapunov, curvature=lam)


def test_the_curvature_p_passes_in_floats_and_exactly(paper_loop, base, disputed):
    data = LoopData.from_loop(paper_loop)
    assert check_solution(data, disputed, CELL, paper_loop.tau_v_max).ok
    report = exact_check(data, disputed, CELL, paper_loop.tau_v_max)
    assert report.ok, report.failures
    assert exact_check(data, base.lyapunov, CELL, paper_loop.tau_v_max).ok


def test_both_reject_a_p_on_a_cell_it_does_not_cover(paper_loop, base):
    wide = (0.04, CELL[1])                     # 0.04 is unstable: no P can cover it
    data = LoopData.from_loop(paper_loop)
    assert not check_solution(data, base.lyapunov, wide, paper_loop.tau_v_max).ok
    assert not exact_check(data, base.lyapunov, wide, paper_loop.tau_v_max).ok
    cert = dataclasses.replace(base, tau_q=wide).sealed()
    report = verify(cert, exact=True)
    assert not report.ok and report.exact is not True


def test_verify_exact_accepts_the_curvature_p(paper_loop, base, disputed):
    margins = check_solution(LoopData.from_loop(paper_loop), disputed, CELL, paper_loop.tau_v_max).margins()
    cert = dataclasses.replace(base, lyapunov=disputed, margins=margins).sealed()
    assert verify(cert).ok and verify(cert).exact is None
    report = verify(cert, exact=True)
    assert report.ok and report.exact is True


class Replay:
    """A solver double that 'solves' the relaxed plain program by writing a given P and Λ into
    its variables (the Certifier then verifies whatever it finds there)."""

    name = label = "replay"

    def __init__(self, certifier, sol):
        self.certifier, self.sol = certifier, sol

    def solve(self, problem):
        prog = self.certifier.program("plain", self.name)
        for var, term in zip(prog.terms, self.sol.terms):
            for k, v in term.items():
                var[k].value = np.asarray(v)
        for var, lam in zip(prog.lams, self.sol.curvature):
            var.value = lam
        return SolveOutcome(SolverStatus.OPTIMAL, 0.0, 0.0, "optimal (replayed)")


@pytest.mark.parametrize("exact", [False, True])
def test_certifier_certifies_the_replayed_p_in_both_modes(paper_loop, disputed, exact):
    opts = CertifyOptions(curvature="relaxed", formulations=("plain",), exact=exact)
    replay = Replay(None, disputed)
    replay.certifier = Certifier(paper_loop, "pdlf", options=opts, solver=replay)
    cert = replay.certifier.certify(CELL)
    assert cert.status is CellStatus.CERTIFIED, cert.verification.reasons
    assert cert.verification.exact is (True if exact else None)


def test_certifier_exact_refuses_a_replayed_p_on_an_uncovered_cell(paper_loop, base):
    opts = CertifyOptions(curvature="relaxed", formulations=("plain",), exact=True)
    replay = Replay(None, base.lyapunov)
    replay.certifier = Certifier(paper_loop, "pdlf", options=opts, solver=replay)
    cert = replay.certifier.certify((0.04, CELL[1]))
    assert cert.status is CellStatus.INCONCLUSIVE
    assert cert.verification is None or not cert.verification.ok
