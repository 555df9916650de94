"""Theorem 2 of Joo (2024): the analytic τ_q interval, from the paper's γ's.

Everything follows ``docs/theory.md`` §4 ("Theorem 2: the analytic τ_q
interval"), which restores the signs the paper's text lost:

* the Lyapunov matrices (Theorem 2's proof): P_s F_s + F_sᵀ P_s = −2I,
  P_f A_f + A_fᵀ P_f = −2I, P_v A_v + A_vᵀ P_v = −2I, with F_s (23), A_f (24) and the
  reduced matrices of :func:`dobcert.reduced`;
* γ1 … γ12 (induced 2-norms)::

      γ1 = ‖P_s A_xq + F_qᵀ P_f‖     γ2 = ‖P_s A_xv‖              γ3 = ‖P_f A_f⁻¹ A_qx A_xq‖
      γ4 = ‖P_f A_qv‖                γ5 = ‖P_f A_f⁻¹ A_qx A_xv‖    γ6 = ‖P_f B_r‖ · sup‖θ‖
      γ7 = ‖F_vᵀ P_v‖                γ8 = ‖P_v A_v⁻¹ A_vq A_f‖     γ9 = ‖P_v A_v⁻¹ A_vx A_xq‖
      γ10 = ‖P_v A_v⁻¹ A_vq A_qv‖    γ11 = ‖P_v A_v⁻¹ A_vx A_xv‖   γ12 = ‖P_v B̄_r‖ · sup‖θ‖

  **γ9 is the corrected form (docs/theory.md §4)**, ‖P_v A_v⁻¹ A_vx A_xq‖: the printed
  ‖P_v A_f⁻¹ A_qx A_xq‖ does not conform (P_v is m×m, A_f⁻¹ is 2l×2l), and the Y2
  equation of (28) has A_v⁻¹ A_vx A_xq as the coefficient of Y1 (re-derived below);
* δ with 32 γ2² τ̄_v ≤ δ ≤ 1/(32 γ7² τ̄_v), the requirement τ̄_v ≤ 1/(16 γ11), and

      τ_lo = max{16 γ10 τ̄_v, 64 γ4² τ̄_v/δ, 64 γ8² δ τ̄_v}
      τ_hi = min{1/(8(2γ1² + γ3)), δ/(64 γ5² τ̄_v), 1/(64 δ γ9² τ̄_v)}

  (a γ equal to 0 removes its term). Every τ_q in (τ_lo, τ_hi) is then stable for
  every 0 < τ_v ≤ τ̄_v.

γ6 and γ12 need a bound sup_t ‖θ(t)‖ on θ = [X_N; V; V̇] (``signal_bounds``); they are 0
when y_r = d = 0 (the default). They enter only the ultimate bound, not the interval.
The ultimate bound itself (garbled in the text) is not implemented.

Re-derivation (the conditions are re-derived, not copied)
----------------------------------------
With Y1 = Z1 − h1, Y2 = Z2 − h2 and X̃ = X − X_N, (27) gives exactly (28) with the
coefficient A_v⁻¹ A_vx A_xq of Y1 in the Y2 equation (hence γ9 above) and F_v X̃ (the
text prints F_v X). For V2 = ½X̃ᵀP_sX̃ + ½Y1ᵀP_fY1 + ½δY2ᵀP_vY2, writing a = ‖X̃‖,
b = ‖Y1‖, c = ‖Y2‖ and θ = 0,

    V̇2 ≤ −a² − b²/τ_q − δc²/τ_v + γ1 ab + (γ2 + δγ7) ac + (γ4/τ_q + γ5 + δγ8/τ_q + δγ9) bc
         + γ3 b² + δ(γ10/τ_q + γ11) c²,

as printed. Young's inequality on each cross term, with the weights below, charges
a² at most 1/4 + 1/8 + 1/8, b² at most γ1² + γ3 + 4/(16τ_q), and c² eight times
δ/(16τ̄_v) ≤ δ/(16τ_v): γ1ab ≤ a²/4 + γ1²b²; γ2ac ≤ a²/8 + 2γ2²c² (needs δ ≥ 32γ2²τ̄_v);
δγ7ac ≤ a²/8 + 2δ²γ7²c² (needs δ ≤ 1/(32γ7²τ̄_v)); γ4bc/τ_q ≤ b²/(16τ_q) + 4γ4²c²/τ_q
(needs τ_q ≥ 64γ4²τ̄_v/δ); δγ8bc/τ_q (needs τ_q ≥ 64γ8²δτ̄_v); γ5bc (needs
τ_q ≤ δ/(64γ5²τ̄_v)); δγ9bc (needs τ_q ≤ 1/(64δγ9²τ̄_v)); δγ10c²/τ_q (needs
τ_q ≥ 16γ10τ̄_v); δγ11c² (needs τ̄_v ≤ 1/(16γ11)); and 2γ1² + γ3 < 1/(8τ_q) gives
γ1² + γ3 < 1/(8τ_q). Altogether V̇2 ≤ −a²/2 − (5/8) b²/τ_q − δc²/(2τ_v) < 0: **the
conditions of Theorem 2 are sufficient, as stated; no disagreement was found.** They
are not tight: the b² budget alone would allow γ1² + γ3 < 3/(4τ_q), i.e. a first τ_hi
term six to twelve times larger. This module implements the paper's conditions unchanged.

Robust evaluation
-----------------
The γ's depend on the plant, and so do P_s, P_f, P_v: each plant has its own V2
(time-invariant uncertainty), so an interval valid for several plants is the
intersection of their intervals for one common δ. With ``plant=None`` the points are
the box's vertices and a tensor grid of ``n_grid`` (≥ 5) points per uncertain
parameter (the vertices are on it). This is a sampled robust bound: it holds at the
evaluated points, not provably between them. A plant in physical parameters is evaluated
on the grid of its rigorous enclosure (:func:`~dobcert.model.physical.coefficient_loop`), a
box holding every physical plant, and ``over`` says so. More points can only narrow the
intersection, so the evaluation stops once the answer is empty or Theorem 2 fails at a
point (:func:`_points`): p = 10 has 5^10 grid points, and an empty answer is usually
settled by the first 25.

The choice of δ: every τ_lo term depends on one γ and increases with it, so the
intersection over points is τ_lo(δ) = max{L0, L1/δ, L2·δ} with L0 = max 16γ10τ̄_v,
L1 = max 64γ4²τ̄_v, L2 = max 64γ8²τ̄_v over the points; likewise τ_hi(δ) =
min{H0, H1·δ, H2/δ} and the δ range is [max 32γ2²τ̄_v, min 1/(32γ7²τ̄_v)]. The per-point
optimal δ differ, but log(τ_hi/τ_lo) of the intersection is a concave piecewise-linear
function of log δ, so its maximum over the common range is attained at a range end or
at a kink (L0 = L1/δ, L0 = L2δ, L1/δ = L2δ, and the same for H): :func:`analytic_bounds`
evaluates all of those candidates and takes the best. This is exactly the δ that
maximises log(τ_hi/τ_lo) of the intersected interval. When the δ range is empty, the
reported δ is the geometric mean of its two ends (where both violations are equal)
and τ_lo, τ_hi are evaluated there for information only.

Examples
--------
>>> import dobcert
>>> b = analytic_bounds(dobcert.examples.paper())         # robust over the box, τ̄_v = 0.02
>>> b.interval is None, [v.split(":")[0] for v in b.violations]
(True, ['delta range empty', 'tau_lo >= tau_hi'])
>>> b2 = analytic_bounds(dobcert.examples.paper(), tau_v_max=1e-8)
>>> b2.interval is not None and b2.interval[0] < b2.interval[1]
True
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.serial import jsonable
from dobcert.model.loop import DOBLoop, PlantPoint, resolve_tau_v_max
from dobcert.model.physical import coefficient_loop, enclosure_text, is_physical
from dobcert.references.gammas import PointGammas, analytic_points, gammas_at, spread_points

__all__ = ["AnalyticBounds", "PointGammas", "analytic_bounds", "gammas_at", "analytic_points", "tau_v_threshold",
           "short_reason"]

#: Names of the three τ_lo and τ_hi terms, in the order of Theorem 2.
TAU_LO_TERMS = ("16 gamma10 tau_v", "64 gamma4^2 tau_v / delta", "64 gamma8^2 delta tau_v")
TAU_HI_TERMS = ("1/(8 (2 gamma1^2 + gamma3))", "delta / (64 gamma5^2 tau_v)", "1/(64 delta gamma9^2 tau_v)")

#: Two values within this relative distance of each other tie: every term (and every plant
#: point) that ties with the max or min is reported as attaining it, in the order of
#: Theorem 2 (of the points). The best δ often sits where two terms are equal by
#: construction (a kink, L1/δ = L2 δ), and each term is a few flops from the γ's, so such
#: terms differ by rounding only (a few ulp, ~1e-16 relative), which decides nothing; 1e-9
#: is far above that and far below any difference that matters for the interval.
TIE_RTOL = 1e-9
#: Plant points of the first chunk of the robust evaluation (all of a 5 × 5 grid: p ≤ 2 evaluates every point).
FIRST_CHUNK = 25


def _tie(v: float, best: float) -> bool:
    return v == best or abs(v - best) <= TIE_RTOL * abs(best)


def _attaining(values: Sequence[float], largest: bool) -> tuple[int, ...]:
    """Indices (in order) of the values that tie with the largest (or smallest) one."""
    best = max(values) if largest else min(values)
    return tuple(i for i, v in enumerate(values) if _tie(v, best))


@dataclass(frozen=True)
class _Constants:
    """τ̄_v-free constants of the intersected conditions (see the module docstring)."""

    L: tuple    # τ_lo = max{L0 τ̄, L1 τ̄/δ, L2 τ̄ δ}
    H: tuple    # τ_hi = min{H0, H1 δ/τ̄, H2/(δ τ̄)}   (inf: term removed)
    d_lo: float  # δ ≥ d_lo τ̄
    d_hi: float  # δ ≤ d_hi / τ̄
    g11: float   # max γ11
    argmax: dict  # which point index gives each constant


def _constants(points: list[PointGammas]) -> _Constants:
    def inv(x: float) -> float:
        return math.inf if x == 0 else 1.0 / x

    cols = {
        "L0": [16 * p.gammas[10] for p in points],
        "L1": [64 * p.gammas[4] ** 2 for p in points],
        "L2": [64 * p.gammas[8] ** 2 for p in points],
        "H0": [inv(8 * (2 * p.gammas[1] ** 2 + p.gammas[3])) for p in points],
        "H1": [inv(64 * p.gammas[5] ** 2) for p in points],
        "H2": [inv(64 * p.gammas[9] ** 2) for p in points],
        "dlo": [32 * p.gammas[2] ** 2 for p in points],
        "dhi": [inv(32 * p.gammas[7] ** 2) for p in points],
        "g11": [p.gammas[11] for p in points],
    }
    # the first point (in the order of ``points``) that attains each constant, ties within TIE_RTOL included
    pick = {k: _attaining(v, largest=k in ("L0", "L1", "L2", "dlo", "g11"))[0] for k, v in cols.items()}
    val = {k: cols[k][i] for k, i in pick.items()}
    return _Constants(L=(val["L0"], val["L1"], val["L2"]), H=(val["H0"], val["H1"], val["H2"]),
                      d_lo=val["dlo"], d_hi=val["dhi"], g11=val["g11"], argmax=pick)


def _terms(c: _Constants, tv: float, delta: float) -> tuple[tuple, tuple]:
    lo = (c.L[0] * tv, c.L[1] * tv / delta, c.L[2] * tv * delta)
    hi = (c.H[0], c.H[1] * delta / tv, c.H[2] / (delta * tv))
    return lo, hi


def _best_delta(c: _Constants, tv: float) -> float:
    """δ in [d_lo τ̄, d_hi/τ̄] maximising log τ_hi(δ) − log τ_lo(δ) (assumes the range is non-empty)."""
    lo, hi = c.d_lo * tv, c.d_hi / tv
    L0, L1, L2 = (x * tv for x in c.L)
    H0, H1, H2 = c.H[0], c.H[1] / tv, c.H[2] / tv
    cand = [lo, hi, 1.0]
    for num, den in ((L1, L0), (L0, L2), (H0, H1), (H2, H0)):       # L1/δ = L0, L2 δ = L0, H1 δ = H0, H2/δ = H0
        if 0 < num < math.inf and 0 < den < math.inf:
            cand.append(num / den)
    for a, b in ((L1, L2), (H2, H1)):                                # L1/δ = L2 δ, H2/δ = H1 δ
        if 0 < a < math.inf and 0 < b < math.inf:
            cand.append(math.sqrt(a / b))
    cand = [min(max(x, lo), hi) for x in cand]
    cand = [x for x in cand if 0 < x < math.inf]
    if not cand:
        return 1.0

    def score(d: float) -> tuple[float, float]:
        tl, th = _terms(c, tv, d)
        tlo, thi = max(tl), min(th)
        if tlo <= 0:
            return (math.inf, thi)
        return (math.log(thi) - math.log(tlo) if thi > 0 else -math.inf, thi)

    return max(cand, key=score)


@dataclass(frozen=True, eq=False)
class AnalyticBounds:
    """Theorem 2's interval at one τ̄_v, at one plant or robustly over sampled box points.

    Attributes
    ----------
    gammas : dict
        γ_i keyed 1 … 12: at the plant, or (robust) the largest value over the points.
    delta : float
        The chosen δ (the maximiser of log(τ_hi/τ_lo); see the module docstring).
    delta_range : (float, float)
        [32 γ2² τ̄_v, 1/(32 γ7² τ̄_v)] (robust: intersected over the points; may be empty, lo > hi).
    interval : (float, float) or None
        (τ_lo, τ_hi) when every condition holds; None when the interval is empty.
    reason : str
        "all conditions hold", or every violated condition with its numbers, "; "-separated.
    violations : tuple of str
        The violated conditions one by one (empty when ``interval`` is not None).
    tau_lo, tau_hi : float
        max and min of their terms at ``delta`` (also when the interval is empty).
    tau_lo_terms, tau_hi_terms : dict
        Each term of Theorem 2 by name (:data:`TAU_LO_TERMS`, :data:`TAU_HI_TERMS`) at ``delta``.
    tau_lo_active, tau_hi_active : tuple of str
        The names of the terms that attain τ_lo and τ_hi, in the order of Theorem 2: more
        than one when terms tie within :data:`TIE_RTOL` (at the best δ two terms are often
        equal by construction); empty when Theorem 2 does not apply at any point.
    active_plants : dict
        ``{"tau_lo": plant, "tau_hi": plant}``: the first evaluated plant whose γ's give the
        first active term (ties within :data:`TIE_RTOL` resolved by the order of ``points``).
    tau_v_max : float
    gamma11_bound : float
        1/(16 γ11) (inf when γ11 = 0).
    P_s, P_f, P_v : ndarray
        Lyapunov matrices at the plant (robust: at the loop's default plant, the actual
        plant or the box centre; per-point matrices are in ``points``).
    points : tuple of PointGammas
        Every evaluated plant.
    robust : bool
        True when evaluated over the box (``plant=None``).
    theta_sup : float
        The signal bound used for γ6 and γ12.
    over : str
        What the points are a grid of: ``"box"``, ``"one plant"``, or a physical plant's enclosure.
    """

    gammas: dict
    delta: float
    delta_range: tuple
    interval: tuple | None
    reason: str
    violations: tuple
    tau_lo: float
    tau_hi: float
    tau_lo_terms: dict
    tau_hi_terms: dict
    tau_lo_active: tuple[str, ...]
    tau_hi_active: tuple[str, ...]
    tau_v_max: float
    gamma11_bound: float
    P_s: np.ndarray
    P_f: np.ndarray
    P_v: np.ndarray
    active_plants: dict = field(repr=False)
    points: tuple = field(repr=False)
    robust: bool = False
    theta_sup: float = 0.0
    over: str = "box"

    def to_dict(self) -> dict:
        """JSON-ready (inf written "inf")."""
        return jsonable({"gammas": {str(k): v for k, v in self.gammas.items()}, "delta": self.delta,
                "delta_range": list(self.delta_range), "interval": None if self.interval is None else list(self.interval),
                "reason": self.reason, "violations": list(self.violations), "tau_lo": self.tau_lo, "tau_hi": self.tau_hi,
                "tau_lo_terms": dict(self.tau_lo_terms), "tau_hi_terms": dict(self.tau_hi_terms),
                "tau_lo_active": list(self.tau_lo_active), "tau_hi_active": list(self.tau_hi_active),
                "active_plants": dict(self.active_plants),
                "tau_v_max": self.tau_v_max, "gamma11_bound": self.gamma11_bound, "robust": self.robust,
                "n_points": len(self.points), "theta_sup": self.theta_sup, "over": self.over})

    def __repr__(self) -> str:
        iv = "empty" if self.interval is None else f"[{self.interval[0]:.4g}, {self.interval[1]:.4g}]"
        why = "" if self.interval is not None else f", reason={short_reason(self.reason)!r}"
        return f"AnalyticBounds(tau_v_max={self.tau_v_max:g}, interval={iv}, robust={self.robust}{why})"


def _evaluate(c: _Constants, tv: float) -> dict:
    """The interval and its diagnostics at τ̄_v = tv from the point-independent constants."""
    g11_bound = math.inf if c.g11 == 0 else 1.0 / (16 * c.g11)
    d_lo, d_hi = c.d_lo * tv, c.d_hi / tv
    violations = []
    if tv > g11_bound:
        violations.append(f"tau_v_max > 1/(16*gamma11): {tv:.6g} > {g11_bound:.6g}")
    if d_lo > d_hi:
        violations.append(f"delta range empty: 32 gamma2^2 tau_v = {d_lo:.6g} > 1/(32 gamma7^2 tau_v) = {d_hi:.6g}")
        delta = math.sqrt(d_lo * d_hi)
        at = f"at delta = {delta:.6g}, the geometric mean of the empty range"
    else:
        delta = _best_delta(c, tv)
        at = f"at the best delta = {delta:.6g}"
    lo_t, hi_t = _terms(c, tv, delta)
    tau_lo, tau_hi = max(lo_t), min(hi_t)
    lo_act = tuple(TAU_LO_TERMS[i] for i in _attaining(lo_t, largest=True))
    hi_act = tuple(TAU_HI_TERMS[i] for i in _attaining(hi_t, largest=False))
    if not tau_lo < tau_hi:
        violations.append(f"tau_lo >= tau_hi: tau_lo = {' = '.join(lo_act)} = {tau_lo:.6g} >= "
                          f"tau_hi = {' = '.join(hi_act)} = {tau_hi:.6g} ({at})")
    lo_key, hi_key = "L" + str(TAU_LO_TERMS.index(lo_act[0])), "H" + str(TAU_HI_TERMS.index(hi_act[0]))
    return dict(delta=delta, delta_range=(d_lo, d_hi), violations=tuple(violations),
                active_points={"tau_lo": c.argmax[lo_key], "tau_hi": c.argmax[hi_key]},
                interval=None if violations else (tau_lo, tau_hi), tau_lo=tau_lo, tau_hi=tau_hi,
                tau_lo_terms=dict(zip(TAU_LO_TERMS, lo_t)), tau_hi_terms=dict(zip(TAU_HI_TERMS, hi_t)),
                tau_lo_active=lo_act, tau_hi_active=hi_act, gamma11_bound=g11_bound)


def _theta_sup(signal_bounds: float | None) -> float:
    th = 0.0 if signal_bounds is None else signal_bounds
    try:
        th = float(th)
    except (TypeError, ValueError) as exc:
        raise ModelError("signal_bounds", f"must be a number sup ||theta(t)|| >= 0, got {signal_bounds!r}") from exc
    if not (math.isfinite(th) and th >= 0):
        raise ModelError("signal_bounds", f"must be a finite number >= 0 (sup ||theta(t)||), got {signal_bounds!r}")
    return th


def _points(loop: DOBLoop, plant: Mapping | PlantPoint | None, theta_sup: float, n_grid: int,
            tau_v_max: float | None = None) -> tuple[list[PointGammas], list[str], bool]:
    """γ's at the evaluated plants, and the messages of the plants where Theorem 2 does not apply.

    With ``tau_v_max`` (robust case), the points come from :func:`spread_points` in chunks
    of :data:`FIRST_CHUNK`, 2·FIRST_CHUNK, … and the evaluation stops after the first chunk
    that leaves the answer settled: a point where Theorem 2 does not apply, or an empty
    interval at τ̄_v. Either is final, because every constant of :func:`_constants` is a
    max (τ_lo terms, the δ range's lower end, γ11) or a min (τ_hi terms, the δ range's upper
    end) over the points: more points can only narrow the interval. Without ``tau_v_max``
    (:func:`tau_v_threshold`, which needs every point) all points are evaluated.
    """
    if plant is not None:
        pts: Iterable[PlantPoint] = [loop.point(plant)]
    else:
        box = coefficient_loop(loop)  # a physical plant: its enclosure
        pts = spread_points(box, n_grid, small=FIRST_CHUNK) if tau_v_max is not None else analytic_points(box, n_grid)
    ok: list[PointGammas] = []
    failed: list[str] = []

    def evaluate(batch: Iterable[PlantPoint]) -> int:
        n = 0
        for p in batch:
            n += 1
            try:
                ok.append(gammas_at(loop, p, theta_sup))
            except ModelError as exc:  # A_f or F_s not Hurwitz there
                failed.append(exc.reason)
        return n

    if tau_v_max is None:
        evaluate(pts)
        return ok, failed, plant is None
    it, chunk = iter(pts), FIRST_CHUNK
    while evaluate(itertools.islice(it, chunk)) == chunk:
        if failed or _evaluate(_constants(ok), tau_v_max)["interval"] is None:
            break
        chunk *= 2
    return ok, failed, plant is None


def _not_applicable(failed: list[str], n: int) -> str:
    return f"Theorem 2 does not apply at {len(failed)} of {n} plant points, e.g. {failed[0]}"


def analytic_bounds(loop: DOBLoop, tau_v_max: float | None = None, plant: Mapping | PlantPoint | None = None, *,
                    signal_bounds: float | None = None, n_grid: int = 5) -> AnalyticBounds:
    """Theorem 2's τ_q interval (docs/theory.md §4; γ9 as corrected there, not as printed).

    Parameters
    ----------
    loop : DOBLoop
    tau_v_max : float, optional
        τ̄_v; default the loop's.
    plant : mapping or PlantPoint, optional
        One plant point. ``None`` (default): robust over the box, at the vertices and a
        tensor grid of ``n_grid`` points per uncertain parameter, with one common δ. The
        points are evaluated in chunks (:data:`FIRST_CHUNK`, doubling) until the answer is
        final: an empty interval, or a point where Theorem 2 does not apply, stays so on
        more points (docs/theory.md §4, "Robust evaluation"); ``points`` lists those evaluated.
    signal_bounds : float, optional
        sup_t ‖θ(t)‖ for γ6 and γ12 (default 0: y_r = d = 0). They do not affect the interval.
    n_grid : int
        Grid points per uncertain parameter (>= 5 as the issue asks; 2 gives the vertices only).

    Returns
    -------
    AnalyticBounds
        ``interval`` is None when empty, and ``reason`` says which condition emptied it.
        Where A_f (24) or F_s (23) is not Hurwitz at an evaluated plant (Lemma 1 fails
        there), Theorem 2 does not apply: the interval is None and the reason says so
        first; the γ's of the other points are still reported (NaN when there are none).

    Raises
    ------
    ModelError
        On a bad argument.

    Examples
    --------
    >>> import dobcert
    >>> b = analytic_bounds(dobcert.examples.paper(), plant={"g": 1.0, "F2": [0.0, -3.0]}, tau_v_max=1e-4)
    >>> b.tau_lo_active                  # the best delta is where these two are equal: a tie
    ('64 gamma4^2 tau_v / delta', '64 gamma8^2 delta tau_v')
    >>> b.tau_hi_active
    ('1/(8 (2 gamma1^2 + gamma3))',)
    """
    tv = resolve_tau_v_max(loop, tau_v_max)
    th = _theta_sup(signal_bounds)
    points, failed, robust = _points(loop, plant, th, n_grid, tv)
    over = "one plant" if not robust else \
        f"normal-form box {enclosure_text(loop.plant)}" if is_physical(loop.plant) else "box"
    n = len(points) + len(failed)
    if not points:
        nan, empty = math.nan, np.zeros((0, 0))
        return AnalyticBounds(gammas={i: nan for i in range(1, 13)}, delta=nan, delta_range=(nan, nan), interval=None,
                              reason=_not_applicable(failed, n), violations=(_not_applicable(failed, n),), tau_lo=nan,
                              tau_hi=nan, tau_lo_terms={k: nan for k in TAU_LO_TERMS},
                              tau_hi_terms={k: nan for k in TAU_HI_TERMS}, tau_lo_active=(), tau_hi_active=(),
                              tau_v_max=tv, gamma11_bound=nan, P_s=empty, P_f=empty, P_v=empty, active_plants={},
                              points=(), robust=robust, theta_sup=th, over=over)
    ev = _evaluate(_constants(points), tv)
    if failed:  # the interval over the points where it applies is for information only
        ev["violations"] = (_not_applicable(failed, n),) + ev["violations"]
        ev["interval"] = None
    ev["active_plants"] = {k: points[i].plant for k, i in ev.pop("active_points").items()}
    gam = {i: max(p.gammas[i] for p in points) for i in range(1, 13)}
    ref = points[0]
    if robust:
        try:
            ref = gammas_at(loop, None, th)
        except ModelError:
            pass
    reason = "; ".join(ev["violations"]) or "all conditions hold"
    return AnalyticBounds(gammas=gam, reason=reason,
                          tau_v_max=tv, P_s=ref.P_s, P_f=ref.P_f, P_v=ref.P_v, points=tuple(points), robust=robust,
                          theta_sup=th, over=over, **ev)


def tau_v_threshold(loop: DOBLoop, plant: Mapping | PlantPoint | None = None, *, n_grid: int = 5,
                    rtol: float = 1e-9) -> float:
    """The τ̄_v below which Theorem 2's interval is non-empty (sup of such τ̄_v).

    The γ's do not depend on τ̄_v, and every condition of Theorem 2 relaxes when τ̄_v
    decreases (at a fixed δ, τ_lo terms scale with τ̄_v, τ_hi terms with 1/τ̄_v or not at
    all, and the δ range widens), so the set of good τ̄_v is an interval (0, τ*); τ* is
    found by bisection to relative tolerance ``rtol``. Robust over the box when
    ``plant`` is None (the points of :func:`analytic_bounds`).

    Returns
    -------
    float
        τ*, reported as the largest τ̄_v found with a non-empty interval; 0.0 when
        Theorem 2 does not apply at some evaluated plant (A_f or F_s not Hurwitz there).

    Examples
    --------
    >>> import dobcert
    >>> t = tau_v_threshold(dobcert.examples.paper())
    >>> analytic_bounds(dobcert.examples.paper(), tau_v_max=t).interval is not None
    True
    """
    points, failed, _ = _points(loop, plant, 0.0, n_grid)
    if failed:
        return 0.0
    c = _constants(points)

    def ok(tv: float) -> bool:
        return _evaluate(c, tv)["interval"] is not None

    lo = loop.tau_v_max
    while not ok(lo):
        lo /= 2
        if lo < 1e-300:
            raise ModelError("loop", "Theorem 2's interval is empty for every tau_v_max")
    hi = 2 * lo
    while ok(hi):
        lo, hi = hi, 2 * hi
        if hi > 1e300:
            return math.inf
    while hi / lo - 1 > rtol:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def short_reason(reason: str) -> str:
    """The names of the violated conditions of a Theorem 2 reason, without the numbers.

    Examples
    --------
    >>> short_reason("delta range empty: 32 gamma2^2 tau_v = 3.2 > 0.017; tau_lo >= tau_hi: tau_lo = 102")
    'delta range empty; tau_lo >= tau_hi'
    """
    return "; ".join(part.split(":")[0].strip() for part in reason.split(";"))
