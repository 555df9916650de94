"""The measured plan against the fixed one, and the deadline, as ratios within one run (issue 23).

Usage::

    python benchmarks/plan.py [CONFIG ...] [--deadline S] [--json]

For each loop (default: the built-in examples, and ``benchmarks/family/*.toml`` when that
folder exists) the main job ``dobcert.bisect(loop, (1e-3, 10))`` runs twice in this
process: with the default certifier (``CertifyOptions()``: plan chosen from measured solves,
box program from 4 parameters on, time limits) and with the fixed plan of before
(``measured=False, box_from=6``). Reported per loop: certify time of each and their ratio,
solves, the certified and sampled lower edges, and whether the certified intervals are the
same. With ``--deadline S`` a third run has that deadline; its wall time / S is reported
(the goal: at most 1.1).

Nothing is asserted; tests/ checks the logic, this measures it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import dobcert  # noqa: E402
from dobcert.certificates.certifier import Certifier, CertifyOptions  # noqa: E402
from dobcert.search.intervals import BisectOptions  # noqa: E402

FIXED = CertifyOptions(measured=False, box_from=6)
RANGE = (1e-3, 10.0)


def _run(loop, options: CertifyOptions | None, deadline: float | None = None) -> dict:
    certifier = Certifier(loop, "pdlf", options=options) if options is not None else None
    t0 = time.perf_counter()
    if certifier is None:
        r = dobcert.bisect(loop, RANGE, deadline=deadline)
    else:
        from dobcert.certificates.partition import DEFAULT_MAX_BOXES, PartitionCertifier

        pc = PartitionCertifier(loop, "pdlf", max_boxes=DEFAULT_MAX_BOXES, root=certifier, options=options,
                                partition_ratio=BisectOptions().partition_ratio)
        r = dobcert.bisect(loop, RANGE, certifier=pc, deadline=deadline)
    wall = time.perf_counter() - t0
    sampled = getattr(r.comparison, "sampled_stable", ()) or ()
    return {"wall": wall, "certify": r.certify_time, "solves": r.n_solves, "stop": r.stop_reason,
            "intervals": [list(i) for i in r.intervals],
            "certified_lower": r.intervals[0][0] if r.intervals else None,
            "sampled_lower": sampled[0][0] if sampled else None}


def bench(loop, deadline: float | None) -> dict:
    new, old = _run(loop, None), _run(loop, FIXED)
    out = {"loop": loop.name, "measured": new, "fixed": old,
           "certify_ratio": new["certify"] / old["certify"] if old["certify"] else None,
           "same_intervals": new["intervals"] == old["intervals"]}
    if deadline is not None:
        d = _run(loop, None, deadline)
        out["deadline"] = {"deadline": deadline, "wall": d["wall"], "ratio": d["wall"] / deadline, "stop": d["stop"]}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("configs", nargs="*", help="TOML loops (default: the examples and benchmarks/family/*.toml)")
    ap.add_argument("--deadline", type=float, default=None, help="also run with this deadline (s)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    loops = [dobcert.load(c) for c in args.configs]
    if not loops:
        ex = dobcert.examples
        loops = [ex.paper(), ex.gap(), ex.zero_dynamics(), ex.triple()]
        loops += [dobcert.load(p) for p in sorted((ROOT / "benchmarks" / "family").glob("*.toml"))]
    rows = []
    for loop in loops:
        row = bench(loop, args.deadline)
        rows.append(row)
        if not args.json:
            m, f = row["measured"], row["fixed"]
            line = (f"{row['loop'][:34]:34s} certify {m['certify']:8.1f} s vs {f['certify']:8.1f} s "
                    f"(x{row['certify_ratio'] or float('nan'):.2f}), solves {m['solves']}/{f['solves']}, "
                    f"lower {m['certified_lower']} vs {f['certified_lower']} (sampled {m['sampled_lower']}), "
                    f"same intervals {row['same_intervals']}")
            if "deadline" in row:
                line += f", deadline wall/limit {row['deadline']['ratio']:.3f}"
            print(line, flush=True)
    if args.json:
        print(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
