"""Issue 26's gain table: certified noise gains against their sampled lower bounds, single box and refined.

Usage::

    python benchmarks/noise_gains.py run [--boxes 48] [--target 1.10] [--seconds 600] [--only paper:0.1] [--out FILE]
    python benchmarks/noise_gains.py table FILE     # the markdown table of a run

For each loop (paper, zero_dynamics, triple; ``dobcert.examples``) and three τ_q cells,
``run`` certifies the four gains (``certify_recovery``) on the whole box and cell (one
solve per channel, the default), then refines n → y and n → u over a cover of the plant
box × cell (``RefineOptions``: at most ``--boxes`` leaves and ``--seconds`` per channel,
stopping at ``--target``), verifies the refined certificate from its dict
(``verify_recovery``) and records certified, sampled (box vertices, 4 random plants and
the actual one; cell ends and midpoint; 6 τ_v; 400 ω refined at the peak) and their
ratio, with the leaves, solves and seconds. Nothing here is asserted; the numbers are
for ``docs/recovery.md`` §10.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CELLS = {"paper": ((0.1, 0.105), (0.2, 0.21), (0.4, 0.42)),
         "zero_dynamics": ((0.05, 0.0525), (0.1, 0.105), (0.2, 0.21)),
         "triple": ((0.05, 0.0525), (0.1, 0.105), (0.2, 0.21))}
NOISE = ("n_y", "n_u")


def run_cell(name: str, cell: tuple, boxes: int, target: float, seconds: float) -> dict:
    import dobcert
    from dobcert.certificates.recovery_certificate import (
        RecoveryCertificate,
        RefineOptions,
        certify_recovery,
        verify_recovery,
    )
    from dobcert.references.recovery import sampled_gains

    loop = getattr(dobcert.examples, name)()
    sampled = sampled_gains(loop, cell, loop.tau_v_max, n_random=4, n_tau_v=6)
    t0 = time.perf_counter()
    single = certify_recovery(loop, cell)
    t1 = time.perf_counter()
    refined = certify_recovery(loop, cell, refine=RefineOptions(max_boxes=boxes, target=target, max_seconds=seconds))
    t2 = time.perf_counter()
    ok = verify_recovery(RecoveryCertificate.from_dict(refined.to_dict())).ok
    t3 = time.perf_counter()
    out = {"loop": name, "tau_q": list(cell), "single_seconds": t1 - t0, "refined_seconds": t2 - t1,
           "verify_seconds": t3 - t2, "refined_verifies": ok, "channels": {}}
    for ch in ("d_dot", "yr_dot", *NOISE):
        s = sampled[ch].value
        c1, c2 = single.channel(ch), refined.channel(ch)
        out["channels"][ch] = {
            "sampled": s, "sampled_argmax": sampled[ch].to_dict()["argmax"],
            "single": c1.gamma, "single_status": c1.status.value,
            "refined": c2.gamma, "refined_status": c2.status.value,
            "leaves": len(c2.cover.leaves()) if c2.cover is not None else 1, "message": c2.message,
            "ratio_single": c1.gamma / s if s > 0 else math.inf, "ratio_refined": c2.gamma / s if s > 0 else math.inf}
    return out


def table(rows: list) -> str:
    head = ("| loop | τ_q cell | channel | single box | refined | leaves | sampled | ratio single | ratio refined |\n"
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    lines = [head]
    fmt = lambda g: f"{g:.4g}" if math.isfinite(g) else "not certified"
    rat = lambda r: f"{r:.3f}" if math.isfinite(r) else ""
    for r in rows:
        for ch, c in r["channels"].items():
            lines.append(f"| {r['loop']} | [{r['tau_q'][0]:g}, {r['tau_q'][1]:g}] | {ch} | {fmt(c['single'])} | "
                         f"{fmt(c['refined'])} | {c['leaves']} | {c['sampled']:.4g} | {rat(c['ratio_single'])} | "
                         f"{rat(c['ratio_refined'])} |")
    lines.append("")
    lines.append("| loop | τ_q cell | single-box s | refined s | refined file verifies |")
    lines.append("| --- | --- | --- | --- | --- |")
    for r in rows:
        lines.append(f"| {r['loop']} | [{r['tau_q'][0]:g}, {r['tau_q'][1]:g}] | {r['single_seconds']:.0f} | "
                     f"{r['refined_seconds']:.0f} | {r['refined_verifies']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--boxes", type=int, default=48)
    r.add_argument("--target", type=float, default=1.10)
    r.add_argument("--seconds", type=float, default=600.0)
    r.add_argument("--only", nargs="*", default=None, help="LOOP:A entries (e.g. paper:0.1)")
    r.add_argument("--out", default=str(ROOT / "benchmarks" / "noise_gains.json"))
    t = sub.add_parser("table")
    t.add_argument("file")
    args = ap.parse_args(argv)
    if args.cmd == "table":
        print(table(json.loads(Path(args.file).read_text())["rows"]))
        return 0
    rows = []
    for name, cells in CELLS.items():
        for cell in cells:
            if args.only and f"{name}:{cell[0]:g}" not in args.only:
                continue
            rows.append(run_cell(name, cell, args.boxes, args.target, args.seconds))
            print(json.dumps({k: v for k, v in rows[-1].items() if k != "channels"}), flush=True)
            Path(args.out).write_text(json.dumps({"boxes": args.boxes, "target": args.target, "seconds": args.seconds,
                                                  "rows": rows}, indent=1))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
