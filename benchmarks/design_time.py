"""Issue 26 goal 2: the paper example's ``dobcert design`` over [0.01, 10] on 2 workers, before and after.

Usage::

    python benchmarks/design_time.py [--code BEFORE_TREE] [--out FILE]

Runs ``dobcert design --tau-q-range 0.01 10 --cells 12 --disturbance-rate 0.5 --noise 0.01
--max-input 1 --max-error 0.5 --workers 2 --json`` as a subprocess with this tree (and, with
``--code``, with another tree's ``dobcert`` on PYTHONPATH, e.g. ``git archive`` of the
commit before), one after the other in the same run; records the wall time, the machine's
load average (``os.getloadavg``) before each, the chosen τ_q and each cell's status and
gains, so the two answers can be compared. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ARGS = ["design", "--tau-q-range", "0.01", "10", "--cells", "12", "--disturbance-rate", "0.5", "--noise", "0.01",
        "--max-input", "1", "--max-error", "0.5", "--workers", "2", "--json"]


def run(tree: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    load = os.getloadavg()
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "dobcert", *ARGS], env=env, capture_output=True, text=True, cwd=tree)
    wall = time.perf_counter() - t0
    out = json.loads(p.stdout) if p.stdout.strip().startswith("{") else {}
    return {"tree": str(tree), "exit": p.returncode, "wall_seconds": wall, "load_before": load,
            "load_after": os.getloadavg(), "chosen_tau_q": out.get("chosen_tau_q"),
            "cells": [{"tau_q": c["tau_q"], "status": c["status"], "gains": c["gains"]} for c in out.get("cells", [])],
            "stderr": p.stderr[-500:]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--code", default=None, help="another tree holding dobcert/ (the before)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "design_time.json"))
    args = ap.parse_args(argv)
    rows = [run(Path(args.code))] if args.code else []
    rows.append(run(ROOT))
    if len(rows) == 2:
        print(f"before {rows[0]['wall_seconds']:.1f} s, after {rows[1]['wall_seconds']:.1f} s, "
              f"ratio {rows[0]['wall_seconds'] / rows[1]['wall_seconds']:.2f}")
    for r in rows:
        print(f"{r['tree']}: {r['wall_seconds']:.1f} s (load {r['load_before'][0]:.2f}), chosen {r['chosen_tau_q']}")
    Path(args.out).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
