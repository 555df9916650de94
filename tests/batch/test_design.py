"""``dobcert design`` and :func:`dobcert.design` (issue 26, item 2): which τ_q, for my D and N.

* the selection against a brute force over random cells and limits;
* a refuted cell (Fig. 4's fast Q-filter) against the exact eigenvalues;
* one certified cell of the paper example: its bounds re-checked by simulation with white
  measurement noise and a sinusoidal disturbance (the H∞ norm bounds the RMS gain);
* the CLI's JSON contract and its one-line errors;
* the whole range [0.01, 10] of the issue on 2 workers (slow).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import dobcert
from dobcert.batch.design import DesignCell, DesignLimits, StabilityStatus, select
from dobcert.batch.executors import InlineExecutor, LocalExecutor
from dobcert.cli import main
from dobcert.core.exceptions import ModelError
from dobcert.model.loop import spectral_abscissa

GAINS = ("d_dot", "yr_dot", "n_y", "n_u")
#: The noise level and disturbance rate of the simulation checks.
NOISE, DRATE = 0.01, 0.5


def _cell(rng, a, b, status):
    g = {k: float(rng.uniform(0.05, 5.0)) if rng.random() > 0.15 else math.inf for k in GAINS}
    return DesignCell((a, b), status, g, {k: 0.9 * v for k, v in g.items()})


def test_selection_is_the_brute_force_answer():
    rng = np.random.default_rng(5)
    for _ in range(200):
        edges = np.geomspace(0.01, 10, 9)
        cells = [_cell(rng, a, b, StabilityStatus(rng.choice(["certified", "refuted", "inconclusive"])))
                 for a, b in zip(edges[:-1], edges[1:])]
        lim = DesignLimits(float(rng.uniform(0, 2)), float(rng.uniform(0, 0.1)),
                           float(rng.choice([math.inf, rng.uniform(0.1, 3)])),
                           float(rng.choice([math.inf, rng.uniform(0.01, 0.3)])))
        feasible, chosen = select(cells, lim)
        good = []
        for c in cells:
            err = (c.gains["d_dot"] * lim.disturbance_rate if lim.disturbance_rate else 0.0) + \
                  (c.gains["n_y"] * lim.noise if lim.noise else 0.0)
            inp = c.gains["n_u"] * lim.noise if lim.noise else 0.0
            if c.status is StabilityStatus.CERTIFIED and err <= lim.max_error and inp <= lim.max_input \
                    and math.isfinite(err) and math.isfinite(inp):
                good.append((err, c.tau_q))
        covered = sorted(t for _, t in good)
        # feasible is the union of the good cells (adjacent ones merged)
        assert sum(b - a for a, b in feasible) == pytest.approx(sum(b - a for a, b in covered))
        assert all(any(fa <= a and b <= fb for fa, fb in feasible) for a, b in covered)
        if good:
            best = min(e for e, _ in good)
            assert chosen in [t for e, t in good if e == best]
        else:
            assert chosen == () and feasible == ()


@pytest.mark.parametrize("kw,field", [({"noise": -1.0}, "noise"), ({"disturbance_rate": math.nan}, "disturbance_rate"),
                                      ({"max_error": 0.0}, "max_error")])
def test_limits_check_themselves(kw, field):
    with pytest.raises(ModelError) as e:
        DesignLimits(**kw)
    assert e.value.field == field


def test_refuted_cell_against_eigenvalues():
    loop = dobcert.examples.paper()
    r = dobcert.design(loop, (0.02, 0.03), cells=1, width=0.5, noise=NOISE, n_random=0, executor=InlineExecutor())
    c = r.cells[0]
    assert c.status is StabilityStatus.REFUTED and all(math.isinf(g) for g in c.gains.values())
    # independent: the implementable loop's eigenvalues at the actual plant, τ_v = τ̄_v
    assert any(spectral_abscissa(dobcert.closed_loop(loop, t, loop.tau_v_max)) > 0 for t in (0.02, 0.0245, 0.03))
    assert r.feasible == () and r.chosen_tau_q == ()


@pytest.fixture(scope="module")
def one_cell():
    return dobcert.design(dobcert.examples.paper(), (0.2, 0.21), cells=1, disturbance_rate=DRATE, noise=NOISE,
                          n_random=0, executor=InlineExecutor())


def test_certified_cell_and_its_bounds(one_cell):
    c = one_cell.cells[0]
    assert c.status is StabilityStatus.CERTIFIED
    for k in GAINS:
        assert c.gains[k] >= c.sampled[k] > 0, k
    assert one_cell.chosen_tau_q == (0.2, 0.21)
    lim = one_cell.limits
    assert c.error_bound(lim) == pytest.approx(c.gains["d_dot"] * DRATE + c.gains["n_y"] * NOISE)
    assert c.input_bound(lim) == pytest.approx(c.gains["n_u"] * NOISE)
    # a limit below the certified input bound leaves nothing feasible
    assert select(one_cell.cells, DesignLimits(DRATE, NOISE, max_input=0.5 * c.input_bound(lim))) == ((), ())


def test_chosen_tau_q_rechecked_by_simulation(one_cell):
    """White noise of level N on the measured output and d = 0.5 sin t (RMS of ḋ: 0.5/√2).

    After a 10 s transient, RMS(e) ≤ γ_d RMS(ḋ) + γ_n→y RMS(n) and RMS(u − u_d) ≤ γ_n→u RMS(n),
    where u_d (the input with d alone, no noise) is removed so that only the noise's share of
    u is compared with γ_n→u (by linearity). Both at the actual plant, τ_v = τ̄_v, τ_q the
    chosen cell's centre: these hold for every power signal, so they may not fail.
    """
    loop = dobcert.examples.paper()
    a, b = one_cell.chosen_tau_q
    c = one_cell.cells[0]
    tq = math.sqrt(a * b)
    kw = dict(reference="zero", t_final=60.0, dt=2e-3)
    both = dobcert.simulate(loop, tq, disturbance="0.5sin", noise=NOISE, seed=3, **kw)
    alone = dobcert.simulate(loop, tq, disturbance="0.5sin", **kw)
    t0 = 10.0
    ddot_rms = float(np.sqrt(np.mean((0.5 * np.cos(both.t[both.t >= t0])) ** 2)))
    assert both.noise_rms > 0.7 * NOISE  # FOH-held samples: RMS √(2/3) of the samples'
    assert both.error_rms_after(t0) <= c.gains["d_dot"] * ddot_rms + c.gains["n_y"] * both.noise_rms
    noise_u = both.u[both.t >= t0] - alone.u[alone.t >= t0]
    assert float(np.sqrt(np.mean(noise_u ** 2))) <= c.gains["n_u"] * both.noise_rms


def test_cli_json_contract(capsys):
    assert main(["design", "--tau-q-range", "0.02", "0.03", "--cells", "1", "--width", "1", "--noise", "0.01", "--samples", "0",
                 "--workers", "1", "--json"]) == 1  # nothing feasible: a negative answer
    d = json.loads(capsys.readouterr().out)
    assert {"cells", "feasible", "chosen_tau_q"} <= set(d)
    assert d["chosen_tau_q"] is None and d["feasible"] == []
    cell = d["cells"][0]
    assert cell["tau_q"] == [0.02, 0.03] and cell["status"] == "refuted"
    assert set(cell["gains"]) == set(cell["sampled"]) == set(GAINS)


@pytest.mark.parametrize("argv,flag", [(["--tau-q-range", "0.2", "0.1"], "--tau-q-range"),
                                       (["--tau-q-range", "0.1", "0.2", "--noise", "-1"], "--noise"),
                                       (["--tau-q-range", "0.1", "0.2", "--max-input", "0"], "--max-input")])
def test_cli_bad_input_is_one_line(argv, flag, capsys):
    assert main(["design", *argv]) == 2
    err = capsys.readouterr().err
    assert flag in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_paper_design_over_the_issue_range_on_two_workers():
    loop = dobcert.examples.paper()
    with LocalExecutor(workers=2) as ex:
        r = dobcert.design(loop, (0.01, 10.0), cells=12, disturbance_rate=DRATE, noise=NOISE, executor=ex)
    st = [c.status for c in r.cells]
    assert st[0] is StabilityStatus.REFUTED and StabilityStatus.CERTIFIED in st
    assert r.chosen_tau_q
    c = next(c for c in r.cells if c.tau_q == r.chosen_tau_q)
    tq = math.sqrt(r.chosen_tau_q[0] * r.chosen_tau_q[1])
    sim = dobcert.simulate(loop, tq, reference="zero", disturbance="zero", noise=NOISE, seed=1, t_final=60.0, dt=2e-3)
    assert sim.error_rms_after(10.0) <= c.gains["n_y"] * sim.noise_rms
    assert sim.u_rms_after(10.0) <= c.gains["n_u"] * sim.noise_rms
