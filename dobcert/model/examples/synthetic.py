"""Seeded random loops of any dimensions, for property tests and scaling benchmarks.

:func:`synthetic` draws every block of the class (1)–(9) from a seeded generator and
repairs the draw so that every assumption holds: S, S̄, A_v and the Q denominator are
Hurwitz by construction, −C_v A_v⁻¹ B_v = 1 by scaling C_v, and Assumption 3 (the
nominal closed loop (4)+(5) stable) by shrinking the couplings (controller gains, F̄1)
toward a block-triangular, Hurwitz limit until the loop is stable.

Examples
--------
>>> loop = synthetic(seed=1, nu=2, nz=1, nz_bar=1, h=1, l=3, k=1, m=2, n_uncertain=3)
>>> loop.n_states, len(loop.plant.parameters)
(13, 3)
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from dobcert.model.loop import Controller, DOBLoop, NominalModel, PlantBox, PlantPoint, QFilter, Unmodeled, spectral_abscissa
from dobcert.model.normal_form import nominal_closed_loop

__all__ = ["synthetic", "hurwitz_poly"]


def hurwitz_poly(rng: np.random.Generator, l: int, lo: float = 0.5, hi: float = 3.0) -> np.ndarray:
    """Coefficients a_0 … a_{l−1} of a monic Hurwitz polynomial with distinct random roots."""
    roots: list[complex] = []
    while len(roots) < l:
        if l - len(roots) >= 2 and rng.random() < 0.5:
            re, im = -rng.uniform(lo, hi), rng.uniform(0.2, hi)
            roots += [complex(re, im), complex(re, -im)]
        else:
            roots.append(complex(-rng.uniform(lo, hi), 0.0))
    coeffs = np.real(np.poly(roots))  # highest power first, monic
    return coeffs[::-1][:-1].copy()


def _hurwitz_matrix(rng: np.random.Generator, n: int) -> np.ndarray:
    if n == 0:
        return np.zeros((0, 0))
    # negative-definite symmetric part plus a skew part: xᵀAx < 0, so A is Hurwitz
    d = -rng.uniform(0.5, 3.0, n)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    K = rng.standard_normal((n, n))
    return Q @ np.diag(d) @ Q.T + 0.5 * (K - K.T)


def synthetic(seed: int, nu: int = 2, nz: int = 0, nz_bar: int = 0, h: int = 0, l: int | None = None,
              k: int = 0, m: int = 1, n_uncertain: int = 2, tau_max: float = 0.01, width: float = 0.2) -> DOBLoop:
    """A random loop satisfying every assumption of the paper.

    Parameters
    ----------
    seed : int
    nu, nz, nz_bar, h, l, k, m : int
        Relative degree, plant and nominal zero-dynamics orders, controller order,
        Q-filter order and numerator degree (``l − k ≥ ν``; ``l`` defaults to ``ν + k``),
        unmodeled-dynamics order.
    n_uncertain : int
        How many scalars of the box are intervals (g first, then entries of F2, F1, G);
        the box has ``2**n_uncertain`` vertices.
    tau_max : float
        τ̄_v.
    width : float
        Relative half-width of each interval around the nominal value.

    Returns
    -------
    DOBLoop
        With ``actual`` at a random point of the box.
    """
    rng = np.random.default_rng(seed)
    l = nu + k if l is None else l
    if l - k < nu:
        raise ValueError(f"l - k = {l - k} must be >= nu = {nu}")
    a = hurwitz_poly(rng, l)
    c = np.concatenate([[a[0]], rng.uniform(-0.5, 0.5, k) * a[1:k + 1]]) if k else np.array([a[0]])
    qf = QFilter(a=a, c=c)

    Av = _hurwitz_matrix(rng, m)
    Bv = rng.standard_normal(m)
    if m and abs(Bv).max() < 0.1:
        Bv[0] = 1.0
    Cv = rng.standard_normal(m)
    while abs(float(-Cv @ np.linalg.solve(Av, Bv))) < 0.1:  # redraw a near-zero DC gain
        Cv = rng.standard_normal(m)
    Cv = Cv / float(-Cv @ np.linalg.solve(Av, Bv))  # Assumption 2: −C_v A_v⁻¹ B_v = 1
    um = Unmodeled(A=Av, B=Bv, C=Cv, tau_max=tau_max)

    # nominal model: x-dynamics Hurwitz on their own, then couplings shrunk until (4)+(5) is stable
    g_n = float(rng.uniform(0.5, 2.0))
    F2n = -hurwitz_poly(rng, nu, 0.5, 2.0)
    Sn = _hurwitz_matrix(rng, nz_bar)
    Gn = rng.standard_normal(nz_bar)
    F1n = rng.standard_normal(nz_bar)
    Ac = _hurwitz_matrix(rng, h)
    Bc, Cc, Ec = rng.standard_normal(h), rng.standard_normal(h), rng.standard_normal(h)
    D = float(rng.uniform(0.5, 2.0))
    H = float(rng.uniform(0.5, 2.0))
    scale = 1.0
    for _ in range(60):
        nom = NominalModel(g=g_n, F1=scale * F1n, F2=F2n, G=Gn, S=Sn)
        ctl = Controller(D=scale * D, H=scale * H, A=Ac, B=Bc, C=scale * Cc, E=scale * Ec)
        probe = _Probe(nom, ctl)
        if spectral_abscissa(nominal_closed_loop(probe)[0]) < -1e-3:
            break
        scale *= 0.7

    # plant box around a perturbed nominal; zero dynamics of the plant are its own
    S = _hurwitz_matrix(rng, nz)
    G0 = rng.standard_normal(nz)
    F10 = rng.standard_normal(nz) * 0.5
    F20 = F2n + 0.2 * rng.standard_normal(nu)
    g0 = g_n * float(rng.uniform(0.8, 1.5))
    slots = [("g", 0)] + [("F2", i) for i in range(nu)] + [("F1", i) for i in range(nz)] + [("G", i) for i in range(nz)]
    uncertain = set(slots[:n_uncertain])

    def bounds(key: str, values: Iterable[float]) -> np.ndarray:
        """The (k, 2) [lo, hi] rows of a field: an interval where uncertain, else [v, v]."""
        rows = []
        for i, v in enumerate(values):
            if (key, i) in uncertain:
                d = width * max(abs(v), 0.1)
                rows.append((v - d, v + d) if key != "g" else (v * (1 - width), v * (1 + width)))
            else:
                rows.append((float(v), float(v)))
        return np.array(rows, dtype=float).reshape(len(rows), 2)

    box = PlantBox(nu=nu, g=bounds("g", [g0])[0], F2=bounds("F2", F20), F1=bounds("F1", F10), G=bounds("G", G0), S=S)
    fr = {p.name: float(rng.uniform()) for p in box.parameters}
    actual = box.point_from_fraction(fr)
    return DOBLoop(plant=box, nominal=nom, controller=ctl, qfilter=qf, unmodeled=um,
                   actual=PlantPoint(g=actual.g, F1=actual.F1, F2=actual.F2, G=actual.G),
                   name=f"synthetic seed={seed} nu={nu} nz={nz} nz_bar={nz_bar} h={h} l={l} k={k} m={m}",
                   source=f"synthetic:{seed}")


class _Probe:
    """Just enough of a loop for :func:`~dobcert.model.normal_form.nominal_closed_loop`."""

    def __init__(self, nominal: NominalModel, controller: Controller) -> None:
        self.nominal, self.controller = nominal, controller
