"""The generated family of issue 23: seeded random DOB loops given as transfer functions.

Each loop is drawn from a *shape* (relative degree ν, plant zeros, nominal zeros, number of
uncertain coefficients p, controller order h, Q-filter order l and numerator degree k,
unmodeled order m) with numbers from ``numpy.random.default_rng(SEED + index)``:

* plant ``k · n(s) / d(s)``: n(s) monic with stable zeros (fixed), d(s) monic of degree
  ν + n_z with poles in the left half-plane (at most one at 0, then the controller has no
  integrator); the gain k and ``p − 1`` coefficients of d are intervals (the
  :class:`~dobcert.model.transfer.UncertainTF` family, exact in normal form), halved in
  width until a controller below stabilizes every vertex;
* nominal model: the box centre, or a reduced model keeping the slowest ν + n̄_z poles and
  the first n̄_z zeros (same high-frequency gain);
* controller C(s) in error feedback: static, PI, filtered PD, filtered PID, PID with a
  roll-off; its gains shrunk until the nominal closed loop (4)+(5) is stable (Assumption 3)
  and so is the outer loop alone at the box's vertices;
* Q(σ) = c(σ)/a(σ) with a Hurwitz and Q(0) = 1; unmodeled 1/(σ + 1) or 1/(σ² + 2ζσ + 1);
* τ̄_v rescaled until the sampled exact lower edge of the stable τ_q set lies well inside
  [1e-3, 10] (a fixed τ̄_v where the issue gave one).

A loop has two twins. ``from_control`` builds it from the transfer functions (controller and
unmodeled dynamics in controllable canonical form). The TOML file gives the same transfer
functions in a different state-space realization (a seeded similarity transform of the
controller and the unmodeled dynamics), as an engineer's own state-space model would be: the
twins have the same spectra, not the same matrices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Seed of the family (loop i uses SEED + i).
SEED = 2312

#: Above this many sampled plants (2^p vertices + 17), the generator checks the edge on a seeded subset.
FULL_CHECK_PLANTS = 40

#: Lower and upper end of the τ_q range of the main job the family is measured on.
TAU_LO, TAU_HI = 1e-3, 10.0


@dataclass(frozen=True)
class Shape:
    """The dimensions of one family loop (closed-loop order h + n + n̄_z + 2l + m, n = ν + n_z)."""

    name: str
    nu: int
    nz: int
    nzb: int
    p: int
    h: int
    l: int
    k: int
    m: int
    tau_max: float | None = None   # fixed τ̄_v (else calibrated)
    note: str = ""

    def __post_init__(self) -> None:
        n = self.nu + self.nz
        if not (1 <= self.nu <= 3 and 0 <= self.nzb <= self.nz and 2 <= self.p <= n + 1 and self.l - self.k >= self.nu
                and self.l <= 4 and self.m in (1, 2)):
            raise ValueError(f"bad shape {self}")
        if not 8 <= self.n_states <= 30:
            raise ValueError(f"{self.name}: {self.n_states} closed-loop states, outside 8..30")

    @property
    def n_states(self) -> int:
        return self.h + self.nu + self.nz + self.nzb + 2 * self.l + self.m


SHAPES = (
    Shape("f01", 1, 0, 0, 2, 1, 2, 1, 2),
    Shape("f02", 1, 1, 0, 2, 1, 2, 0, 1),
    Shape("f03", 1, 1, 1, 3, 2, 2, 1, 1),
    Shape("f04", 1, 2, 0, 3, 0, 3, 2, 2),
    Shape("f05", 1, 2, 2, 4, 1, 1, 0, 2),
    Shape("f06", 1, 3, 3, 5, 2, 3, 1, 1),
    Shape("f07", 1, 4, 0, 6, 1, 4, 3, 2),
    Shape("f08", 1, 5, 5, 7, 2, 2, 0, 2),
    Shape("f09", 1, 8, 0, 10, 1, 2, 1, 1),
    Shape("f10", 1, 9, 9, 10, 2, 3, 0, 2),
    Shape("f11", 2, 0, 0, 2, 0, 2, 0, 2),
    Shape("f12", 2, 0, 0, 3, 2, 2, 0, 2),
    Shape("f13", 2, 1, 0, 3, 1, 3, 1, 1),
    Shape("f14", 2, 1, 1, 4, 2, 3, 0, 2),
    Shape("f15", 2, 2, 1, 5, 1, 3, 0, 2, tau_max=0.01,
          note="issue 23's first loop: 5 parameters, 14 states, nu = 2 with zeros, filtered PD, third-order Q, "
               "second-order actuator, tau_v_max = 0.01"),
    Shape("f16", 2, 2, 2, 4, 2, 4, 2, 1),
    Shape("f17", 2, 3, 0, 6, 1, 2, 0, 2),
    Shape("f18", 2, 4, 4, 7, 2, 4, 1, 2),
    Shape("f19", 2, 6, 0, 9, 1, 2, 0, 2, note="issue 23: 9 parameters, 15 states"),
    Shape("f20", 2, 7, 7, 10, 3, 4, 2, 2),
    Shape("f21", 3, 0, 0, 2, 1, 3, 0, 1),
    Shape("f22", 3, 0, 0, 4, 2, 3, 0, 2),
    Shape("f23", 3, 1, 0, 3, 0, 4, 1, 2),
    Shape("f24", 3, 1, 1, 5, 2, 4, 0, 1),
    Shape("f25", 3, 2, 0, 6, 1, 3, 0, 2),
    Shape("f26", 3, 2, 2, 4, 3, 4, 1, 2),
    Shape("f27", 3, 3, 3, 7, 2, 3, 0, 2),
    Shape("f28", 3, 5, 0, 9, 1, 4, 0, 1),
    Shape("f29", 3, 6, 6, 8, 3, 4, 1, 2),
    Shape("f30", 3, 7, 7, 2, 3, 4, 0, 2, note="issue 23: 2 parameters, 30 states"),
    Shape("f31", 1, 0, 0, 2, 2, 2, 0, 2),
    Shape("f32", 2, 1, 0, 2, 2, 2, 0, 1),
    Shape("f33", 1, 1, 0, 2, 0, 3, 1, 1),
    Shape("f34", 2, 5, 5, 8, 1, 3, 1, 1),
)


def _roots(rng: np.random.Generator, count: int, lo: float, hi: float) -> list[complex]:
    """``count`` stable roots (real or conjugate pairs) with −Re in [lo, hi]."""
    out: list[complex] = []
    while len(out) < count:
        if count - len(out) >= 2 and rng.random() < 0.4:
            re, im = -rng.uniform(lo, hi), rng.uniform(0.3, 1.5) * hi
            out += [complex(re, im), complex(re, -im)]
        else:
            out.append(complex(-rng.uniform(lo, hi), 0.0))
    return out


def _poly(roots) -> list[float]:
    """Monic polynomial (highest power first) of ``roots``, real, rounded to 6 significant digits."""
    c = np.real(np.poly(np.asarray(roots, dtype=complex))) if len(roots) else np.ones(1)
    return [float(f"{x:.6g}") if x != 0 else 0.0 for x in c]


def _slowest(roots: list[complex], count: int) -> list[complex]:
    """The ``count`` roots nearest the origin, conjugate pairs kept together (a split pair becomes one real root)."""
    out: list[complex] = []
    for r in sorted((r for r in roots if r.imag >= 0), key=abs):
        if len(out) == count:
            break
        if r.imag > 0:
            out += [r, r.conjugate()] if count - len(out) >= 2 else [complex(r.real, 0.0)]
        else:
            out.append(r)
    return out


def _hurwitz(coeffs: list[float], margin: float = 1e-3) -> bool:
    r = np.roots(coeffs)
    return bool(r.size == 0 or r.real.max() < -margin)


def _controller(rng: np.random.Generator, h: int, integrating_plant: bool) -> tuple[list[float], list[float]]:
    """C(s) = num/den of order h: static, PI / filtered PD, filtered PID / PD with a second-order filter, + roll-off."""
    kp, ki, kd = rng.uniform(0.5, 3.0), rng.uniform(0.2, 1.5), rng.uniform(0.05, 0.5)
    tf, tr = rng.uniform(0.02, 0.1), rng.uniform(0.01, 0.05)
    P = np.polynomial.polynomial
    if h == 0:
        num, den = [kp], [1.0]
    elif integrating_plant or h == 1 and rng.random() < 0.5:
        num = list(P.polyadd([kp], [0.0, kd]))[::-1]        # (kd s + kp) / (tf s + 1)^h
        den = list(P.polypow([1.0, tf], h))[::-1]
    else:
        if h == 1:
            num, den = [kp, ki], [1.0, 0.0]                  # PI
        else:                                                # filtered PID, roll-off for h = 3
            num = [kp * tf + kd, kp + ki * tf, ki]
            den = [tf, 1.0, 0.0]
            if h == 3:
                den = list(np.polymul(den, [tr, 1.0]))
    return [float(x) for x in num], [float(x) for x in den]


def _nominal_stable(nn: list[float], nd: list[float], cn: list[float], cd: list[float]) -> bool:
    """Assumption 3 on the transfer functions: den_n·den_c + num_n·num_c Hurwitz."""
    return _hurwitz(list(np.polyadd(np.polymul(nd, cd), np.polymul(nn, cn))))


def _similarity(rng: np.random.Generator, n: int) -> np.ndarray:
    """A well-conditioned T: a rotation times scales in [0.5, 2] (condition number at most 4)."""
    Qm, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return Qm * rng.uniform(0.5, 2.0, n)


def _vertex_dens(pden: list, limit: int = 128) -> list[list[float]]:
    """Denominators at the box's vertices (all up to ``limit``, else an even stride through them; gain aside)."""
    import itertools

    slots = [i for i, c in enumerate(pden) if isinstance(c, list)]
    corners = list(itertools.product((0, 1), repeat=len(slots)))
    corners = corners if len(corners) <= limit else corners[::math.ceil(len(corners) / limit)]
    out = []
    for c in corners:
        d = [x if not isinstance(x, list) else 0.0 for x in pden]
        for i, j in zip(slots, c):
            d[i] = pden[i][j]
        out.append(d)
    return out


