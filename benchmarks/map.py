"""dobcert map benchmarks (issue 12): ratios within one run, on whatever machine runs it.

Usage::

    python benchmarks/map.py            # the paper map, 8 rows (a few minutes on 2 cores)
    python benchmarks/map.py --quick    # 4 rows, fewer overhead jobs
    python benchmarks/map.py --json     # machine output
    python benchmarks/map.py --out benchmarks/results_map.json   # the table, and the JSON to a file

What it measures:

1. ``speedup`` — the same map (the paper example, τ_q ∈ [0.01, 10], τ̄_v geometric over
   [0.001, 0.05], rtol 0.01, pdlf) with 1 and with 2 workers, on each executor: local
   processes (:class:`~dobcert.batch.executors.LocalExecutor`) and a Dask
   ``LocalCluster`` on 127.0.0.1 reached through its scheduler address
   (:class:`~dobcert.batch.executors.DaskExecutor`, as ``--scheduler`` does). The wall
   time is the whole ``stability_map`` call with a fresh executor: worker start-up, one
   program compilation per worker, the rows and the client's re-verification of every
   certificate. Runs go 1, 2, 2, 1 workers (so a machine load that drifts during the run
   favours neither side) and speedup = mean wall(1 worker) / mean wall(2 workers); the
   load average before each run is recorded. Every run's rows must equal
   the first run's (same cells, same certified sets), or the benchmark stops.
2. ``overhead`` — the per-job cost of the executor itself: N trivial jobs on warm
   executors with 2 workers (``wall / N``), Dask against local, and the size of a real
   job's record (what travels back and is re-checked).

Targets are reported, not asserted: speedup of 2 workers over 1 ≥ 1.6.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import dobcert  # noqa: E402
from dobcert.batch.executors import DaskExecutor, LocalExecutor  # noqa: E402
from dobcert.batch.jobs import BisectJob, run_job  # noqa: E402
from dobcert.batch.maps import stability_map  # noqa: E402
from dobcert.core.serial import jsonable  # noqa: E402

MAP = dict(tau_q_range=(0.01, 10.0), tau_v_range=(0.001, 0.05), rtol=0.01)
SAME = ("tau_v_max", "certified", "sampled_stable", "analytic", "status_counts", "status", "key")


def _noop(x):
    return x


class _Cluster:
    """A Dask LocalCluster of ``n`` single-thread worker processes, used through its address."""

    def __init__(self, n: int):
        from distributed import LocalCluster

        self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                    scheduler_port=0, dashboard_address=None, silence_logs=logging.ERROR)
        self.executor = DaskExecutor(self.cluster.scheduler_address)
        self.executor.client.wait_for_workers(n, timeout=120)

    def __enter__(self):
        return self.executor

    def __exit__(self, *exc):
        self.executor.close()
        self.cluster.close()


def _executor(kind: str, n: int):
    return LocalExecutor(workers=n) if kind == "local" else _Cluster(n)


def bench_speedup(rows: int, order: tuple[int, ...]) -> dict:
    runs, reference = [], None
    for kind in ("local", "dask"):
        for n in order:  # 1, 2, 2, 1: a load that drifts during the run biases neither side
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            with _executor(kind, n) as ex:  # start-up is inside the timing: a user pays it
                m = stability_map(dobcert.examples.paper(), rows=rows, executor=ex, **MAP)
            wall = time.perf_counter() - t0
            d = m.to_dict()
            same = [{k: r[k] for k in SAME} for r in d["rows"]]
            if reference is None:
                reference = d
            elif same != [{k: r[k] for k in SAME} for r in reference["rows"]]:
                raise SystemExit(f"{kind} with {n} workers gave other rows than the first run")
            runs.append({"executor": kind, "workers": n, "wall_s": wall, "load_before": load,
                         "job_s_sum": sum(r["elapsed"] for r in d["rows"]),
                         "cpu_s_sum": sum(r["cpu_time"] for r in d["rows"]),
                         "built_certifiers": d["built_certifiers"], "unresolved": d["unresolved"],
                         "rechecked": sum(r["rechecked"] for r in d["rows"]),
                         "demoted": sum(r["demoted"] for r in d["rows"])})

    def mean_wall(kind, n):
        walls = [r["wall_s"] for r in runs if (r["executor"], r["workers"]) == (kind, n)]
        return sum(walls) / len(walls)

    rows_out = [{"tau_v_max": r["tau_v_max"], "certified": r["certified"], "sampled_stable": r["sampled_stable"],
                 "analytic": r["analytic"]["interval"], "status_counts": r["status_counts"]}
                for r in reference["rows"]]
    return {"rows": rows, "map": dict(MAP), "order": list(order), "runs": runs, "paper_map_rows": rows_out,
            "mean_wall_s": {f"{kind}_{n}": mean_wall(kind, n) for kind in ("local", "dask") for n in (1, 2)},
            "speedup": {kind: mean_wall(kind, 1) / mean_wall(kind, 2) for kind in ("local", "dask")},
            "dask_over_local_2_workers": mean_wall("dask", 2) / mean_wall("local", 2)}


def bench_overhead(n_jobs: int) -> dict:
    out = {}
    for kind in ("local", "dask"):
        with _executor(kind, 2) as ex:
            list(ex.run(_noop, list(range(8))))  # warm: processes up, function shipped
            t0 = time.perf_counter()
            got = dict(ex.run(_noop, list(range(n_jobs))))
            wall = time.perf_counter() - t0
            assert got == {i: i for i in range(n_jobs)}
        out[kind] = {"jobs": n_jobs, "wall_s": wall, "per_job_ms": 1e3 * wall / n_jobs}
    job = BisectJob(dobcert.examples.paper(), MAP["tau_q_range"], tau_v_max=0.02, rtol=MAP["rtol"])
    t0 = time.perf_counter()
    record = run_job(job)
    row_s = time.perf_counter() - t0
    return {**out, "dask_over_local_per_job": out["dask"]["per_job_ms"] / out["local"]["per_job_ms"],
            "record_bytes": len(json.dumps(record)), "row_s_in_process": row_s,
            "dask_per_job_over_row": out["dask"]["per_job_ms"] / 1e3 / row_s}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 rows and 100 overhead jobs")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--out", default=None, metavar="FILE", help="also write the JSON object to FILE")
    args = ap.parse_args(argv)
    import platform

    import distributed

    t0 = time.perf_counter()
    res = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "distributed": distributed.__version__,
                       "dobcert": dobcert.__version__, "date": time.strftime("%Y-%m-%d %H:%M")},
           "quick": args.quick,
           "speedup": bench_speedup(4, (1, 2)) if args.quick else bench_speedup(8, (1, 2, 2, 1)),
           "overhead": bench_overhead(100 if args.quick else 400)}
    res["wall_s"] = time.perf_counter() - t0
    if args.out:
        Path(args.out).write_text(json.dumps(jsonable(res), indent=2) + "\n")
    if args.json:
        print(json.dumps(jsonable(res), indent=2))
        return 0
    s, o = res["speedup"], res["overhead"]
    print(f"[speedup] paper map, {s['rows']} rows, {MAP}")
    for r in s["runs"]:
        print(f"  {r['executor']:5s} {r['workers']} worker(s): {r['wall_s']:7.2f} s  (jobs {r['job_s_sum']:.1f} s, "
              f"cpu {r['cpu_s_sum']:.1f} s, "
              f"{r['built_certifiers']} compiles, {r['rechecked']} certificates re-checked, "
              f"{r['demoted']} demoted, load {r['load_before']:.1f})")
    print("  speedup 2 vs 1 worker (mean walls): " + ", ".join(f"{k} {v:.2f}" for k, v in s["speedup"].items())
          + "  (target >= 1.6)")
    for r in s["paper_map_rows"]:
        print(f"  tau_v_max {r['tau_v_max']:.4g}: certified {r['certified']}, sampled {r['sampled_stable']}")
    print(f"[overhead] {o['local']['jobs']} trivial jobs on 2 warm workers: local {o['local']['per_job_ms']:.2f} ms/job, "
          f"dask {o['dask']['per_job_ms']:.2f} ms/job (ratio {o['dask_over_local_per_job']:.2f}); a row takes "
          f"{o['row_s_in_process']:.2f} s, so dask's per-job cost is {100 * o['dask_per_job_over_row']:.2f} % of it; "
          f"a record is {o['record_bytes']} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
