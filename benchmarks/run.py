"""dobcert benchmarks: ratios measured within one run (these machines are noisy).

Usage::

    python benchmarks/run.py            # full run (a few minutes)
    python benchmarks/run.py --quick    # under 2 minutes
    python benchmarks/run.py --json     # machine output

What it measures (issue 6):

1. ``cell`` — one τ_q cell of the paper example with the ``pdlf`` program: end-to-end
   ``Certifier.certify`` (build, compile, solve, verify), cvxpy's compile time, the
   solver's own solve time (``problem.solver_stats.solve_time``) and the numpy
   verification; the ratio end-to-end / solve for the first solve (program built and
   compiled) and for re-solves of new cells (DPP: parameters updated, no recompile).
2. ``bisect`` — wall time and cell count of the main job (``dobcert.bisect`` at the
   README's settings) in-process, and of the ``dobcert bisect`` command.
3. ``solvers`` — the same cells with Clarabel, SCS and CVXOPT (the ``bench`` extra):
   time, status and whether verification passed, as ratios against Clarabel.
4. ``scaling`` — time per cell against closed-loop state dimension (synthetic loops
   8 → 40 states, 4 vertices) and against the number of vertices (2 → 64 on a 9-state
   loop, both methods), with fitted log-log growth exponents, variable counts and LMI
   rows. Each solve is capped (TIME_LIMIT); a capped point is reported as such and
   left out of the time fits.
5. ``partition`` — cost and gain of box partitions (issue 15) on the ``gap`` example:
   cells near the lower edge with one P(g) over the whole box and with up to 8 verified
   sub-boxes; status, boxes, solves and the time ratio partition / one box.

Targets are reported, not asserted: re-solve overhead ratio ≤ 1.3; ``dobcert bisect``
on the paper example ≤ 10 s; vertex cost linear in the number of vertices.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import dobcert  # noqa: E402
from dobcert.certificates.certifier import Certifier, CertifyOptions  # noqa: E402
from dobcert.lmi.status import CellStatus  # noqa: E402
from dobcert.model.examples import synthetic  # noqa: E402

#: This script measures the cvxpy DPP path (sections 1-4 of the README); benchmarks/scale.py
#: compares it with the default direct Clarabel backend (issue 17).
CVXPY_PATH = CertifyOptions(backend="cvxpy", cheap_first=False, reuse=False)

#: Certified cells of the paper example at τ̄_v = 0.02 used for the per-cell timing.
PAPER_CELLS = [(0.1, 0.12), (0.2, 0.25), (0.3, 0.4), (0.5, 0.7), (1.0, 1.5), (2.0, 3.0), (0.07, 0.08), (4.0, 6.0)]


def _certify_timed(certifier: Certifier, cell, tau_v_max=None) -> dict:
    t0 = time.perf_counter()
    cert = certifier.certify(cell, tau_v_max)
    total = time.perf_counter() - t0
    return {"cell": list(cell), "total_s": total, "compile_s": cert.compile_time,
            "solve_s": cert.solve_time, "verify_s": cert.verify_time, "status": cert.status.value,
            "attempts": len(cert.attempts), "solver": cert.solver}


def bench_cell(quick: bool) -> dict:
    """First solve (build + compile) and DPP re-solves of the paper example's pdlf program."""
    loop = dobcert.examples.paper()
    cells = PAPER_CELLS[:4] if quick else PAPER_CELLS
    certifier = Certifier(loop, "pdlf", options=CVXPY_PATH)
    runs = [_certify_timed(certifier, c) for c in cells]
    first, rest = runs[0], runs[1:]
    ok = [r for r in rest if r["solve_s"]]
    med = lambda key: statistics.median(r[key] for r in ok)
    ratios = [r["total_s"] / r["solve_s"] for r in ok]
    return {
        "total_s": first["total_s"], "compile_s": first["compile_s"], "solve_s": first["solve_s"],
        "verify_s": first["verify_s"],
        "overhead_ratio": first["total_s"] / first["solve_s"],
        "resolve_total_s": med("total_s"), "resolve_compile_s": med("compile_s"),
        "resolve_solve_s": med("solve_s"), "resolve_verify_s": med("verify_s"),
        "resolve_overhead_ratio": statistics.median(ratios),
        "statuses": [r["status"] for r in runs],
        "runs": runs,
    }