def draw(shape: Shape, seed: int) -> dict:
    """The transfer functions of one loop (τ̄_v not yet calibrated), or ValueError if the draw is unusable.

    The controller's gains are shrunk until the nominal loop (4)+(5) and the outer loop alone
    at the box's vertices (both gain ends) are stable: a loop must be the latter to stay
    stable at large τ_q.
    """
    rng = np.random.default_rng(seed)
    n = shape.nu + shape.nz
    integrating = shape.h != 1 and rng.random() < 0.3
    zeros = _roots(rng, shape.nz, 0.5, 5.0)
    poles = _roots(rng, n - int(integrating), 0.3, 4.0) + ([0j] if integrating else [])
    g0 = float(f"{rng.uniform(0.5, 3.0):.4g}")
    zpoly = _poly(zeros)
    den = _poly(poles)
    wg = rng.uniform(0.15, 0.5)
    klo, khi = float(f"{g0 * (1 - wg):.4g}"), float(f"{g0 * (1 + wg):.4g}")
    num = [[c * klo, c * khi] if i else [klo, khi] for i, c in enumerate(zpoly)]
    slots = rng.choice(np.arange(1, n + 1), size=shape.p - 1, replace=False)
    widths = {int(i): rng.uniform(0.05, 0.25) * max(abs(den[i]), 0.2) for i in slots}
    if shape.nzb == shape.nz:
        nn, nd = [g0 * c for c in zpoly], den
    else:
        nn = [g0 * c for c in _poly(zeros[:shape.nzb])]
        nd = _poly(_slowest(poles, shape.nu + shape.nzb))
    cn0, cd = _controller(rng, shape.h, integrating)
    for scale in (1.0, 0.5, 0.25, 0.125, 0.0625):     # narrower coefficient intervals until a controller exists
        pden: list = list(den)
        for i, w in widths.items():
            pden[i] = [float(f"{den[i] - scale * w:.4g}"), float(f"{den[i] + scale * w:.4g}")]
        vdens, cn = _vertex_dens(pden), cn0
        for _ in range(40):
            if _nominal_stable(nn, nd, cn, cd) and all(_nominal_stable([k * c for c in zpoly], d, cn, cd)
                                                       for d in vdens for k in (klo, khi)):
                break
            cn = [0.6 * c for c in cn]
        else:
            continue
        break
    else:
        raise ValueError("no controller stabilizes the nominal loop and the box's vertices")
    a = _poly(_roots(rng, shape.l, 0.5, 3.0))[::-1][:-1]            # a_0 .. a_(l-1) of Q's monic denominator
    c = [a[0]] + [float(f"{a[i] * rng.uniform(0.0, 0.5):.4g}") for i in range(1, shape.k + 1)]
    zeta = float(f"{rng.uniform(0.4, 1.0):.3g}")
    um_den = [1.0, 1.0] if shape.m == 1 else [1.0, 2 * zeta, 1.0]
    Tc = _similarity(rng, shape.h).tolist() if shape.h else []
    Tv = _similarity(rng, shape.m).tolist()
    return {"name": shape.name, "note": shape.note, "seed": seed,
            "plant": {"num": num, "den": pden}, "nominal": {"num": nn, "den": nd},
            "controller": {"num": cn, "den": cd},
            "qfilter": {"num": c[::-1], "den": [1.0] + a[::-1]},
            "unmodeled": {"num": [1.0], "den": um_den},
            "toml_similarity": {"controller": Tc, "unmodeled": Tv},
            "tau_max": shape.tau_max if shape.tau_max is not None else 0.01}


