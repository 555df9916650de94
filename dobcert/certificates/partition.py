"""Box partition: one verified Lyapunov certificate per sub-box of the plant box.

One affine P(θ) per τ_q cell can be too little where the loop is nearly unstable inside
the box (README, "Known limits"; the ``gap`` example). Because the plant parameters are
*constant* (Assumption 1), a τ_q cell is robustly stable on the box as soon as it is
robustly stable on each member of a cover of the box by sub-boxes, and each sub-box may
have its own P: the Lyapunov function only has to exist for each fixed θ. So
:class:`PartitionCertifier` runs a branch and bound over θ beside the τ_q cells: it
halves a failing sub-box at the midpoint of one parameter (the one with the largest
curvature deficit in the failed check, else the one along which M(θ) varies most,
‖M̃_j‖₂ of :class:`~dobcert.lmi.structure.LoopData`) and certifies each half with the
ordinary :class:`~dobcert.certificates.certifier.Certifier` on the loop whose plant box is the
half (:func:`narrowed_loop`), until every leaf is certified or ``max_boxes`` is reached.

The split tree is stored (:class:`BoxNode`). :func:`verify_partition` checks, in exact
rational arithmetic (:class:`fractions.Fraction` of the stored floats), that the root is
the loop's box and that every split node's two children are its two halves at the
stored split point, so the leaves cover the box exactly (a guillotine partition); then it
re-checks every leaf certificate against its own sub-box loop with
:func:`dobcert.certificates.certifier.verify` (fingerprint, digest, numpy check, margins).

Examples
--------
>>> import dobcert
>>> loop = dobcert.examples.paper()
>>> half = narrowed_loop(loop, {"g": (1.0, 2.5)})
>>> [(p.name, p.lo, p.hi) for p in half.plant.parameters]
[('g', 1.0, 2.5), ('F2[1]', -3.0, -2.0)]
>>> pc = PartitionCertifier(loop, "common", max_boxes=4).partition((0.1, 0.12))  # one common P fails
>>> pc.status.value, [leaf.box[0] for leaf in pc.leaves], verify_partition(pc).ok
('certified', [('g', 1.0, 2.5), ('g', 2.5, 4.0)], True)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable, ClassVar, Sequence

import numpy as np

from dobcert.certificates.certificate import (
    Certificate,
    _count,
    _digest,
    _embedded,
    binding,
    format_fields,
    header,
    strict_keys,
    verify,
    write_json,
)
from dobcert.certificates.certifier import FORMAT as CELL_FORMAT
from dobcert.certificates.certifier import Certifier, CertifyOptions
from dobcert.certificates.files import Fields, read_json
from dobcert.certificates.screen import WorstPlantScreen
from dobcert.certificates.subbox import Box, box_of, halves, narrowed_loop
from dobcert.core.exceptions import ModelError, VerificationError
from dobcert.core.log import get_logger
from dobcert.core.progress import ProgressCallback, report
from dobcert.lmi.budget import Budget
from dobcert.lmi.check import VerificationReport
from dobcert.lmi.status import CellStatus
from dobcert.model.physical import is_physical

_log = get_logger(__name__)

__all__ = ["FORMAT", "DEFAULT_MAX_BOXES", "BoxNode", "box_of", "cover_problems", "halves", "read_box", "PartitionCertificate",
           "PartitionReport", "PartitionCertifier", "narrowed_loop", "verify_partition", "read_certificate", "verify_any"]

#: File format tag of saved partition certificates.
FORMAT = "dobcert-partition/2"
#: Every top-level key of the format (anything else is refused when read).
_KEYS = ("format", "loop", "status", "tau_q", "tau_v_max", "method", "fingerprint", "source", "n_boxes", "n_solves",
         "compile_time", "solve_time", "tree", "digest")
#: Default budget of sub-boxes per τ_q cell (``--max-boxes``).
DEFAULT_MAX_BOXES = 8



def read_box(f: Fields, d, at: str) -> list:
    """A tree node's ``box``, read strictly: [name, lo, hi] entries with JSON numbers, lo ≤ hi
    (shared by the partitions' and the gain covers' nodes)."""
    if not isinstance(d, dict):
        raise f.fail(at, "must be an object")
    box = []
    for i, e in enumerate(f.array(d, "box", f"{at}.box")):
        ei = f"{at}.box[{i}]"
        if not isinstance(e, list) or len(e) != 3:
            raise f.fail(ei, "must be [name, lo, hi]")
        lo, hi = f.to_number(e[1], f"{ei}[1]"), f.to_number(e[2], f"{ei}[2]")
        if not lo <= hi:
            raise f.fail(ei, f"lower end {lo!r} exceeds upper end {hi!r}")
        box.append((f.text({"n": e[0]}, "n", f"{ei}[0]"), lo, hi))
    return box


@dataclass(frozen=True, eq=False)
class TreeNode:
    """A node of a split tree over a box: the box, and either two children (``split`` names
    the entry halved at ``at``) or a leaf payload, stored in JSON under :attr:`LEAF`. The
    stability partitions (:class:`BoxNode`) and the gain covers
    (:class:`dobcert.certificates.gain_cover.GainNode`) differ only in that payload."""

    box: Box
    split: str = ""
    at: float = float("nan")
    children: tuple = ()
    #: The JSON key of a leaf's payload.
    LEAF: ClassVar[str] = ""

    def leaves(self) -> list:
        return [self] if not self.children else [leaf for c in self.children for leaf in c.leaves()]

    def payload(self) -> Any:
        """A leaf's payload (an object with ``to_dict``), or None."""
        raise NotImplementedError

    @classmethod
    def leaf(cls, box: Box, value: Any, f: Fields, at: str) -> "TreeNode":
        """A leaf node read from its JSON payload ``value`` (an object or null) at ``at``."""
        raise NotImplementedError

    def to_dict(self) -> dict:
        d: dict = {"box": [[n, lo, hi] for n, lo, hi in self.box]}
        if self.children:
            d.update(split=self.split, at=self.at, children=[c.to_dict() for c in self.children])
        else:
            value = self.payload()
            d[self.LEAF] = None if value is None else value.to_dict()
        return d

    @classmethod
    def read(cls, d: Any, f: Fields, at: str) -> Any:
        """Read a node strictly (:class:`~dobcert.certificates.files.Fields`): a box of [name, lo, hi]
        entries with JSON numbers, and either ``split``, ``at`` and children, or a leaf payload
        (an object or null). Errors name the node's path (``tree.children[1].at``)."""
        box = tuple(read_box(f, d, at))
        if "children" in d:
            strict_keys(f, d, ("box", "split", "at", "children"), at)
            kids = f.array(d, "children", f"{at}.children")
            return cls(box, f.text(d, "split", f"{at}.split"), f.number(d, "at", f"{at}.at"),
                       tuple(cls.read(c, f, f"{at}.children[{k}]") for k, c in enumerate(kids)))
        strict_keys(f, d, ("box", cls.LEAF), at)
        return cls.leaf(box, f.get(d, cls.LEAF, f"{at}.{cls.LEAF}"), f, f"{at}.{cls.LEAF}")


