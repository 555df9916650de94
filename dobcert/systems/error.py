"""The error system of performance recovery: e = y − y_n driven by ẏ_r and ḋ.

The DOB loop in descriptor form (27), ``E Ż = M(θ) Z + N(θ) V`` with V = [y_r; d], is
stacked with the nominal closed loop (4)+(5) (states [η, x_n, z_n], input y_r, output
y_n). The nominal states join the slow block, so the stacked system keeps the form
``E_a(τ_q, τ_v) Ż_a = M_a(θ) Z_a + N_a(θ) V`` with E_a = diag(I, τ_q I, τ_v I), and
``e = C_e Z_a`` with C_e = [e_x1ᵀ, −C_n] (y = x_1). ``docs/recovery.md`` derives:

* G_k(s) = C_e (s E_a − M_a)⁻¹ N_a e_k has G_k(0) = 0 for both inputs, because Q(0) = 1;
* with the steady state Z_ss,k(θ) = −M_a(θ)⁻¹ N_a(θ) e_k (so C_e Z_ss,k = 0), the change
  of coordinates Z̃ = Z_a − Z_ss,k V_k gives ``E_a Z̃' = M_a Z̃ − E_a Z_ss,k V̇_k``,
  ``e = C_e Z̃``: T_k(s) = G_k(s)/s = −C_e (s E_a − M_a)⁻¹ E_a Z_ss,k.
  This is affine in θ exactly when Z_ss,k does not depend on θ, i.e.
  ``M_j Z_ss,k + N_j e_k = 0`` for every j (:attr:`Channel.theta_free`). It holds for
  ḋ on every loop (in steady state x = z = 0 and C_v v = −d, so no parameter acts).

Examples
--------
>>> import numpy as np, dobcert
>>> es = error_system(dobcert.examples.paper())
>>> es.descriptor.n_slow, [c.name for c in es.channels], [c.theta_free for c in es.channels]
(4, ['d_dot', 'yr_dot'], [True, True])
>>> bool(abs(es.dc_gain(0, es.centre(), 0.1, 0.02)) < 1e-12)   # G(0) = 0: no DC term
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dobcert.model.normal_form import nominal_closed_loop
from dobcert.model.physical import coefficient_loop
from dobcert.systems.descriptor import Blocks, Descriptor, descriptor, rational

EPS = float(np.finfo(float).eps)

__all__ = ["CHANNELS", "NOISE_CHANNELS", "Channel", "NoiseChannel", "ErrorSystem", "error_system"]

#: (name, column of V = [y_r; d]) of the two exogenous derivatives.
CHANNELS = (("d_dot", 1), ("yr_dot", 0))
#: The measurement-noise channels: n → y (the plant output) and n → u (the plant input C_v v).
NOISE_CHANNELS = ("n_y", "n_u")


@dataclass(frozen=True, eq=False)
class Channel:
    """One input of T: its name, its column of V, its steady state and how it depends on θ.

    ``residual`` is max_j ‖M_j Z_ss + N_j e_k‖∞ (θ-dependence of the steady state, 0 for
    θ-free) and ``dc`` is |C_e Z_ss| (0 in exact arithmetic, the DC gain G_k(0)).
    """

    name: str
    column: int
    z_ss: np.ndarray
    residual: float
    dc: float
    tol: float

    @property
    def theta_free(self) -> bool:
        """Z_ss does not depend on θ (to the stated rounding tolerance ``tol``)."""
        return bool(self.residual <= self.tol)


@dataclass(frozen=True, eq=False)
class NoiseChannel:
    """Measurement noise n → output z of the stacked system, as data (``docs/recovery.md`` §8).

    ``E Ż = M(θ) Z + B(τ_q) n``, ``z = C Z + D n`` with ``B(τ_q) = Σ_k τ_q^-k B_k`` over
    ``terms = ((k, B_k), …)`` (k = 0 … ν; B does not depend on θ). The powers 1/τ_q^k come
    from the DOB's nominal inverse acting on the noise, P_n⁻¹ n, which needs n's first ν
    derivatives: in the scaled filter coordinates, Q(s) s^k n enters the ξ rows as
    τ_q^-k A_ξ^k B_ξ n (and, when l − k = ν, the feedthrough τ_q^-ν C_ξ A_ξ^(ν−1) B_ξ n/g_n
    enters u_v). Only the k with B_k ≠ 0 are kept.
    """

    name: str
    C: np.ndarray
    D: np.ndarray
    terms: tuple
    #: ((k, e_k), …): entrywise bounds on the rounding error of each B_k.
    errors: tuple = ()

    def B(self, tau_q: float) -> np.ndarray:
        """B(τ_q) = Σ_k τ_q^-k B_k, an (n, 1) column."""
        return sum((float(tau_q) ** -k * b for k, b in self.terms), np.zeros_like(self.terms[0][1]))[:, None]


@dataclass(frozen=True, eq=False)
class ErrorSystem:
    """DOB loop (27) stacked with the nominal loop (4)+(5); output e = y − y_n.

    Attributes
    ----------
    descriptor : Descriptor
        The stacked ``M_a(θ) = M_0 + Σ θ_j M_j`` and ``N_a``; slow block [X, X_n].
    C : ndarray
        (1, n) output row of e.
    lo, hi : tuple of float
        The box of θ.
    channels : tuple of Channel
        ḋ and ẏ_r.
    noise : tuple of NoiseChannel
        n → y and n → u (:data:`NOISE_CHANNELS`).
    """

    descriptor: Descriptor
    C: np.ndarray
    lo: tuple
    hi: tuple
    channels: tuple
    noise: tuple = ()

    def centre(self) -> np.ndarray:
        return (np.asarray(self.lo) + np.asarray(self.hi)) / 2

    def channel(self, name: str) -> Channel:
        return next(c for c in self.channels if c.name == name)

    def noise_channel(self, name: str) -> NoiseChannel:
        return next(c for c in self.noise if c.name == name)

    def noise_transfer(self, name: str, theta, tau_q: float, tau_v: float, omega) -> np.ndarray:
        """C (jω E − M)⁻¹ B(τ_q) + D of a noise channel (the realization the LMI uses)."""
        ch, d = self.noise_channel(name), self.descriptor
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        A = 1j * w[:, None, None] * np.diag(d.e_diag(tau_q, tau_v))[None] - d.M(theta)[None]
        b = ch.B(tau_q)
        x = np.linalg.solve(A, np.broadcast_to(b[None], (w.size, *b.shape)).astype(complex))
        return (ch.C @ x)[:, 0, 0] + ch.D.item()

    def transfer(self, k: int, theta, tau_q: float, tau_v: float, omega) -> np.ndarray:
        """T_k(jω) = G_k(jω)/(jω) computed directly (ω > 0), and G_k'(0) at ω = 0.

        This is the reference the sampled bound uses: it does not use Z_ss. At ω = 0,
        G_k(0) = 0, so T_k(0) = G_k'(0) = −C_e M⁻¹ E M⁻¹ N e_k.
        """
        d = self.descriptor
        M, N = d.M(theta), d.N(theta)[:, self.channels[k].column]
        e = d.e_diag(tau_q, tau_v)
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        out = np.empty(w.shape, dtype=complex)
        pos = w > 0
        if np.any(pos):
            A = 1j * w[pos, None, None] * np.diag(e)[None] - M[None]
            x = np.linalg.solve(A, np.broadcast_to(N[None, :, None], (A.shape[0], N.size, 1)).astype(complex))
            out[pos] = (self.C @ x)[:, 0, 0] / (1j * w[pos])
        if np.any(~pos):
            x = np.linalg.solve(M, N)
            out[~pos] = -(self.C @ np.linalg.solve(M, e * x)).item()
        return out

    def transfer_realization(self, k: int, theta, tau_q: float, tau_v: float, omega) -> np.ndarray:
        """T_k(jω) from the realization −C_e (jω E − M)⁻¹ E Z_ss,k (the one the LMI uses)."""
        d = self.descriptor
        M = d.M(theta)
        e = d.e_diag(tau_q, tau_v)
        b = -e * self.channels[k].z_ss
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        A = 1j * w[:, None, None] * np.diag(e)[None] - M[None]
        x = np.linalg.solve(A, np.broadcast_to(b[None, :, None], (w.size, b.size, 1)).astype(complex))
        return (self.C @ x)[:, 0, 0]

    def dc_gain(self, k: int, theta, tau_q: float, tau_v: float) -> float:
        """G_k(0) = −C_e M⁻¹ N e_k (zero for a loop with Q(0) = 1)."""
        d = self.descriptor
        return float(-(self.C @ np.linalg.solve(d.M(theta), d.N(theta)[:, self.channels[k].column])).item())


def _stack(d: Descriptor, An, Bn, with_nominal: bool, M, N):
    """Insert the nominal states after the slow block: [X, X_n, Z1, Z2]."""
    ns, nn, n = d.n_slow, An.shape[0], M.shape[0]
    idx = np.r_[0:ns, ns + nn:n + nn]
    Ma = np.zeros((n + nn, n + nn), dtype=M.dtype); Na = np.zeros((n + nn, N.shape[1]), dtype=N.dtype)
    Ma[np.ix_(idx, idx)] = M
    Na[idx] = N
    if with_nominal:
        Ma[ns:ns + nn, ns:ns + nn] = An
        Na[ns:ns + nn, 0:1] = Bn
    return Ma, Na


def _noise_terms(loop, blocks: Blocks, n: int, absolute: bool = False) -> dict:
    """{k: B_k} of the noise input (``docs/recovery.md`` §8); with ``absolute``, every factor
    replaced by its absolute value (the entrywise bound the rounding error is charged to)."""
    nu, nb, ctl, qf, um = loop.plant.nu, loop.nominal, loop.controller, loop.qfilter, loop.unmodeled
    f = np.abs if absolute else (lambda v: v)
    Axi, Bxi, Cxi = f(qf.A(1.0)), f(qf.B().ravel()), f(qf.C(1.0).ravel())
    power = lambda j: np.linalg.matrix_power(Axi, j) @ Bxi
    sign = 1.0 if absolute else -1.0
    feed = float(Cxi @ power(nu - 1)) / abs(nb.g)  # C_ξ A_ξ^(ν−1) B_ξ / g_n: 0 unless l − k = ν
    terms = {k: np.zeros(n) for k in range(nu + 1)}
    b0 = terms[0]
    if ctl.h:
        b0[blocks.sl("eta")] = sign * f(np.ravel(ctl.E))
    if nb.nz:
        b0[blocks.sl("zb")] = f(np.ravel(nb.G))
    b0[blocks.sl("zeta")] = sign * f(ctl.H) * Bxi
    b0[blocks.sl("v")] = sign * f(ctl.H) * f(np.ravel(um.B))
    for j in range(nu):  # −F̄2[j] n^(j) / g_n through Q
        terms[j][blocks.sl("xi")] += sign * f(float(np.ravel(nb.F2)[j])) / abs(nb.g) * power(j)
    terms[nu][blocks.sl("xi")] += power(nu) / abs(nb.g)  # n^(ν) / g_n through Q
    terms[nu][blocks.sl("zeta")] += sign * feed * Bxi
    terms[nu][blocks.sl("v")] += sign * feed * f(np.ravel(um.B))
    return terms


def _noise_channels(loop, blocks: Blocks, n: int) -> tuple:
    """n → y and n → u of the stacked system (:class:`NoiseChannel`; ``docs/recovery.md`` §8)."""
    exact, absolute = _noise_terms(loop, blocks, n), _noise_terms(loop, blocks, n, absolute=True)
    l = loop.qfilter.order
    kept = tuple(k for k, b in exact.items() if np.any(b != 0))
    # each entry is a product of at most k·l + 4 rounded factors summed over at most l terms
    errs = tuple((k, 4 * (l * k + l + 4) * EPS * absolute[k]) for k in kept)
    terms = tuple((k, exact[k]) for k in kept)
    for _, b in (*terms, *errs):
        b.setflags(write=False)
    cy = np.zeros((1, n)); cy[0, blocks.start["x"]] = 1.0
    cu = np.zeros((1, n)); cu[0, blocks.sl("v")] = np.ravel(loop.unmodeled.C)
    return tuple(NoiseChannel(name=name, C=c, D=np.zeros((1, 1)), terms=terms, errors=errs)
                 for name, c in zip(NOISE_CHANNELS, (cy, cu)))


def error_system(loop) -> ErrorSystem:
    """Build the error system of a :class:`~dobcert.model.loop.DOBLoop` (module docstring).

    Examples
    --------
    >>> import dobcert
    >>> es = error_system(dobcert.examples.zero_dynamics())
    >>> es.channel("d_dot").theta_free, es.channel("yr_dot").theta_free
    (True, False)
    """
    loop = coefficient_loop(loop)  # a physical plant: its enclosure, whose θ the descriptor and the box below are in
    d = descriptor(loop)
    An, Bn, Cn = nominal_closed_loop(loop)
    nn = An.shape[0]
    M0, N0 = _stack(d, An, Bn, True, d.M0, d.N0)
    stacked = [_stack(d, An, Bn, False, Mj, Nj) for Mj, Nj in zip(d.Mj, d.Nj)]
    old = d.blocks
    sizes = [(name, old.sizes[name]) for name in old.names]
    k = old.names.index("xi")
    blocks = Blocks(sizes[:k] + [("nom", nn)] + sizes[k:])
    # the exact family, stacked the same way (A_n's floats taken as exact; zeros are exact)
    none = np.zeros((d.M0.shape[0], 1), dtype=object)
    exact = tuple(_stack(d, rational(An), rational(Bn), j == 0, m, none)[0] for j, m in enumerate(d.exact))
    for a in (M0, N0, *exact, *(x for pair in stacked for x in pair)):
        a.setflags(write=False)
    aug = Descriptor(M0=M0, Mj=tuple(m for m, _ in stacked), N0=N0, Nj=tuple(n for _, n in stacked),
                     names=d.names, blocks=blocks, n_slow=d.n_slow + nn, n_fast=d.n_fast, m=d.m, exact=exact)
    C = np.zeros((1, M0.shape[0]))
    C[0, blocks.start["x"]] = 1.0
    C[0, blocks.sl("nom")] = -Cn.ravel()
    pars = loop.plant.parameters
    lo, hi = tuple(p.lo for p in pars), tuple(p.hi for p in pars)
    centre = (np.asarray(lo) + np.asarray(hi)) / 2
    Mc, Nc = aug.M(centre), aug.N(centre)
    channels = []
    for name, col in CHANNELS:
        z = -np.linalg.solve(Mc, Nc[:, col])
        z.setflags(write=False)
        res = max((float(np.abs(Mj @ z + Nj[:, col]).max()) for Mj, Nj in zip(aug.Mj, aug.Nj)), default=0.0)
        scale = max((float(np.abs(Mj).sum(axis=1).max() * np.abs(z).max() + np.abs(Nj[:, col]).max())
                     for Mj, Nj in zip(aug.Mj, aug.Nj)), default=0.0)
        channels.append(Channel(name=name, column=col, z_ss=z, residual=res,
                                dc=float(abs((C @ z).item())), tol=64 * aug.M0.shape[0] * 2.2e-16 * max(scale, 1.0)))
    return ErrorSystem(descriptor=aug, C=C, lo=lo, hi=hi, channels=tuple(channels),
                       noise=_noise_channels(loop, blocks, M0.shape[0]))