def bench_bisect(quick: bool) -> dict:
    """The main job at the README's settings: in-process and as the CLI command."""
    loop = dobcert.examples.paper()
    t0 = time.perf_counter()
    res = dobcert.bisect(loop)
    wall = time.perf_counter() - t0
    out = {"wall_s": wall, "cells": len(res.cells), "solves": res.n_solves,
           "certified": [list(iv) for iv in res.intervals], "method": res.method,
           "certify_s": res.certify_time, "compile_s": res.compile_time}
    if res.comparison is not None:
        out["sampled_s"] = res.comparison.sampled_time
        out["analytic_s"] = res.comparison.analytic_time
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "dobcert", "bisect", "--json"], cwd=ROOT,
                          capture_output=True, text=True)
    out["cli_wall_s"] = time.perf_counter() - t0
    out["cli_exit"] = proc.returncode
    return out


def bench_solvers(quick: bool) -> dict:
    """Same cells, one solver each (no fallback), against Clarabel."""
    import cvxpy as cp

    loop = dobcert.examples.paper()
    cells = PAPER_CELLS[:2] if quick else PAPER_CELLS[:4]
    names = [s for s in ("CLARABEL", "SCS", "CVXOPT") if s in cp.installed_solvers()]
    per = {}
    for name in names:
        c = Certifier(loop, "pdlf", options=CertifyOptions(solvers=(name,), formulations=("balanced",),
                                                           backend="cvxpy", cheap_first=False, reuse=False))
        c.certify(cells[0])  # build and compile once, outside the timing
        runs = [_certify_timed(c, cell) for cell in cells]
        per[name] = {"total_s": sum(r["total_s"] for r in runs),
                     "solve_s": sum((r["solve_s"] or 0.0) for r in runs),
                     "statuses": [r["status"] for r in runs],
                     "verified": sum(r["status"] == CellStatus.CERTIFIED.value for r in runs),
                     "cells": len(runs)}
    ref = per.get("CLARABEL", {}).get("total_s")
    for d in per.values():
        d["time_ratio_vs_clarabel"] = d["total_s"] / ref if ref else None
    missing = [s for s in ("SCS", "CVXOPT") if s not in names]
    return {"per_solver": per, "missing": missing}


def _fit(xs, ys) -> float | None:
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    good = (xs > 0) & (ys > 0)
    if good.sum() < 2:
        return None
    return float(np.polyfit(np.log(xs[good]), np.log(ys[good]), 1)[0])


def _size(certifier: Certifier, formulation="balanced") -> dict:
    prob = certifier.program(formulation).problem
    n_vars = sum(v.size for v in prob.variables())
    rows = sum(c.shape[0] for c in prob.constraints)
    return {"variables": int(n_vars), "lmis": len(prob.constraints), "lmi_rows": int(rows)}


def _one_cell(loop, method: str, cell, time_limit: float) -> dict:
    """First certify (build + compile + solve) and one re-solve, each solve capped at time_limit."""
    from dobcert.lmi.solvers import CvxpySolver

    solver = CvxpySolver("CLARABEL", options=(("time_limit", float(time_limit)),))
    c = Certifier(loop, method, options=CertifyOptions(formulations=("balanced",)), solver=solver)
    first = _certify_timed(c, cell)
    again = _certify_timed(c, (cell[0] * 1.05, cell[1] * 1.05))
    limited = any((r["solve_s"] or 0.0) >= 0.95 * time_limit for r in (first, again))
    row = {"states": loop.n_states, "vertices": len(loop.plant.vertices()), "method": method,
           "first_s": first["total_s"], "compile_s": first["compile_s"], "resolve_s": again["total_s"],
           "solve_s": again["solve_s"], "status": again["status"], "time_limited": bool(limited), **_size(c)}
    print(f"  scaling: states {row['states']:3d} vertices {row['vertices']:3d} {method:6s} "
          f"resolve {row['resolve_s']:.2f}s ({row['status']}{', time limit' if limited else ''})",
          file=sys.stderr, flush=True)
    return row


