"""Physical parameters and the rational expressions built from them (issue 25).

A control engineer's uncertainty sits in physical quantities: an inertia J ∈ [0.8, 1.2],
a damping b ∈ [0.05, 0.2]. :class:`Real` declares one (in the spirit of MATLAB's
``ureal``); Python arithmetic on it (``+ - * /``, integer powers, numbers) builds an
:class:`Expr`, a small frozen expression tree over the declared names. TOML configs
write the same expressions as strings, read by :func:`parse_expression`: the text is
parsed with :mod:`ast` and converted node by node from a whitelist (numbers, declared
names, ``+ - * /``, ``**`` with a small integer exponent, unary minus), as the signal
parser of :mod:`dobcert.systems.signals` does; it is never passed to ``eval``.

Two evaluations, both exact:

* :meth:`Expr.value` at a point, in rationals (:class:`fractions.Fraction` of the given
  floats), so a sampled plant is the exact image of its parameters, rounded once;
* :meth:`Expr.enclose` over a box, by interval arithmetic in rationals: every operation's
  exact range over the operand intervals contains the operation's values, so by
  induction over the tree the result contains the expression's range over the box
  (docs/theory.md §"Physical parameters", (P1)). No rounding happens inside; the caller
  rounds the two ends outward once (:func:`outward`).

Examples
--------
>>> J, b = Real("J", 0.8, 1.2), Real("b", 0.05, 0.2)
>>> e = b / J
>>> str(e), float(e.value({"J": 1.0, "b": 0.1}))
('b / J', 0.1)
>>> [float(x) for x in e.enclose({"J": (0.8, 1.2), "b": (0.05, 0.2)})]
[0.04166666666666667, 0.25]
>>> parse_expression("J*b + 2", {"J": J, "b": b}).names()
('J', 'b')
>>> parse_expression("__import__('os')", {"J": J})
Traceback (most recent call last):
...
dobcert.core.exceptions.ModelError: expression: bad expression "__import__('os')": only numbers, ... (got a call)
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Mapping

from dobcert.core.exceptions import ModelError

__all__ = ["Real", "Expr", "parse_expression", "as_expr", "outward", "is_expression"]

#: Longest expression text accepted, most syntax nodes, largest |integer exponent|.
MAX_LENGTH, MAX_NODES, MAX_POWER = 500, 200, 16

Interval = tuple  # (Fraction lo, Fraction hi)


def _fmt(x: float) -> str:
    return f"{x:g}"


@dataclass(frozen=True, eq=False)
class Expr:
    """A rational expression over declared :class:`Real` parameters (immutable).

    ``op`` is ``"const"`` (args: one Fraction), ``"param"`` (args: one Real), ``"neg"``
    (one Expr), ``"+" "-" "*" "/"`` (two Exprs) or ``"**"`` (an Expr and an int).
    Build it by arithmetic on :class:`Real` or with :func:`parse_expression`.
    """

    op: str
    args: tuple

    def __post_init__(self) -> None:
        kinds = {"const": (Fraction,), "param": (Real,), "neg": (Expr,), "+": (Expr, Expr), "-": (Expr, Expr),
                 "*": (Expr, Expr), "/": (Expr, Expr), "**": (Expr, int)}
        if self.op not in kinds:
            raise ModelError("expression", f"unknown operation {self.op!r}")
        want = kinds[self.op]
        if len(self.args) != len(want) or not all(isinstance(a, t) for a, t in zip(self.args, want)):
            raise ModelError("expression", f"operation {self.op!r} takes {[t.__name__ for t in want]}")
        if self.op == "**" and abs(self.args[1]) > MAX_POWER:
            raise ModelError("expression", f"exponent {self.args[1]} exceeds {MAX_POWER} in magnitude")

    # ---- arithmetic
    def __add__(self, o: Any) -> "Expr":
        return Expr("+", (self, as_expr(o)))

    def __radd__(self, o: Any) -> "Expr":
        return Expr("+", (as_expr(o), self))

    def __sub__(self, o: Any) -> "Expr":
        return Expr("-", (self, as_expr(o)))

    def __rsub__(self, o: Any) -> "Expr":
        return Expr("-", (as_expr(o), self))

    def __mul__(self, o: Any) -> "Expr":
        return Expr("*", (self, as_expr(o)))

    def __rmul__(self, o: Any) -> "Expr":
        return Expr("*", (as_expr(o), self))

    def __truediv__(self, o: Any) -> "Expr":
        return Expr("/", (self, as_expr(o)))

    def __rtruediv__(self, o: Any) -> "Expr":
        return Expr("/", (as_expr(o), self))

    def __neg__(self) -> "Expr":
        return Expr("neg", (self,))

    def __pos__(self) -> "Expr":
        return self

    def __pow__(self, n: Any) -> "Expr":
        if isinstance(n, bool) or not isinstance(n, int):
            raise ModelError("expression", f"powers must have an integer exponent, got {n!r}")
        return Expr("**", (self, int(n)))

    # ---- inspection
    def parameters(self) -> tuple["Real", ...]:
        """The declared parameters the expression uses, in order of first use."""
        out: dict[str, Real] = {}
        stack: list = [self]
        while stack:
            e = stack.pop(0)
            if e.op == "param":
                p = e.args[0]
                if p.name in out and out[p.name] != p:
                    raise ModelError(f"parameters.{p.name}", "two different parameters share this name")
                out.setdefault(p.name, p)
            elif e.op != "const":
                stack[:0] = [a for a in e.args if isinstance(a, Expr)]
        return tuple(out.values())

    def names(self) -> tuple[str, ...]:
        """Names of :meth:`parameters`."""
        return tuple(p.name for p in self.parameters())

    @property
    def is_constant(self) -> bool:
        return not self.parameters()

    def __str__(self) -> str:
        return self._text(0)

    def __repr__(self) -> str:
        return f"Expr({str(self)!r})"

    def _text(self, prec: int) -> str:
        """Text that :func:`parse_expression` reads back to the same tree's values (floats by repr)."""
        if self.op == "const":
            c = self.args[0]
            s = repr(float(c)) if Fraction(float(c)) == c else f"({c.numerator} / {c.denominator})"
            return f"({s})" if s.startswith("-") and prec > 0 else s
        if self.op == "param":
            return self.args[0].name
        if self.op == "neg":
            s = "-" + self.args[0]._text(3)
            return f"({s})" if prec > 1 else s
        if self.op == "**":
            s = f"{self.args[0]._text(4)} ** {self.args[1]}"
            return f"({s})" if prec > 3 else s
        mine = {"+": 1, "-": 1, "*": 2, "/": 2}[self.op]
        a, b = self.args
        s = f"{a._text(mine)} {self.op} {b._text(mine + 1)}"
        return f"({s})" if prec > mine else s

    # ---- evaluation
    def value(self, point: Mapping[str, Any]) -> Fraction:
        """The exact value at ``point`` (name → number; each float taken as the rational it is).

        Raises ModelError on a missing name or a division by zero."""
        if self.op == "const":
            return self.args[0]
        if self.op == "param":
            name = self.args[0].name
            if name not in point:
                raise ModelError(f"parameters.{name}", "no value given for this parameter")
            return Fraction(point[name])
        if self.op == "neg":
            return -self.args[0].value(point)
        if self.op == "**":
            x, n = self.args[0].value(point), self.args[1]
            if x == 0 and n < 0:
                raise ModelError("expression", f"{self} divides by zero at {dict(point)}")
            return x ** n
        a, b = (e.value(point) for e in self.args)
        if self.op == "/":
            if b == 0:
                raise ModelError("expression", f"{self} divides by zero at {dict(point)}")
            return a / b
        return a + b if self.op == "+" else a - b if self.op == "-" else a * b

    def enclose(self, box: Mapping[str, tuple]) -> Interval:
        """An interval (two Fractions) containing the expression's range over ``box``
        (name → (lo, hi)), by exact interval arithmetic (module docstring, (P1)).

        Raises
        ------
        ModelError
            If a divisor's interval contains 0 (the expression is unbounded on the box).
        """
        if self.op == "const":
            return self.args[0], self.args[0]
        if self.op == "param":
            name = self.args[0].name
            if name not in box:
                raise ModelError(f"parameters.{name}", "no interval given for this parameter")
            lo, hi = box[name]
            return Fraction(lo), Fraction(hi)
        if self.op == "neg":
            lo, hi = self.args[0].enclose(box)
            return -hi, -lo
        if self.op == "**":
            return _power(self.args[0].enclose(box), self.args[1], self)
        (a, b), (c, d) = (e.enclose(box) for e in self.args)
        if self.op == "+":
            return a + c, b + d
        if self.op == "-":
            return a - d, b - c
        if self.op == "/":
            if c <= 0 <= d:
                raise ModelError("expression", f"the divisor of {self} ranges over [{_fmt(float(c))}, "
                                               f"{_fmt(float(d))}], which contains 0, on the box")
            c, d = 1 / d, 1 / c
        prods = (a * c, a * d, b * c, b * d)
        return min(prods), max(prods)


