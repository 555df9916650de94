"""The one τ_q scanner: where the descriptor-form closed loop is Hurwitz, sampled and bisected.

Every τ_q stability scan of the package runs here, on the descriptor form
``E(τ_q, τ_v)⁻¹ M(θ)`` (docs/theory.md §3, (17)–(18)/(27)): its entries are O(1/τ), where
the implementable realization's are O(1/τ_q^(l+ν)), so it stays accurate at small τ_q.
Signs are decided beyond eigenvalue rounding by
:func:`dobcert.core.spectra.spectral_abscissae` (the package's one stability-sign rule);
what cannot be resolved counts as not stable.

* :class:`DescriptorSpectra`: batched spectral abscissas over plants × τ_v samples.
* :func:`scan_tau_q`: a geometric τ_q grid, every verdict change bisected (all brackets
  in one batch per round) to a relative tolerance.
* :func:`stable_tau_q_intervals`: the scan at one plant and one τ_v.

A scan is sampling: an unstable band narrower than a grid step can be missed. It is a
reference (a necessary condition), never a certificate.

Examples
--------
>>> import dobcert
>>> [(round(a, 4), b) for a, b in stable_tau_q_intervals(dobcert.examples.paper(), 0.02)]
[(0.0535, 10.0)]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from dobcert.core.spectra import spectral_abscissae
from dobcert.core.validate import check_count, check_fraction, check_positive, check_range
from dobcert.model.loop import DOBLoop, PlantPoint
from dobcert.systems.descriptor import descriptor

__all__ = ["DescriptorSpectra", "Scan", "scan_tau_q", "stable_tau_q_intervals", "EDGE_RTOL"]

#: Relative tolerance of the edges found by :func:`stable_tau_q_intervals`.
EDGE_RTOL = 1e-10
#: Matrices per batched eigvals call (bounds memory).
_CHUNK = 20000


class DescriptorSpectra:
    """Batched spectral abscissas of E(τ_q, τ_v)⁻¹ M(θ_p) over τ_v samples and plants.

    M(θ_p) and its inverse are built once per plant; a batch of τ_q values costs one
    stacked eigenvalue call. Counters record how many spectra were computed and how
    many needed the extended-precision recomputation or stayed unresolved.

    Parameters
    ----------
    loop : DOBLoop
    plants : sequence of PlantPoint
    tau_vs : array_like
        τ_v samples (> 0).
    """

    def __init__(self, loop: DOBLoop, plants: Sequence[PlantPoint], tau_vs):
        d = descriptor(loop)
        self.plants = list(plants)
        self.M = np.stack([d.M(loop.plant.theta(p)) for p in self.plants])  # (P, N, N)
        with np.errstate(all="ignore"):
            try:
                self.Minv: np.ndarray | None = np.linalg.inv(self.M)
            except np.linalg.LinAlgError:
                self.Minv = None
        self.tau_vs = np.asarray(tau_vs, dtype=float).reshape(-1)
        self.n_slow, self.n_fast, self.m = d.n_slow, d.n_fast, d.m
        self.n_spectra = 0
        self.n_marginal = 0
        self.n_extended = 0

    def abscissae(self, tau_qs) -> np.ndarray:
        """Resolved abscissas, shape (Q, T, P) for Q τ_q values, T τ_v values, P plants."""
        tau_qs = np.asarray(tau_qs, dtype=float).reshape(-1)
        Q, T, P = tau_qs.size, self.tau_vs.size, len(self.plants)
        N = self.M.shape[1]
        e = np.ones((Q, T, P, N))
        e[..., self.n_slow:self.n_slow + self.n_fast] = tau_qs[:, None, None, None]
        e[..., self.n_slow + self.n_fast:] = self.tau_vs[None, :, None, None]
        e = e.reshape(-1, N)
        pidx = np.broadcast_to(np.arange(P), (Q, T, P)).reshape(-1)
        alpha = np.empty(e.shape[0])
        Minv = self.Minv  # a local, so that the lambda below sees it narrowed to an array
        for s in range(0, e.shape[0], _CHUNK):
            es, ps = e[s:s + _CHUNK], pidx[s:s + _CHUNK]
            A = self.M[ps] / es[:, :, None]                              # E⁻¹M: row i of M divided by e_i
            inverse = None if Minv is None else (lambda idx, es=es, ps=ps: Minv[ps[idx]] * es[idx][:, None, :])
            r = spectral_abscissae(A, inverse=inverse)                   # A⁻¹ = M⁻¹E: column j times e_j
            alpha[s:s + _CHUNK] = r.values
            self.n_extended += r.n_extended
            self.n_marginal += r.n_marginal
        self.n_spectra += e.shape[0]
        return alpha.reshape(Q, T, P)


@dataclass(frozen=True, eq=False)
class Scan:
    """What :func:`scan_tau_q` found.

    Attributes
    ----------
    grid : ndarray
        The geometric τ_q grid.
    stable : ndarray of bool
        The verdict at each grid point (every sample's abscissa < 0).
    brackets : list of [float, float]
        One per verdict change of the grid, bisected: its ends differ by at most 1 + rtol.
    seen : dict
        τ_q → (T, P) abscissas of every τ_q evaluated (grid and midpoints).
    """

    grid: np.ndarray
    stable: np.ndarray
    brackets: list
    seen: dict

    def runs(self) -> list[tuple[bool, float, float]]:
        """Maximal runs of equal verdicts as (stable, lo, hi).

        Inner ends are the stable side of each bracket: a stable run is the part known
        stable, an unstable run spans every unstable sample evaluated in it. An end of the
        grid is kept as it is.
        """
        g, st = self.grid, self.stable
        cuts = [0] + [i + 1 for i in range(g.size - 1) if st[i] != st[i + 1]] + [g.size]
        out = []
        for r in range(len(cuts) - 1):
            left = self.brackets[r - 1] if r > 0 else None
            right = self.brackets[r] if r < len(self.brackets) else None
            s = bool(st[cuts[r]])
            a = float(g[0]) if left is None else float(left[1] if s else left[0])
            b = float(g[-1]) if right is None else float(right[0] if s else right[1])
            out.append((s, a, b))
        return out

    def stable_intervals(self) -> list[tuple[float, float]]:
        """The stable runs as (lo, hi)."""
        return [(a, b) for s, a, b in self.runs() if s]


def scan_tau_q(spectra: DescriptorSpectra, tau_q_range, *, n_grid: int = 48, rtol: float = 1e-3) -> Scan:
    """Sample the worst abscissa on a geometric τ_q grid and bisect every verdict change.

    Parameters
    ----------
    spectra : DescriptorSpectra
    tau_q_range : (float, float)
        0 < lo < hi < inf.
    n_grid : int
        Grid points (>= 2).
    rtol : float
        In (0, 1): bisection stops when a bracket's ends differ by a factor <= 1 + rtol.

    Returns
    -------
    Scan
    """
    lo, hi = check_range("tau_q_range", tau_q_range)
    rtol = check_fraction("rtol", rtol)
    grid = np.geomspace(lo, hi, check_count("n_grid", n_grid, 2))
    alpha = spectra.abscissae(grid)                   # (Q, T, P)
    stable = alpha.reshape(grid.size, -1).max(axis=1) < 0
    seen = {float(t): a for t, a in zip(grid, alpha)}
    changes = [i for i in range(grid.size - 1) if stable[i] != stable[i + 1]]
    brackets = [[float(grid[i]), float(grid[i + 1])] for i in changes]
    left_stable = [bool(stable[i]) for i in changes]
    while True:
        open_ = [i for i, (a, b) in enumerate(brackets) if b / a - 1 > rtol]
        if not open_:
            break
        mids = np.array([math.sqrt(brackets[i][0] * brackets[i][1]) for i in open_])
        for i, m, a in zip(open_, mids, spectra.abscissae(mids)):
            seen[float(m)] = a
            brackets[i][0 if (a.max() < 0) == left_stable[i] else 1] = float(m)
    return Scan(grid=grid, stable=stable, brackets=brackets, seen=seen)


def stable_tau_q_intervals(loop: DOBLoop, tau_v: float | None = None, plant=None, *,
                           lo: float = 1e-3, hi: float = 10.0, n: int = 241) -> tuple[tuple[float, float], ...]:
    """The τ_q intervals inside [lo, hi] where the loop at one plant and one τ_v is Hurwitz.

    :func:`scan_tau_q` at one plant and one τ_v on ``n`` log-spaced τ_q, each sign change
    bisected to :data:`EDGE_RTOL` relative; an interval's inner ends lie on its stable
    side. A sign change narrower than the grid spacing can be missed.

    Parameters
    ----------
    loop : DOBLoop
    tau_v : float, optional
        Unmodeled time constant; default τ̄_v.
    plant : mapping or PlantPoint, optional
        Default the loop's actual plant.
    lo, hi : float
        Ends of the scan.
    n : int
        Number of log-spaced scan points.

    Returns
    -------
    tuple of (float, float)
        Stable intervals, increasing; an end equal to lo or hi means the scan ended there.

    Examples
    --------
    >>> import dobcert
    >>> stable_tau_q_intervals(dobcert.examples.paper(), 0.02, lo=0.1, hi=1.0, n=3)
    ((0.1, 1.0),)
    """
    tv = loop.tau_v_max if tau_v is None else check_positive("tau_v", tau_v)
    spectra = DescriptorSpectra(loop, [loop.point(plant)], [tv])
    return tuple(scan_tau_q(spectra, (lo, hi), n_grid=n, rtol=EDGE_RTOL).stable_intervals())
