"""Input signals for simulation: the paper's presets and safe expressions in t.

The simulations of Joo (2024), Section 5, drive the loop with a reference y_r(t) and a
disturbance d(t): y_r = tanh t with d = 1 + 0.5 sin t (Figs. 2–3) or d = 0.5 sin t
(Figs. 4–6). :func:`parse_signal` accepts those as presets (``tanh``, ``1+0.5sin``,
``0.5sin``, plus ``step`` and ``zero``) and any expression in ``t`` built from numbers,
``+ - * / ** %``, comparisons (true = 1) and a whitelist of numpy functions.

Expressions are parsed with :mod:`ast` and evaluated by walking the tree node by node;
raw text is never passed to ``eval``. Anything outside the whitelist (attributes,
subscripts, keywords, lambdas, strings, unknown names) is rejected with a
:class:`SignalError` that names the expression. Numbers are floats, so ``10**10**10``
overflows to inf (then rejected as non-finite) instead of hanging on a huge integer.

Examples
--------
>>> s = parse_signal("1 + 0.5*sin(t)")
>>> s(np.array([0.0, np.pi / 2]))
array([1. , 1.5])
>>> parse_signal("tanh").expression
'tanh(t)'
>>> parse_signal("os.system('ls')")
Traceback (most recent call last):
...
dobcert.systems.signals.SignalError: signal: bad expression "os.system('ls')": attribute access (.system) is not allowed; ...
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable
from dataclasses import dataclass
from dataclasses import field as _field
from typing import Any

import numpy as np

from dobcert.core.exceptions import DobcertError

__all__ = ["Signal", "SignalError", "parse_signal", "PRESETS", "FUNCTIONS", "CONSTANTS"]

#: Preset name → expression (the paper's signals, Section 5, and two simple ones).
PRESETS = {
    "tanh": "tanh(t)",              # y_r of Figs. 2–6
    "1+0.5sin": "1 + 0.5*sin(t)",   # d of Figs. 2–3
    "0.5sin": "0.5*sin(t)",         # d of Figs. 4–6
    "step": "step(t)",              # unit step at t = 0
    "zero": "0",
}


def _step(x):
    """Unit step: 1 for x >= 0, else 0."""
    return np.where(np.asarray(x) >= 0, 1.0, 0.0)


#: Whitelisted functions (name → numpy callable, number of arguments).
FUNCTIONS = {
    **{name: (getattr(np, name), 1) for name in (
        "sin", "cos", "tan", "arcsin", "arccos", "arctan", "sinh", "cosh", "tanh",
        "exp", "log", "log10", "sqrt", "abs", "sign", "floor", "ceil")},
    "step": (_step, 1),
    "minimum": (np.minimum, 2),
    "maximum": (np.maximum, 2),
    "where": (np.where, 3),
}

#: Whitelisted names besides ``t``.
CONSTANTS = {"pi": math.pi, "e": math.e}

_BINOPS: dict[type[ast.operator], Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.Pow: operator.pow, ast.Mod: operator.mod}
_UNARY: dict[type[ast.unaryop], Callable[[Any], Any]] = {ast.UAdd: operator.pos, ast.USub: operator.neg}
_COMPARE: dict[type[ast.cmpop], Callable[[Any, Any], Any]] = {
    ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge}
_MAX_LENGTH = 500
_MAX_NODES = 400
_HINT = "use t, numbers, + - * / ** and functions such as sin(t)"


class SignalError(DobcertError, ValueError):
    """A reference or disturbance is not a preset nor a valid expression in t.

    Parameters
    ----------
    field : str
        Which signal (e.g. ``"reference"``, ``"disturbance"``); prefixed to the message.
    message : str
        What is wrong, naming the expression.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.reason = message
        super().__init__(f"{field}: {message}")


class _Reject(Exception):
    """Internal: a node outside the whitelist (turned into SignalError with the text)."""


