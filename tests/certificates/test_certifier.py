"""Certificates: the paper's boundary, solver failures, files, and the driver's interface."""

import dataclasses

import numpy as np
import pytest

import dobcert
from dobcert.certificates.certifier import Certificate, Certifier, CertifyOptions, certify, verify
from dobcert.lmi.solvers import SolveOutcome, SolverStatus
from dobcert.lmi.status import CellStatus
from dobcert.model.loop import spectral_abscissa
from dobcert.search.common import CellCertifier

from soundness import boundary
from strategies import box_samples


def sampled_boundary(loop, lo=0.05, hi=0.06, steps=18, n_random=8, n_tv=16, seed=0):
    """Sampled exact lower stability boundary in τ_q at the loop's τ̄_v.

    Bisection on the sign of the largest closed-loop spectral abscissa over the box
    vertices, random box points and a τ_v grid on (0, τ̄_v]. A necessary condition for
    robust stability, so no certified cell may reach below it.
    """
    rng = np.random.default_rng(seed)
    plants = box_samples(loop, n_random, rng)
    tvs = np.linspace(loop.tau_v_max / n_tv, loop.tau_v_max, n_tv)
    worst = lambda tq: max(spectral_abscissa(dobcert.closed_loop(loop, tq, tv, p)) for p in plants for tv in tvs)
    assert worst(lo) > 0 > worst(hi)  # the paper's Fig. 4: 0.05 unstable, 0.06 stable
    for _ in range(steps):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if worst(mid) < 0 else (mid, hi)
    return hi


@pytest.fixture(scope="module")
def pdlf(paper_loop):
    """The default backend (direct Clarabel) without the strategies, so every cell is solved
    (reuse and common-first are tested in tests/lmi/test_conic.py, the cvxpy path's cache below)."""
    return Certifier(paper_loop, "pdlf", options=CertifyOptions(cheap_first=False, reuse=False))


def test_pdlf_certifies_within_5_percent_of_the_sampled_boundary(paper_loop, pdlf):
    """Issue 4: at τ̄_v = 0.02 a pdlf cell starts within 5 % of the sampled boundary.
    (Measured: boundary 0.0535325; the cell [1.01, 1.03]·boundary certifies.)"""
    b = sampled_boundary(paper_loop)
    # Against the other sampler (tests/soundness.py: vertices only, 41 geometric τ_v, bisected
    # to 1e-9): τ_u is unstable at a vertex, so b > τ_u; the 18 steps here leave b at most
    # 0.01 / 2^18 = 3.8e-8 above the first stable point (instability appears first at a vertex
    # at τ̄_v, so the random box points do not move it).
    tau_u, tau_s = boundary(paper_loop, 0.05, 0.06)
    assert tau_u < b <= tau_s + 0.01 / 2**18
    cell = (1.01 * b, 1.03 * b)
    cert = pdlf.certify(cell)
    assert cert.status is CellStatus.CERTIFIED and cert.tau_q == cell
    assert verify(cert).ok


def test_common_is_infeasible_on_the_paper_box_but_certifies_a_narrower_box(paper_loop):
    """Measured: one P for g in [1, 4] is infeasible for every cell tried (0.01 ... 12);
    on the box g in [2, 4] it certifies. INFEASIBLE is a statement about the program."""
    common = Certifier(paper_loop, "common")
    for cell in [(0.06, 0.065), (0.3, 0.35)]:  # which non-certified status is the solver's business
        assert common.certify(cell).status is not CellStatus.CERTIFIED
    narrow = dataclasses.replace(paper_loop, plant=dobcert.PlantBox(nu=2, g=(2.0, 4.0), F2=(0.0, (-3.0, -2.0))))
    cert = Certifier(narrow, "common").certify((0.1, 0.12))
    assert cert.status is CellStatus.CERTIFIED and verify(cert, narrow).ok


def test_infeasible_is_documented_as_no_claim_of_instability():
    for doc in (Certificate.__doc__, dobcert.certificates.certifier.__doc__):
        assert "not a claim of instability" in " ".join(doc.split())


class Raising:
    name = "raising"

    def solve(self, problem):
        raise RuntimeError("solver crashed")


