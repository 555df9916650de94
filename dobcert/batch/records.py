"""The client's review of a job record: bound to its job, read strictly, re-derived where cheap.

A record (:func:`dobcert.batch.jobs.run_job`) comes from a worker, which is not
trusted, or from a checkpoint file, which anyone can edit. :func:`review` reads it
against the :class:`~dobcert.batch.jobs.BisectJob` it claims to answer and raises
:class:`RecordRejected` (one line: what is wrong) unless:

* it is **bound to the job**: its key is the job's (loop fingerprint, method, τ_q range,
  τ̄_v, rtol and cell budget), it was written by this version of dobcert, and its result
  names the job's method, range, τ̄_v and rtol;
* its **cells partition the range**: finite numbers, each cell ordered (lo < hi), the
  first starting at the range's lower end, each next one starting exactly where the last
  ended, the last ending at the upper end; labels from the known set
  (:data:`LABELS`); at most :func:`leaf_cap` cells and ``max_cells`` certified ones (each
  certified cell is one solve), so a record with thousands of duplicate cells is refused
  in one pass instead of re-verified cell by cell;
* its **references are well formed**: the sampled stable set and Theorem 2's interval are
  ordered, disjoint intervals inside the range.

What it claims is then re-derived on the client. Each certified cell's certificate is
verified again (:func:`dobcert.certificates.verify.verify`, numpy, every vertex; each
certificate at most once) and must cover the cell for the job's method and τ̄_v. Each
refuted cell's witness must lie in the cell and be unstable when recomputed from the
descriptor form (the driver's own re-check, :class:`dobcert.search.comparison.Refuter`).
A cell that fails is *demoted* (``inconclusive``, with the reason). Theorem 2's interval
is recomputed (a closed form, well under a second) and shown instead of the record's.

With ``strict=True`` (a record read back from a checkpoint, which the client itself
wrote after its own review), any demotion means the record is not what was written and
rejects it. The sampled stable set, which costs as much as the references of the job,
is recomputed too and must agree with the record's to the sampler's tolerance; the
recomputed one is shown. A rejected checkpoint record is re-run, never displayed.

``infeasible`` and ``inconclusive`` labels claim nothing and cannot be re-derived without
solving the cell; they are read as labels only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

from dobcert.core.exceptions import DobcertError, VerificationError
from dobcert.core.log import version
from dobcert.lmi.status import CellStatus
from dobcert.model.loop import DOBLoop
from dobcert.search.results import NotSolved


class Job(Protocol):
    """What a review needs of a :class:`dobcert.batch.jobs.BisectJob` (whose module imports this one)."""

    @property
    def loop(self) -> DOBLoop: ...

    @property
    def tau_q_range(self) -> tuple[float, float]: ...

    @property
    def method(self) -> str: ...

    @property
    def rtol(self) -> float: ...

    @property
    def max_cells(self) -> int: ...

    @property
    def tv(self) -> float: ...

    def key(self) -> str: ...

__all__ = ["RecordRejected", "CellRecord", "Reviewed", "review", "leaf_cap", "LABELS", "STOP_REASONS",
           "ANALYTIC_RTOL"]

#: Every label a cell of a record may carry.
LABELS = frozenset({s.value for s in CellStatus} | {s.value for s in NotSolved})
STOP_REASONS = frozenset({"complete", "max_cells", "deadline"})
#: Theorem 2's interval is a closed form; recomputed on another machine its ends agree to
#: a few ulps. A record's interval farther than this (relative) from the client's is refused.
ANALYTIC_RTOL = 1e-9
#: Longest note kept from a record (a cell's solver note, the stop reason).
NOTE_LIMIT = 300


class RecordRejected(DobcertError, ValueError):
    """A job record that the client does not accept (its message says why, in one line)."""


@dataclass(frozen=True)
class CellRecord:
    """One leaf cell as the client accepted it (``status`` is a CellStatus or NotSolved value)."""

    lo: float
    hi: float
    status: str
    witness_tau_q: float | None = None
    witness_tau_v: float | None = None
    note: str = ""

    def __post_init__(self):
        if self.status not in LABELS:
            raise RecordRejected(f"cell label {self.status!r} is not one of {', '.join(sorted(LABELS))}")
        if not (0 < self.lo < self.hi < math.inf):
            raise RecordRejected(f"cell [{self.lo!r}, {self.hi!r}] is not an ordered positive interval")

    @property
    def certified(self) -> bool:
        return self.status == CellStatus.CERTIFIED.value

    def to_dict(self) -> dict:
        d: dict[str, object] = {"tau_q": [self.lo, self.hi], "status": self.status}
        if self.witness_tau_q is not None:
            d["witness"] = {"tau_q": self.witness_tau_q, "tau_v": self.witness_tau_v}
        if self.note:
            d["note"] = self.note
        return d


@dataclass(frozen=True)
class Reviewed:
    """What the client accepts of a record; ``record`` is the record as it should be checkpointed
    (demoted cells relabelled, so that reading it back demotes nothing)."""

    cells: tuple[CellRecord, ...]
    sampled_stable: tuple[tuple[float, float], ...]
    analytic_interval: tuple[float, float] | None
    analytic_reason: str
    n_rechecked: int
    n_demoted: int
    n_solves: int
    elapsed: float
    cpu_time: float
    worker: str
    stop_note: str
    record: dict


# --------------------------------------------------------------------------- strict reading


def _obj(x: Any, what: str) -> dict:
    if not isinstance(x, dict):
        raise RecordRejected(f"{what} must be an object, got {type(x).__name__}")
    return x


def _num(x: Any, what: str, *, lo: float = -math.inf) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise RecordRejected(f"{what} must be a number, got {type(x).__name__}")
    try:
        v = float(x)
    except OverflowError:
        raise RecordRejected(f"{what} is too large for a float") from None
    if not (lo <= v < math.inf):
        raise RecordRejected(f"{what} must be a finite number >= {lo:g}, got {v!r}")
    return v


def _pair(x: Any, what: str) -> tuple[float, float]:
    if not isinstance(x, list) or len(x) != 2:
        raise RecordRejected(f"{what} must be a pair [lo, hi]")
    a, b = _num(x[0], what), _num(x[1], what)
    if not (0 < a < b):
        raise RecordRejected(f"{what} [{a:g}, {b:g}] is not ordered (0 < lo < hi)")
    return a, b


def _intervals(x: Any, rng: tuple[float, float], what: str, *, limit: int) -> tuple[tuple[float, float], ...]:
    """Ordered, disjoint intervals inside ``rng``."""
    if not isinstance(x, list) or len(x) > limit:
        raise RecordRejected(f"{what} must be a list of at most {limit} intervals")
    out = tuple(_pair(iv, what) for iv in x)
    for k, (a, b) in enumerate(out):
        if a < rng[0] or b > rng[1]:
            raise RecordRejected(f"{what} [{a:g}, {b:g}] leaves the range [{rng[0]:g}, {rng[1]:g}]")
        if k and a < out[k - 1][1]:
            raise RecordRejected(f"{what} overlap or are out of order at [{a:g}, {b:g}]")
    return out


def _text(x: Any, what: str) -> str:
    if not isinstance(x, str):
        raise RecordRejected(f"{what} must be a string, got {type(x).__name__}")
    return x[:NOTE_LIMIT]


def leaf_cap(job: Job) -> int:
    """The most leaf cells a record of ``job`` may hold: the coarse grid plus four per solve.

    A bisection's leaves come from the coarse grid (``cells_per_decade`` per decade) and
    from splits; a split replaces one cell by two and is tried on cells that were solved or
    refuted, so four leaves per budgeted solve bound them with room to spare. The cap
    bounds the client's work on a forged record, not the driver.
    """
    from dobcert.search.intervals import BisectOptions

    decades = math.log10(job.tau_q_range[1] / job.tau_q_range[0])
    return int(math.ceil(BisectOptions().cells_per_decade * decades)) + 4 * job.max_cells + 16


def _cells(job: Job, raw: Any) -> list[dict]:
    """The record's leaf cells, checked to partition the job's range with known labels."""
    cap = leaf_cap(job)
    if not isinstance(raw, list) or not raw or len(raw) > cap:
        raise RecordRejected(f"cells must be a non-empty list of at most {cap} cells")
    lo, hi = job.tau_q_range
    edge, n_certified = lo, 0
    for k, c in enumerate(raw):
        c = _obj(c, f"cell {k}")
        a, b = _pair(c.get("tau_q"), f"cell {k} tau_q")
        if a != edge:
            raise RecordRejected(f"cell {k} starts at {a:g}, not where the last ended ({edge:g}): "
                                 "the cells do not partition the range")
        edge = b
        status = c.get("status")
        if status not in LABELS:
            raise RecordRejected(f"cell {k} label {str(status)[:40]!r} is not one of {', '.join(sorted(LABELS))}")
        n_certified += status == CellStatus.CERTIFIED.value
    if edge != hi:
        raise RecordRejected(f"the cells end at {edge:g}, not at the range's end {hi:g}")
    if n_certified > job.max_cells:
        raise RecordRejected(f"{n_certified} certified cells exceed the job's {job.max_cells} solves")
    return raw


# --------------------------------------------------------------------------- re-derivation


class _Certificates:
    """The record's certificates, each parsed and verified at most once, on the job's loop."""

    def __init__(self, job: Job, raw: Any):
        if not isinstance(raw, list) or len(raw) > job.max_cells:
            raise RecordRejected(f"certificates must be a list of at most {job.max_cells}")
        self.job, self.raw = job, [_obj(d, "certificate") for d in raw]
        self._done: dict[int, str] = {}

    def _check(self, k: int) -> str:
        if k not in self._done:
            self._done[k] = self._verify(self.raw[k])
        return self._done[k]

    def _verify(self, d: dict) -> str:
        from dobcert.certificates.verify import certificate_from_dict, verify

        job = self.job
        try:
            cert = certificate_from_dict(d)  # a cell certificate or a box partition of one
            if cert.method != job.method or not cert.tau_v_max >= job.tv:
                return f"certificate is for method {cert.method}, tau_v_max {cert.tau_v_max:g}"
            report = verify(cert, job.loop.with_tau_v_max(job.tv))  # the loop the job certified: covered or not
            status = cert.status
        except (VerificationError, KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            return f"certificate rejected: {' '.join(str(exc).split())[:160]}"
        if report.ok and status is CellStatus.CERTIFIED:
            return ""
        return "client re-check failed: " + "; ".join(report.reasons)[:200]

    def covering(self, lo: float, hi: float) -> str:
        """'' if a certificate covers [lo, hi] and passes verify(); else why not."""
        why = "no certificate returned for the cell"
        for k, d in enumerate(self.raw):
            tq = d.get("tau_q")
            try:
                a, b = _pair(tq, "certificate tau_q")
            except RecordRejected:
                continue
            if a <= lo and hi <= b:
                why = self._check(k)
                if not why:
                    return ""
        return why


class _Witnesses:
    """Refuted cells' witnesses, re-checked as the driver re-checks them, each distinct one once."""

    def __init__(self, job: Job):
        from dobcert.search.comparison import Refuter

        self.refuter = Refuter(job.loop.with_tau_v_max(job.tv), job.tv, ())
        self._seen: dict[tuple, bool] = {}

    def _unstable(self, tq: float, tv: float, plant: dict) -> bool:
        from dobcert.references.sampled import Witness

        key = (tq, tv, tuple(sorted((str(k), repr(v)) for k, v in plant.items())))
        if key not in self._seen:
            try:
                self._seen[key] = bool(self.refuter.confirms(Witness(tq, tv, plant, math.nan)))
            except (DobcertError, KeyError, TypeError, ValueError, OverflowError, ArithmeticError):
                self._seen[key] = False  # a plant point the loop does not have: not a witness
        return self._seen[key]

    def check(self, c: dict, lo: float, hi: float) -> tuple[float, float, str]:
        """(τ_q, τ_v, why-not) of the refuted cell ``c``'s witness ('' when it is confirmed unstable)."""
        if c.get("witness") is None:
            return math.nan, math.nan, "a refuted cell without a witness"
        w = _obj(c.get("witness"), "witness")
        tq, tv = _num(w.get("tau_q"), "witness tau_q"), _num(w.get("tau_v"), "witness tau_v")
        plant = w.get("plant") or {}
        if not isinstance(plant, dict):
            raise RecordRejected("witness plant must be an object")
        if not lo <= tq <= hi:
            return tq, tv, f"witness tau_q {tq:g} lies outside the cell"
        return tq, tv, "" if self._unstable(tq, tv, dict(plant)) else "witness not confirmed unstable on the client"


