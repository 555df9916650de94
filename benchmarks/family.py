"""Issue 23's generated family: loops nobody tuned for, kept as configs, and the main job's cost on each.

Usage::

    python benchmarks/family.py generate [--resume] # (re)write benchmarks/family/*.toml and specs.json
    python benchmarks/family.py check               # every TOML twin has the spectra of its from_control twin
    python benchmarks/family.py run [--loops f01 f15 ...] [--cap 150] [--twin] [--out FILE]
    python benchmarks/family.py table FILE [FILE2]  # the markdown table of a run (before/after with two)
    python benchmarks/family.py twin NAME [bisect options]   # the from_control twin's main job, JSON
    python benchmarks/family.py sampled [--loops ...]  # the sampled analysis of both twins: time, mpmath fallbacks

The loops (:mod:`family_gen`: seed ``SEED``, 34 generated shapes plus the README's DC motor)
span p = 2 … 10 uncertain coefficients, 8 … 30 closed-loop states, ν = 1, 2, 3, with and
without zero dynamics, Q orders 1 … 4, first- and second-order unmodeled dynamics, and a
τ̄_v that puts the sampled exact lower edge inside [1e-3, 10]. Each is kept twice:
``family/NAME.toml`` (read by ``dobcert bisect``) and its transfer functions in
``family/specs.json``, from which :func:`build` makes the same loop through
``dobcert.from_control``.

``run`` starts ``dobcert bisect CONFIG --tau-min 0.001 --tau-max 10 --json`` per loop (a
subprocess, default options, a wall cap after which the loop counts as *did not finish*)
and records the wall time, ``timing.certify``, ``timing.sampled``, ``timing.analytic``,
solves, refusals (inconclusive cells), partitioned cells, and the certified against the
sampled lower edge. ``--twin`` also runs the from_control twin the same way (``twin``).
Nothing here is asserted; the numbers are for ``benchmarks/README.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FAMILY = HERE / "family"
SPECS = FAMILY / "specs.json"
#: The dobcert source tree the main jobs run on (``run --code DIR``: e.g. an export of main, for a before/after).
CODE = Path(os.environ.get("FAMILY_CODE", ROOT))
sys.path[:0] = [str(CODE), str(HERE)]

from family_gen import SEED, SHAPES, TAU_HI, TAU_LO, calibrate, draw  # noqa: E402


def motor_toml() -> str:
    """The README's DC motor ("Your own loop", ``my_motor.toml``), word for word: the motor's TOML twin."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("```toml", text.index("Save as\n`my_motor.toml`")) + len("```toml\n")
    return text[start:text.index("```", start)]


MOTOR_SPEC = {"name": "motor", "note": "README's DC motor with PID; TOML twin = the README's file",
              "plant": {"num": [[1.0, 4.0]], "den": [1.0, [2.0, 3.0], 0.0]},
              "nominal": {"num": [1.0], "den": [1.0, 3.0, 0.0]},
              "controller": {"pid": [3.0, 0.5, 0.3, 0.05]},
              "qfilter": {"num": [1.0], "den": [1.0, 2.0, 1.0]},
              "unmodeled": {"num": [1.0], "den": [1.0, 2.0, 1.0]}, "tau_max": 0.02}


def build(spec: dict):
    """The loop of ``spec`` through ``dobcert.from_control`` (controller and unmodeled in companion form)."""
    import control

    import dobcert
    from dobcert.model.transfer import UncertainTF

    tf = lambda d: control.tf(d["num"], d["den"])  # noqa: E731
    c = spec["controller"]
    if "pid" in c:
        s = control.tf("s")
        kp, ki, kd, tfilt = c["pid"]
        ctrl = kp + ki / s + kd * s / (tfilt * s + 1)
    else:
        ctrl = tf(c)
    return dobcert.from_control(UncertainTF(num=spec["plant"]["num"], den=spec["plant"]["den"]), tf(spec["nominal"]),
                                ctrl, tf(spec["qfilter"]), tf(spec["unmodeled"]), tau_max=spec["tau_max"],
                                name=f"family {spec['name']}")


