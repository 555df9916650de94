"""The descriptor form (27) of the DOB loop, ``E(τ_q, τ_v) Ż = M(θ) Z + N(θ) V``, in floats and in rationals.

The analysis form (17)–(18) / (27) (Joo 2024; docs/theory.md §2) with states
``[η, x, z, z̄, ξ, ζ, v]`` and ``M(θ) = M_0 + Σ_j θ_j M_j``: :func:`descriptor` gives the
affine family over the loop's plant box, :func:`descriptor_matrices` M and N at one raw
parameter value, :func:`rational_affine` the family in exact rationals (what the certificate
checks start from), and :func:`rational` / :func:`rounded` convert between the two. The
implementable realization and the reduced matrices are in :mod:`dobcert.systems.realizations`,
which re-exports these names.

Examples
--------
>>> import dobcert
>>> d = descriptor(dobcert.examples.paper())
>>> d.names, d.M0.shape
(('g', 'F2[1]'), (8, 8))
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from dobcert.model.affine import AffinePlantBox
from dobcert.model.loop import DOBLoop
from dobcert.model.normal_form import shift_matrices

__all__ = ["Blocks", "Descriptor", "descriptor", "descriptor_matrices", "rational", "rounded", "rational_affine"]


class Blocks:
    """Index bookkeeping for block matrices: ``blocks.sl("x")`` is the slice of block x."""

    def __init__(self, sizes: list[tuple[str, int]]):
        self.names = [n for n, _ in sizes]
        self.sizes = dict(sizes)
        self.start = {}
        i = 0
        for name, size in sizes:
            self.start[name] = i
            i += size
        self.n = i

    def sl(self, name: str) -> slice:
        s = self.start[name]
        return slice(s, s + self.sizes[name])

    def idx(self, *names: str) -> np.ndarray:
        return np.concatenate([np.arange(self.n)[self.sl(n)] for n in names]) if names else np.zeros(0, int)



@dataclass(frozen=True, eq=False)
class Descriptor:
    """Descriptor form (27): ``E(τ_q, τ_v) Ż = M(θ) Z + N(θ) V``, V = [y_r; d].

    Attributes
    ----------
    M0, N0 : ndarray
        Parts of M(θ), N(θ) that do not depend on the uncertain parameters.
    Mj, Nj : tuple of ndarray
        ``M(θ) = M0 + Σ_j θ_j Mj[j]`` (likewise N), one per uncertain parameter.
    names : tuple of str
        The θ_j, e.g. ``("g", "F2[1]")``.
    blocks : Blocks
        State partition ``eta, x, z, zb, xi, zeta, v``.
    exact : tuple of ndarray
        (M_0, M_1, …, M_p) as object arrays of exact ``Fraction`` (:func:`rational_affine`),
        of which ``M0``, ``Mj`` are the entrywise nearest floats; empty for a descriptor
        built from float data only.
    """

    M0: np.ndarray
    Mj: tuple
    N0: np.ndarray
    Nj: tuple
    names: tuple
    blocks: Blocks
    n_slow: int
    n_fast: int
    m: int
    exact: tuple = ()

    def M(self, theta: ArrayLike) -> np.ndarray:
        """M(θ) = M_0 + Σ θ_j M_j."""
        theta = np.asarray(theta, dtype=float).reshape(-1)
        return self.M0 + sum((t * Mj for t, Mj in zip(theta, self.Mj)), np.zeros_like(self.M0))

    def N(self, theta: ArrayLike) -> np.ndarray:
        theta = np.asarray(theta, dtype=float).reshape(-1)
        return self.N0 + sum((t * Nj for t, Nj in zip(theta, self.Nj)), np.zeros_like(self.N0))

    def E(self, tau_q: float, tau_v: float) -> np.ndarray:
        """E = diag(I, τ_q I_2l, τ_v I_m) of (17)–(18)."""
        return np.diag(self.e_diag(tau_q, tau_v))

    def e_diag(self, tau_q: float, tau_v: float) -> np.ndarray:
        return np.concatenate([np.ones(self.n_slow), np.full(self.n_fast, float(tau_q)), np.full(self.m, float(tau_v))])

    def state_matrix(self, theta: ArrayLike, tau_q: float, tau_v: float) -> np.ndarray:
        """E⁻¹ M(θ), the descriptor form's state matrix."""
        return self.M(theta) / self.e_diag(tau_q, tau_v)[:, None]