@dataclass(frozen=True, eq=False)
class BoxNode(TreeNode):
    """A node of the stability split tree (:class:`TreeNode`) whose leaves hold a ``certificate``."""

    certificate: Certificate | None = field(default=None, repr=False)
    LEAF: ClassVar[str] = "certificate"

    def payload(self) -> Certificate | None:
        return self.certificate

    @classmethod
    def leaf(cls, box: Box, value: Any, f: Fields, at: str) -> "BoxNode":
        if value is not None and not isinstance(value, dict):
            raise f.fail(at, "must be an object or null")
        return cls(box, certificate=None if value is None else Certificate.from_dict(value, where=f"{f.where}: {at}"))

    @classmethod
    def from_dict(cls, d: dict, f: Fields | None = None, at: str = "tree") -> "BoxNode":
        """Read a node strictly (:meth:`TreeNode.read`); the leaves' certificates as :class:`Certificate`."""
        return cls.read(d, f or Fields("partition"), at)


@dataclass(frozen=True, eq=False)
class PartitionCertificate:
    """A τ_q cell certified box by box. CERTIFIED only when every leaf of ``root`` holds a
    verified certificate for its sub-box and the leaves cover the loop's box (module docstring).

    ``n_solves`` counts the sub-box certifier calls, ``solve_time`` their wall time.
    """

    status: CellStatus
    tau_q: tuple
    tau_v_max: float
    method: str
    fingerprint: str
    source: str
    root: BoxNode
    n_solves: int = 0
    compile_time: float = 0.0
    solve_time: float = 0.0
    digest: str = ""
    loop: dict = field(default_factory=dict)  # the loop as data, embedded once (as in format-2 cell certificates)
    #: What the file recorded that disagrees with what it is derived from (reported by verify; not written)
    inconsistent: tuple = field(default=(), repr=False)

    @property
    def leaves(self) -> list[BoxNode]:
        return self.root.leaves()

    @property
    def n_boxes(self) -> int:
        return len(self.leaves)

    def __repr__(self) -> str:
        return (f"PartitionCertificate({self.status.value}, tau_q=[{self.tau_q[0]:g}, {self.tau_q[1]:g}], "
                f"tau_v_max={self.tau_v_max:g}, method={self.method}, boxes={self.n_boxes}, solves={self.n_solves})")

    def to_dict(self) -> dict:
        """Plain-JSON form (format ``dobcert-partition/2``, the loop embedded) with a SHA-256 digest of its content."""
        d = self._payload()
        d["digest"] = _digest(d)
        return d

    def _payload(self) -> dict:
        from dobcert.core.serial import jsonable

        return jsonable({"format": FORMAT, "loop": self.loop, "status": self.status.value, "tau_q": list(self.tau_q),
                      "tau_v_max": self.tau_v_max, "method": self.method, "fingerprint": self.fingerprint,
                      "source": self.source, "n_boxes": self.n_boxes, "n_solves": self.n_solves,
                      "compile_time": self.compile_time, "solve_time": self.solve_time,
                      "tree": self.root.to_dict()})

    def sealed(self) -> "PartitionCertificate":
        """This certificate with the digest of its content."""
        return replace(self, digest=_digest(self._payload()))

    def to_json(self, path) -> Path:
        """Write the certificate to ``path`` (JSON); returns the path."""
        return write_json(path, self.to_dict())

    @classmethod
    def from_dict(cls, d: dict, where: str = "partition") -> "PartitionCertificate":
        """Rebuild from :meth:`to_dict` output, reading every field as untrusted input: the
        shared header (:func:`~dobcert.certificates.certificate.header`), the tree (:meth:`BoxNode.from_dict`),
        counts as JSON integers, times as numbers; no unknown field. A recorded ``n_boxes``
        that is not the tree's number of leaves is kept in ``inconsistent``, and
        :func:`verify_partition` answers not verified.

        Raises
        ------
        VerificationError
            Naming ``where`` and the field.
        """
        f = format_fields(d, where, FORMAT, _KEYS)
        root = BoxNode.from_dict(f.obj(d, "tree"), f)
        cert = cls(**header(d, where), root=root, n_solves=_count(f, d, "n_solves", "n_solves", default=0),
                   compile_time=_time(f, d, "compile_time"), solve_time=_time(f, d, "solve_time"))
        n_boxes = _count(f, d, "n_boxes", "n_boxes", default=cert.n_boxes)
        if n_boxes != cert.n_boxes:  # derived from the tree; the digest is recomputed from the tree, so verify reports it
            return replace(cert, inconsistent=(f"n_boxes: recorded {n_boxes}, but the tree has {cert.n_boxes} leaves",))
        return cert

    @classmethod
    def from_json(cls, path) -> "PartitionCertificate":
        cert = read_certificate(path)
        if not isinstance(cert, cls):
            raise VerificationError(f"{path}: not a partition certificate (format {CELL_FORMAT!r})")
        return cert