def _lower_edge(loop, tau_v_max: float, plants, *, fast: bool) -> float | None:
    """Lower end of the sampled stable τ_q set, or None unless that set reaches the range's top.

    The family's loops are stable at large τ_q (the DOB slow: the outer loop alone, stable
    over the box) and lose stability below an edge that τ̄_v moves; a loop unstable at the
    top of the range is redrawn.
    """
    from dobcert.references.sampled import sampled_stability

    kw = {"n_random": 2, "n_tau_v": 6, "n_grid": 30, "rtol": 1e-2} if fast else {}
    rng = (1e-5, 1e3) if fast else (TAU_LO, TAU_HI)
    s = sampled_stability(loop, rng, tau_v_max=tau_v_max, plants=plants, **kw)
    if not s.stable_intervals or s.stable_intervals[-1][1] < rng[1]:
        return None
    return s.stable_intervals[0][0]


def calibrate(spec: dict, build, rng: np.random.Generator, fixed: bool) -> dict | None:
    """``spec`` with τ̄_v set so the sampled lower edge lies in [3e-3, 3] (log-uniform target); None if it cannot."""
    from dobcert.references.sampled import plant_samples

    loop = build(spec)
    pts = plant_samples(loop, n_random=4, seed=1)
    sub = pts if len(pts) <= 40 else [pts[i] for i in sorted(rng.choice(len(pts), 40, replace=False))]
    tau = spec["tau_max"]
    if not fixed:
        target = math.exp(rng.uniform(math.log(3e-3), math.log(1.0)))
        for _ in range(6):
            e = _lower_edge(loop, tau, sub, fast=True)
            if e is None:
                return None
            if abs(math.log(e / target)) < 0.3:
                break
            tau = min(max(tau * min(max(target / e, 1e-3), 1e3), 1e-6), 1e2)
        tau = float(f"{tau:.3g}")
    spec = dict(spec, tau_max=tau)
    full = len(pts) <= FULL_CHECK_PLANTS
    e = _lower_edge(build(spec), tau, None if full else sub, fast=False)
    if e is None or not (1.5 * TAU_LO <= e <= TAU_HI / 1.5):
        return None
    spec["sampled_lower_edge"] = e
    spec["sampled_lower_edge_plants"] = "all (vertices, 16 random, actual)" if full else f"{len(sub)} of them"
    return spec