class Garbage:
    """Claims optimal, leaves random values in every variable."""

    name = "garbage"

    def __init__(self, scale=1.0):
        self.rng = np.random.default_rng(0)
        self.scale = scale

    def solve(self, problem):
        for v in problem.variables():
            val = self.scale * self.rng.standard_normal(v.shape)
            v.value = (val + val.T) / 2 if v.is_symmetric() else val
        return SolveOutcome(SolverStatus.OPTIMAL, 0.0, 0.0, "optimal")


class Untouched:
    """Claims optimal, sets nothing (variables stay None)."""

    name = "untouched"

    def solve(self, problem):
        return SolveOutcome(SolverStatus.OPTIMAL, 0.0, 0.0, "optimal")


@pytest.mark.parametrize("solver", [Raising(), Garbage(), Garbage(1e300), Untouched()])
def test_solver_failure_is_inconclusive_never_certified(paper_loop, solver):
    cert = Certifier(paper_loop, "pdlf", solver=solver).certify((0.1, 0.12))
    assert cert.status is CellStatus.INCONCLUSIVE
    assert len(cert.attempts) == 2  # both formulations were tried with the injected solver
    assert all(a.verified is not True for a in cert.attempts)


def test_a_raising_first_solver_falls_back_and_records_attempts(paper_loop):
    from dobcert.lmi.solvers import CvxpySolver

    cert = Certifier(paper_loop, "pdlf", solver=[Raising(), CvxpySolver("CLARABEL")],
                     options=CertifyOptions(formulations=("plain",))).certify((0.1, 0.12))
    assert cert.status is CellStatus.CERTIFIED
    assert [a.status for a in cert.attempts] == [SolverStatus.RAISED, cert.solver_status]
    assert cert.solver == "CLARABEL"


def test_the_quick_plan_stops_after_its_first_step(paper_loop):
    """``quick=True`` runs the plan's first step only: the raising solver, then no fallback;
    the whole plan falls back to Clarabel and certifies (the numpy check decides, as always)."""
    from dobcert.lmi.solvers import CvxpySolver

    def certifier():
        return Certifier(paper_loop, "pdlf", solver=[Raising(), CvxpySolver("CLARABEL")],
                         options=CertifyOptions(formulations=("plain",)))

    quick = certifier().certify((0.1, 0.12), quick=True)
    assert quick.status is CellStatus.INCONCLUSIVE and [a.status for a in quick.attempts] == [SolverStatus.RAISED]
    full = certifier().certify((0.1, 0.12))
    assert full.status is CellStatus.CERTIFIED and full.verification.ok


def test_certificate_fields_and_json_roundtrip(tmp_path, paper_loop, pdlf):
    cert = pdlf.certify((0.1, 0.12))
    assert cert.fingerprint == paper_loop.fingerprint() and cert.source == "builtin:paper"
    assert cert.method == "pdlf" and cert.tau_v_max == paper_loop.tau_v_max
    assert isinstance(cert.solver_status, SolverStatus) and cert.solver == "CLARABEL"
    assert cert.solve_time is not None and cert.solve_time > 0 and cert.compile_time >= 0
    assert set(cert.margins) == {"decay", "pe", "curvature"}
    assert cert.blocks[0]["P11"].shape == (2, 2) and len(cert.blocks) == 3  # P_0, P_g, P_f
    back = Certificate.from_json(cert.to_json(tmp_path / "c.json"))
    assert back.status is cert.status and back.tau_q == cert.tau_q and back.attempts == cert.attempts
    for t0, t1 in zip(cert.blocks, back.blocks):
        for k in t0:
            np.testing.assert_array_equal(t0[k], t1[k])  # JSON floats round-trip exactly (repr)
    assert verify(back).ok


def test_certifier_satisfies_the_driver_protocol_and_resolves(paper_loop, pdlf):
    assert isinstance(pdlf, CellCertifier) and pdlf.method == "pdlf"
    first = pdlf.certify((0.2, 0.25), tau_v_max=0.01)
    assert first.tau_v_max == 0.01 and first.status is CellStatus.CERTIFIED
    conic = pdlf._program_for(pdlf.solvers[0], "balanced", "pdlf")
    solves, built = conic.solves, conic.build_time
    assert pdlf.certify((0.3, 0.35)).status is CellStatus.CERTIFIED
    assert conic.solves == solves + 1 and conic.build_time == built  # one program per loop: re-assembled per cell
    old = Certifier(paper_loop, "pdlf", options=CertifyOptions(backend="cvxpy", cheap_first=False, reuse=False))
    prog = old.program("balanced")
    assert old.certify((0.2, 0.25), tau_v_max=0.01).status is CellStatus.CERTIFIED
    assert old.program("balanced") is prog  # one program per loop, formulation and solver
    solves, cached = prog.solves, prog.problem._cache.param_prog
    assert old.certify((0.3, 0.35)).status is CellStatus.CERTIFIED
    assert prog.solves == solves + 1 and prog.problem._cache.param_prog is cached  # re-solved, not recompiled