def toml_twin(spec: dict):
    """The same loop with the controller and the unmodeled dynamics in the spec's other realization."""
    from dobcert.model.loop import Controller, Unmodeled

    loop = build(spec)
    Tc, Tv = (np.array(x, dtype=float) for x in (spec["toml_similarity"]["controller"],
                                                  spec["toml_similarity"]["unmodeled"]))
    ct, um = loop.controller, loop.unmodeled
    if ct.h:
        Ti = np.linalg.inv(Tc)
        ct = Controller(A=Tc @ ct.A @ Ti, B=Tc @ ct.B, C=ct.C @ Ti, E=Tc @ ct.E, D=ct.D, H=ct.H)
    Ti = np.linalg.inv(Tv)
    um = Unmodeled(A=Tv @ um.A @ Ti, B=Tv @ um.B, C=um.C @ Ti, tau_max=um.tau_max)
    return replace(loop, controller=ct, unmodeled=um)


def load_specs(path: Path = SPECS) -> dict[str, dict]:
    return {s["name"]: s for s in json.loads(path.read_text())}


def generate(args) -> int:
    """Draw, calibrate and write every loop (about a minute per dozen loops)."""
    FAMILY.mkdir(exist_ok=True)
    out = Path(args.specs) if args.specs else SPECS
    done: dict[str, dict] = {}
    for f in [SPECS, *map(Path, args.merge)] if args.resume else []:
        if f.exists():
            done.update(load_specs(f))
    specs = []
    for i, shape in enumerate(SHAPES):
        if shape.name in done and (FAMILY / f"{shape.name}.toml").exists():
            specs.append(done[shape.name])
            continue
        if args.only and shape.name not in args.only:
            continue
        t0 = time.perf_counter()
        for attempt in range(40):
            seed = SEED + 1000 * i + attempt
            try:
                spec = draw(shape, seed)
                spec = calibrate(spec, build, np.random.default_rng(seed), shape.tau_max is not None)
            except Exception as exc:  # noqa: BLE001 - a rejected draw (ModelError, no stable nominal loop)
                print(f"  {shape.name} seed {seed}: {type(exc).__name__}: {str(exc)[:100]}", file=sys.stderr)
                continue
            if spec is None:
                print(f"  {shape.name} seed {seed}: no sampled edge inside the range", file=sys.stderr)
                continue
            try:   # a draw whose TOML form would break the config file's limits (units) is rejected too
                toml_text = toml_twin(spec).to_toml()
            except Exception as exc:  # noqa: BLE001 - ModelError: a magnitude beyond a config file's limit
                print(f"  {shape.name} seed {seed}: no TOML form: {str(exc)[:100]}", file=sys.stderr)
                continue
            break
        else:
            raise SystemExit(f"{shape.name}: no admissible draw")
        loop = toml_twin(spec)
        spec.update(p=len(loop.plant.parameters), n_states=loop.n_states, nu=shape.nu, nz=shape.nz, nzb=shape.nzb,
                    h=shape.h, l=shape.l, k=shape.k, m=shape.m)
        (FAMILY / f"{shape.name}.toml").write_text(f"# issue 23 family, {shape.name}: generated by benchmarks/family.py "
                                                   f"(seed {seed}); {shape.note or 'random shape'}\n"
                                                   + toml_text)
        specs.append(spec)
        out.write_text(json.dumps(specs, indent=1) + "\n")   # after every loop, so that --resume can go on
        print(f"{shape.name}: p={spec['p']} N={spec['n_states']} nu={shape.nu} tau_max={spec['tau_max']:g} "
              f"edge={spec['sampled_lower_edge']:.4g} ({time.perf_counter() - t0:.1f} s)", flush=True)
    if args.only:
        return 0
    (FAMILY / "motor.toml").write_text(motor_toml())
    motor = build(MOTOR_SPEC)
    specs.append(dict(MOTOR_SPEC, p=len(motor.plant.parameters), n_states=motor.n_states, nu=2, nz=0, nzb=0, h=2,
                      l=2, k=0, m=2))
    SPECS.write_text(json.dumps(specs, indent=1) + "\n")
    return 0