def _power(iv: Interval, n: int, e: Expr) -> Interval:
    lo, hi = iv
    if n < 0:
        if lo <= 0 <= hi:
            raise ModelError("expression", f"{e} divides by an interval containing 0 on the box")
        lo, hi = 1 / hi, 1 / lo
        n = -n
    if n == 0:
        return Fraction(1), Fraction(1)
    if n % 2 or lo >= 0:
        return lo ** n, hi ** n
    if hi <= 0:
        return hi ** n, lo ** n
    return Fraction(0), max(lo ** n, hi ** n)


def is_expression(v: Any) -> bool:
    """Is ``v`` an :class:`Expr` or a :class:`Real` (as opposed to a number or an interval)?"""
    return isinstance(v, (Expr, Real))


def as_expr(v: Any) -> Expr:
    """``v`` as an :class:`Expr`: an Expr, a Real, or a finite real number (a constant)."""
    if isinstance(v, Expr):
        return v
    if isinstance(v, Real):
        return v.expr
    if isinstance(v, bool) or not isinstance(v, (int, float, Fraction)) and not hasattr(v, "__float__"):
        raise ModelError("expression", f"expected a number or a parameter expression, got {type(v).__name__}")
    x = Fraction(v) if isinstance(v, (int, Fraction)) else Fraction(float(v))
    if isinstance(v, float) and not math.isfinite(v):
        raise ModelError("expression", "numbers must be finite")
    return Expr("const", (x,))