def _check(node: ast.AST) -> None:
    """Raise _Reject unless every node of the tree is whitelisted."""
    callees = {id(sub.func) for sub in ast.walk(node) if isinstance(sub, ast.Call)}
    count = 0
    for sub in ast.walk(node):
        count += 1
        if count > _MAX_NODES:
            raise _Reject(f"more than {_MAX_NODES} syntax nodes")
        if isinstance(sub, (ast.Expression, ast.Load)) or type(sub) in _BINOPS or type(sub) in _UNARY \
                or type(sub) in _COMPARE:
            continue
        if isinstance(sub, ast.BinOp):
            if type(sub.op) not in _BINOPS:
                raise _Reject(f"operator {type(sub.op).__name__} is not allowed")
        elif isinstance(sub, ast.UnaryOp):
            if type(sub.op) not in _UNARY:
                raise _Reject(f"operator {type(sub.op).__name__} is not allowed")
        elif isinstance(sub, ast.Compare):
            if any(type(op) not in _COMPARE for op in sub.ops):
                raise _Reject("only the comparisons < <= > >= are allowed")
        elif isinstance(sub, ast.Constant):
            if isinstance(sub.value, bool) or not isinstance(sub.value, (int, float)):
                raise _Reject(f"constant {sub.value!r} is not a real number")
        elif isinstance(sub, ast.Name):
            if sub.id in FUNCTIONS and id(sub) not in callees:
                raise _Reject(f"function {sub.id!r} must be called, e.g. {sub.id}(t)")
            if sub.id != "t" and sub.id not in CONSTANTS and sub.id not in FUNCTIONS:
                raise _Reject(f"unknown name {sub.id!r} (allowed: t, {', '.join(CONSTANTS)}, "
                              f"and functions {', '.join(sorted(FUNCTIONS))})")
        elif isinstance(sub, ast.Call):
            if isinstance(sub.func, ast.Attribute):
                raise _Reject(f"attribute access (.{sub.func.attr}) is not allowed; {_HINT}")
            if not isinstance(sub.func, ast.Name) or sub.func.id not in FUNCTIONS:
                raise _Reject(f"only calls of whitelisted functions are allowed ({', '.join(sorted(FUNCTIONS))})")
            if sub.keywords:
                raise _Reject(f"keyword arguments are not allowed in {sub.func.id}()")
            nargs = FUNCTIONS[sub.func.id][1]
            if len(sub.args) != nargs or any(isinstance(a, ast.Starred) for a in sub.args):
                raise _Reject(f"{sub.func.id}() takes {nargs} argument{'s' if nargs > 1 else ''}, got {len(sub.args)}")
        elif isinstance(sub, ast.Attribute):
            raise _Reject(f"attribute access (.{sub.attr}) is not allowed; {_HINT}")
        else:
            raise _Reject(f"{type(sub).__name__} is not allowed; {_HINT}")


def _evaluate(node: ast.AST, t: np.ndarray):
    """Evaluate a checked tree on the time array t (numbers as float64)."""
    if isinstance(node, ast.Expression):
        return _evaluate(node.body, t)
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
        return np.float64(node.value)
    if isinstance(node, ast.Name):
        return t if node.id == "t" else np.float64(CONSTANTS[node.id])
    if isinstance(node, ast.BinOp):
        return _BINOPS[type(node.op)](_evaluate(node.left, t), _evaluate(node.right, t))
    if isinstance(node, ast.UnaryOp):
        return _UNARY[type(node.op)](_evaluate(node.operand, t))
    if isinstance(node, ast.Compare):
        left, out = _evaluate(node.left, t), np.ones_like(t, dtype=bool)
        for op, comp in zip(node.ops, node.comparators):
            right = _evaluate(comp, t)
            out = out & _COMPARE[type(op)](left, right)
            left = right
        return out.astype(float)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        func = FUNCTIONS[node.func.id][0]
        return func(*[_evaluate(a, t) for a in node.args])
    raise AssertionError(f"unchecked node {type(node).__name__}")  # _check rejects it first