#: (ν, n−ν, n̄−ν, h, l, m) → closed-loop states h + n + (n̄−ν) + 2l + m.
STATE_DIMS = [(2, 0, 0, 0, 2, 2), (2, 1, 1, 1, 3, 1), (2, 2, 2, 2, 3, 2), (3, 3, 3, 3, 4, 4),
              (3, 4, 4, 4, 6, 5), (3, 5, 5, 6, 7, 7)]


#: Cap on one Clarabel solve in the scaling runs (a capped point is reported and left out of the fits).
TIME_LIMIT = {True: 20.0, False: 60.0}


def bench_scaling(quick: bool) -> dict:
    """Time per cell against states (4 vertices) and vertices (9 states)."""
    cell = (0.5, 0.6)
    tl = TIME_LIMIT[quick]
    dims = STATE_DIMS[:4] if quick else STATE_DIMS
    states = []
    for nu, nz, nzb, h, l, m in dims:
        loop = synthetic(seed=7, nu=nu, nz=nz, nz_bar=nzb, h=h, l=l, m=m, n_uncertain=2, tau_max=0.005)
        states.append(_one_cell(loop, "pdlf", cell, tl))
    vert = []
    ps = [1, 2, 3, 4] if quick else [1, 2, 3, 4, 5, 6]
    for p in ps:
        loop = synthetic(seed=3, nu=2, nz=2, nz_bar=0, h=0, l=2, m=1, n_uncertain=p, tau_max=0.005)  # 9 states
        for method in ("common", "pdlf"):
            vert.append(_one_cell(loop, method, cell, tl))
    fit_states = [r for r in states if not r["time_limited"]]
    exps = {"states_pdlf": _fit([r["states"] for r in fit_states], [r["resolve_s"] for r in fit_states]),
            "states_pdlf_variables": _fit([r["states"] for r in states], [r["variables"] for r in states])}
    for method in ("common", "pdlf"):
        rows = [r for r in vert if r["method"] == method and not r["time_limited"]]
        exps[f"vertices_{method}"] = _fit([r["vertices"] for r in rows], [r["resolve_s"] for r in rows])
        exps[f"vertices_{method}_lmi_rows"] = _fit([r["vertices"] for r in rows], [r["lmi_rows"] for r in rows])
        exps[f"vertices_{method}_variables"] = _fit([r["vertices"] for r in rows], [r["variables"] for r in rows])
    return {"states": states, "vertices": vert, "exponents": exps, "time_limit_s": tl}


#: Cells of the ``gap`` example near the lower edge of its stable τ_q set (about 7.0e-4
#: by the worst-case search): 10 % cells at about 1.2x, 1.4x and 2.1x the edge.
GAP_CELLS = [(8.5e-4, 9.35e-4), (1e-3, 1.1e-3), (1.5e-3, 1.65e-3)]


def bench_partition(quick: bool) -> dict:
    """Cost and gain of box partitions on the ``gap`` example: the same cells with one
    P(g) over the whole box, and with up to 8 sub-boxes (each leaf verified)."""
    from dobcert.certificates.partition import PartitionCertifier, verify_partition

    loop = dobcert.examples.gap()
    rows = []
    for cell in GAP_CELLS[1:2] if quick else GAP_CELLS:
        pc = PartitionCertifier(loop, "pdlf", max_boxes=8)
        t0 = time.perf_counter()
        first = pc._certifiers[pc.root_box].certify(cell)
        t1 = time.perf_counter()
        cert = first if first.status is CellStatus.CERTIFIED else pc.partition(cell, first=first)
        t2 = time.perf_counter()
        ok = cert.status is CellStatus.CERTIFIED and (not hasattr(cert, "n_boxes") or verify_partition(cert).ok)
        rows.append({"cell": list(cell), "one_box_status": first.status.value, "one_box_s": t1 - t0,
                     "partition_status": cert.status.value, "verified": ok,
                     "boxes": getattr(cert, "n_boxes", 1), "solves": getattr(cert, "n_solves", 1),
                     "partition_s": t2 - t0, "time_ratio": (t2 - t0) / (t1 - t0)})
    return {"loop": loop.name, "cells": rows,
            "gain": f"{sum(r['partition_status'] == 'certified' for r in rows)} certified with partitions vs "
                    f"{sum(r['one_box_status'] == 'certified' for r in rows)} with one P of {len(rows)} cells"}