def test_exact_option_certifies_only_with_the_rational_check(paper_loop):
    cert = certify(paper_loop, (0.1, 0.12), exact=True)
    assert cert.status is CellStatus.CERTIFIED and cert.verification.exact is True


def test_bad_cells_are_model_errors(paper_loop, pdlf):
    for cell in [(0.2, 0.1), (-1.0, 0.1), (0.0, 0.1), (float("nan"), 0.1)]:
        with pytest.raises(dobcert.ModelError, match="tau_q"):
            pdlf.certify(cell)
    with pytest.raises(dobcert.ModelError, match="method"):
        Certifier(paper_loop, "quadratic")


def test_verifying_a_file_needs_no_cvxpy(tmp_path, pdlf):
    """`verify` on a saved certificate runs with cvxpy made unimportable."""
    import subprocess
    import sys

    path = pdlf.certify((0.1, 0.12)).to_json(tmp_path / "c.json")
    code = ("import sys; sys.modules['cvxpy'] = None\n"
            "import dobcert\n"
            f"r = dobcert.verify(dobcert.Certificate.from_json({str(path)!r}), exact=True)\n"
            "assert 'cvxpy' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
            "print(r.ok, r.exact)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True"]


class ErrorsWithRetry:
    """Reports solver_error; its one retry (like CvxpySolver.retries()) claims garbage optimal."""

    name = label = "erroring"

    def __init__(self, status=SolverStatus.SOLVER_ERROR):
        self.status = status

    def solve(self, problem):
        return SolveOutcome(self.status, 0.0, 0.0, self.status.value)

    def retries(self):
        retry = Garbage()
        retry.label = "erroring[retry]"
        return (retry,)


def test_a_solver_error_is_retried_on_the_same_formulation_before_the_next(paper_loop):
    cert = Certifier(paper_loop, "pdlf", solver=ErrorsWithRetry()).certify((0.1, 0.12))
    assert [(a.solver, a.formulation) for a in cert.attempts] == [
        ("erroring", "balanced"), ("erroring[retry]", "balanced"), ("erroring", "plain"), ("erroring[retry]", "plain")]
    assert cert.status is CellStatus.INCONCLUSIVE  # the retry's garbage P fails verification
    assert all(a.verified is not True for a in cert.attempts)
    # other statuses are not retried
    cert = Certifier(paper_loop, "pdlf", solver=ErrorsWithRetry(SolverStatus.USER_LIMIT)).certify((0.1, 0.12))
    assert [a.solver for a in cert.attempts] == ["erroring", "erroring"]


@pytest.mark.slow
def test_zero_dynamics_certifies_at_its_analytic_scale():
    """Issue 4: Theorem 2's interval for zero_dynamics exists only at τ̄_v = τ*/2 ≈ 7e-9,
    τ_q ≈ 6e-6 … 1.2e-5. There Clarabel's default settings stopped with NumericalError for
    both formulations (solvers.SOLVER_RETRIES); the cell must certify, and its P must pass
    the numpy check in the original coordinates and the exact rational re-check."""
    from dobcert.references.theorem2 import analytic_bounds, tau_v_threshold

    loop = dobcert.examples.zero_dynamics()
    tv = tau_v_threshold(loop) / 2
    cell = analytic_bounds(loop, tau_v_max=tv).interval
    assert cell is not None and 1e-6 < cell[0] < cell[1] < 1e-4 and 1e-9 < tv < 1e-8
    cert = Certifier(loop, "pdlf").certify(cell, tau_v_max=tv)
    assert cert.status is CellStatus.CERTIFIED, [(a.solver, a.formulation, a.status.value) for a in cert.attempts]
    assert cert.verification.ok and cert.attempts[-1].verified is True
    report = verify(cert, exact=True)  # rebuilt from builtin:zero_dynamics, numpy + rationals
    assert report.ok and report.exact is True
