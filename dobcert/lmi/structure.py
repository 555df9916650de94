"""What a full-loop Lyapunov certificate is: the structure of P, the vertex sets, the loop data.

Shared by the programs (:mod:`dobcert.lmi.programs`), the numeric check
(:mod:`dobcert.lmi.check`) and the rational re-check (:mod:`dobcert.lmi.rational`), so
all three speak of the same P and the same vertices.

The certificate claims, for the descriptor form (27) ``E(τ_q, τ_v) Ż = M(θ) Z`` of
(``E = diag(I, τ_q I, τ_v I)``, ``M(θ) = M_0 + Σ_j θ_j M_j``),
that ``V = Zᵀ P E Z`` is a Lyapunov function for every τ_q in the cell [a, b], every
τ_v in (0, τ̄_v] and every *constant* θ in the box. This module rebuilds each vertex
condition from the loop and the numeric P, and checks eigenvalues against a stated
floating-point bound. It never imports cvxpy.

**Structure of P** (``docs/theory.md``, "LMI conditions"): with the
state blocks (slow X | fast Z1 = (ξ, ζ) | v),

    P(τ) = [[P11, P12, P13], [τ_q P12ᵀ, P22, τ_q X], [τ_v P13ᵀ, τ_v Xᵀ, P33]],

P11, P22, P33 symmetric, so that ``P E`` is symmetric and ``He(P M)`` is affine in
(τ_q, τ_v). After the congruence diag(I, τ_q^-1/2 I, τ_v^-1/2 I), ``P E ≻ 0`` is

    Q(s_q, s_v) = [[P11, s_q P12, s_v P13], [·, P22, s_q s_v X], [·, ·, P33]],   s = √τ,

multi-affine in (s_q, s_v). The box parameters are normalised, θ_j = c_j + r_j u_j with
u ∈ [−1, 1]^p, so ``M(u) = M_c + Σ u_j M̃_j`` (``M̃_j = r_j M_j``). ``common`` has one P;
``pdlf`` has ``P(u) = P_0 + Σ_j u_j P_j``, each term of the structure above.

Examples
--------
>>> import dobcert
>>> from dobcert.lmi.structure import LoopData
>>> d = LoopData.from_loop(dobcert.examples.paper())
>>> d.sizes, len(d.Mt), d.names
((2, 4, 2), 2, ('g', 'F2[1]'))
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from typing import Callable, Sequence, TypeVar, cast

import numpy as np

from dobcert.core.exceptions import VerificationError
from dobcert.model.physical import coefficient_loop
from dobcert.systems.descriptor import Descriptor, descriptor, rational, rounded

__all__ = [
    "BLOCKS", "METHODS", "SYMMETRIC", "EPS", "DATA_ROUNDING", "data_bound", "LoopData", "LyapunovSolution", "sym",
    "p_matrix", "pe_scaled", "tau_vertices", "s_vertices", "u_vertices", "channels", "CHANNEL_RTOL",
]

_S = TypeVar("_S", float, Fraction)  # a square-root bound: floats (check) or exact rationals (rational)

#: Names of the blocks of one term of P (see the module docstring).
BLOCKS = ("P11", "P12", "P13", "P22", "X", "P33")
#: Lyapunov structures: one P for the box, or P affine in the normalised parameters.
METHODS = ("common", "pdlf")
#: Blocks that must be exactly symmetric for P E to be symmetric.
SYMMETRIC = ("P11", "P22", "P33")
EPS = float(np.finfo(float).eps)
#: Relative error of each entry of :attr:`LoopData.Mc` and ``Mt`` against the exact family:
#: rounding to nearest once gives |fl(x) − x| ≤ u|x| ≤ u/(1 − u)·|fl(x)|, u = eps/2, below this.
DATA_ROUNDING = EPS


def sym(a):
    return (a + a.T) / 2


def p_matrix(B, tau_q, tau_v, bmat: Callable = np.block):
    """P(τ) = [[P11, P12, P13], [τ_q P12ᵀ, P22, τ_q X], [τ_v P13ᵀ, τ_v Xᵀ, P33]].

    Works on numpy arrays, object arrays of Fractions and cvxpy expressions (pass
    ``bmat=cvxpy.bmat``), so the program, the check and the rational re-check share one
    definition of the structure.
    """
    return bmat([[B["P11"], B["P12"], B["P13"]],
                 [tau_q * B["P12"].T, B["P22"], tau_q * B["X"]],
                 [tau_v * B["P13"].T, tau_v * B["X"].T, B["P33"]]])


def pe_scaled(B, s_q, s_v, s_qv, bmat: Callable = np.block):
    """Q(s) = [[P11, s_q P12, s_v P13], [·, P22, s_qv X], [·, ·, P33]], s_qv = s_q s_v.

    The congruence diag(I, τ_q^-1/2 I, τ_v^-1/2 I) of P E; ``s_qv`` is passed separately
    so that cvxpy programs stay DPP (a product of two parameters is not).
    """
    return bmat([[B["P11"], s_q * B["P12"], s_v * B["P13"]],
                 [s_q * B["P12"].T, B["P22"], s_qv * B["X"]],
                 [s_v * B["P13"].T, s_qv * B["X"].T, B["P33"]]])


def tau_vertices(a, b, tau_v_max):
    """T = {a, b} × {0, τ̄_v}: He(P M) is affine in (τ_q, τ_v)."""
    return [(a, 0.0), (a, tau_v_max), (b, 0.0), (b, tau_v_max)]


def s_vertices(s_lo: _S, s_hi: _S, s_v: _S) -> list[tuple[_S, _S | float, _S | float]]:
    """S = {√a, √b} × {0, √τ̄_v} as (s_q, s_v, s_q s_v) triples."""
    return [(s_lo, 0.0, 0.0), (s_lo, s_v, s_lo * s_v), (s_hi, 0.0, 0.0), (s_hi, s_v, s_hi * s_v)]


#: Singular values below this fraction of the largest are left in a channel's residual.
CHANNEL_RTOL = 1e-10


def channels(Mt) -> tuple[np.ndarray, np.ndarray, tuple, tuple]:
    """Rank-one channels of the normalised parameters: M̃_j = Σ_{k ∈ j} l_k r_kᵀ + E_j.

    From the SVD of each M̃_j (numpy's LAPACK ``gesdd``): l_k = σ_k^½ u_k, r_k = σ_k^½ v_k
    for σ_k > CHANNEL_RTOL σ_1. Returns (L, R, owner, E): L and R are n × c, ``owner[k]``
    the parameter of channel k, ``E[j]`` the float residual M̃_j − Σ l_k r_kᵀ (the check
    bounds its effect, :mod:`dobcert.lmi.box`). Shared by the box program and the box
    check, so both speak of the same channels and multipliers. A sign flip of (u_k, v_k)
    leaves l_k l_kᵀ and r_k r_kᵀ unchanged.

    Examples
    --------
    >>> L, R, owner, E = channels([np.outer([1.0, 2.0], [0.0, 3.0])])
    >>> L.shape, owner, float(abs(E[0]).max()) < 1e-15
    ((2, 1), (0,), True)
    """
    n = Mt[0].shape[0] if len(Mt) else 0
    ls, rs, owner, res = [], [], [], []
    for j, m in enumerate(Mt):
        u, sv, vt = np.linalg.svd(np.asarray(m, dtype=float))
        keep = [k for k in range(len(sv)) if sv[k] > CHANNEL_RTOL * sv[0]] if len(sv) and sv[0] > 0 else []
        approx = np.zeros_like(m, dtype=float)
        for k in keep:
            lk, rk = np.sqrt(sv[k]) * u[:, k], np.sqrt(sv[k]) * vt[k]
            ls.append(lk)
            rs.append(rk)
            owner.append(j)
            approx = approx + np.outer(lk, rk)
        res.append(np.asarray(m, dtype=float) - approx)
    L = np.column_stack(ls) if ls else np.zeros((n, 0))
    R = np.column_stack(rs) if rs else np.zeros((n, 0))
    return L, R, tuple(owner), tuple(res)


def data_bound(abs_p: np.ndarray, abs_m: np.ndarray) -> float:
    """ρ ‖2 |P| M_abs‖_F: how far rounding the loop data once can move He(P M) (:mod:`dobcert.lmi.check`).

    Examples
    --------
    >>> bool(data_bound(np.eye(2), np.eye(2)) == DATA_ROUNDING * 2 * np.sqrt(2))
    True
    """
    return DATA_ROUNDING * float(np.linalg.norm(2 * abs_p @ abs_m))


def u_vertices(p: int) -> list[tuple[float, ...]]:
    """{−1, 1}^p, the vertices of the normalised box."""
    return list(itertools.product((-1.0, 1.0), repeat=p))


@dataclass(frozen=True, eq=False)
class LoopData:
    """The descriptor form (27) a certificate is about, seen in normalised box coordinates.

    This is not a second description of M(θ): it holds the loop's
    :class:`~dobcert.systems.descriptor.Descriptor` and adds the box normalisation
    θ_j = c_j + r_j u_j, u ∈ [−1, 1]^p, under which ``M(u) = M_c + Σ u_j M̃_j``.

    Attributes
    ----------
    descriptor : Descriptor
        ``M(θ) = M_0 + Σ θ_j M_j`` (27) with its state partition.
    lo, hi : tuple of float
        The box of θ.
    Mc : ndarray
        M at the box centre, ``M_0 + Σ c_j M_j``, the nearest float to each entry of
        ``exact[0]``.
    Mt : tuple of ndarray
        ``M̃_j = r_j M_j`` (r_j the half-width of θ_j), the nearest floats to ``exact[1:]``.
    scale : float
        ‖M_c‖₂ + Σ ‖M̃_j‖₂, the data's scale (margins are relative to it).
    exact : tuple of ndarray
        (M_c, M̃_1, …, M̃_p) as object arrays of ``Fraction``, assembled without rounding
        from the descriptor's exact family (:func:`dobcert.systems.descriptor.rational_affine`)
        and the box ends. ``Mc`` and ``Mt`` are these rounded once, so every entry of the
        float data is within :data:`DATA_ROUNDING` · |entry| of the exact one; the numeric
        check charges that (:mod:`dobcert.lmi.check`), the rational check uses ``exact``.
    """

    descriptor: Descriptor
    lo: tuple
    hi: tuple
    Mc: np.ndarray
    Mt: tuple
    scale: float
    exact: tuple = ()

    @classmethod
    def from_loop(cls, loop) -> "LoopData":
        """The certificate data of a :class:`~dobcert.model.loop.DOBLoop`'s descriptor form."""
        loop = coefficient_loop(loop)  # a physical plant: its enclosure (dobcert.model.physical)
        d = descriptor(loop)
        pars = loop.plant.parameters
        return cls.from_descriptor(d, tuple(p.lo for p in pars), tuple(p.hi for p in pars))

    @classmethod
    def from_descriptor(cls, d: Descriptor, lo, hi) -> "LoopData":
        """Normalise ``d`` over the box ``lo ≤ θ ≤ hi``, in exact rationals, then round once.

        M_c = M_0 + Σ c_j M_j and M̃_j = r_j M_j are formed from ``d.exact`` (or, for a
        descriptor without one, from its floats taken as exact) with c_j, r_j the exact
        midpoints and half-widths of the float box ends; each entry is then rounded to the
        nearest float. In floats, M_c would cancel when the nominal entries are large.
        """
        lo, hi = tuple(float(x) for x in lo), tuple(float(x) for x in hi)
        family = d.exact or (rational(d.M0), *(rational(m) for m in d.Mj))
        c = [(Fraction(a) + Fraction(b)) / 2 for a, b in zip(lo, hi)]
        r = [(Fraction(b) - Fraction(a)) / 2 for a, b in zip(lo, hi)]
        Mc_q = family[0]
        for cj, Mj in zip(c, family[1:]):
            Mc_q = Mc_q + cj * Mj
        exact = (Mc_q, *(rj * Mj for rj, Mj in zip(r, family[1:])))
        for q in exact:
            q.setflags(write=False)
        Mc, *Mt = (rounded(q) for q in exact)
        scale = float(np.linalg.norm(Mc, 2) + sum(np.linalg.norm(m, 2) for m in Mt))
        return cls(descriptor=d, lo=lo, hi=hi, Mc=Mc, Mt=tuple(Mt), scale=scale, exact=exact)

    @property
    def M0(self) -> np.ndarray:
        return self.descriptor.M0

    @property
    def Mj(self) -> tuple:
        return self.descriptor.Mj

    @property
    def names(self) -> tuple:
        return self.descriptor.names

    @property
    def sizes(self) -> tuple:
        """(n_slow, n_fast, m): the blocks of E = diag(I, τ_q I, τ_v I)."""
        d = self.descriptor
        return (d.n_slow, d.n_fast, d.m)

    @property
    def n(self) -> int:
        return sum(self.sizes)

    @property
    def p(self) -> int:
        return len(self.Mt)

    def M(self, u) -> np.ndarray:
        """M at normalised parameters u ∈ [−1, 1]^p."""
        return self.Mc + sum((uj * m for uj, m in zip(u, self.Mt)), np.zeros_like(self.Mc))

    @cached_property
    def channels(self) -> tuple[np.ndarray, np.ndarray, tuple, tuple]:
        """:func:`channels` of ``Mt``, computed once per loop data (the box program and every
        box check use the same ones)."""
        return channels(self.Mt)

    def block_shapes(self) -> dict:
        ns, nf, m = self.sizes
        return {"P11": (ns, ns), "P12": (ns, nf), "P13": (ns, m), "P22": (nf, nf), "X": (nf, m), "P33": (m, m)}


@dataclass(frozen=True, eq=False)
class LyapunovSolution:
    """Numeric P: ``terms[0]`` is P_0, ``terms[j]`` multiplies u_j (pdlf), each a dict of BLOCKS.

    ``curvature[j]`` is Λ_{j+1} (n × n, pdlf only; zeros for exact multiconvexity).
    ``multipliers`` (a P constant over the box only): one row per τ vertex of
    :func:`tau_vertices`, the scalars d_k > 0 of the S-procedure over the box for the
    rank-one channels of :func:`channels` (:mod:`dobcert.lmi.box`); empty when the
    decay is certified at the box vertices instead.
    """

    method: str
    terms: tuple
    curvature: tuple = ()
    multipliers: tuple = ()

    def to_dict(self) -> dict:
        out = {"method": self.method,
               "terms": [{k: np.asarray(t[k]).tolist() for k in BLOCKS} for t in self.terms],
               "curvature": [np.asarray(c).tolist() for c in self.curvature]}
        if self.multipliers:
            out["multipliers"] = [np.asarray(m).tolist() for m in self.multipliers]
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "LyapunovSolution":
        try:
            terms = tuple({k: np.array(t[k], dtype=float).reshape(np.shape(t[k])) for k in BLOCKS} for t in d["terms"])
            curv = tuple(np.array(c, dtype=float) for c in d.get("curvature", []))
            mult = tuple(np.array(m, dtype=float).reshape(-1) for m in d.get("multipliers", []))
            return cls(method=str(d["method"]), terms=terms, curvature=curv, multipliers=mult)
        except (KeyError, TypeError, ValueError) as exc:
            raise VerificationError(f"certificate.lyapunov: malformed P ({exc}); regenerate the certificate") from exc

    def P(self, u: Sequence[float], tau_q: float, tau_v: float) -> np.ndarray:
        """P(u, τ) = P_0(τ) + Σ u_j P_j(τ)."""
        coef = (1.0, *u)[: len(self.terms)]
        return cast(np.ndarray, sum(c * p_matrix(t, tau_q, tau_v) for c, t in zip(coef, self.terms)))