def rational(a: ArrayLike) -> np.ndarray:
    """An array (floats, ints or Fractions) as an object array of the exact ``Fraction`` of each entry.

    A float is a dyadic rational, so ``Fraction(x)`` is exact.

    Examples
    --------
    >>> rational([0.5, 1]).tolist()
    [Fraction(1, 2), Fraction(1, 1)]
    """
    a = np.asarray(a, dtype=object)
    out = np.empty(a.shape, dtype=object)
    for idx, x in np.ndenumerate(a):
        out[idx] = Fraction(x)
    return out


def rounded(a: np.ndarray) -> np.ndarray:
    """An object array of Fractions rounded entrywise to the nearest float64 (|error| ≤ ulp/2).

    ``float(Fraction)`` divides two Python integers, which is correctly rounded.
    """
    return np.vectorize(float, otypes=[float])(a) if np.size(a) else np.zeros(np.shape(a))


def descriptor_matrices(loop: DOBLoop, g: Any, F1: ArrayLike, F2: ArrayLike, G: ArrayLike, in_rationals: bool = False
                        ) -> tuple[np.ndarray, np.ndarray, Blocks]:
    """M and N of (27) at raw (unvalidated) parameter values; affine in (g, F1, F2, G).

    With ``in_rationals``, every number of the loop is taken as the exact rational it is and
    M, N are object arrays of ``Fraction`` computed without rounding (:func:`rational_affine`).
    """
    nu, nb, ctl, qf, um = loop.plant.nu, loop.nominal, loop.controller, loop.qfilter, loop.unmodeled
    q = rational if in_rationals else (lambda v: np.asarray(v, dtype=float))
    s = Fraction if in_rationals else float
    r_, c_ = (lambda v: q(v).reshape(1, -1)), (lambda v: q(v).reshape(-1, 1))
    l = qf.order
    bl = Blocks([("eta", ctl.h), ("x", nu), ("z", loop.plant.nz), ("zb", nb.nz),
                 ("xi", l), ("zeta", l), ("v", um.m)])
    Ax, Bx, Cx = (q(m) for m in shift_matrices(nu))
    Axi, Bxi, Cxi = q(qf.A(1.0)), q(qf.B()), q(qf.C(1.0))
    F1, F2, G, g = r_(F1), r_(F2), c_(G), s(g)
    Cv, Bv = r_(um.C), c_(um.B)
    ng, H, D = s(nb.g), s(ctl.H), s(ctl.D)
    n = bl.n
    M = q(np.zeros((n, n))); N = q(np.zeros((n, 2)))

    def blk(r: str, c: str, val: Any) -> None:
        M[bl.sl(r), bl.sl(c)] += val

    # X rows: Ā_s, A_xv, B̄_x
    if ctl.h:
        blk("eta", "eta", q(ctl.A)); blk("eta", "x", -c_(ctl.E) @ Cx); N[bl.sl("eta"), 0] = q(ctl.B)
    blk("x", "x", Ax + Bx @ F2); blk("x", "z", Bx @ F1); blk("x", "v", g * Bx @ Cv); N[bl.sl("x"), 1:2] = g * Bx
    if loop.plant.nz:
        blk("z", "x", G @ Cx); blk("z", "z", q(loop.plant.S))
    if nb.nz:
        blk("zb", "x", c_(nb.G) @ Cx); blk("zb", "zb", q(nb.S))
    # Z1 rows: Ā_qx, Ā_f, A_qv, B̄_q
    blk("xi", "x", Bxi @ (F2 - r_(nb.F2)) / ng); blk("xi", "z", Bxi @ F1 / ng)
    if nb.nz:
        blk("xi", "zb", -Bxi @ r_(nb.F1) / ng)
    blk("xi", "xi", Axi); blk("xi", "v", (g / ng) * Bxi @ Cv); N[bl.sl("xi"), 1:2] = (g / ng) * Bxi
    if ctl.h:
        blk("zeta", "eta", Bxi @ r_(ctl.C))
    blk("zeta", "x", -H * Bxi @ Cx); blk("zeta", "xi", -Bxi @ Cxi); blk("zeta", "zeta", Axi + Bxi @ Cxi)
    N[bl.sl("zeta"), 0:1] = D * Bxi
    # Z2 rows: A_vx, A_vq, A_v, B̄_v
    if ctl.h:
        blk("v", "eta", Bv @ r_(ctl.C))
    blk("v", "x", -H * Bv @ Cx); blk("v", "xi", -Bv @ Cxi); blk("v", "zeta", Bv @ Cxi); blk("v", "v", q(um.A))
    N[bl.sl("v"), 0:1] = D * Bv
    return M, N, bl