def _references(job: Job, res: dict, rng: tuple[float, float], strict: bool):
    """(sampled stable set, analytic interval, reason): the record's, checked; re-derived on the client."""
    from dobcert.references.theorem2 import analytic_bounds

    loop = job.loop.with_tau_v_max(job.tv)
    sampled = _intervals(res.get("sampled_stable"), rng, "sampled_stable", limit=leaf_cap(job))
    an = _obj(res.get("analytic"), "analytic")
    iv_raw = an.get("interval")
    iv = None if iv_raw is None else _pair(iv_raw, "analytic interval")
    _text(an.get("reason", ""), "analytic reason")
    ab = analytic_bounds(loop)
    own = None if ab.interval is None else (float(ab.interval[0]), float(ab.interval[1]))
    if (iv is None) != (own is None) or (iv is not None and own is not None and not all(
            math.isclose(x, y, rel_tol=ANALYTIC_RTOL) for x, y in zip(iv, own))):
        raise RecordRejected(f"Theorem 2's interval {iv} is not the one recomputed on the client ({own})")
    if strict:
        from dobcert.search.comparison import reference_answers
        from dobcert.search.intervals import BisectOptions

        comp, ss = reference_answers(loop, rng, BisectOptions())
        pad = 1.0 + 2.0 * float(getattr(ss, "rtol", 1e-3))
        if len(comp.sampled_stable) != len(sampled) or not all(
                y / pad <= x <= y * pad for p, q in zip(sampled, comp.sampled_stable) for x, y in zip(p, q)):
            raise RecordRejected("the sampled stable set is not the one recomputed on the client")
        sampled = comp.sampled_stable
    return sampled, own, str(ab.reason)


