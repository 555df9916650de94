"""Reading certificate files as untrusted input, and binding a certificate to a loop.

A certificate file is data from anywhere. This module reads it without trusting it:

* :func:`read_json` reads a regular file of at most :data:`MAX_CERTIFICATE_BYTES`
  (strict UTF-8, :func:`dobcert.core.text.read_text`) and parses JSON with NaN,
  Infinity and out-of-range numbers refused and nesting depth bounded, so a truncated,
  empty, UTF-16, binary or hostile file is a :class:`~dobcert.core.exceptions.VerificationError`
  naming the file;
* :class:`Fields` reads typed fields and names the dotted field in every error
  (``margins: must be an object, got a list``); numbers are JSON numbers, never strings
  or booleans, and integers must fit a float;
* :func:`coverage` decides whether a certificate made for one loop (the loop embedded
  in it) also covers a user's loop: the same fixed data, a set of plants inside the
  certificate's (:func:`plant_coverage`: the sets themselves, exactly, never their
  interval hulls when the certificate's plant is an affine family) and τ̄_v no larger
  than the certificate's.

Nothing here opens a path named inside a file.

Examples
--------
>>> f = Fields("c.json")
>>> f.number({"tau_v_max": 0.02}, "tau_v_max")
0.02
>>> f.number({"tau_v_max": "0.02"}, "tau_v_max")
Traceback (most recent call last):
...
dobcert.core.exceptions.VerificationError: c.json: tau_v_max: must be a number, got a string
"""

from __future__ import annotations

import json
import math
from fractions import Fraction
from typing import Any, Literal, overload

import numpy as np

from dobcert.core.exceptions import ConfigError, VerificationError
from dobcert.core.text import QUOTE_LIMIT, read_text, safe
from dobcert.lmi.structure import BLOCKS, LyapunovSolution
from dobcert.model.physical import is_physical

__all__ = ["MAX_CERTIFICATE_BYTES", "MAX_DEPTH", "Fields", "read_json", "coverage", "plant_coverage"]

#: Largest certificate file read (bytes).
MAX_CERTIFICATE_BYTES = 64 << 20
#: Deepest JSON nesting accepted (a certificate needs 6 levels).
MAX_DEPTH = 32


def _depth(text: str) -> int:
    """Largest bracket nesting of JSON text, ignoring brackets inside strings."""
    depth = worst = 0
    in_str = esc = False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            worst = max(worst, depth)
        elif ch in "]}":
            depth -= 1
    return worst


def _finite_float(s: str) -> float:
    x = float(s)
    if not math.isfinite(x):
        raise ValueError(f"number {s[:30]} is outside the float range")
    return x


def _unique_keys(pairs: list) -> dict:
    """``object_pairs_hook``: an object with a repeated key is refused (readers disagree on which
    value wins, so the file does not say one thing)."""
    d: dict = {}
    for k, v in pairs:
        if k in d:
            raise ValueError(f"duplicate key {safe(repr(k), 60)} in one object; a certificate states each field once")
        d[k] = v
    return d


def _no_constant(s: str):
    raise ValueError(f"{s} is not a JSON number (write non-finite values as the strings \"inf\"/\"-inf\")")