@dataclass(frozen=True, eq=False)
class Signal:
    """A scalar signal of time: a checked expression in t.

    It checks itself when built (syntax, whitelist, a trial evaluation) and raises
    :class:`SignalError` naming the expression. :func:`parse_signal` also accepts the
    preset names. Calling a signal on an array of times returns an array of the same
    shape.

    Parameters
    ----------
    name : str
        The text the user gave (a preset name or the expression).
    expression : str
        The expression evaluated (the preset's expansion).
    field : str
        Which signal this is, for error messages.

    Raises
    ------
    SignalError
        If the expression is too long, not valid syntax, or uses anything outside the whitelist.

    Examples
    --------
    >>> Signal("ramp", "t/2")(np.array([1.0, 4.0]))
    array([0.5, 2. ])
    """

    name: str
    expression: str
    field: str = "signal"
    _tree: ast.Expression = _field(init=False, repr=False)

    def __post_init__(self):
        name, expression = self.name, self.expression
        if not isinstance(expression, str):
            raise SignalError(self.field, f"expression must be a string, got {expression!r}")
        if len(expression) > _MAX_LENGTH:
            raise SignalError(self.field, f"expression is longer than {_MAX_LENGTH} characters")
        try:
            tree = ast.parse(expression, mode="eval")
        except SyntaxError as exc:
            raise SignalError(self.field, f"bad expression {name!r}: not a valid expression ({exc.msg}); "
                                          f"presets are {', '.join(PRESETS)}") from None
        try:
            _check(tree)
        except _Reject as exc:
            raise SignalError(self.field, f"bad expression {name!r}: {exc}") from None
        object.__setattr__(self, "_tree", tree)
        try:
            self(np.zeros(1))  # shape/type errors surface here, not deep inside a simulation
        except SignalError:
            pass  # non-finite at t = 0 is reported when sampled on the actual grid
        except (TypeError, ValueError) as exc:
            raise SignalError(self.field, f"bad expression {name!r}: {exc}") from None

    def __call__(self, t) -> np.ndarray:
        """Sample the signal at the times ``t``.

        Raises
        ------
        SignalError
            If the expression is not finite at some sample (e.g. ``log(t)`` at t = 0).
        """
        t = np.asarray(t, dtype=float)
        with np.errstate(all="ignore"):
            value = np.broadcast_to(np.asarray(_evaluate(self._tree, t), dtype=float), t.shape).copy()
        bad = ~np.isfinite(value)
        if bad.any():
            t0 = float(t.reshape(-1)[np.argmax(bad.reshape(-1))])
            raise SignalError(self.field, f"expression {self.expression!r} is not finite at t = {t0:g}")
        return value


def parse_signal(text: str, field: str = "signal") -> Signal:
    """A :class:`Signal` from a preset name (see :data:`PRESETS`) or an expression in t.

    Parameters
    ----------
    text : str
        ``"tanh"``, ``"1+0.5sin"``, ``"0.5sin"``, ``"step"``, ``"zero"``, or an
        expression such as ``"1 + 0.5*sin(t)"`` or ``"(t >= 5) * 0.2"``.
    field : str
        Name of the signal in error messages (``"reference"``, ``"disturbance"``).

    Returns
    -------
    Signal

    Raises
    ------
    SignalError
        If the text is empty, not valid Python expression syntax, or uses anything
        outside the whitelist.

    Examples
    --------
    >>> parse_signal("step")(np.array([-1.0, 0.0, 2.0]))
    array([0., 1., 1.])
    >>> parse_signal("2*t + pi")(np.array([0.0])).round(4)
    array([3.1416])
    >>> parse_signal("sin(t", field="disturbance")
    Traceback (most recent call last):
    ...
    dobcert.systems.signals.SignalError: disturbance: bad expression 'sin(t': not a valid expression ...
    """
    if not isinstance(text, str) or not text.strip():
        raise SignalError(field, f"empty signal {text!r}; give a preset ({', '.join(PRESETS)}) or an expression in t")
    name = text.strip()
    return Signal(name=name, expression=PRESETS.get(name.lower(), name), field=field)