class PartitionCertifier:
    """Certify τ_q cells by branch and bound over the plant box (module docstring).

    Parameters
    ----------
    loop : DOBLoop
    method : {"pdlf", "common"}
    max_boxes : int
        Most sub-boxes (leaves) per cell; default :data:`DEFAULT_MAX_BOXES`.
    options : CertifyOptions, optional
    root : Certifier, optional
        The certifier of the whole box (shared with a driver so its program is compiled once).

    partition_ratio : float
        :meth:`certify` partitions only cells no wider than b/a ≤ ``partition_ratio``.
    screen : bool or callable
        Before :meth:`certify` partitions a cell, ask ``screen(tau_q, tau_v_max)`` (a
        :class:`~dobcert.certificates.screen.ScreenAnswer`) whether a partition can pay,
        and return the whole box's answer when it cannot. ``True`` (default): the worst
        plant's own cell (:class:`~dobcert.certificates.screen.WorstPlantScreen`); ``False``:
        always partition. :meth:`partition` itself never screens.

    Sub-box certifiers are cached by sub-box: splits are at midpoints, so the same
    sub-boxes recur from cell to cell and each program is compiled once.
    """

    def __init__(self, loop, method: str = "pdlf", *, max_boxes: int = DEFAULT_MAX_BOXES,
                 options: CertifyOptions | None = None, root: Certifier | None = None,
                 partition_ratio: float = math.inf, screen: bool | Callable = True):
        from dobcert.core.validate import check_count, check_positive

        self.loop, self.method, self.max_boxes = loop, method, check_count("max_boxes", max_boxes, 1)
        self.partition_ratio = check_positive("partition_ratio", partition_ratio, allow_inf=True)
        if not self.partition_ratio > 1:
            raise ModelError("partition_ratio", f"must be a number above 1, got {partition_ratio!r}")
        self.options = options or CertifyOptions()
        self.root_box = box = box_of(loop)
        self._certifiers = {box: root or Certifier(loop, method, options=self.options)}
        self._data: dict = {}
        self.budget = Budget()
        self.screen = (WorstPlantScreen(loop, method, self.options) if screen is True else screen or None)
        #: the screens run by :meth:`certify` (a :class:`ScreenAnswer` each), in order
        self.screened: list = []

    def set_budget(self, budget: Budget) -> None:
        """Solve within ``budget`` (:meth:`Certifier.set_budget`), in every sub-box; no sub-box
        is split once it is spent."""
        self.budget = budget
        for c in self._certifiers.values():
            c.set_budget(budget)

    def _certifier(self, box: Box) -> Certifier:
        if box not in self._certifiers:
            self._certifiers[box] = Certifier(narrowed_loop(self.loop, box), self.method, options=self.options)
            self._certifiers[box].set_budget(self.budget)
        return self._certifiers[box]

    def _direction(self, box: Box, cert, split: Sequence[str] | None) -> int:
        """Index of the parameter to halve: the largest curvature deficit of the failed
        check if there is one, else the largest ‖M̃_j‖₂ (M's variation over the sub-box)."""
        allowed = [i for i, (n, _, _) in enumerate(box) if split is None or n in split]
        if not allowed:
            raise ModelError("split", f"none of {split} is an uncertain parameter of the box")
        plant = narrowed_loop(self.loop, box).plant
        if is_physical(plant):  # physical parameters: the half whose enclosure shrinks most
            return plant.split_index(allowed)
        report = getattr(cert, "verification", None)
        deficit = tuple(getattr(report, "curvature_deficit", ()) or ())
        if len(deficit) == len(box) and max(deficit[i] for i in allowed) > 0:
            return max(allowed, key=lambda i: deficit[i])
        if box not in self._data:
            self._data[box] = [float(np.linalg.norm(m, 2)) for m in self._certifier(box).data.Mt]
        return max(allowed, key=lambda i: self._data[box][i])

    def partition(self, tau_q: Sequence[float], tau_v_max: float | None = None, *, first=None,
                  split: Sequence[str] | None = None, progress: ProgressCallback | None = None) -> PartitionCertificate:
        """Branch and bound over θ for one cell; ``first`` is the whole box's answer if known.

        ``split`` restricts the directions (parameter names). The result is CERTIFIED iff
        every leaf is; otherwise INCONCLUSIVE (the box budget ran out), never INFEASIBLE.
        ``progress`` gets a :class:`~dobcert.core.progress.ProgressStep` after each sub-box
        solve, of a budget of 2 ``max_boxes`` − 1 solves (each split halves one sub-box).
        """
        a, b = (float(x) for x in tau_q)
        tv = self.loop.tau_v_max if tau_v_max is None else float(tau_v_max)
        t0, n_solves, compile_time = time.perf_counter(), 0, 0.0

        def solve(box):
            nonlocal n_solves, compile_time
            n_solves += 1
            c = self._certifier(box).certify((a, b), tv)
            compile_time += float(getattr(c, "compile_time", 0.0) or 0.0)
            report(progress, "sub-box solves", n_solves, budget=2 * self.max_boxes - 1, info=f"last {c.status.value}")
            return c

        root_box = box_of(self.loop)
        first = first if first is not None else solve(root_box)
        # leaves: box -> certificate; tree: box -> (param, at, left, right)
        leaves: dict = {root_box: first}
        tree: dict = {}
        while True:
            failing = [bx for bx, c in leaves.items() if c.status is not CellStatus.CERTIFIED]
            if not failing or len(leaves) >= self.max_boxes or not root_box or self.budget.exhausted(time.perf_counter()):
                break
            bx = max(failing, key=lambda x: np.prod([(hi - lo) for _, lo, hi in x]))  # widest first
            j = self._direction(bx, leaves[bx], split)
            split_at = halves(self.loop, bx, j)
            if split_at is None:  # cannot halve (in floating point, or exactly in the loop's own form)
                break
            m, kids = split_at
            del leaves[bx]
            tree[bx] = (bx[j][0], m, kids)
            for k in kids:
                leaves[k] = solve(k)

        def node(bx):
            if bx in tree:
                name, m, kids = tree[bx]
                return BoxNode(bx, name, m, tuple(node(k) for k in kids))
            return BoxNode(bx, certificate=leaves[bx])

        ok = all(c.status is CellStatus.CERTIFIED for c in leaves.values())
        return PartitionCertificate(status=CellStatus.CERTIFIED if ok else CellStatus.INCONCLUSIVE, tau_q=(a, b),
                                    tau_v_max=tv, method=self.method, fingerprint=self.loop.fingerprint(),
                                    source=self.loop.source, root=node(root_box), n_solves=n_solves,
                                    compile_time=compile_time, solve_time=time.perf_counter() - t0,
                                    loop=_embedded(self.loop)).sealed()

    supports_quick: ClassVar[bool] = True

    def certify(self, tau_q: Sequence[float], tau_v_max: float | None = None, *, quick: bool = False):
        """The whole box's certificate if it certifies, else :meth:`partition`'s answer
        (only for cells no wider than b/a ≤ ``partition_ratio``: wider cells are split in τ_q
        first; and only where the screen says a partition can pay). ``quick``: the whole
        box's quick answer (:meth:`Certifier.certify`), never a partition."""
        first = self._certifiers[self.root_box].certify(tau_q, tau_v_max, quick=quick)
        if (quick or first.status is CellStatus.CERTIFIED or self.max_boxes < 2
                or tau_q[1] / tau_q[0] > self.partition_ratio):
            return first
        if self.screen is not None and not self.budget.exhausted(time.perf_counter()):
            answer = self.screen(tau_q, tau_v_max)
            self.screened.append(answer)
            if not answer.pays:
                _log.info("cell (%g, %g): not partitioned: the worst plant alone is %s (%s, %.2g s)", tau_q[0], tau_q[1],
                          answer.status.value, answer.plant, answer.time)
                return first
        return self.partition(tau_q, tau_v_max, first=first)


