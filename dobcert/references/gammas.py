"""The constants γ1 … γ12 of Theorem 2 at one plant, and the plant points they are taken at.

The definitions (induced 2-norms of products of the reduced matrices (23)–(24) and the
Lyapunov matrices P_s, P_f, P_v of Theorem 2's proof, γ9 in its corrected form) are
listed in :mod:`dobcert.references.theorem2` and ``docs/theory.md`` §4.

Examples
--------
>>> import dobcert
>>> g = gammas_at(dobcert.examples.paper())
>>> round(g.gammas[2], 3), g.gammas[9]   # γ9 = 0: C_v B_v = 0 for ν = 2
(2.222, 0.0)
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Iterator, Mapping

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from dobcert.core.exceptions import ModelError
from dobcert.model.loop import DOBLoop, PlantPoint, spectral_abscissa
from dobcert.systems.realizations import reduced

__all__ = ["PointGammas", "gammas_at", "analytic_points", "spread_points"]


def _norm(a: np.ndarray) -> float:
    """Induced 2-norm (largest singular value); 0 for an empty matrix."""
    return float(np.linalg.norm(a, 2)) if a.size else 0.0


def _lyap(a: np.ndarray) -> np.ndarray:
    """P with P a + aᵀ P = −2I (a Hurwitz), symmetrised."""
    p = solve_continuous_lyapunov(a.T, -2.0 * np.eye(a.shape[0]))
    return (p + p.T) / 2


@dataclass(frozen=True, eq=False)
class PointGammas:
    """γ1 … γ12 and the Lyapunov matrices at one plant point.

    Attributes
    ----------
    plant : dict
        The plant point (``PlantPoint.to_dict()``).
    gammas : dict
        γ_i keyed 1 … 12.
    P_s, P_f, P_v : ndarray
        Solutions of P F_s + F_sᵀ P = −2I, P A_f + A_fᵀ P = −2I, P A_v + A_vᵀ P = −2I.
    """

    plant: dict
    gammas: dict
    P_s: np.ndarray
    P_f: np.ndarray
    P_v: np.ndarray


def gammas_at(loop: DOBLoop, plant: Mapping | PlantPoint | None = None, theta_sup: float = 0.0) -> PointGammas:
    """γ1 … γ12 of Theorem 2 at one plant (γ9 as corrected in docs/theory.md §4).

    Parameters
    ----------
    loop : DOBLoop
    plant : mapping or PlantPoint, optional
        Default: the actual plant (or the box centre).
    theta_sup : float
        sup_t ‖θ(t)‖, θ = [X_N; V; V̇]; 0 when y_r = d = 0. Scales γ6 and γ12.

    Returns
    -------
    PointGammas

    Raises
    ------
    ModelError
        If A_f (24) is not Hurwitz at this plant (Lemma 1 fails: Theorem 2 does not apply),
        or F_s (23) is not Hurwitz.

    Examples
    --------
    >>> import dobcert
    >>> pg = gammas_at(dobcert.examples.paper())
    >>> pg.gammas[9], pg.gammas[10], pg.gammas[11]    # C B = 0 and C_ξ B_ξ = 0: structurally zero
    (0.0, 0.0, 0.0)
    """
    pt = loop.point(plant)
    r = reduced(loop, pt)
    for name, a, eq in (("A_f", r.A_f, "(24)"), ("F_s", r.F_s, "(23)")):
        alpha = spectral_abscissa(a)
        if not alpha < 0:
            raise ModelError("plant", f"{name} {eq} is not Hurwitz at g = {pt.g:g} (spectral abscissa {alpha:.3g}); "
                                      "Theorem 2 does not apply (see Lemma 1: dobcert af)")
    P_s, P_f, P_v = _lyap(r.F_s), _lyap(r.A_f), _lyap(r.A_v)
    Afi, Avi = np.linalg.inv(r.A_f), np.linalg.inv(r.A_v)
    th = float(theta_sup)
    g = {
        1: _norm(P_s @ r.A_xq + r.F_q.T @ P_f),
        2: _norm(P_s @ r.A_xv),
        3: _norm(P_f @ Afi @ r.A_qx @ r.A_xq),
        4: _norm(P_f @ r.A_qv),
        5: _norm(P_f @ Afi @ r.A_qx @ r.A_xv),
        6: _norm(P_f @ r.B_r) * th,
        7: _norm(r.F_v.T @ P_v),
        8: _norm(P_v @ Avi @ r.A_vq @ r.A_f),
        9: _norm(P_v @ Avi @ r.A_vx @ r.A_xq),
        10: _norm(P_v @ Avi @ r.A_vq @ r.A_qv),
        11: _norm(P_v @ Avi @ r.A_vx @ r.A_xv),
        12: _norm(P_v @ r.Bbar_r) * th,
    }
    return PointGammas(plant=pt.to_dict(), gammas=g, P_s=P_s, P_f=P_f, P_v=P_v)


def analytic_points(loop: DOBLoop, n_grid: int = 5) -> list[PlantPoint]:
    """The box's vertices and a tensor grid of ``n_grid`` points per uncertain parameter.

    The grid includes both ends of every range, so the vertices are among its points.

    Examples
    --------
    >>> import dobcert
    >>> len(analytic_points(dobcert.examples.paper()))   # 5 × 5, vertices included
    25
    """
    if n_grid < 2:
        raise ModelError("n_grid", f"must be >= 2, got {n_grid}")
    box = loop.plant
    names = [p.name for p in box.parameters]
    fr = np.linspace(0.0, 1.0, n_grid)
    return [box.point_from_fraction(dict(zip(names, c))) for c in itertools.product(fr.tolist(), repeat=len(names))]


# --------------------------------------------------------------------------- the interval


def spread_points(loop: DOBLoop, n_grid: int = 5, *, small: int = 25) -> Iterator[PlantPoint]:
    """The points of :func:`analytic_points`, lazily, vertices first when there are more than ``small``.

    Up to ``small`` points come in :func:`analytic_points`' order. A larger grid (n_grid^p
    grows fast: 5^10 ≈ 10^7) starts with the 2^p vertices, then the other grid points, so
    that a caller that stops early (:func:`~dobcert.references.theorem2.analytic_bounds`
    stops once the intersected interval is empty) has seen the corners of the box first.

    Examples
    --------
    >>> import dobcert
    >>> [p.g for p in spread_points(dobcert.examples.paper(), small=4)][:4]
    [1.0, 1.0, 4.0, 4.0]
    """
    if n_grid < 2:
        raise ModelError("n_grid", f"must be >= 2, got {n_grid}")
    box = loop.plant
    names = [p.name for p in box.parameters]
    if n_grid ** len(names) <= small:
        yield from analytic_points(loop, n_grid)
        return
    point = lambda c: box.point_from_fraction(dict(zip(names, c)))  # noqa: E731
    yield from (point(c) for c in itertools.product((0.0, 1.0), repeat=len(names)))
    fr = np.linspace(0.0, 1.0, n_grid).tolist()
    inner = fr[1:-1]
    for c in itertools.product(fr, repeat=len(names)):
        if any(x in inner for x in c):   # not a vertex
            yield point(c)