def read_json(path) -> dict:
    """The JSON object in the certificate file ``path``.

    Raises
    ------
    VerificationError
        Naming the file: unreadable, not a regular file, too large, not UTF-8, not JSON
        (truncated, empty), NaN/Infinity or out-of-range numbers, a key repeated in one
        object, nested deeper than :data:`MAX_DEPTH`, or not an object.
    """
    name = safe(str(path), QUOTE_LIMIT)
    try:
        text = read_text(path, limit=MAX_CERTIFICATE_BYTES, what="certificate")
    except ConfigError as exc:
        raise VerificationError(f"{exc}") from exc
    if _depth(text) > MAX_DEPTH:
        raise VerificationError(f"{name}: file: JSON nested deeper than {MAX_DEPTH} levels; not a certificate")
    try:
        d = json.loads(text, parse_float=_finite_float, parse_constant=_no_constant, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise VerificationError(f"{name}: file: not valid JSON ({safe(exc.msg, 80)} at line {exc.lineno} "
                                f"column {exc.colno}); truncated or not a certificate") from exc
    except (ValueError, RecursionError) as exc:
        raise VerificationError(f"{name}: file: {safe(exc, QUOTE_LIMIT)}") from exc
    if not isinstance(d, dict):
        raise VerificationError(f"{name}: file: a certificate is a JSON object, got {type(d).__name__}")
    return d


def _kind(v) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "a list"
    if isinstance(v, dict):
        return "an object"
    if v is None:
        return "null"
    return type(v).__name__


class Fields:
    """Typed, field-naming reads of a parsed certificate (every error is a VerificationError).

    Parameters
    ----------
    where : str
        The file (or ``"certificate"``), prefixed to every message.
    """

    def __init__(self, where: str = "certificate"):
        self.where = safe(where, QUOTE_LIMIT)

    def fail(self, field: str, message: str) -> VerificationError:
        return VerificationError(f"{self.where}: {safe(field, QUOTE_LIMIT)}: {message}")

    def get(self, d: dict, key: str, field: str | None = None, default=KeyError):
        if not isinstance(d, dict):
            raise self.fail(field or key, f"must be inside an object, got {_kind(d)}")
        if key not in d:
            if default is KeyError:
                raise self.fail(field or key, "required field is missing; regenerate with `dobcert certify`")
            return default
        return d[key]

    def obj(self, d, key, field=None, default=KeyError) -> dict:
        v = self.get(d, key, field, default)
        if not isinstance(v, dict):
            raise self.fail(field or key, f"must be an object, got {_kind(v)}")
        return v

    def array(self, d, key, field=None, default=KeyError) -> list:
        v = self.get(d, key, field, default)
        if not isinstance(v, list):
            raise self.fail(field or key, f"must be a list, got {_kind(v)}")
        return v

    def text(self, d, key, field=None, default=KeyError) -> str:
        v = self.get(d, key, field, default)
        if not isinstance(v, str):
            raise self.fail(field or key, f"must be a string, got {_kind(v)}")
        return v

    @overload
    def to_number(self, v: Any, field: str, *, none: Literal[False] = ..., inf: bool = ...) -> float: ...

    @overload
    def to_number(self, v: Any, field: str, *, none: bool, inf: bool = ...) -> float | None: ...

    def to_number(self, v: Any, field: str, *, none: bool = False, inf: bool = False) -> float | None:
        """A JSON number as a float; ``"inf"``/``"-inf"`` only with ``inf``, null only with ``none``."""
        if v is None and none:
            return None
        if inf and v in ("inf", "-inf"):
            return float(v)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(field, f"must be a number, got {_kind(v)}")
        try:
            x = float(v)
        except OverflowError:
            raise self.fail(field, "integer too large for a float") from None
        if not math.isfinite(x):
            raise self.fail(field, "must be finite")
        return x

    @overload
    def number(self, d: Any, key: str, field: str | None = ..., *, none: Literal[False] = ..., inf: bool = ...,
               default: Any = ...) -> float: ...

    @overload
    def number(self, d: Any, key: str, field: str | None = ..., *, none: bool, inf: bool = ...,
               default: Any = ...) -> float | None: ...

    def number(self, d: Any, key: str, field: str | None = None, *, none: bool = False, inf: bool = False,
               default: Any = KeyError) -> float | None:
        return self.to_number(self.get(d, key, field, default), field or key, none=none, inf=inf)

    def nan_number(self, d: Any, key: str, field: str | None = None) -> float:
        """A recorded margin: a number, ``"inf"``/``"-inf"``, or null for NaN (how :func:`jsonable` writes it)."""
        x = self.number(d, key, field, none=True, inf=True)
        return float("nan") if x is None else x

    @overload
    def flag(self, d: Any, key: str, field: str | None = ..., *, none: Literal[False] = ...,
             default: Any = ...) -> bool: ...

    @overload
    def flag(self, d: Any, key: str, field: str | None = ..., *, none: bool, default: Any = ...) -> bool | None: ...

    def flag(self, d: Any, key: str, field: str | None = None, *, none: bool = False,
             default: Any = KeyError) -> bool | None:
        v = self.get(d, key, field, default)
        if v is None and none:
            return None
        if not isinstance(v, bool):
            raise self.fail(field or key, f"must be true or false, got {_kind(v)}")
        return v

    def matrix(self, v, field: str) -> np.ndarray:
        """A list of equally long rows of JSON numbers (or an empty list) as a float array."""
        if not isinstance(v, list):
            raise self.fail(field, f"must be a list of rows, got {_kind(v)}")
        rows = []
        for i, r in enumerate(v):
            if not isinstance(r, list):
                raise self.fail(f"{field}[{i}]", f"must be a row (a list of numbers), got {_kind(r)}")
            rows.append([self.to_number(x, f"{field}[{i}][{j}]") for j, x in enumerate(r)])
        if any(len(r) != len(rows[0]) for r in rows):
            raise self.fail(field, "ragged: rows of different lengths")
        width = len(rows[0]) if rows else 0
        return np.array(rows, dtype=float).reshape(len(rows), width)

    def lyapunov(self, d: dict, field: str = "lyapunov") -> LyapunovSolution:
        """P's terms, curvature matrices and box multipliers (shapes are checked later, against the loop)."""
        method = self.text(d, "method", f"{field}.method")
        terms = []
        for i, t in enumerate(self.array(d, "terms", f"{field}.terms")):
            if not isinstance(t, dict):
                raise self.fail(f"{field}.terms[{i}]", f"must be an object of blocks, got {_kind(t)}")
            terms.append({k: self.matrix(self.get(t, k, f"{field}.terms[{i}].{k}"), f"{field}.terms[{i}].{k}")
                          for k in BLOCKS})
        curv = tuple(self.matrix(c, f"{field}.curvature[{j}]")
                     for j, c in enumerate(self.array(d, "curvature", f"{field}.curvature", default=[])))
        mult = self.matrix(self.get(d, "multipliers", f"{field}.multipliers", default=[]), f"{field}.multipliers")
        return LyapunovSolution(method=method, terms=tuple(terms), curvature=curv, multipliers=tuple(mult))


def _same(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.array_equal(a, b))


def coverage(cert_loop, user_loop, tau_v_max: float) -> str | None:
    """Why a certificate for ``cert_loop`` at τ̄_v = ``tau_v_max`` does not cover ``user_loop``, or None.

    A certificate covers every loop with the same fixed data (nominal model, controller,
    Q-filter, unmodeled dynamics A_v, B_v, C_v, the plant's ν and S), a set of plants
    inside its own (:func:`plant_coverage`), and ``unmodeled.tau_max`` ≤ its τ̄_v: its
    conditions hold on a superset of that loop's (τ_v, θ) set (docs/theory.md).

    Examples
    --------
    >>> import dobcert
    >>> loop = dobcert.examples.paper()
    >>> coverage(loop, loop, 0.02) is None
    True
    >>> coverage(loop, loop, 0.01)[:60]
    "the certificate's tau_v_max 0.01 is smaller than the loop's "
    """
    c, u = cert_loop, user_loop
    fixed = {
        "plant.nu": (c.plant.nu, u.plant.nu), "plant.S": (c.plant.S, u.plant.S),
        "nominal.g": (c.nominal.g, u.nominal.g), "nominal.F1": (c.nominal.F1, u.nominal.F1),
        "nominal.F2": (c.nominal.F2, u.nominal.F2), "nominal.G": (c.nominal.G, u.nominal.G),
        "nominal.S": (c.nominal.S, u.nominal.S), "controller.A": (c.controller.A, u.controller.A),
        "controller.B": (c.controller.B, u.controller.B), "controller.C": (c.controller.C, u.controller.C),
        "controller.E": (c.controller.E, u.controller.E), "controller.D": (c.controller.D, u.controller.D),
        "controller.H": (c.controller.H, u.controller.H), "qfilter.a": (c.qfilter.a, u.qfilter.a),
        "qfilter.c": (c.qfilter.c, u.qfilter.c), "unmodeled.A": (c.unmodeled.A, u.unmodeled.A),
        "unmodeled.B": (c.unmodeled.B, u.unmodeled.B), "unmodeled.C": (c.unmodeled.C, u.unmodeled.C),
    }
    for key, (x, y) in fixed.items():
        if not _same(x, y):
            return f"{key} differs from the loop the certificate was made for; it covers a different loop"
    why = plant_coverage(c.plant, u.plant)
    if why is not None:
        return why
    if u.unmodeled.tau_max > tau_v_max:
        return (f"the certificate's tau_v_max {tau_v_max:g} is smaller than the loop's unmodeled.tau_max "
                f"{u.unmodeled.tau_max:g}; it says nothing about tau_v in ({tau_v_max:g}, {u.unmodeled.tau_max:g}]")
    return None


def _hull_exact(plant, key: str) -> list[tuple[Fraction, Fraction]]:
    """The interval hull of ``plant.key`` over its box, in exact rationals.

    A box of independent entries is its own hull; an affine family's hull entry is
    base + Σ_j min/max(θ_j d_j) over lo_j ≤ θ_j ≤ hi_j, summed exactly (no rounding)."""
    if not hasattr(plant, "directions"):
        return [(Fraction(lo), Fraction(hi)) for lo, hi in np.atleast_2d(getattr(plant, key))]
    nz, nu = plant.nz, plant.nu
    sl = {"g": slice(0, 1), "F1": slice(1, 1 + nz), "F2": slice(1 + nz, 1 + nz + nu), "G": slice(1 + nz + nu, None)}[key]
    lo, hi = [Fraction(x) for x in plant.lo], [Fraction(x) for x in plant.hi]
    out = []
    for e in range(plant.base.size)[sl]:
        b, ends = Fraction(plant.base[e]), [(lo[j] * Fraction(d), hi[j] * Fraction(d))
                                            for j, d in enumerate(plant.directions[:, e])]
        out.append((b + sum((min(x) for x in ends), Fraction(0)), b + sum((max(x) for x in ends), Fraction(0))))
    return out


def _physical_coverage(c, u) -> str | None:
    """A certificate over a physical box covers the same expressions over a sub-box only
    (its cover is of that box's image; other plants in its enclosure may not be covered)."""
    if not is_physical(u):
        return ("plant: the certificate's plant is in physical parameters "
                f"({', '.join(p.name for p in c.declared)}); the loop's is not: give the same plant expressions")
    if type(c.form) is not type(u.form) or c.form.text() != u.form.text() or not np.array_equal(c.S, u.S):
        return "plant: the loop's plant expressions (num, den or g, F1, F2, G) differ from the certificate's"
    cp = {p.name: p for p in c.declared}
    if set(cp) != {p.name for p in u.declared}:
        return "parameters: the loop declares other parameters than the certificate"
    for p in u.declared:
        q = cp[p.name]
        if Fraction(p.lo) < Fraction(q.lo) or Fraction(p.hi) > Fraction(q.hi):
            return f"parameters.{p.name} = [{p.lo:g}, {p.hi:g}] is not inside the certificate's [{q.lo:g}, {q.hi:g}]"
    return None


def plant_coverage(cert_plant, user_plant) -> str | None:
    """Why the plants of ``user_plant`` are not all plants of ``cert_plant``, or None.

    Decided on the sets themselves, exactly (rational arithmetic, no tolerance):

    * a certificate for a box of independent entries (normal form,
      :class:`~dobcert.model.plant.PlantBox`) covers any plant set whose exact interval
      hull lies in that box (a box, or an affine family: the hull of
      base + Σ θ_j d_j is attained at its vertices, :func:`_hull_exact`);
    * a certificate over a physical box (:class:`~dobcert.model.physical.PhysicalPlant`)
      covers the same expressions over a sub-box; a certificate for a box covers a
      physical plant whose rigorous enclosure lies in it (the enclosure holds its image);
    * a certificate for an affine family (:class:`~dobcert.model.affine.AffinePlantBox`,
      e.g. a transfer function with interval coefficients, where one coefficient moves
      several normal-form entries together) covers only the same family: the same base
      and directions, bit for bit, with a parameter box inside its own. Its set is a
      slice of its hull, and the hull holds plants it says nothing about, so a box, or a
      family with other directions, is refused.

    Examples
    --------
    >>> from dobcert.model.transfer import UncertainTF
    >>> tf = UncertainTF(num=[[1, 2], [2, 4]], den=[1, [3, 4], 5, [1, 2]]).to_box()
    >>> plant_coverage(tf, tf.narrowed({"den[1]": (3.0, 3.5)})) is None
    True
    >>> from dobcert.model.plant import PlantBox
    >>> hull = PlantBox(nu=2, g=(1.0, 2.0), F1=[(0.0, 5.0)], F2=[(-3.0, -1.0), (-2.0, -1.0)], G=[1.0], S=tf.S)
    >>> plant_coverage(tf, hull)[:72]
    "plant: the certificate's plant is an affine family (a transfer function'"
    >>> plant_coverage(hull, tf) is None   # the family lies in its hull
    True
    """
    c, u = cert_plant, user_plant
    if is_physical(c):
        return _physical_coverage(c, u)
    if hasattr(c, "directions"):
        if not hasattr(u, "directions"):
            return ("plant: the certificate's plant is an affine family (a transfer function's coefficients "
                    f"{', '.join(c.names)}: one moves several normal-form entries together), the loop's is a box of "
                    "independent normal-form entries, which holds plants outside that family; give the same "
                    "transfer function (with intervals inside the certificate's)")
        if c.directions.shape != u.directions.shape:
            return (f"plant: the loop's family has {u.directions.shape[0]} parameters moving {u.directions.shape[1]} "
                    f"normal-form entries, the certificate's {c.directions.shape[0]} moving {c.directions.shape[1]}")
        if not np.array_equal(c.base, u.base):
            return "plant.base: the loop's affine family has another base (its fixed coefficients differ)"
        for j, nm in enumerate(c.names):
            if not np.array_equal(c.directions[j], u.directions[j]):
                return f"plant.directions[{j}]: parameter {nm} moves the normal form in another direction in the loop"
            if Fraction(u.lo[j]) < Fraction(c.lo[j]) or Fraction(u.hi[j]) > Fraction(c.hi[j]):
                return (f"plant.{nm} = [{u.lo[j]:g}, {u.hi[j]:g}] is not inside the certificate's box "
                        f"[{c.lo[j]:g}, {c.hi[j]:g}]")
        return None
    for key in ("g", "F1", "F2", "G"):
        cb, ub = _hull_exact(c, key), _hull_exact(u, key)
        if len(cb) != len(ub):
            return f"plant.{key} has another length than in the certificate's loop"
        for i, ((clo, chi), (ulo, uhi)) in enumerate(zip(cb, ub)):
            if ulo < clo or uhi > chi:
                return (f"plant.{key}[{i}] = [{float(ulo):g}, {float(uhi):g}] is not inside the certificate's box "
                        f"[{float(clo):g}, {float(chi):g}]")
    return None
