"""Issue 17 benchmarks: the old path (cvxpy DPP program) against the new one (direct Clarabel,
lmi.conic) on the same cells, in one run, as ratios (these machines are noisy).

Usage::

    python benchmarks/scale.py              # default run
    python benchmarks/scale.py --quick      # smaller loops, lower caps
    python benchmarks/scale.py --json out.json
    python benchmarks/scale.py --only grow       # before/after, N = 8 … 40 and p = 1 … 16
    python benchmarks/scale.py --only cells --only bisect

Parts:

``cells``
    One first cell and one re-solved cell per loop, per path, with the cheap-first and
    reuse strategies off (so both paths solve the same program on the same cell): wall
    time, compile (cvxpy canonicalisation, or the conic assembly), Clarabel's solve time,
    iterations, the numpy check, and the working-set size when constraint generation runs.
    Loops: growing states N at p = 2, growing parameters p (1 to 9) at 10 states. Each solve is
    capped (``--cap``); a capped point is reported and left out of the fits. The old path
    is skipped above ``OLD_MAX_P`` parameters (its cvxpy program has 2^p·4 LMIs).
``grow``
    Before and after on the same cells, in one run, with the certifier's own plan
    (strategies on, reuse off): *before* is ``CertifyOptions(dense_from=BIG_NUMBER,
    box_from=BIG_NUMBER)`` (Clarabel only, vertex programs with constraint generation),
    *after* the defaults (CVXOPT first from 12 states, the box program first from 8
    parameters). States N = 8 … 40 at p = 2 (pdlf) and parameters p = 1 … 16 at N = 14
    (common and pdlf). Per cell: wall time, the solver and program that certified,
    assembly, solve and check times, iterations, and the fitted exponents (time against
    N, against p, and against 2^p).
``bisect``
    The main job (``dobcert.bisect``) per built-in example and on a synthetic loop with
    5 parameters and 14 states: ``timing.certify / timing.sampled`` and the certified
    intervals, old path and new path (all strategies on). The old path on the synthetic
    loop only with ``--old-synthetic`` (the issue measured 338 s for it). Beside the new
    path, the same run with ``BisectOptions(presplit=False)``, the driver before it learned
    the coarse width (``presplit_off``).

Every certified cell on either path was accepted by the same check
(:func:`dobcert.lmi.check.check_solution` at every vertex); this script only times.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import dobcert  # noqa: E402
from dobcert.certificates.certifier import Certifier, CertifyOptions  # noqa: E402
from dobcert.lmi.conic_solvers import ClarabelSolver  # noqa: E402
from dobcert.lmi.solvers import CvxpySolver  # noqa: E402
from dobcert.model.examples import synthetic  # noqa: E402
from dobcert.search.intervals import BisectOptions  # noqa: E402

#: (ν, n−ν, n̄−ν, h, l, m): closed-loop states h + n + (n̄−ν) + 2l + m = 8, 12, 16, 24, 32, 40.
STATE_DIMS = [(2, 0, 0, 0, 2, 2), (2, 1, 1, 1, 3, 1), (2, 2, 2, 2, 3, 2), (3, 3, 3, 3, 4, 4),
              (3, 4, 4, 4, 6, 5), (3, 5, 5, 6, 7, 7)]
#: The synthetic loop of the issue's size: 5 parameters, 14 states.
BIG = dict(seed=7, nu=2, nz=2, nz_bar=1, h=1, l=3, m=2, n_uncertain=5, tau_max=0.005)
OLD_MAX_P = 6
CELL = (0.5, 0.6)


def _fit(xs, ys):
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    good = (xs > 0) & (ys > 0)
    return float(np.polyfit(np.log(xs[good]), np.log(ys[good]), 1)[0]) if good.sum() >= 2 else None


def _certifier(loop, method: str, backend: str, cap: float) -> Certifier:
    opts = CertifyOptions(backend=backend, formulations=("balanced",), cheap_first=False, reuse=False)
    solver = (ClarabelSolver(options=(("time_limit", cap),)) if backend == "clarabel"
              else CvxpySolver("CLARABEL", options=(("time_limit", cap),)))
    return Certifier(loop, method, options=opts, solver=solver)


def _timed(c: Certifier, backend: str, cell) -> dict:
    t0 = time.perf_counter()
    cert = c.certify(cell)
    wall = time.perf_counter() - t0
    row = {"wall_s": wall, "compile_s": cert.compile_time, "solve_s": cert.solve_time,
           "verify_s": cert.verify_time, "status": cert.status.value}
    if backend == "clarabel":
        stats = c._programs[("conic", "balanced", c.method)].stats
        row.update({k: stats.get(k) for k in ("iterations", "rounds", "working_set", "vertices", "cones",
                                                "variables", "screen_s")})
    else:
        prob = c.program("balanced").problem
        row["iterations"] = getattr(prob.solver_stats, "num_iters", None)
        row["cones"] = len(prob.constraints)
        row["variables"] = int(sum(v.size for v in prob.variables()))
    return row


def one_loop(loop, method: str, cap: float, old: bool) -> dict:
    """First and re-solved cell, new path and (if ``old``) old path."""
    out = {"states": loop.n_states, "p": len(loop.plant.parameters), "method": method}
    for backend in (("cvxpy", "clarabel") if old else ("clarabel",)):
        c = _certifier(loop, method, backend, cap)
        first = _timed(c, backend, CELL)
        again = _timed(c, backend, (CELL[0] * 1.05, CELL[1] * 1.05))
        capped = any((r["solve_s"] or 0.0) >= 0.95 * cap for r in (first, again))
        out[backend] = {"first": first, "resolve": again, "capped": bool(capped)}
    if old:
        o, n = out["cvxpy"], out["clarabel"]
        out["speedup_first"] = o["first"]["wall_s"] / n["first"]["wall_s"]
        out["speedup_resolve"] = o["resolve"]["wall_s"] / n["resolve"]["wall_s"]
    n = out["clarabel"]
    print(f"  N={out['states']:3d} p={out['p']:2d} {method:6s} new first {n['first']['wall_s']:7.2f}s "
          f"resolve {n['resolve']['wall_s']:7.2f}s ({n['resolve']['status']}{', capped' if n['capped'] else ''})"
          + (f"  old first {out['cvxpy']['first']['wall_s']:7.2f}s resolve {out['cvxpy']['resolve']['wall_s']:7.2f}s"
             f" ({out['cvxpy']['resolve']['status']})  x{out['speedup_first']:.2f} / x{out['speedup_resolve']:.2f}"
             if old else ""), file=sys.stderr, flush=True)
    return out


def bench_cells(quick: bool, cap: float, max_states: int) -> dict:
    states = []
    for nu, nz, nzb, h, l, m in STATE_DIMS:
        loop = synthetic(seed=7, nu=nu, nz=nz, nz_bar=nzb, h=h, l=l, m=m, n_uncertain=2, tau_max=0.005)
        if loop.n_states > max_states:
            break
        states.append(one_loop(loop, "pdlf", cap, old=loop.n_states <= (12 if quick else 16)))
    params = []
    for p in ([1, 2, 4, 8] if quick else [1, 2, 3, 4, 6, 8, 9]):
        loop = synthetic(seed=3, nu=2, nz=3, nz_bar=0, h=0, l=2, m=1, n_uncertain=p, tau_max=0.005)  # 10 states
        for method in ("common", "pdlf"):
            params.append(one_loop(loop, method, cap, old=p <= (4 if quick else OLD_MAX_P)))
    fits = {}
    for path in ("cvxpy", "clarabel"):
        rows = [r for r in states if path in r and not r[path]["capped"]]
        fits[f"states_pdlf_{path}"] = _fit([r["states"] for r in rows], [r[path]["resolve"]["wall_s"] for r in rows])
        for method in ("common", "pdlf"):
            rows = [r for r in params if r["method"] == method and path in r and not r[path]["capped"]]
            fits[f"params_{method}_{path}_vs_2^p"] = _fit([2 ** r["p"] for r in rows],
                                                          [r[path]["resolve"]["wall_s"] for r in rows])
            big = [r for r in rows if r["p"] >= 6]
            fits[f"params_{method}_{path}_vs_p_from_6"] = _fit([r["p"] for r in big],
                                                               [r[path]["resolve"]["wall_s"] for r in big])
    return {"states": states, "params": params, "exponents": fits, "cap_s": cap}


#: Off: a threshold no loop reaches.
NEVER = 10 ** 9
#: 14 closed-loop states; up to 17 uncertain slots (g, F2, F1, G).
WIDE = dict(seed=3, nu=2, nz=7, nz_bar=0, h=0, l=2, m=1, tau_max=0.005)


def _grow_cell(loop, method: str, after: bool) -> dict:
    opts = CertifyOptions(reuse=False) if after else CertifyOptions(reuse=False, dense_from=NEVER, box_from=NEVER)
    t0 = time.perf_counter()
    c = Certifier(loop, method, options=opts)
    build = time.perf_counter() - t0
    rows = []
    for cell in (CELL, (CELL[0] * 1.05, CELL[1] * 1.05)):
        t0 = time.perf_counter()
        cert = c.certify(cell)
        wall = time.perf_counter() - t0
        last = cert.attempts[-1] if cert.attempts else None
        progs = {k: v for k, v in c._programs.items() if k[0] == "conic"}
        stats = [dict(v.stats, program=k[2]) for k, v in progs.items() if getattr(v, "stats", None)]
        rows.append({"wall_s": wall, "status": cert.status.value, "solver": cert.solver,
                     "formulation": cert.formulation, "verify_s": cert.verify_time,
                     "attempts": [(a.solver, a.formulation, a.status.value, round(a.wall_time, 3)) for a in cert.attempts],
                     "solve_s": sum(a.solve_time or 0.0 for a in cert.attempts), "programs": stats,
                     "last_solver": None if last is None else last.solver})
    return {"build_s": build, "first": rows[0], "resolve": rows[1]}


def bench_grow(quick: bool) -> dict:
    states, params = [], []
    for nu, nz, nzb, h, l, m in STATE_DIMS[: 4 if quick else None]:
        loop = synthetic(seed=7, nu=nu, nz=nz, nz_bar=nzb, h=h, l=l, m=m, n_uncertain=2, tau_max=0.005)
        row = {"states": loop.n_states, "p": 2, "method": "pdlf"}
        for side in ("after", "before"):  # before: Clarabel at 40 states takes about 5 minutes a cell
            row[side] = _grow_cell(loop, "pdlf", side == "after") if side == "after" or loop.n_states <= 32 else None
        states.append(row)
        _say(row)
    for p in ([2, 4, 8, 12] if quick else [1, 2, 4, 6, 8, 10, 12, 14, 16]):
        loop = synthetic(n_uncertain=p, **WIDE)
        for method in ("common", "pdlf"):
            row = {"states": loop.n_states, "p": len(loop.plant.parameters), "method": method}
            for side in ("after", "before"):
                row[side] = _grow_cell(loop, method, side == "after")
            params.append(row)
            _say(row)
    fits = {}
    for side in ("after", "before"):
        ok = lambda r, side=side: r[side] is not None and r[side]["first"]["status"] == "certified"
        rows = [r for r in states if ok(r)]
        fits[f"states_{side}"] = _fit([r["states"] for r in rows], [r[side]["first"]["wall_s"] for r in rows])
        for method in ("common", "pdlf"):
            rows = [r for r in params if r["method"] == method and ok(r)]
            ts = [r[side]["first"]["wall_s"] for r in rows]
            fits[f"params_{method}_{side}_vs_p"] = _fit([r["p"] for r in rows], ts)
            fits[f"params_{method}_{side}_vs_2^p"] = _fit([2 ** r["p"] for r in rows], ts)
            big = [r for r in rows if r["p"] >= 8]
            fits[f"params_{method}_{side}_vs_p_from_8"] = _fit([r["p"] for r in big],
                                                                [r[side]["first"]["wall_s"] for r in big])
    return {"states": states, "params": params, "exponents": fits}


def _say(row: dict) -> None:
    a, b = row["after"], row["before"]
    before = (f"before {b['first']['wall_s']:8.2f}s ({b['first']['status']}) resolve {b['resolve']['wall_s']:7.2f}s"
              f" | x{b['first']['wall_s'] / max(a['first']['wall_s'], 1e-9):.1f}" if b else "before: not run")
    print(f"  N={row['states']:3d} p={row['p']:2d} {row['method']:6s} after {a['first']['wall_s']:8.2f}s "
          f"({a['first']['status']}, {a['first']['last_solver']} {a['first']['formulation']}) "
          f"resolve {a['resolve']['wall_s']:7.2f}s | {before}", file=sys.stderr, flush=True)


def _bisect(loop, backend: str, strategies: bool, presplit: bool = True) -> dict:
    opts = CertifyOptions(backend=backend, cheap_first=strategies, reuse=strategies)
    t0 = time.perf_counter()
    res = dobcert.bisect(loop, certifier=Certifier(loop, "pdlf", options=opts),
                         options=BisectOptions(presplit=presplit))
    wall = time.perf_counter() - t0
    d = res.to_dict()
    tm = d["timing"]
    ratio = tm["certify"] / tm["sampled"] if tm.get("sampled") else None
    print(f"  bisect {loop.source or '?':28s} {backend:8s} strategies={strategies!s:5s} presplit={presplit!s:5s} {wall:7.2f}s "
          f"certify/sampled {ratio if ratio is None else round(ratio, 1)}  {d['certified']} "
          f"(sampled {d['sampled_stable']})", file=sys.stderr, flush=True)
    return {"wall_s": wall, "timing": tm, "ratio_certify_sampled": ratio, "certified": d["certified"],
            "sampled_stable": d["sampled_stable"], "n_solves": d["n_solves"], "status_counts": d["status_counts"]}


def bench_bisect(quick: bool, old_synthetic: bool, old: bool = True) -> dict:
    out = {}
    loops = {name: f() for name, f in dobcert.examples.BUILTIN.items()}
    loops["synthetic_p5_n14"] = synthetic(**BIG)
    for name, loop in loops.items():
        row = {"states": loop.n_states, "p": len(loop.plant.parameters),
               "new": _bisect(loop, "clarabel", True),
               "presplit_off": _bisect(loop, "clarabel", True, presplit=False)}
        if old and (name != "synthetic_p5_n14" or old_synthetic):
            row["old"] = _bisect(loop, "cvxpy", False)
            row["speedup_certify"] = row["old"]["timing"]["certify"] / row["new"]["timing"]["certify"]
        out[name] = row
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--only", action="append", choices=("cells", "grow", "bisect"))
    ap.add_argument("--cap", type=float, default=None, help="seconds per Clarabel solve (default 60, quick 20)")
    ap.add_argument("--max-states", type=int, default=24)
    ap.add_argument("--old-synthetic", action="store_true")
    ap.add_argument("--no-old", action="store_true", help="bisect: the default certifier only (no cvxpy path)")
    args = ap.parse_args(argv)
    cap = args.cap or (20.0 if args.quick else 60.0)
    parts = args.only or ["cells", "grow", "bisect"]
    res = {"argv": sys.argv[1:], "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    for part in parts:  # written after each part, so a long run keeps what it measured
        res[part] = (bench_cells(args.quick, cap, args.max_states) if part == "cells" else bench_grow(args.quick)
                     if part == "grow" else bench_bisect(args.quick, args.old_synthetic, not args.no_old))
        if args.json:
            args.json.write_text(json.dumps(res, indent=1, default=str))
    if not args.json:
        print(json.dumps(res, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