def check(args) -> int:
    """Each TOML file loads to a loop with the spectra of its from_control twin (a few sample points)."""
    import dobcert
    from dobcert.core.spectra import spectral_abscissa

    bad = 0
    for name, spec in load_specs().items():
        a, b = dobcert.load(FAMILY / f"{name}.toml"), build(spec)
        for frac in (0.0, 0.5, 1.0):
            pa = a.plant.point_from_fraction({p.name: frac for p in a.plant.parameters})
            for tq in (TAU_LO, 0.1, TAU_HI):
                sa = spectral_abscissa(dobcert.closed_loop(a, tq, a.tau_v_max, pa))
                sb = spectral_abscissa(dobcert.closed_loop(b, tq, b.tau_v_max, pa))
                if (sa < 0) != (sb < 0) or not math.isclose(sa, sb, rel_tol=1e-6, abs_tol=1e-8):
                    print(f"{name}: tau_q={tq} frac={frac}: TOML {sa:.6g}, from_control {sb:.6g}")
                    bad += 1
    print("twins agree" if not bad else f"{bad} disagreements")
    return 1 if bad else 0


def sampled(args) -> int:
    """The sampled exact analysis of both twins: time, extended-precision recomputations, intervals."""
    import dobcert
    from dobcert.references.sampled import sampled_stability

    specs = load_specs()
    out = {}
    for name in args.loops or list(specs):
        row = {}
        for label, loop in (("toml", dobcert.load(FAMILY / f"{name}.toml")), ("from_control", build(specs[name]))):
            t0 = time.perf_counter()
            s = sampled_stability(loop, (TAU_LO, TAU_HI))
            row[label] = {"time": time.perf_counter() - t0, "n_spectra": s.n_spectra, "n_extended": s.n_extended,
                          "n_marginal": s.n_marginal, "n_lyapunov": getattr(s, "n_lyapunov", None),   # None before
                          "intervals": [list(iv) for iv in s.stable_intervals]}
        a, b = row["toml"], row["from_control"]
        same = len(a["intervals"]) == len(b["intervals"]) and np.allclose(a["intervals"], b["intervals"], rtol=2e-3)
        row["same_intervals"] = bool(same)
        print(f"{name}: TOML {a['time']:.2f} s ({a['n_extended']} extended), from_control {b['time']:.2f} s "
              f"({b['n_extended']} extended), ratio {b['time'] / a['time']:.2f}, same intervals: {same}", flush=True)
        out[name] = row
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    return 0


def twin(args) -> int:
    """The from_control twin's main job, as ``dobcert bisect --json`` prints it."""
    import dobcert
    from dobcert.core.serial import jsonable

    loop = build(load_specs()[args.name])
    t0 = time.perf_counter()
    res = dobcert.bisect(loop, (args.tau_min, args.tau_max))
    d = res.to_dict()
    d["twin_wall_in_process"] = time.perf_counter() - t0
    print(json.dumps(jsonable(d)))
    return 0


def _edge(intervals) -> float | None:
    return intervals[0][0] if intervals else None


def _children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far: the main job's own
    cost, whatever else the shared machine runs (wall times under load are several times it)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _measure(cmd: list[str], cap: float, code: Path) -> dict:
    t0 = time.perf_counter()
    c0 = _children_cpu()
    env = dict(os.environ, PYTHONPATH=str(code), FAMILY_CODE=str(code))
    try:
        p = subprocess.run(["nice", "-n", "5", *cmd], capture_output=True, text=True, timeout=cap, env=env, cwd=code)
    except subprocess.TimeoutExpired:
        return {"finished": False, "wall": time.perf_counter() - t0, "outcome": f"did not finish ({cap:g} s cap)",
                "cap": cap, "load_average": os.getloadavg()[0]}
    wall = time.perf_counter() - t0
    cpu = _children_cpu() - c0
    try:
        d = json.loads(p.stdout)
    except json.JSONDecodeError:
        return {"finished": False, "wall": wall, "outcome": f"exit {p.returncode}: {p.stderr.strip()[-200:]}"}
    t = d["timing"]
    counts = d["status_counts"]
    cert, samp = _edge(d["certified"]), _edge(d["sampled_stable"])
    return {"finished": bool(d["finished"]), "wall": wall, "cpu": cpu, "cap": cap, "exit": p.returncode, "outcome": d["stop_reason"],
            "certify": t["certify"], "sampled": t["sampled"], "analytic": t["analytic"], "compile": t["compile"],
            "ratio": t["certify"] / t["sampled"] if t["sampled"] else None,
            "solves": d["n_solves"], "refusals": counts.get("inconclusive", 0), "refuted": counts.get("refuted", 0),
            "certified_cells": counts.get("certified", 0), "partitioned": d["n_partitioned"],
            "partition_solves": d.get("n_partition_solves"),
            "certified": d["certified"], "sampled_stable": d["sampled_stable"],
            "certified_lower": cert, "sampled_lower": samp,
            "edge_ratio": cert / samp if cert is not None and samp else None, "load_average": os.getloadavg()[0]}


