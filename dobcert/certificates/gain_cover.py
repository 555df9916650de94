"""A gain certified box by box: a cover of the plant box × τ_q cell with one BRL solution per leaf.

One P for the whole plant box and the whole τ_q cell can be loose for a gain (the noise
channels, ``docs/recovery.md`` §8, §10: P must serve every g, F of the box and the σ_k =
τ_q^-k box is wider than the curve it contains). Because the plant parameters are
constant and τ_q is fixed in each loop, the H∞ norm over the box × cell is the largest of
the norms over the members of any cover of it, so

    sup over the box × cell ‖T‖∞  ≤  max over the leaves γ_leaf,

each leaf carrying its own bounded-real-lemma solution (:mod:`dobcert.lmi.recovery`) for the
loop narrowed to its sub-box (:func:`dobcert.certificates.partition.narrowed_loop`) and its
τ_q sub-interval. The boxes of a :class:`GainNode` tree are the plant box followed by the
entry ``(TAU_Q, a, b)``; the cover is checked exactly, in rationals, by the same function as
the stability partitions (:func:`dobcert.certificates.partition.cover_problems`).

:func:`refine_channel` is the branch and bound that builds the tree: it halves the leaf
that attains the largest γ, along the direction (a plant parameter or τ_q) of the widest
relative extent not yet tried on it, keeps the split only when both halves certify a
γ below their parent's (so the refined γ never exceeds the unrefined one), and stops when
that leaf's γ is within ``target`` of the sampled lower bound in the leaf, when no split
of it helps, or when ``max_boxes`` leaves are reached. :func:`verify_cover` re-checks a
stored tree from the loop alone.

Examples
--------
>>> import dobcert
>>> root_box(dobcert.examples.paper(), (0.1, 0.105))   # what a cover of this cell must cover
(('g', 1.0, 4.0), ('F2[1]', -3.0, -2.0), ('@tau_q', 0.1, 0.105))
>>> opts = RefineOptions(max_boxes=16)   # certify_recovery(loop, cell, refine=opts): n_y, n_u refined
>>> opts.target, opts.channels
(1.1, ('n_y', 'n_u'))
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, ClassVar

import numpy as np

from dobcert.certificates.certificate import strict_keys
from dobcert.certificates.files import Fields
from dobcert.certificates.partition import Box, TreeNode, box_of, cover_problems, halves, narrowed_loop
from dobcert.core.exceptions import ModelError, VerificationError
from dobcert.lmi.check import Condition
from dobcert.lmi.recovery import GainSolution, check_channel
from dobcert.lmi.status import CellStatus

__all__ = ["TAU_Q", "MAX_GAMMA2", "RefineOptions", "GainNode", "claimed_gamma", "read_solution", "refine_channel",
           "verify_cover", "root_box"]

#: The name of the τ_q entry of a cover's boxes (not a valid parameter name, so it cannot clash).
TAU_Q = "@tau_q"
#: Largest γ² a file may state. The check forms γ² I beside P M and C^T C (lmi/recovery.py),
#: so a γ² of 1e300 overflows it; within 1e150 (γ ≤ 1e75, far above any bound of use) the
#: products with the loop data's entries (≤ 1e6) stay inside the float range.
MAX_GAMMA2 = 1e150


def claimed_gamma(gamma2: float) -> float:
    """The γ a certificate states for a checked γ²: √γ² rounded up by one ulp (never below)."""
    return float(np.nextafter(math.sqrt(gamma2), math.inf))


@dataclass(frozen=True)
class RefineOptions:
    """How far :func:`refine_channel` refines a channel's gain (``dobcert recovery --refine``).

    Attributes
    ----------
    max_boxes : int
        Most leaves per channel (1: no refinement, the single-box certificate).
    target : float
        Stop when the largest leaf γ is within ``target`` × the sampled lower bound in that
        leaf (> 1; default 1.10).
    channels : tuple of str
        The channels refined (default the noise gains "n_y", "n_u").
    n_random, n_tau_v, n_omega, seed : int
        The sampling of each leaf's lower bound (:func:`dobcert.references.recovery.sampled_gains`).
    max_seconds : float
        No split is started after this many seconds of one channel's refinement (default inf).
    """

    max_boxes: int = 1
    target: float = 1.10
    channels: tuple = ("n_y", "n_u")
    n_random: int = 2
    n_tau_v: int = 4
    n_omega: int = 300
    seed: int = 0
    max_seconds: float = math.inf

    def __post_init__(self) -> None:
        if isinstance(self.max_seconds, bool) or not isinstance(self.max_seconds, (int, float)) or not self.max_seconds > 0:
            raise ModelError("max_seconds", f"must be a number > 0 (inf for none), got {self.max_seconds!r}")
        for name in ("max_boxes", "n_tau_v", "n_omega"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ModelError(name, f"must be an integer >= 1, got {v!r}")
        for name in ("n_random", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ModelError(name, f"must be an integer >= 0, got {v!r}")
        if isinstance(self.target, bool) or not isinstance(self.target, (int, float)) or not self.target > 1:
            raise ModelError("target", f"must be a number above 1, got {self.target!r}")
        if not isinstance(self.channels, tuple) or not all(isinstance(c, str) for c in self.channels):
            raise ModelError("channels", f"must be a tuple of channel names, got {self.channels!r}")

    def to_dict(self) -> dict:
        return {"max_boxes": self.max_boxes, "target": self.target, "channels": list(self.channels),
                "n_random": self.n_random, "n_tau_v": self.n_tau_v, "n_omega": self.n_omega, "seed": self.seed,
                "max_seconds": self.max_seconds}


@dataclass(frozen=True, eq=False)
class GainNode(TreeNode):
    """A node of a gain cover (:class:`~dobcert.certificates.partition.TreeNode`): a box (plant
    entries, then ``(TAU_Q, a, b)``) whose leaves hold a ``solution`` (a :class:`GainSolution`)."""

    solution: GainSolution | None = field(default=None, repr=False)
    LEAF: ClassVar[str] = "solution"

    @property
    def gamma2(self) -> float:
        """The largest γ² of the leaves (inf when a leaf has no solution)."""
        return max((math.inf if x.solution is None else x.solution.gamma2 for x in self.leaves()), default=math.inf)

    def payload(self) -> GainSolution | None:
        return self.solution

    @classmethod
    def leaf(cls, box: Box, value: Any, f: Fields, at: str) -> "GainNode":
        return cls(box, solution=None if value is None else read_solution(f, value, at))

    @classmethod
    def from_dict(cls, d: Any, f: Fields, at: str = "cover") -> "GainNode":
        """Read a node strictly (:meth:`~dobcert.certificates.partition.TreeNode.read`); leaves as
        :func:`read_solution`."""
        return cls.read(d, f, at)


def read_solution(f: Fields, d: Any, at: str) -> GainSolution:
    """A stored BRL solution, read strictly (γ² a finite number in [0, MAX_GAMMA2], R1/R2 matrices or null)."""
    if not isinstance(d, dict):
        raise f.fail(at, "must be an object or null")
    strict_keys(f, d, ("channel", "form", "gamma2", "lyapunov", "R1", "R2"), at)
    gamma2 = f.number(d, "gamma2", f"{at}.gamma2")
    if not 0 <= gamma2 <= MAX_GAMMA2:
        raise f.fail(f"{at}.gamma2", f"must lie in [0, {MAX_GAMMA2:g}] (beyond it the check's matrices overflow), "
                                     f"got {gamma2:g}")

    def mat(key: str) -> np.ndarray | None:
        v = f.get(d, key, f"{at}.{key}", default=None)
        return None if v is None else f.matrix(v, f"{at}.{key}")

    return GainSolution(channel=f.text(d, "channel", f"{at}.channel"), form=f.text(d, "form", f"{at}.form"),
                        gamma2=gamma2, lyapunov=f.lyapunov(f.obj(d, "lyapunov", f"{at}.lyapunov"), f"{at}.lyapunov"),
                        R1=mat("R1"), R2=mat("R2"))


def root_box(loop, tau_q) -> Box:
    """The box a cover of ``loop``'s plant box × the cell ``tau_q`` must have at its root."""
    return (*box_of(loop), (TAU_Q, float(tau_q[0]), float(tau_q[1])))