@dataclass(frozen=True)
class Real:
    """An uncertain real physical parameter: ``name`` ∈ [lo, hi] (MATLAB's ``ureal``).

    Parameters
    ----------
    name : str
        An identifier (letters, digits, underscores; not starting with a digit).
    lo, hi : float
        The interval, lo < hi, finite.
    nominal : float, optional
        The nominal value, in [lo, hi]; default the midpoint. ``dobcert margin`` scales
        the box about it.
    min, max : float, optional
        Declared physical bounds (e.g. ``min=0`` for a damping): the interval must lie
        inside them, and the margin's scaled box stops where it would cross one.

    Raises
    ------
    ModelError
        Naming ``parameters.NAME``.

    Examples
    --------
    >>> J = Real("J", 0.8, 1.2)
    >>> str(2 * J ** 2 - 1), J.nominal
    ('2.0 * J ** 2 - 1.0', 1.0)
    """

    name: str
    lo: float
    hi: float
    nominal: float | None = None
    min: float | None = None
    max: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier() or len(self.name) > 40:
            raise ModelError("parameters", f"a parameter name must be an identifier of at most 40 characters, "
                                           f"got {str(self.name)[:40]!r}")
        key = f"parameters.{self.name}"
        vals = {}
        for f in ("lo", "hi", "nominal", "min", "max"):
            v = getattr(self, f)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) and not hasattr(v, "__float__"):
                raise ModelError(key, f"{f} must be a number, got {type(v).__name__}")
            x = float(v)
            if not math.isfinite(x):
                raise ModelError(key, f"{f} must be finite")
            object.__setattr__(self, f, x)
            vals[f] = x
        if not self.lo < self.hi:
            raise ModelError(key, f"the interval must have lo < hi, got [{_fmt(self.lo)}, {_fmt(self.hi)}]; "
                                  "a fixed value is a number, not a parameter")
        if self.nominal is None:
            object.__setattr__(self, "nominal", (self.lo + self.hi) / 2)
        nom = float(self.nominal)  # type: ignore[arg-type]
        if not self.lo <= nom <= self.hi:
            raise ModelError(key, f"nominal {_fmt(nom)} must lie in [{_fmt(self.lo)}, {_fmt(self.hi)}]")
        if self.min is not None and self.lo < self.min:
            raise ModelError(key, f"the interval [{_fmt(self.lo)}, {_fmt(self.hi)}] crosses the declared min "
                                  f"{_fmt(self.min)}; raise lo or lower min")
        if self.max is not None and self.hi > self.max:
            raise ModelError(key, f"the interval [{_fmt(self.lo)}, {_fmt(self.hi)}] crosses the declared max "
                                  f"{_fmt(self.max)}; lower hi or raise max")

    @property
    def expr(self) -> Expr:
        return Expr("param", (self,))

    def with_interval(self, lo: float, hi: float, nominal: float | None = None) -> "Real":
        """The same parameter (name, bounds) over another interval; the nominal is kept if it lies inside."""
        nom = float(self.nominal if nominal is None else nominal)  # type: ignore[arg-type]
        return Real(self.name, lo, hi, nom if lo <= nom <= hi else None, self.min, self.max)

    def to_config(self) -> Any:
        """The TOML value: ``[lo, hi]``, or an inline table when a nominal or bound is declared."""
        d: dict = {"interval": [self.lo, self.hi]}
        if self.nominal != (self.lo + self.hi) / 2:
            d["nominal"] = self.nominal
        for f in ("min", "max"):
            if getattr(self, f) is not None:
                d[f] = getattr(self, f)
        return d["interval"] if len(d) == 1 else d

    def __str__(self) -> str:
        return self.name

    def __add__(self, o: Any) -> Expr:
        return self.expr + o

    def __radd__(self, o: Any) -> Expr:
        return o + self.expr

    def __sub__(self, o: Any) -> Expr:
        return self.expr - o

    def __rsub__(self, o: Any) -> Expr:
        return o - self.expr

    def __mul__(self, o: Any) -> Expr:
        return self.expr * o

    def __rmul__(self, o: Any) -> Expr:
        return o * self.expr

    def __truediv__(self, o: Any) -> Expr:
        return self.expr / o

    def __rtruediv__(self, o: Any) -> Expr:
        return o / self.expr

    def __neg__(self) -> Expr:
        return -self.expr

    def __pow__(self, n: Any) -> Expr:
        return self.expr ** n