def _shape_of(name: str, specs: dict) -> dict:
    """p, N, ν, ... of a loop: from specs.json, else read off its TOML file."""
    if name in specs:
        return {k: specs[name].get(k) for k in ("p", "n_states", "nu", "nz", "nzb", "h", "l", "k", "m", "tau_max")}
    import dobcert

    loop = dobcert.load(FAMILY / f"{name}.toml")
    return {"p": len(loop.plant.parameters), "n_states": loop.n_states, "nu": loop.plant.nu, "nz": loop.plant.nz,
            "h": loop.controller.h, "l": loop.qfilter.order, "m": loop.unmodeled.m, "tau_max": loop.tau_v_max}


def run(args) -> int:
    specs = load_specs() if SPECS.exists() else {}
    names = args.loops or list(specs)
    out = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cap": args.cap, "host_cpus": os.cpu_count(),
           "code": str(args.code), "load_average": os.getloadavg()[0], "loops": {}}
    if args.append and args.out and Path(args.out).exists():   # continue a run: keep its loops, redo none of them
        out = json.loads(Path(args.out).read_text())
        names = [n for n in names if n not in out["loops"]]
    for name in names:
        cfg = FAMILY / f"{name}.toml"
        row = _shape_of(name, specs)
        row["toml"] = _measure([sys.executable, "-m", "dobcert", "bisect", str(cfg), "--tau-min", str(TAU_LO),
                                "--tau-max", str(TAU_HI), "--json"], args.cap, Path(args.code))
        if args.twin:
            row["from_control"] = _measure([sys.executable, str(Path(__file__)), "twin", name], args.cap,
                                        Path(args.code))
        out["loops"][name] = row
        r = row["toml"]
        print(f"{name}: p={row['p']} N={row['n_states']} {r['outcome']} wall={r['wall']:.1f} s cpu={r.get('cpu', 0):.1f} s "
              f"certify/sampled={_fmt(r.get('ratio'))} analytic={_fmt(r.get('analytic'))} solves={r.get('solves')}"
              + (f" twin wall={row['from_control']['wall']:.1f} s" if args.twin else ""), flush=True)
        if args.out:
            Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    return 0


def _fmt(x, digits: int = 3) -> str:
    if x is None:
        return "–"
    return f"{x:.{digits}g}"


def _stats(values: list[float]) -> str:
    if not values:
        return "–"
    return f"{min(values):.3g} / {statistics.median(values):.3g} / {max(values):.3g}"


def _summary(run: dict) -> str:
    rows = run["loops"].values()
    done = [r["toml"] for r in rows if r["toml"]["finished"]]
    ratios = [r["ratio"] for r in done if r.get("ratio") is not None]
    analytic = [r["analytic"] for r in rows if r["toml"].get("analytic") is not None for r in [r["toml"]]]
    cpu = [r["cpu"] for r in done if "cpu" in r]
    return (f"{len(done)} of {len(run['loops'])} main jobs finished within {run['cap']:g} s wall"
            + (f" ({sum(c <= 120 for c in cpu)} within 120 s of CPU)" if cpu else "") + "; "
            f"certify/sampled over the finished ones (min / median / max): {_stats(ratios)}; "
            f"timing.analytic (min / median / max): {_stats(analytic)} s")