def _rational_family(loop: DOBLoop) -> tuple[list, list, Blocks]:
    """([M_0, M_1, …], [N_0, N_1, …], blocks) of (27) in exact rationals (:func:`rational_affine`)."""
    box = loop.plant
    p = len(box.parameters)

    def raw(theta: list) -> tuple[np.ndarray, np.ndarray, Blocks]:
        if isinstance(box, AffinePlantBox):  # base + θ·directions, in rationals
            vec = rational(box.base)
            for t, d in zip(theta, box.directions):
                vec = vec + t * rational(d)
            nz, nu = box.nz, box.nu
            vals = {"g": vec[:1], "F1": vec[1:1 + nz], "F2": vec[1 + nz:1 + nz + nu], "G": vec[1 + nz + nu:]}
        else:  # PlantBox: θ_j is the entry itself, and 0 and 1 are exact floats
            vals = box.raw_at(np.array([float(t) for t in theta]))
        return descriptor_matrices(loop, vals["g"][0], vals["F1"], vals["F2"], vals["G"], in_rationals=True)

    M0, N0, bl = raw([Fraction(0)] * p)
    Ms, Ns = [M0], [N0]
    for j in range(p):
        M1, N1, _ = raw([Fraction(int(i == j)) for i in range(p)])
        Ms.append(M1 - M0); Ns.append(N1 - N0)
    return Ms, Ns, bl


def rational_affine(loop: DOBLoop) -> tuple:
    """The exact family of (27): (M_0, M_1, …, M_p) as object arrays of ``Fraction``.

    Each number of the loop (the config's values, as the float64 numbers they were read
    as; for an :class:`~dobcert.model.affine.AffinePlantBox` its ``base`` and
    ``directions``) is taken as the exact rational it is, and ``M_j = M(e_j) − M(0)`` is
    formed without rounding, so ``M(θ) = M_0 + Σ θ_j M_j`` holds exactly for the loop
    these numbers describe. :func:`descriptor` rounds each entry once (to the nearest
    float, an error of at most ulp/2); the certificate checks
    (:mod:`dobcert.lmi.structure`) assemble their vertex data from the exact family.

    Examples
    --------
    >>> import dobcert
    >>> M = rational_affine(dobcert.examples.paper())
    >>> len(M), M[0].dtype
    (3, dtype('O'))
    """
    return tuple(_rational_family(loop)[0])


def descriptor(loop: DOBLoop) -> Descriptor:
    """The descriptor form (17)–(18) / (27) with its affine dependence on θ.

    Every uncertain parameter (g and each uncertain entry of F1, F2, G) enters M and N
    affinely and never multiplies another, so ``M(θ) = M_0 + Σ_j θ_j M_j`` exactly: M_j is
    M(e_j) − M(0), formed in exact rational arithmetic (:func:`rational_affine`; in floats it
    cancels when the nominal entries are large) and rounded once to the nearest float, so
    every entry of M0, Mj, N0, Nj is within ulp/2 of the exact family, which is kept in
    ``exact``. The same holds for an :class:`~dobcert.model.affine.AffinePlantBox`, whose
    (g, F1, F2, G) are affine in θ.

    Examples
    --------
    >>> import dobcert
    >>> d = descriptor(dobcert.examples.paper())
    >>> d.names, d.M0.shape, len(d.Mj)
    (('g', 'F2[1]'), (8, 8), 2)
    """
    params = loop.plant.parameters
    Ms, Ns, bl = _rational_family(loop)
    M0, *Mj = (rounded(m) for m in Ms)
    N0, *Nj = (rounded(m) for m in Ns)
    for a in (M0, N0, *Mj, *Nj, *Ms):
        a.setflags(write=False)
    return Descriptor(M0=M0, Mj=tuple(Mj), N0=N0, Nj=tuple(Nj), names=tuple(p.name for p in params),
                      blocks=bl, n_slow=loop.n_slow, n_fast=2 * loop.qfilter.order, m=loop.unmodeled.m,
                      exact=tuple(Ms))