@dataclass(frozen=True)
class PartitionReport:
    """Outcome of :func:`verify_partition`. ``conditions`` are, per condition name, the
    leaf condition closest to failing; ``leaves`` the leaf reports in tree order."""

    ok: bool
    n_boxes: int
    reasons: tuple = ()
    leaves: tuple = ()
    conditions: tuple = ()
    exact: bool | None = None

    def to_dict(self) -> dict:
        from dobcert.core.serial import jsonable

        return jsonable({"ok": self.ok, "format": FORMAT, "n_boxes": self.n_boxes, "exact": self.exact,
                         "reasons": list(self.reasons), "leaves": [r.to_dict() for r in self.leaves]})


def _time(f: Fields, d: dict, key: str) -> float:
    """A recorded duration: a number >= 0 (0 when absent)."""
    t = f.number(d, key, default=0.0)
    if t < 0:
        raise f.fail(key, f"must be >= 0, got {t:g}")
    return t


def _has_certificate(node) -> bool:
    return node.certificate is not None


def cover_problems(root, box: Box, path: str = "tree", has_leaf=_has_certificate) -> list[str]:
    """Why the tree ``root`` is not an exact cover of ``box`` (empty when it is).

    Exact (rational, :class:`fractions.Fraction` of the stored floats): the root's box is
    ``box``, every split node's two children are its two halves at the stored split point
    (a guillotine partition), and every leaf holds its answer (``has_leaf``). Shared by
    the stability partitions and the gain covers (:mod:`dobcert.certificates.gain_cover`);
    ``root`` is any node with ``box``, ``split``, ``at``, ``children``.
    """
    rb = root.box
    out = []
    if len(rb) != len(box) or not all(r[0] == x[0] and Fraction(r[1]) == Fraction(x[1]) and Fraction(r[2]) == Fraction(x[2])
                                      for r, x in zip(rb, box)):
        out.append(f"{path}: the root box {rb} is not the loop's box {box}")
    return out + _cover_problems(root, path, has_leaf)


