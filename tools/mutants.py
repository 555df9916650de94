"""Semantic mutants of the certificate path, and which fast test kills each (not part of CI).

Each mutant breaks one thing a sound certifier relies on (a vertex set, the numeric
check, the search's refusal of a sub-cell answer, ...). The script copies the working
tree to a temporary directory, patches the copy by searching for code fragments (never
line numbers), runs the fast tests on it and reports, per mutant, the first test that
failed ("killed") or "SURVIVED". A pattern that is no longer in the code stops the
script with "mutant X could not be applied": update the table below after a refactor,
do not delete the mutant.

Usage::

    python tools/mutants.py                 # every mutant: FIRST's tests, then the quick suite (-m "not slow")
    python tools/mutants.py --list          # the table
    python tools/mutants.py -k tau-v,tau-q  # a subset of mutants (substrings of names)
    python tools/mutants.py --tests tests/integration/test_hard_questions.py

The exit status is 0 when every mutant was killed, 1 when one survived or its tests ran
past ``--timeout`` (reported as timed out: neither killed nor survived), 2 when the
unmutated copy fails its own tests or times out, or a mutant could not be applied. At most two
mutants run at a time (the machine has two cores). Run it before resolving any issue
that touches the certificate path (dobcert/lmi, dobcert/certificates, dobcert/search, dobcert/batch).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Patch:
    """Replace every occurrence of ``old`` by ``new`` in ``path`` (relative to the root)."""

    path: str
    old: str
    new: str


@dataclass(frozen=True)
class Mutant:
    name: str
    breaks: str
    patches: tuple


LMI = "dobcert/lmi/"
CERTIFY = "dobcert/certificates/"
BATCH = "dobcert/batch/"

#: The mutants: name (what it breaks), a sentence, and the text patches. Keep patterns short
#: and semantic (a formula, a condition), so that reformatting elsewhere does not break them.
MUTANTS = (
    Mutant("certify-everything", "Certifier.certify answers CERTIFIED for every cell, without a P",
           (Patch(CERTIFY + "certifier.py", "        if decided is not None and decided[5].ok:\n",
                  "        return Certificate(status=CellStatus.CERTIFIED, lyapunov=None, solver='mutant',\n"
                  "                           solver_status=SolverStatus.OPTIMAL, **common)\n"
                  "        if decided is not None and decided[5].ok:\n"),)),
    Mutant("check-accepts-everything", "the numeric check's verdict is always ok",
           (Patch(LMI + "check.py", "    ok = not reasons\n", "    ok = True\n"),)),
    Mutant("tau-v-vertex-quarter", "the τ_v vertex of T is τ̄_v/4 (program, numeric and exact check share it)",
           (Patch(LMI + "structure.py", "[(a, 0.0), (a, tau_v_max), (b, 0.0), (b, tau_v_max)]",
                  "[(a, 0.0), (a, tau_v_max / 4), (b, 0.0), (b, tau_v_max / 4)]"),)),
    Mutant("tau-q-vertex-inside", "the lower τ_q vertex of T is the cell's midpoint (shared code)",
           (Patch(LMI + "structure.py", "[(a, 0.0), (a, tau_v_max), (b, 0.0), (b, tau_v_max)]",
                  "[((a + b) / 2, 0.0), ((a + b) / 2, tau_v_max), (b, 0.0), (b, tau_v_max)]"),)),
    Mutant("multiconvexity-dropped", "He(P_j M̃_j) + Λ_j ⪰ 0 is neither imposed nor checked (program, both checks)",
           (Patch(LMI + "programs.py", "cons.append(sym(H + H.T + (lams[i] if lams else 0)) >> 0)", "pass"),
            Patch(LMI + "conic.py", "        if self.curv:  # multiconvexity", "        if False:  # multiconvexity"),
            Patch(LMI + "check.py", "need = max(need, -lam + fp)", "need = max(need, 0.0)"),
            Patch(LMI + "rational.py", "delta = curvature_deficit([L, *curv]) * eye", "delta = curvature_deficit([L]) * eye"),
            Patch(LMI + "rational.py", "            need_pd(C + delta, f\"curvature {data.names[j]}",
                  "            (lambda *_: None)(C + delta, f\"curvature {data.names[j]}")),),
    Mutant("pe-check-dropped", "the numeric check ignores P E ⪰ 0 (the pe condition)",
           (Patch(LMI + "check.py", "for c in conds if c.name != \"curvature\" and not c.ok)",
                  "for c in conds if c.name not in (\"curvature\", \"pe\") and not c.ok)"),)),
    Mutant("rounding-bound-zero", "the floating-point bound fp(H) is 0",
           (Patch(LMI + "check.py", "    return (4 * (n + K + 4) * (EPS",
                  "    return 0.0\n    return (4 * (n + K + 4) * (EPS"),)),
    Mutant("decay-margin-sign-flipped", "the decay margin is +λ_max(He(P M)) instead of −λ_max",
           (Patch(LMI + "check.py", "margin = -np.linalg.eigvalsh(H)[:, -1]", "margin = np.linalg.eigvalsh(H)[:, -1]"),)),
    Mutant("curvature-deficit-sign-flipped", "the curvature deficit is subtracted from the decay requirement",
           (Patch(LMI + "check.py", "axis=(1, 2)) + total_deficit", "axis=(1, 2)) - total_deficit"),)),
    Mutant("p-symmetry-not-enforced", "the check accepts P11, P22, P33 that are not exactly symmetric",
           (Patch(LMI + "check.py", "elif k in SYMMETRIC and not np.array_equal(a, a.T):",
                  "elif False:"),
            Patch(LMI + "rational.py", "for k in SYMMETRIC if not np.array_equal(", "for k in () if not np.array_equal("),)),
    Mutant("p-structure-wrong", "P's τ_v Xᵀ block is zero, so P E is not symmetric (shared by program and checks)",
           (Patch(LMI + "structure.py", "[tau_v * B[\"P13\"].T, tau_v * B[\"X\"].T, B[\"P33\"]]",
                  "[tau_v * B[\"P13\"].T, 0 * tau_v * B[\"X\"].T, B[\"P33\"]]"),)),
    Mutant("sub-cell-accepted", "search.common.ask accepts a certificate for less than the asked cell",
           (Patch("dobcert/search/common.py", "if a > cell[0] or b < cell[1] or (tv is not None and tv < tau_v_max):",
                  "if False:"),)),
    Mutant("check-lower-tau-q-end-only", "the numeric check evaluates the cell [a, b] at a only (issue 22)",
           (Patch(LMI + "check.py", "            return _check(data, sol, a, b, tv)",
                  "            return _check(data, sol, a, a, tv)"),)),
    Mutant("cover-ignores-last-parameter", "the partition's cover check skips the last parameter of each child box",
           (Patch(CERTIFY + "partition.py", "for c, x in zip(child.box, w)]", "for c, x in zip(child.box[:-1], w[:-1])]"),)),
    Mutant("coverage-compares-hulls", "an affine family's certificate covers any plant set inside its interval hull",
           (Patch(CERTIFY + "files.py", "    if hasattr(c, \"directions\"):\n        if not hasattr(u, \"directions\"):",
                  "    if False:\n        if not hasattr(u, \"directions\"):"),)),
    Mutant("coverage-ignores-base", "an affine family's certificate covers a family with another base",
           (Patch(CERTIFY + "files.py", "if not np.array_equal(c.base, u.base):", "if False:"),)),
    Mutant("coverage-ignores-directions", "an affine family's certificate covers a family with other directions",
           (Patch(CERTIFY + "files.py", "if not np.array_equal(c.directions[j], u.directions[j]):", "if False:"),)),
    Mutant("coverage-ignores-parameter-box", "an affine family's certificate covers the family on a larger parameter box",
           (Patch(CERTIFY + "files.py", "if Fraction(u.lo[j]) < Fraction(c.lo[j]) or Fraction(u.hi[j]) > Fraction(c.hi[j]):",
                  "if False:"),)),
    Mutant("partition-leaves-unbound", "a partition's leaves are verified on their own loops, not its sub-boxes",
           (Patch(CERTIFY + "partition.py", "r = verify(c, narrowed_loop(loop, leaf.box), rational=rational)",
                  "r = verify(c, None, rational=rational)"),)),
    Mutant("client-recheck-unbound", "the map/sweep client re-checks a worker's certificate on its own loop, not the job's",
           (Patch(BATCH + "records.py", "report = verify(cert, job.loop.with_tau_v_max(job.tv))", "report = verify(cert)"),)),
    Mutant("box-young-term-dropped", "the box check leaves out Σ d_k r_k r_kᵀ (the S-procedure's price for the channels)",
           (Patch(LMI + "box.py", "H = H + H.T + (R * d[None, :]) @ R.T", "H = H + H.T"),)),
    Mutant("box-residual-ignored", "the box check ignores what the rank-one channels leave of M̃_j",
           (Patch(LMI + "box.py", "        total += ej + n * n * _TINY", "        total += 0.0"),)),
    Mutant("presplit-keeps-uncertified-halves", "the learned width keeps two failing halves without solving the whole cell",
           (Patch("dobcert/search/intervals.py",
                  "if any(not h.certified and h.status is not NotSolved.UNRESOLVED for h in halves):", "if False:"),)),
    Mutant("presplit-drops-the-failing-half", "the learned width keeps only the certified half of a pre-split cell",
           (Patch("dobcert/search/intervals.py", "        return halves, True\n",
                  "        return [h for h in halves if h.certified] or halves, True\n"),)),
    Mutant("presplit-split-after-budget", "the coarse pass splits a solved cell with no budget left for its halves",
           (Patch("dobcert/search/intervals.py", "if self._open(cell) and self._budget_left():", "if self._open(cell):"),)),
    Mutant("presplit-any-grid", "the coarse pass makes the first round's split on grids the first round does not split",
           (Patch("dobcert/search/intervals.py",
                  "        return all(b / a > self.options.bracket_ratio and b / a - 1.0 > self.rtol for a, b in coarse)",
                  "        return True"),)),
    Mutant("presplit-ignores-sampled-set", "the learned width pre-splits cells the sampled set says are unstable",
           (Patch("dobcert/search/intervals.py", "if (presplit and self._may_be_stable(a, b) and self._budget_left()",
                  "if (presplit and self._budget_left()"),)),
    Mutant("presplit-ignores-witness", "the learned width solves the halves before asking the whole cell for a witness",
           (Patch("dobcert/search/intervals.py",
                  "                    and (self.refuter is None or self.refuter.witness(a, b) is None)):",
                  "                    and True):"),)),
    Mutant("presplit-refuted-cells-late", "the coarse pass makes the first round's split for solved cells only",
           (Patch("dobcert/search/intervals.py", "if self._open(cell) and self._budget_left():",
                  "if cell.solved and self._open(cell) and self._budget_left():"),)),
    Mutant("recovery-lambda-not-charged", "the gain check ignores the curvature matrices Λ_j it charges to stability",
           (Patch(LMI + "recovery.py", "                    F[:data.n, :data.n] += lam\n", ""),)),
    Mutant("loop-data-rounding-not-charged", "the check leaves out the rounding of the loop data (data_bound is 0)",
           (Patch(LMI + "structure.py", "    return DATA_ROUNDING * float(np.linalg.norm(2 * abs_p @ abs_m))",
                  "    return 0.0"),)),
    Mutant("loop-data-float-assembly", "M_j = M(e_j) − M(0) and M_c = M_0 + Σ c_j M_j are assembled in floats again",
           (Patch("dobcert/systems/descriptor.py", "    M0, *Mj = (rounded(m) for m in Ms)\n",
                  "    _v = lambda th: loop.plant.raw_at(th)\n"
                  "    _f = lambda th: descriptor_matrices(loop, float(_v(th)['g'][0]), _v(th)['F1'], _v(th)['F2'],"
                  " _v(th)['G'])[0]\n"
                  "    M0 = _f(np.zeros(len(params))); Mj = [_f(np.eye(len(params))[j]) - M0 for j in range(len(params))]\n"),
            Patch(LMI + "structure.py", "        Mc, *Mt = (rounded(q) for q in exact)\n",
                  "        Mc, *Mt = (d.M(np.array([float(x) for x in c])), *(float(rj) * m for rj, m in zip(r, d.Mj)))\n"),)),
    Mutant("status-map-infeasible-as-solved", "Clarabel's PrimalInfeasible maps to optimal (a solver class's status map)",
           (Patch(LMI + "solvers.py", "    \"PrimalInfeasible\": SolverStatus.INFEASIBLE,\n",
                  "    \"PrimalInfeasible\": SolverStatus.OPTIMAL,\n"),)),
    Mutant("exact-check-from-floats", "the rational check starts from the rounded float loop data, not the exact family",
           (Patch(LMI + "rational.py", "    Mc, Mt = data.exact[0], list(data.exact[1:])",
                  "    Mc, Mt = _q(data.Mc), [_q(m) for m in data.Mt]"),)),
    Mutant("record-witness-trusted", "a job record's refuted cells are shown without recomputing their witness",
           (Patch(BATCH + "records.py",
                  "self._seen[key] = bool(self.refuter.confirms(Witness(tq, tv, plant, math.nan)))",
                  "self._seen[key] = True"),)),
    Mutant("record-sampled-trusted", "a checkpoint record's sampled stable set is not compared with the recomputed one",
           (Patch(BATCH + "records.py",
                  '            raise RecordRejected("the sampled stable set is not the one recomputed on the client")',
                  "            pass"),)),
    Mutant("record-partition-unchecked", "a job record's cells need not start where the last one ended",
           (Patch(BATCH + "records.py", "        if a != edge:\n", "        if False:\n"),)),
    Mutant("scalar-search-inconclusive-holds", "the scalar search (τ̄_v, margin) bisects past an inconclusive answer",
           (Patch("dobcert/search/scalar.py", "            if answer is Answer.HOLDS:\n                good = m",
                  "            if answer is not Answer.FAILS:\n                good = m"),)),
    Mutant("derived-fields-unchecked", "verify ignores a partition's n_boxes or a recovery file's gains that disagree "
                                       "with the tree or channels (the digest is recomputed from those)",
           (Patch(CERTIFY + "partition.py", "    problems = [*cert.inconsistent, *problems]", "    problems = list(problems)"),
            Patch(CERTIFY + "recovery_certificate.py", "    problems = [*certificate.inconsistent, *problems]",
                  "    problems = list(problems)"))),
    Mutant("duplicate-keys-accepted", "the certificate reader lets the last of two equal JSON keys win",
           (Patch(CERTIFY + "files.py", ", object_pairs_hook=_unique_keys)", ")"),)),
    Mutant("pid-filter-dropped", "a TOML PID's derivative is realised as kd/tf, without its filter pole (another loop "
                                 "is certified)",
           (Patch("dobcert/model/controller_tf.py", "        den = np.polymul(den, [tf, 1.0])\n",
                  "        den = np.polymul(den, [0.0, 1.0])\n"),)),
    Mutant("progress-under-json", "the progress line is drawn on a terminal under --json",
           (Patch("dobcert/cli/progress.py", ' and not getattr(args, "json", False))', ")"),)),
    Mutant("input-loop-sign-flipped", "the loop transfer at the plant input is +G_(u_ret,u), not -G (margins, S, T)",
           (Patch("dobcert/systems/control.py", "    L = -control.ss(G.A", "    L = control.ss(G.A"),)),
    Mutant("effort-wrong-actuator-state", "u is read off the last actuator state instead of C_v v (loop break, effort)",
           (Patch("dobcert/systems/realizations.py", "    r[0, n - loop.unmodeled.m:] = loop.unmodeled.C",
                  "    r[0, n - 1] = 1.0"),)),
    Mutant("enclosure-not-outward", "a physical sub-box's enclosure ends are rounded to nearest, not outward",
           (Patch("dobcert/model/expressions.py", "    if Fraction(a) > lo:\n", "    if False:\n"),
            Patch("dobcert/model/expressions.py", "    if Fraction(b) < hi:\n", "    if False:\n"))),
    Mutant("interval-product-ends", "interval multiplication takes only the products of equal ends (a c, b d)",
           (Patch("dobcert/model/expressions.py", "        prods = (a * c, a * d, b * c, b * d)",
                  "        prods = (a * c, b * d)"),)),
    Mutant("physical-coverage-skipped", "verify accepts a leaf box that does not contain the re-derived enclosure",
           (Patch("dobcert/certificates/files.py", "    for key in (\"g\", \"F1\", \"F2\", \"G\"):\n        cb, ub = _hull_exact",
                  "    for key in () if is_physical(u) else (\"g\", \"F1\", \"F2\", \"G\"):\n        cb, ub = _hull_exact"),)),
    Mutant("noise-bernstein-ends", "the noise input B_n(τ_q) keeps only its end control points (the curve's chord), "
                                   "not the inner Bernstein points (program and check)",
           (Patch(LMI + "recovery.py", "                   for k in ks] for i in range(nu + 1)])",
                  "                   for k in ks] for i in sorted({0, nu})])"),)),
    Mutant("noise-feedthrough-dropped", "the feedthrough τ_q^-ν C_ξ A_ξ^(ν−1) B_ξ n/g_n of the DOB into u_v is left out "
                                        "of the noise input",
           (Patch("dobcert/systems/error.py", '    terms[nu][blocks.sl("zeta")] += sign * feed * Bxi\n', ""),)),
    Mutant("noise-lifted-form-accepted", "the gain check accepts a noise channel's solution in the lifted form",
           (Patch(LMI + "recovery.py", "(sol.form != want and (noise or want == \"lifted\"))",
                  "(sol.form != want and want == \"lifted\")"),)),
    Mutant("noise-input-rounding-not-charged", "the gain check leaves out the rounding of the noise input B_n",
           (Patch(LMI + "recovery.py", "                              2 * float(np.linalg.norm(absP @ err)))",
                  "                              0.0)"),)),
    Mutant("gain-cover-unchecked", "verify accepts a gain cover whose sub-boxes do not cover the plant box x cell",
           (Patch(CERTIFY + "gain_cover.py", "    problems = [f\"{channel}.{p}\" for p in cover_problems(",
                  "    problems = [] and [f\"{channel}.{p}\" for p in cover_problems("),)),
    Mutant("gain-cover-gamma-unchecked", "verify accepts a refined channel's gamma below its largest leaf's",
           (Patch(CERTIFY + "recovery_certificate.py", "if not bad and not (gammas and c.gamma >= claimed_gamma(max(gammas))):",
                  "if False:"),)),
    Mutant("gain-cover-leaf-unchecked", "verify takes a gain cover's leaves without their BRL check",
           (Patch(CERTIFY + "gain_cover.py", "        if not rep.ok:\n            problems.append(f\"{channel}.cover leaf",
                  "        if False:\n            problems.append(f\"{channel}.cover leaf"),)),
    Mutant("recovery-partial-channels-verify", "verify accepts a recovery file with the noise channels alone",
           (Patch(CERTIFY + "recovery_certificate.py", "COMPLETE = (CHANNEL_NAMES, CHANNEL_NAMES[:2])",
                  "COMPLETE = (CHANNEL_NAMES, CHANNEL_NAMES[:2], CHANNEL_NAMES[2:])"),)),
)


class NotApplied(Exception):
    pass


def _ignore(_dir, names):
    return [n for n in names if n in {".git", "__pycache__", ".pytest_cache", ".hypothesis", "out", "build", "dist"}
            or n.endswith(".egg-info")]


def copy_tree(dest: Path) -> Path:
    shutil.copytree(ROOT, dest, ignore=_ignore)
    return dest


def apply(mutant: Mutant, tree: Path) -> None:
    for p in mutant.patches:
        f = tree / p.path
        text = f.read_text(encoding="utf-8")
        if p.old not in text:
            raise NotApplied(f"mutant {mutant.name} could not be applied: pattern not found in {p.path}: {p.old!r}")
        f.write_text(text.replace(p.old, p.new), encoding="utf-8")


_FAIL = re.compile(r"^(FAILED|ERROR) (.+?)(?: - .*)?$", re.M)  # the test id may hold spaces


#: Tests that read the mutant table itself (they fail on any mutated copy, which would be a
#: false kill), so the mutated copies do not run them.
SELF_TESTS = ("tests/integration/test_mutant_table.py",)


def pytest_args(tests: list[str], stop_first: bool) -> list[str]:
    return ["-q", "-p", "no:cacheprovider", "-m", "not slow", "-rfE", *(["-x"] if stop_first else []),
            *(f"--ignore={t}" for t in SELF_TESTS), *tests]


#: Exit code reported for a test run stopped by ``--timeout`` (not pytest's own codes).
TIMED_OUT = -1


def run_tests(tree: Path, tests: list[str], stop_first: bool, timeout: float) -> tuple[int, list[str], float, str]:
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1")
    env.pop("CI", None)  # the random tests may explore (they are derandomized under CI only)
    cmd = [sys.executable, "-m", "pytest", *pytest_args(tests, stop_first)]
    t0 = time.perf_counter()
    # A session of its own, so that a timeout also stops the workers a test started.
    proc = subprocess.Popen(["nice", *cmd], cwd=tree, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        stdout, _ = proc.communicate(timeout=timeout)
        rc = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, _ = proc.communicate()
        rc = TIMED_OUT
    return rc, _FAIL.findall(stdout), time.perf_counter() - t0, stdout[-3000:]


#: The certificate path's own quick tests: a mutant runs these first, and the whole
#: selection only if it survives them. A check that refuses everything makes the earlier
#: tests (in collection order) spend their cell budgets before these would catch it.
FIRST = ("tests/certificates/test_verify.py", "tests/search/test_intervals.py", "tests/lmi/test_box.py",
         "tests/search/test_scalar.py")


def run_mutant(mutant: Mutant | None, tests: list[str], stop_first: bool, tmp: Path, timeout: float,
               first: list[str]) -> tuple:
    tree = copy_tree(tmp / (mutant.name if mutant else "baseline"))
    try:
        if mutant is not None:
            apply(mutant, tree)
            if first:
                out = run_tests(tree, first, stop_first, timeout)
                if out[0] != 0:
                    return out
        return run_tests(tree, tests, stop_first, timeout)
    finally:
        shutil.rmtree(tree, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-k", dest="select", default="",
                    help="run only mutants whose name contains this (several: comma-separated)")
    ap.add_argument("--tests", nargs="*", default=["tests", "dobcert"],
                    help="pytest arguments (default: the quick suite, tests and doctests)")
    ap.add_argument("--all-killers", action="store_true", help="do not stop at the first failing test")
    ap.add_argument("--no-baseline", action="store_true", help="skip the run of the unmutated copy")
    ap.add_argument("--first", nargs="*", default=None, metavar="TEST",
                    help="tests a mutant runs first, the rest only if it survives them (default: FIRST with the "
                         "default --tests; none with --tests given; --first alone: none)")
    ap.add_argument("--timeout", type=float, default=1200.0, metavar="S",
                    help="seconds per test run (default 1200); a run stopped by it is reported as timed out")
    ap.add_argument("--list", action="store_true")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if any(k in m.name for k in args.select.split(","))]
    if args.list:
        for m in chosen:
            print(f"{m.name:32s} {m.breaks}")
        return 0
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="dobcert-mutants-") as tmp:
        tmp = Path(tmp)
        try:  # every pattern must apply before anything runs
            for m in chosen:
                probe = copy_tree(tmp / f"probe-{m.name}")
                apply(m, probe)
                shutil.rmtree(probe)
        except NotApplied as exc:
            print(exc, file=sys.stderr)
            return 2
        jobs = ([None] if not args.no_baseline else []) + chosen
        print(f"{len(chosen)} mutants; pytest {' '.join(pytest_args(args.tests, not args.all_killers))}", flush=True)
        with ThreadPoolExecutor(max_workers=2) as pool:
            first = list(FIRST) if args.first is None and args.tests == ap.get_default("tests") else (args.first or [])
            futures = [(m, pool.submit(run_mutant, m, args.tests, not args.all_killers, tmp, args.timeout, first))
                       for m in jobs]
            survived = killed = timed_out = 0
            for m, future in futures:  # reported in table order, each as soon as it is known
                rc, failed, secs, tail = future.result()
                if rc == TIMED_OUT:  # neither killed nor survived: the tests did not finish
                    timed_out += 1
                    print(f"{'baseline (unmutated)' if m is None else m.name:32s} TIMED OUT after {secs:.0f} s "
                          f"(--timeout); last output:\n{tail[-600:]}", flush=True)
                    if m is None:
                        for _m, f in futures:
                            f.cancel()
                        return 2
                elif m is None:
                    if rc != 0:
                        print(f"baseline: the unmutated copy fails its tests (exit {rc}):\n{tail}", file=sys.stderr)
                        for _m, f in futures:
                            f.cancel()
                        return 2
                    print(f"{'baseline (unmutated)':32s} passes ({secs:.0f} s)", flush=True)
                elif rc == 0:
                    survived += 1
                    print(f"{m.name:32s} SURVIVED ({secs:.0f} s)  -- {m.breaks}", flush=True)
                else:
                    killed += 1
                    if failed:
                        print(f"{m.name:32s} killed by {failed[0][1]} ({secs:.0f} s)", flush=True)
                        for _kind, test in failed[1:]:
                            print(f"{'':32s}    also {test}")
                    else:
                        print(f"{m.name:32s} killed (pytest exit {rc}, no test named) ({secs:.0f} s)\n{tail}", flush=True)
    print(f"{killed} killed, {survived} survived, {timed_out} timed out, {time.perf_counter() - t_start:.0f} s")
    return 1 if survived or timed_out else 0


if __name__ == "__main__":
    sys.exit(main())