def machine() -> dict:
    import clarabel
    import cvxpy

    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
            "numpy": np.__version__, "cvxpy": cvxpy.__version__, "clarabel": clarabel.__version__,
            "dobcert": dobcert.__version__, "date": time.strftime("%Y-%m-%d")}


def _print(results: dict) -> None:
    c = results["cell"]
    print(f"machine: {results['machine']['platform']}, {results['machine']['cpus']} cpus, "
          f"cvxpy {results['machine']['cvxpy']}, clarabel {results['machine']['clarabel']}")
    print("\n[cell] paper example, pdlf")
    print(f"  first : total {c['total_s']:.3f}s  compile {c['compile_s']:.3f}s  solve {c['solve_s']:.3f}s  "
          f"verify {c['verify_s']:.4f}s  ratio {c['overhead_ratio']:.2f}")
    print(f"  resolve (median): total {c['resolve_total_s']:.3f}s  compile {c['resolve_compile_s']:.4f}s  "
          f"solve {c['resolve_solve_s']:.3f}s  verify {c['resolve_verify_s']:.4f}s  "
          f"ratio {c['resolve_overhead_ratio']:.2f}  (target <= 1.3)")
    b = results["bisect"]
    print(f"\n[bisect] paper example, {b['method']}: {b['wall_s']:.2f}s in-process, {b['cli_wall_s']:.2f}s as "
          f"`dobcert bisect --json` (target <= 10 s); {b['cells']} cells, {b['solves']} solves; "
          f"certified {b['certified']}")
    print("\n[solvers] same cells, time ratio vs Clarabel")
    for name, d in results["solvers"]["per_solver"].items():
        print(f"  {name:9s} total {d['total_s']:.3f}s  ratio {d['time_ratio_vs_clarabel']:.2f}  "
              f"verified {d['verified']}/{d['cells']}  statuses {d['statuses']}")
    if results["solvers"]["missing"]:
        print(f"  not installed: {results['solvers']['missing']} (pip install '.[bench]')")
    s = results["scaling"]
    print("\n[scaling] time per re-solved cell")
    for r in s["states"]:
        print(f"  states {r['states']:3d}  vertices {r['vertices']:3d}  {r['method']:6s} {r['resolve_s']:.3f}s  "
              f"vars {r['variables']:6d}  LMIs {r['lmis']:4d}  rows {r['lmi_rows']:6d}  {r['status']}")
    for r in s["vertices"]:
        print(f"  states {r['states']:3d}  vertices {r['vertices']:3d}  {r['method']:6s} {r['resolve_s']:.3f}s  "
              f"vars {r['variables']:6d}  LMIs {r['lmis']:4d}  rows {r['lmi_rows']:6d}  {r['status']}")
    print("  exponents: " + ", ".join(f"{k} {v:.2f}" for k, v in s["exponents"].items() if v is not None))
    p = results["partition"]
    print(f"\n[partition] {p['loop']}: {p['gain']}")
    for r in p["cells"]:
        print(f"  cell [{r['cell'][0]:.4g}, {r['cell'][1]:.4g}]  one P {r['one_box_status']} {r['one_box_s']:.2f}s  "
              f"partition {r['partition_status']} ({r['boxes']} boxes, {r['solves']} solves, verified {r['verified']}) "
              f"{r['partition_s']:.2f}s  ratio {r['time_ratio']:.1f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller problems; under 2 minutes")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--only", choices=["cell", "bisect", "solvers", "scaling", "partition"], action="append",
                    help="run only these parts (repeatable)")
    args = ap.parse_args(argv)
    parts = args.only or ["cell", "bisect", "solvers", "scaling", "partition"]
    t0 = time.perf_counter()
    results = {"machine": machine(), "quick": args.quick}
    for name in parts:
        results[name] = globals()[f"bench_{name}"](args.quick)
    results["wall_s"] = time.perf_counter() - t0
    if args.json:
        from dobcert.cli.common import jsonable

        print(json.dumps(jsonable(results), indent=2))
    elif set(parts) == {"cell", "bisect", "solvers", "scaling", "partition"}:
        _print(results)
    else:
        print(json.dumps(results, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