def outward(iv: Interval) -> tuple[float, float]:
    """The smallest float interval containing the rational interval ``iv`` (ends rounded outward)."""
    lo, hi = iv
    a, b = float(lo), float(hi)
    if Fraction(a) > lo:
        a = math.nextafter(a, -math.inf)
    if Fraction(b) < hi:
        b = math.nextafter(b, math.inf)
    return a, b


_BIN = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}


class _Reject(Exception):
    pass


def parse_expression(text: Any, parameters: Mapping[str, Real], field: str = "expression") -> Expr:
    """Read an expression in the declared ``parameters`` from ``text`` (never ``eval``).

    Raises
    ------
    ModelError
        Naming ``field``: not a string, too long, a syntax error, or anything outside
        the whitelist (module docstring), with the allowed names.
    """
    if not isinstance(text, str):
        raise ModelError(field, f"an expression must be a string, got {type(text).__name__}")
    shown = text if len(text) <= 60 else text[:57] + "..."
    if len(text) > MAX_LENGTH:
        raise ModelError(field, f"expression longer than {MAX_LENGTH} characters")
    allowed = f"only numbers, the parameters {', '.join(parameters) or '(none declared)'}, + - * / and ** with an " \
              "integer exponent are allowed"
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ModelError(field, f"bad expression {shown!r}: not valid syntax ({exc.msg}); {allowed}") from exc
    if sum(1 for _ in ast.walk(tree)) > MAX_NODES:
        raise ModelError(field, f"bad expression {shown!r}: more than {MAX_NODES} syntax nodes")

    def conv(n: ast.AST) -> Expr:
        if isinstance(n, ast.Constant) and not isinstance(n.value, bool) and isinstance(n.value, (int, float)):
            if not math.isfinite(float(n.value)) or abs(n.value) > 1e300:
                raise _Reject(f"number {n.value!r} is too large")
            return as_expr(n.value if isinstance(n.value, float) else int(n.value))
        if isinstance(n, ast.Name):
            if n.id not in parameters:
                raise _Reject(f"unknown name {n.id!r}; declare it in [parameters] (declared: "
                              f"{', '.join(parameters) or 'none'})")
            return parameters[n.id].expr
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, (ast.USub, ast.UAdd)):
            x = conv(n.operand)
            return -x if isinstance(n.op, ast.USub) else x
        if isinstance(n, ast.BinOp) and type(n.op) in _BIN:
            return Expr(_BIN[type(n.op)], (conv(n.left), conv(n.right)))
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow):
            e: ast.AST = n.right
            neg = isinstance(e, ast.UnaryOp) and isinstance(e.op, ast.USub)
            if isinstance(e, ast.UnaryOp) and neg:
                e = e.operand
            if not (isinstance(e, ast.Constant) and type(e.value) is int and e.value <= MAX_POWER):
                raise _Reject(f"the exponent must be an integer constant of magnitude at most {MAX_POWER}")
            return Expr("**", (conv(n.left), -e.value if neg else e.value))
        kind = {ast.Call: "a call", ast.Attribute: "an attribute", ast.Subscript: "a subscript"}.get(type(n))
        raise _Reject(f"{allowed} (got {kind or type(n).__name__})")

    try:
        return conv(tree.body)
    except _Reject as exc:
        raise ModelError(field, f"bad expression {shown!r}: {exc}") from None