class _Leaves:
    """The error systems of the sub-boxes, built once each (the loop data are cached on them)."""

    def __init__(self, loop):
        self.loop = loop
        self._es: dict = {}

    def es(self, box: Box):
        from dobcert.systems.error import error_system

        plant = box[:-1]
        if plant not in self._es:
            self._es[plant] = error_system(narrowed_loop(self.loop, plant))
        return self._es[plant]

    def narrowed(self, box: Box):
        return narrowed_loop(self.loop, box[:-1])


def _split(loop, box: Box, j: int) -> tuple[float, tuple] | None:
    """(split point, halves) of a cover box along entry j: a plant parameter as the stability
    partitions halve it (:func:`dobcert.certificates.partition.halves`), τ_q at its midpoint."""
    if j < len(box) - 1:
        out = halves(loop, box[:-1], j)
        return None if out is None else (out[0], tuple((*k, box[-1]) for k in out[1]))
    name, lo, hi = box[j]
    m = (lo + hi) / 2
    if not lo < m < hi:
        return None
    return m, (box[:j] + ((name, lo, m),), box[:j] + ((name, m, hi),))


def refine_channel(loop, name: str, tau_q, tau_v_max: float, first, certify_leaf: Callable[[Any, tuple], Any],
                   options: RefineOptions) -> tuple[GainNode | None, Any, int]:
    """Branch and bound on one channel's γ over sub-boxes of the plant box × τ_q cell.

    ``first`` is the channel's single-box answer (``.status``, ``.solution``) and
    ``certify_leaf(error_system, (a, b))`` certifies the channel on a leaf (the same call,
    on the narrowed loop). Returns (cover or None when no split was kept, the answer of the
    leaf with the largest γ, the number of leaf solves).
    """
    from dobcert.references.recovery import sampled_gains

    leaves = _Leaves(loop)
    root = root_box(loop, tau_q)
    widths = [hi - lo if n != TAU_Q else math.log(hi / lo) for n, lo, hi in root]
    answers: dict = {root: first}
    tree: dict = {}
    lower: dict = {}
    solves = 0

    def gamma2(bx: Box) -> float:
        a = answers[bx]
        return a.solution.gamma2 if a.status is CellStatus.CERTIFIED and a.solution is not None else math.inf

    def rel(bx: Box, j: int) -> float:
        n, lo, hi = bx[j]
        w = math.log(hi / lo) if n == TAU_Q else hi - lo
        return w / widths[j] if widths[j] > 0 else 0.0

    def solve(bx: Box):
        nonlocal solves
        solves += 1
        return certify_leaf(leaves.es(bx), (bx[-1][1], bx[-1][2]))

    def g2_of(out) -> float:
        return out.solution.gamma2 if out.status is CellStatus.CERTIFIED and out.solution is not None else math.inf

    t0 = time.perf_counter()
    while len(answers) < options.max_boxes and time.perf_counter() - t0 < options.max_seconds:
        worst = max(answers, key=lambda bx: (gamma2(bx), float(np.prod([rel(bx, j) for j in range(len(bx))]))))
        g2 = gamma2(worst)
        if worst not in lower:
            a, b = worst[-1][1], worst[-1][2]
            lower[worst] = sampled_gains(leaves.narrowed(worst), (a, b), tau_v_max, n_random=options.n_random,
                                         n_tau_v=options.n_tau_v, n_omega=options.n_omega, seed=options.seed,
                                         channels=(name,))[name]
        s = lower[worst]
        if math.isfinite(g2) and s.value > 0 and math.sqrt(g2) <= options.target * s.value:
            break
        where = _argmax_point(leaves.narrowed(worst), s)
        where = where if where is not None and len(where) == len(worst) else None
        # per direction, the half holding the sampled worst point: the split that lowers it most is kept
        trials = []
        for j in sorted(range(len(worst)), key=lambda i: -rel(worst, i)):  # widest (relative to the root) first
            halves_ = _split(loop, worst, j) if rel(worst, j) > 0 else None
            if halves_ is None:
                continue
            m, kids = halves_
            side = 0 if where is None or where[j] <= m else 1
            out = solve(kids[side])
            trials.append((g2_of(out), j, m, kids, side, out))
            if where is None:  # no argmax to follow: the widest direction that halves
                break
        if not trials:
            break
        new, j, m, kids, side, out = min(trials, key=lambda t: (t[0], t[1]))
        other = solve(kids[1 - side])
        outs = [out, other] if side == 0 else [other, out]
        if not (max(g2_of(o) for o in outs) < g2 or not math.isfinite(g2)):
            break
        del answers[worst]
        tree[worst] = (worst[j][0], m, kids)
        answers.update(zip(kids, outs))
    if not tree:
        return None, first, solves

    def node(bx: Box) -> GainNode:
        if bx in tree:
            split, m, kids = tree[bx]
            return GainNode(bx, split, m, tuple(node(k) for k in kids))
        a = answers[bx]
        return GainNode(bx, solution=a.solution if a.status is CellStatus.CERTIFIED else None)

    worst = max(answers, key=gamma2)
    return node(root), answers[worst], solves


