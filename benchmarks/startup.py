"""Start-up benchmark (issue 27): how long ``import dobcert`` and the light CLI paths take.

Usage::

    python benchmarks/startup.py            # 7 runs of each command, the table
    python benchmarks/startup.py --runs 15  # more runs
    python benchmarks/startup.py --json     # machine output
    git archive HEAD~3 | tar -x -C /tmp/old && python benchmarks/startup.py --compare /tmp/old
                                            # before/after: another source tree in the same rounds

Each command is a fresh ``python`` subprocess (the source tree on ``PYTHONPATH``, as the
installed ``dobcert`` script would import it), run ``--runs`` times, interleaved, so a
load that drifts during the run favours no command. Reported per command: the median
and the minimum wall time, the median minus the bare interpreter's (``python -c pass``,
measured in the same rounds), that as a multiple of the bare start, and which heavy
modules the command imported (read from ``sys.modules`` at exit). With ``--compare DIR``
the same commands also run from the source tree DIR, interleaved with this one's, and
the table gives DIR's median over this tree's (the speed-up, on the same load).

Targets (reported, not asserted; these machines are noisy, so never in a test):
``import dobcert`` under 0.2 s, ``dobcert --help`` and ``dobcert --version`` under 0.5 s.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Modules a light path should not import (checked structurally in tests/cli/test_startup.py).
HEAVY = ("numpy", "scipy", "scipy.signal", "sympy", "cvxpy", "matplotlib", "rich", "dask", "clarabel", "cvxopt")

#: Prefixed to every command (the bare start too, so it costs all of them the same): at exit,
#: print to stderr which of HEAVY the command imported.
_REPORT = ("import sys, json, atexit; atexit.register(lambda: print(json.dumps(sorted(m for m in "
           f"{HEAVY!r} if m in sys.modules)), file=sys.stderr)); ")


def _cli(*argv: str) -> str:
    return f"from dobcert.cli import main; raise SystemExit(main({list(argv)!r}))"


#: name -> (python code, target in seconds or None)
COMMANDS = {
    "python -c pass": ("pass", None),
    "import dobcert": ("import dobcert", 0.2),
    "dobcert --version": (_cli("--version"), 0.5),
    "dobcert --help": (_cli("--help"), 0.5),
    "dobcert bisect --help": (_cli("bisect", "--help"), None),
    "dobcert analytic --help": (_cli("analytic", "--help"), None),
    "dobcert simulate --help": (_cli("simulate", "--help"), None),
}


def _once(code: str, root: Path) -> tuple[float, list[str]]:
    env = dict(os.environ, PYTHONPATH=str(root))
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", _REPORT + code], env=env, capture_output=True, text=True, cwd=root)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"startup benchmark: {code!r} exited {p.returncode}: {p.stderr.strip()[-300:]}")
    last = p.stderr.strip().splitlines()[-1] if p.stderr.strip() else "[]"
    return wall, (json.loads(last) if last.startswith("[") else [])


def _summary(walls: dict[str, list[float]], heavy: dict[str, list[str]]) -> dict:
    bare = statistics.median(walls["python -c pass"])
    out = {}
    for name, (_code, target) in COMMANDS.items():
        med = statistics.median(walls[name])
        out[name] = {"median_s": med, "min_s": min(walls[name]), "over_bare_s": med - bare,
                     "over_bare_ratio": (med - bare) / bare if bare > 0 else float("nan"),
                     "target_s": target, "met": None if target is None else med < target,
                     "heavy_imported": heavy[name], "runs": walls[name]}
    return out


def measure(runs: int, compare: Path | None = None) -> dict:
    """Median/min wall per command over ``runs`` interleaved rounds, and the heavy modules it
    imported; the same for the source tree ``compare`` in the same rounds, if given."""
    roots = {"this": ROOT} if compare is None else {"this": ROOT, "compare": compare}
    walls: dict[str, dict[str, list[float]]] = {r: {k: [] for k in COMMANDS} for r in roots}
    heavy: dict[str, dict[str, list[str]]] = {r: {} for r in roots}
    load = [os.getloadavg()[0]]
    for _ in range(runs):
        for name, (code, _target) in COMMANDS.items():
            for r, root in roots.items():
                wall, mods = _once(code, root)
                walls[r][name].append(wall)
                heavy[r][name] = mods
        load.append(os.getloadavg()[0])
    res = {"python": sys.version.split()[0], "runs": runs, "load_avg": [min(load), max(load)],
           "root": str(ROOT), "commands": _summary(walls["this"], heavy["this"])}
    if compare is not None:
        res["compare_root"] = str(compare)
        res["compare"] = _summary(walls["compare"], heavy["compare"])
        for name, r in res["commands"].items():
            r["compare_over_this"] = res["compare"][name]["median_s"] / r["median_s"]
    return res


def _rows(summary: dict, label: str) -> list[str]:
    lines = []
    for name, r in summary.items():
        target = "" if r["target_s"] is None else f"< {r['target_s']} s: {'met' if r['met'] else 'NOT met'}"
        lines.append(f"| {label}`{name}` | {r['median_s']:.3f} s | {r['min_s']:.3f} s | {r['over_bare_s']:.3f} s | "
                     f"{r['over_bare_ratio']:.1f} | {target} | {', '.join(r['heavy_imported']) or '-'} |")
    return lines


def _table(res: dict) -> str:
    lo, hi = res["load_avg"]
    lines = [f"Python {res['python']}, {res['runs']} runs each, 1-minute load average {lo:.2f}-{hi:.2f}", "",
             "| command | median | min | minus bare start | x bare start | target | heavy modules imported |",
             "|---|---|---|---|---|---|---|", *_rows(res["commands"], "")]
    if "compare" in res:
        lines += _rows(res["compare"], "compare: ")
        lines += ["", f"compare = {res['compare_root']}; its median over this tree's:", "",
                  "| command | compare / this |", "|---|---|"]
        lines += [f"| `{name}` | {r['compare_over_this']:.1f} |" for name, r in res["commands"].items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="runs of each command (default 7)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of the table")
    ap.add_argument("--compare", type=Path, default=None, metavar="DIR",
                    help="also time the source tree DIR (e.g. an older commit, unpacked) in the same rounds")
    args = ap.parse_args(argv)
    if args.compare is not None and not (args.compare / "dobcert" / "__init__.py").is_file():
        ap.error(f"--compare {args.compare}: not a source tree (no dobcert/__init__.py there)")
    res = measure(max(1, args.runs), args.compare)
    print(json.dumps(res, indent=2) if args.json else _table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