def _cover_problems(node, path: str = "tree", has_leaf=_has_certificate) -> list[str]:
    """Exact (rational) check that every split node's children are its two halves."""
    if not node.children:
        return [] if has_leaf(node) else [f"{path}: a leaf without a certificate"]
    names = [n for n, _, _ in node.box]
    if len(node.children) != 2 or node.split not in names:
        return [f"{path}: a split node needs two children and a parameter of its box (got {len(node.children)}, "
                f"{node.split!r}); a sub-box is missing"]
    j = names.index(node.split)
    _, lo, hi = node.box[j]
    at = Fraction(node.at) if np.isfinite(node.at) else None
    if at is None or not (Fraction(lo) < at < Fraction(hi)):
        return [f"{path}: split point {node.at!r} is not inside ({lo!r}, {hi!r})"]
    want = [node.box[:j] + ((node.split, lo, node.at),) + node.box[j + 1:],
            node.box[:j] + ((node.split, node.at, hi),) + node.box[j + 1:]]
    out = []
    for k, (child, w) in enumerate(zip(node.children, want)):
        same = [c[0] == x[0] and Fraction(c[1]) == Fraction(x[1]) and Fraction(c[2]) == Fraction(x[2])
                for c, x in zip(child.box, w)]
        if len(child.box) != len(w) or not all(same):
            out.append(f"{path}.{k}: box {child.box} is not the half {w}")
        out += _cover_problems(child, f"{path}.{k}", has_leaf)
    return out