def review(job: Job, record: Any, *, strict: bool = False) -> Reviewed:
    """Check ``record`` against ``job`` and re-derive what it claims (module docstring).

    Raises
    ------
    RecordRejected
        When the record is not bound to the job or not well formed; with ``strict``, also
        when any claim fails its re-derivation.
    """
    rec = _obj(record, "record")
    if rec.get("key") != job.key():
        raise RecordRejected("record belongs to another job")
    if rec.get("version") != version():
        raise RecordRejected(f"record written by dobcert {str(rec.get('version'))[:20]}, this is {version()}")
    res = _obj(rec.get("result"), "result")
    rng = job.tau_q_range
    if res.get("method") != job.method or res.get("tau_v_max") != job.tv or res.get("rtol") != job.rtol \
            or res.get("tau_q_range") != list(rng):
        raise RecordRejected("result is not for the job's method, tau_q range, tau_v_max and rtol")
    raw_cells = _cells(job, res.get("cells"))
    certs, witnesses = _Certificates(job, rec.get("certificates", [])), _Witnesses(job)
    cells, out_cells, n_checked, n_demoted = [], [], 0, 0
    for c in raw_cells:
        lo, hi = c["tau_q"]
        status, note = c["status"], _text(c.get("note", ""), "cell note")
        wq = wv = None
        why = ""
        if status == CellStatus.CERTIFIED.value:
            n_checked += 1
            why = certs.covering(lo, hi)
        elif status == NotSolved.REFUTED.value:
            wq, wv, why = witnesses.check(c, lo, hi)
        if status != NotSolved.REFUTED.value and "witness" in c:  # only a refuted cell shows a witness
            c = {k: v for k, v in c.items() if k != "witness"}
        if why:
            if strict:
                raise RecordRejected(f"cell [{lo:g}, {hi:g}] {status}: {why}")
            status, note, wq, wv, n_demoted = CellStatus.INCONCLUSIVE.value, why, None, None, n_demoted + 1
            c = {"tau_q": [lo, hi], "status": status, "note": note}
        cells.append(CellRecord(lo, hi, status, wq, wv, note))
        out_cells.append(c)
    sampled, iv, reason = _references(job, res, rng, strict)
    n_solves = res.get("n_solves", 0)
    if isinstance(n_solves, bool) or not isinstance(n_solves, int) or not 0 <= n_solves <= job.max_cells:
        raise RecordRejected(f"n_solves must be an integer in [0, {job.max_cells}]")
    finished, stop = res.get("finished", True), res.get("stop_reason", "complete")
    if not isinstance(finished, bool) or stop not in STOP_REASONS or finished != (stop == "complete"):
        raise RecordRejected("finished and stop_reason disagree or are not known values")
    w = _obj(rec.get("worker", {}), "worker")
    host, pid = _text(w.get("host", "?"), "worker host")[:64], w.get("pid", "?")
    if not isinstance(pid, (int, str)) or isinstance(pid, bool):
        raise RecordRejected("worker pid must be an integer")
    return Reviewed(tuple(cells), sampled, iv, reason, n_checked, n_demoted, n_solves,
                    _num(rec.get("elapsed", 0.0), "elapsed", lo=0.0), _num(rec.get("cpu_time", 0.0), "cpu_time", lo=0.0),
                    f"{host}:{str(pid)[:12]}", "" if finished else f"stopped on {stop}",
                    {**rec, "result": {**res, "cells": out_cells}})