def table(args) -> int:
    runs = [json.loads(Path(f).read_text()) for f in args.files]
    labels = ["before", "after"][:len(runs)] if len(runs) > 1 else [""]
    head = ["loop", "p", "N", "ν", "n_z"]
    for lab in labels:
        sfx = f" {lab}" if lab else ""
        head += [f"wall{sfx}", f"CPU{sfx}", f"certify/sampled{sfx}", f"analytic{sfx}", f"solves{sfx}", f"refusals{sfx}",
                 f"partitioned (sub-box solves){sfx}", f"certified / sampled lower edge{sfx}"]
    twin = any("from_control" in r for run in runs for r in run["loops"].values())
    if twin:
        head += ["from_control / TOML wall"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, r0 in runs[0]["loops"].items():
        cells = [name, str(r0["p"]), str(r0["n_states"]), str(r0["nu"]), str(r0["nz"])]
        for run in runs:
            r = run["loops"].get(name, {}).get("toml")
            if r is None:
                cells += ["–"] * 8
            elif "certify" not in r:
                cells += [r["outcome"]] + ["–"] * 7
            else:
                mark = "" if r["finished"] else f" ({r['outcome']})"
                edge = (f"{_fmt(r['certified_lower'], 4)} / {_fmt(r['sampled_lower'], 4)}"
                        + (f" ({r['edge_ratio']:.4f})" if r.get("edge_ratio") else ""))
                cells += [f"{r['wall']:.1f} s{mark}", f"{r['cpu']:.1f} s" if "cpu" in r else "–", _fmt(r["ratio"]), f"{r['analytic']:.2f} s", str(r["solves"]),
                          str(r["refusals"]), str(r["partitioned"])
                          + (f" ({r['partition_solves']})" if r.get("partition_solves") is not None else ""), edge]
        if twin:
            rr = runs[-1]["loops"].get(name, {})
            a, b = rr.get("toml"), rr.get("from_control")
            cells.append(f"{b['wall'] / a['wall']:.2f}" if a and b and a["finished"] and b["finished"] else "–")
        lines.append("| " + " | ".join(cells) + " |")
    print("\n".join(lines))
    for lab, run in zip(labels, runs):
        print(f"\n{lab or 'run'} ({run['date']}): {_summary(run)}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    gen = sub.add_parser("generate")
    gen.add_argument("--resume", action="store_true", help="keep the loops specs.json (and --merge files) already have")
    gen.add_argument("--only", nargs="+", help="generate only these shapes (with --specs: a partial file)")
    gen.add_argument("--specs", help="write the specs here instead of family/specs.json")
    gen.add_argument("--merge", nargs="*", default=[], help="with --resume: more specs files to keep loops from")
    gen.set_defaults(fn=generate)
    sub.add_parser("check").set_defaults(fn=check)
    r = sub.add_parser("run")
    r.add_argument("--loops", nargs="+")
    r.add_argument("--cap", type=float, default=150.0, help="wall cap per main job, seconds (default 150)")
    r.add_argument("--twin", action="store_true", help="also run each from_control twin")
    r.add_argument("--out", help="write the JSON here (after every loop)")
    r.add_argument("--append", action="store_true", help="add to --out, skipping the loops it already has")
    r.add_argument("--code", default=str(CODE), help="the dobcert source tree to run (default: this one)")
    r.set_defaults(fn=run)
    sp = sub.add_parser("sampled")
    sp.add_argument("--loops", nargs="+")
    sp.add_argument("--out")
    sp.set_defaults(fn=sampled)
    t = sub.add_parser("table")
    t.add_argument("files", nargs="+")
    t.set_defaults(fn=table)
    w = sub.add_parser("twin")
    w.add_argument("name")
    w.add_argument("--tau-min", type=float, default=TAU_LO)
    w.add_argument("--tau-max", type=float, default=TAU_HI)
    w.set_defaults(fn=twin)
    args = ap.parse_args(argv)
    return args.fn(args)


if __name__ == "__main__":
    raise SystemExit(main())
