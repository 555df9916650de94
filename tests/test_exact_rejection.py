"""Exact mode rejects a P that passes the floating-point check: `verify(exact=True)` and
`Certifier(exact=True)`.

Construction. Take a certified pdlf P of the paper example (decay margin m = −λ_max of
He(P M) at the worst vertex) and give it curvature matrices Λ_j = −c I with c = 0.6 m.
The numeric check (dobcert.lmi.check) charges the deficit δ_j ≈ c (Λ_j + δ_j I ⪰ 0) to the
decay condition, which the Λ_j improved by exactly Σ c, so it still passes: a valid
certificate in floats. The rational re-check (dobcert.lmi.rational) uses a cruder, rounded
up, deficit *hint* δ_j = 2·|worst eigenvalue| + 1e-12·size ≈ 2c, so it needs m > Σ_j (2c − c)
= 2c = 1.2 m and rejects. (This is the exact check being more conservative than the float
check, not a soundness defect of either; it is the one honest way we found to make the two
disagree, since a margin below the float bound is rejected by both. If the rational hint is
ever sharpened, this construction must change.)
"""

import dataclasses

import numpy as np
import pytest

from dobcert.lmi.certificate import Certifier, CertifyOptions, verify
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


def test_the_disputed_p_passes_in_floats_and_fails_exactly(paper_loop, base, disputed):
    data = LoopData.from_loop(paper_loop)
    assert check_solution(data, disputed, CELL, paper_loop.tau_v_max).ok
    report = exact_check(data, disputed, CELL, paper_loop.tau_v_max)
    assert not report.ok and any("decay" in f for f in report.failures)
    # the original P passes both: the difference is the curvature matrices only
    assert exact_check(data, base.lyapunov, CELL, paper_loop.tau_v_max).ok


def test_verify_exact_rejects_it(paper_loop, base, disputed):
    cert = dataclasses.replace(base, lyapunov=disputed, digest="", margins={})
    assert verify(cert).ok and verify(cert).exact is None
    report = verify(cert, exact=True)
    assert not report.ok and report.exact is False and any("exact" in r for r in report.reasons)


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


@pytest.mark.parametrize("exact, status", [(False, CellStatus.CERTIFIED), (True, CellStatus.INCONCLUSIVE)])
def test_certifier_exact_rejects_it(paper_loop, disputed, exact, status):
    opts = CertifyOptions(curvature="relaxed", formulations=("plain",), exact=exact)
    replay = Replay(None, disputed)
    replay.certifier = Certifier(paper_loop, "pdlf", options=opts, solver=replay)
    cert = replay.certifier.certify(CELL)
    assert cert.status is status, cert.verification.reasons
    if exact:
        assert cert.verification.exact is False and "exact rational check failed" in cert.verification.reasons