def verify_partition(cert: PartitionCertificate, loop=None, *, rational: bool = False, exact: bool = False) -> PartitionReport:
    """Re-check a partition certificate: exact cover of the box, then every leaf (each also in
    rational arithmetic with ``rational=True``; ``exact=True`` is its older name).

    The tree and the leaves are checked on the loop the file embeds; ``loop``, if given,
    must be covered by it (:func:`dobcert.certificates.files.coverage`).

    Raises
    ------
    VerificationError
        If the certificate embeds no loop or an invalid one.
    """
    rational = rational or exact
    own, problems = binding(cert, loop, _digest(cert._payload()))  # the loop the file carries
    problems = [*cert.inconsistent, *problems]
    loop = own
    problems += cover_problems(cert.root, box_of(loop))
    reports = []
    for i, leaf in enumerate(cert.leaves):
        c = leaf.certificate
        if c is None:
            continue
        if c.tau_q[0] > cert.tau_q[0] or c.tau_q[1] < cert.tau_q[1] or c.tau_v_max < cert.tau_v_max:
            problems.append(f"leaf {i}: certifies tau_q {c.tau_q}, tau_v_max {c.tau_v_max:g}, less than the cell")
        try:
            r = verify(c, narrowed_loop(loop, leaf.box), rational=rational)
        except (VerificationError, ModelError) as exc:
            problems.append(f"leaf {i}: {exc}")
            continue
        reports.append(r)
        if not r.ok:
            problems.append(f"leaf {i} {leaf.box}: " + "; ".join(r.reasons))
    if cert.status is not CellStatus.CERTIFIED and not problems:
        problems.append(f"status: recorded {cert.status.value}")
    worst: dict = {}
    for r in reports:
        for cond in r.conditions:
            if cond.name not in worst or cond.margin - cond.required < worst[cond.name].margin - worst[cond.name].required:
                worst[cond.name] = cond
    ex = None if not rational else bool(reports) and all(r.exact for r in reports) and not problems
    return PartitionReport(ok=not problems, n_boxes=cert.n_boxes, reasons=tuple(problems), leaves=tuple(reports),
                           conditions=tuple(worst.values()), exact=ex)


def read_certificate(path) -> Certificate | PartitionCertificate:
    """Read a certificate file of either format (dispatch on its ``format`` key), with the
    bounded, strict reader of :func:`dobcert.certificates.files.read_json`."""
    d = read_json(path)
    if d.get("format") == FORMAT:
        return PartitionCertificate.from_dict(d, where=str(path))
    return Certificate.from_dict(d, where=str(path))


def verify_any(cert, loop=None, *, rational: bool = False, exact: bool = False) -> VerificationReport | PartitionReport:
    """:func:`verify_partition` for a partition, :func:`dobcert.certificates.certifier.verify` otherwise
    (``exact`` is the older name of ``rational``)."""
    if isinstance(cert, PartitionCertificate):
        return verify_partition(cert, loop, rational=rational or exact)
    return verify(cert, loop, rational=rational or exact)
