"""Physical parameters against the coefficient box (issue 25): answers and cost in one run.

For each loop in physical parameters (``dobcert.examples.dc_motor``, ``two_mass``) the
main job (``dobcert.bisect``) runs twice in the same process:

* **physical**: over the physical box, certified through the enclosures of a partition of
  the physical box (:mod:`dobcert.model.physical`);
* **coefficient**: over the coefficient box a user gets by dividing by the leading
  coefficient, i.e. the interval hull of (g, F1, F2) over the physical box. It is computed
  tightly here (the union of the rigorous enclosures of a 3^p grid of sub-boxes, each itself a hull over a grid of cells, so a
  sound hull at most a few ulps wider than the exact one), not as one wide enclosure.

Printed: certified and sampled τ_q sets of both, the physical certified lower end over
the physical sampled lower end, and the wall-time ratio physical / coefficient.

Usage::

    python benchmarks/physical.py [--loops dc_motor two_mass] [--json FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import time

import numpy as np

import dobcert
from dobcert.model.physical import coefficient_loop
from dobcert.model.plant import PlantBox

SETTINGS = {"dc_motor": {"tau_q_range": (0.02, 0.2), "rtol": 0.002},
            "two_mass": {"tau_q_range": (0.005, 0.5), "rtol": 0.01}}


def coefficient_box(loop, n: int = 3):
    """The loop with the (tight, sound) interval hull of the physical plant's image as its box."""
    plant = loop.plant
    grids = [np.linspace(p.lo, p.hi, n + 1) for p in plant.declared]
    lo = hi = None
    for cell in itertools.product(*(range(n) for _ in grids)):
        box = {p.name: (float(g[i]), float(g[i + 1])) for p, g, i in zip(plant.declared, grids, cell)}
        e = plant.enclosure(box)
        arr = np.concatenate([e.g, e.F1, e.F2, e.G])
        lo = arr[:, 0] if lo is None else np.minimum(lo, arr[:, 0])
        hi = arr[:, 1] if hi is None else np.maximum(hi, arr[:, 1])
    nz, nu = plant.nz, plant.nu
    iv = [float(a) if a == b else (float(a), float(b)) for a, b in zip(lo, hi)]
    box = PlantBox(nu=nu, g=iv[0], F1=iv[1:1 + nz], F2=iv[1 + nz:1 + nz + nu], G=iv[1 + nz + nu:],  # type: ignore[arg-type]
                   S=plant.S)
    return dataclasses.replace(coefficient_loop(loop), plant=box, actual=None, name=f"{loop.name}, coefficient box")


def run(name: str) -> dict:
    loop = dobcert.examples.PHYSICAL[name]()
    kw = SETTINGS[name]
    out = {"loop": loop.name, **{k: list(v) if isinstance(v, tuple) else v for k, v in kw.items()}}
    for label, lp in (("physical", loop), ("coefficient", coefficient_box(loop))):
        t0 = time.perf_counter()
        res = dobcert.bisect(lp, **kw)
        wall = time.perf_counter() - t0
        out[label] = {"certified": [list(i) for i in res.intervals],
                      "sampled": [list(i) for i in res.comparison.sampled_stable], "wall_time": wall,
                      "box": [(p.name, p.lo, p.hi) for p in lp.plant.parameters]}
        print(f"{name:9s} {label:11s} certified {res.intervals}  sampled {res.comparison.sampled_stable}  "
              f"{wall:.1f} s", flush=True)
    p, c = out["physical"], out["coefficient"]
    if p["certified"] and p["sampled"]:
        out["physical_lower_over_sampled"] = p["certified"][0][0] / p["sampled"][0][0]
    out["cost_ratio"] = p["wall_time"] / c["wall_time"]
    print(f"{name:9s} physical lower / physical sampled lower = {out.get('physical_lower_over_sampled')}, "
          f"cost physical / coefficient = {out['cost_ratio']:.2f}", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loops", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()
    results = [run(n) for n in args.loops]
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main()