def _argmax_point(loop, sampled) -> tuple | None:
    """The sampled worst point as cover coordinates (θ of the loop's parameters, then τ_q), or None."""
    try:
        theta = loop.plant.theta(loop.plant.make_point(sampled.plant))
    except (AttributeError, KeyError, TypeError, ValueError, ModelError):
        return None
    return (*(float(t) for t in np.atleast_1d(theta)), float(sampled.tau_q))


def verify_cover(loop, cover: GainNode, channel: str, method: str, tau_q, tau_v_max: float) -> tuple[list, list, list]:
    """Re-check a gain cover: the exact cover of the plant box × cell, then every leaf's BRL
    solution on its own narrowed loop and τ_q interval (:func:`dobcert.lmi.recovery.check_channel`).

    Returns (conditions, problems, leaf γ² values); the cover proves γ only when ``problems`` is
    empty, and then for every γ ≥ √(max γ²).
    """
    problems = [f"{channel}.{p}" for p in cover_problems(cover, root_box(loop, tau_q), has_leaf=lambda n: n.solution is not None)]
    names = [n for n, _, _ in cover.box]
    if names.count(TAU_Q) != 1 or names[-1] != TAU_Q:
        problems.append(f"{channel}.cover: the last entry of a box must be {TAU_Q!r}")
    if problems:
        return [], problems, []
    leaves = _Leaves(loop)
    conds: list[Condition] = []
    gammas = []
    for i, leaf in enumerate(cover.leaves()):
        sol = leaf.solution
        if sol is None:  # cover_problems refuses it; kept for the type checker
            problems.append(f"{channel}.cover leaf {i}: no solution")
            continue
        if sol.channel != channel or sol.lyapunov.method != method:
            problems.append(f"{channel}.cover leaf {i}: the stored solution is for {sol.channel}/{sol.lyapunov.method}")
            continue
        try:
            rep = check_channel(leaves.es(leaf.box), sol, (leaf.box[-1][1], leaf.box[-1][2]), tau_v_max)
        except (FloatingPointError, ModelError, VerificationError) as exc:
            problems.append(f"{channel}.cover leaf {i}: not checked ({exc})")
            continue
        conds += [replace(k, name=f"{channel}.cover[{i}].{k.name}") for k in rep.conditions]
        if not rep.ok:
            problems.append(f"{channel}.cover leaf {i} {leaf.box}: " + ("; ".join(rep.reasons) or "the check failed"))
        gammas.append(sol.gamma2)
    return conds, problems, gammas
