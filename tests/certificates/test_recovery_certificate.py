"""A recovery certificate whose curvature matrices Λ_j pay for negative curvature (issue 22, item 2).

The forgery: on the ``gap`` example (one parameter g ∈ [1, 5], whose worst-case |T_d| is at
an interior g, not at a vertex) solve the bounded-real-lemma program at the two vertices
only, with P affine in g and *no* multiconvexity condition on the gain, and let Λ_1 ⪰ 0
absorb the negative curvature in the stability conditions (He(P_1 M̃_1) + Λ_1 ⪰ 0 and
He(P M) + Λ_1 ≺ 0, which the stability check accepts, ``docs/theory.md`` §5 "relaxed
curvature"). The vertex BRL then "certifies" a γ_d below the true gain of an interior
plant, which a frequency sweep of the implementable loop (another realization,
:func:`dobcert.references.recovery.error_transfer`) exhibits. The check must charge Λ_1 to
the gain as it does to stability (``docs/recovery.md`` §3), and refuse this file.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import dobcert
from dobcert.certificates.recovery_certificate import certify_recovery, claimed_gamma
from dobcert.certificates.verify import read_certificate, verify
from dobcert.cli import main
from dobcert.lmi.check import check_solution
from dobcert.lmi.recovery import GainSolution, brl_matrix, check_channel, loop_data
from dobcert.lmi.structure import BLOCKS, SYMMETRIC, LyapunovSolution, p_matrix, pe_scaled, s_vertices, tau_vertices, u_vertices
from dobcert.references.recovery import error_transfer
from dobcert.systems.error import error_system

#: The cell of the issue: the honest γ_d certificate is 0.0126 there, the true gain ≈ 0.0077.
CELL = (0.01, 0.0105)


def forge(es, cell, tv):
    """γ_d-minimising BRL at the vertices only, curvature paid by Λ_1 in the stability part."""
    import cvxpy as cp

    data, ch = loop_data(es), es.channel("d_dot")
    n, p = data.n, data.p
    terms = [{k: cp.Variable(s, symmetric=(k in SYMMETRIC)) for k, s in data.block_shapes().items()}
             for _ in range(1 + p)]
    lam = [cp.Variable((n, n), symmetric=True) for _ in range(p)]
    g2 = cp.Variable(nonneg=True)
    mu = 1e-9 * data.scale
    sym = lambda A: (A + A.T) / 2
    a, b = cell
    cons = [L >> 0 for L in lam]
    for u in u_vertices(p):
        for tq, tvv in tau_vertices(a, b, tv):
            P = sum(c * p_matrix(t, tq, tvv, cp.bmat) for c, t in zip((1.0, *u), terms))
            F = brl_matrix(P, data.M(u), np.diag(es.descriptor.e_diag(tq, tvv)), es.C, ch.z_ss, None, g2,
                           bmat=cp.bmat)
            cons.append(sym(F) << -mu * np.eye(n + 1))
            H = P @ data.M(u)
            cons.append(sym(H + H.T) + sum(lam) << -mu * np.eye(n))
        for s in s_vertices(np.sqrt(a), np.sqrt(b), np.sqrt(tv)):
            Q = sum(c * pe_scaled(t, *s, bmat=cp.bmat) for c, t in zip((1.0, *u), terms))
            cons.append(sym(Q) >> 1e-8 * np.eye(n))
    for j in range(p):
        for tq, tvv in tau_vertices(a, b, tv):
            H = p_matrix(terms[j + 1], tq, tvv, cp.bmat) @ data.Mt[j]
            cons.append(sym(H + H.T) + lam[j] >> mu * np.eye(n))
    cp.Problem(cp.Minimize(g2), cons).solve(solver="CLARABEL")
    blocks = tuple({k: sym(np.asarray(t[k].value)) if k in SYMMETRIC else np.asarray(t[k].value) for k in BLOCKS}
                   for t in terms)
    curv = tuple(sym(np.asarray(L.value)) for L in lam)
    # 0.1 % above the solver's γ², so that rounding is not what decides
    return GainSolution("d_dot", "eliminated", LyapunovSolution("pdlf", blocks, curv), float(g2.value) * 1.001)


@pytest.fixture(scope="module")
def gap():
    loop = dobcert.examples.gap()
    es = error_system(loop)
    return loop, es, forge(es, CELL, loop.tau_v_max)


def true_gain_lower_bound(loop, cell) -> float:
    """max |T_d(jω)| over a grid of g, the cell ends, τ_v ∈ {1e-9, τ̄_v} and ω ∈ {0} ∪ [1e-2, 1e4]."""
    w = np.r_[0.0, np.geomspace(1e-2, 1e4, 300)]
    return max(float(np.max(np.abs(error_transfer(loop, "d_dot", tq, tv, {"g": g})(w))))
               for g in np.linspace(1.0, 5.0, 41) for tq in cell for tv in (1e-9, loop.tau_v_max))


def test_forged_gain_is_false_and_refused_naming_lambda(gap):
    loop, es, sol = gap
    data = loop_data(es)
    # the forgery is what the issue describes: strongly negative curvature, paid by Λ_1
    curv = min(float(np.linalg.eigvalsh(sym_he(p_matrix(sol.lyapunov.terms[1], tq, tv) @ data.Mt[0]))[0])
               for tq, tv in tau_vertices(*CELL, loop.tau_v_max))
    assert curv < -0.01 * np.abs(sol.lyapunov.curvature[0]).max()
    assert check_solution(data, sol.lyapunov, CELL, loop.tau_v_max).ok  # Λ_1 makes stability pass
    # and its γ is false: an interior plant's gain (frequency sweep, another realization) exceeds it,
    # while the vertex plants' gains do not (so only the interior can refute it)
    truth = true_gain_lower_bound(loop, CELL)
    w = np.r_[0.0, np.geomspace(1e-2, 1e4, 300)]
    vertex = max(float(np.max(np.abs(error_transfer(loop, "d_dot", tq, tv, {"g": g})(w))))
                 for g in (1.0, 5.0) for tq in CELL for tv in (1e-9, loop.tau_v_max))
    assert vertex < sol.gamma < truth / 1.2, (vertex, sol.gamma, truth)
    report = check_channel(es, sol, CELL, loop.tau_v_max)
    assert not report.ok
    assert any("brl" in r and "Lambda" in r for r in report.reasons), report.reasons
    # Λ_1 = 0: the same P fails already in the stability part (its curvature is charged as a deficit)
    bare = replace(sol, lyapunov=replace(sol.lyapunov, curvature=()))
    assert not check_channel(es, bare, CELL, loop.tau_v_max).ok


def sym_he(A):
    return A + A.T


@pytest.mark.slow
def test_forged_file_refused_by_verify_and_cli(gap, tmp_path, capsys):
    loop, es, sol = gap
    # the forgery is of γ_d: the recovery pair alone (on gap at this cell n → y ends in Clarabel's NumericalError)
    honest = certify_recovery(loop, CELL, channels=("d_dot", "yr_dot"))
    assert honest.status.value == "certified" and verify(honest).ok
    assert honest.gains["d_dot"] > true_gain_lower_bound(loop, CELL)  # the honest γ_d is a true bound
    good = honest.to_json(tmp_path / "honest.json")
    assert main(["verify", str(good)]) == 0
    d_dot = honest.channel("d_dot")
    forged = replace(d_dot, gamma=claimed_gamma(sol.gamma2), solution=sol, verification=None)
    cert = replace(honest, channels=tuple(forged if c.channel == "d_dot" else c for c in honest.channels)).sealed()
    path = cert.to_json(tmp_path / "forged.json")
    report = verify(read_certificate(path))
    assert not report.ok and any("Lambda" in r for r in report.reasons), report.reasons
    capsys.readouterr()
    assert main(["verify", str(path)]) == 1
    assert "Lambda" in capsys.readouterr().out
