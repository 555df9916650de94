"""Signals: the paper's presets and safe expressions in t (dobcert.systems.signals)."""

import numpy as np
import pytest

from dobcert.core.exceptions import DobcertError
from dobcert.systems.signals import PRESETS, SignalError, parse_signal

T = np.linspace(-1.0, 10.0, 23)


PRESET_VALUES = [
    ("tanh", np.tanh(T)),                     # y_r of Joo 2024, Figs. 2–6
    ("1+0.5sin", 1 + 0.5 * np.sin(T)),        # d of Figs. 2–3
    ("0.5sin", 0.5 * np.sin(T)),              # d of Figs. 4–6
    ("step", (T >= 0).astype(float)),
    ("zero", np.zeros_like(T)),
]


@pytest.mark.parametrize("name, expected", PRESET_VALUES)
def test_presets(name, expected):
    # Same numpy functions on the same floats: equal to rounding (1e-15).
    np.testing.assert_allclose(parse_signal(name)(T), expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("name, expected", PRESET_VALUES)
def test_presets_are_themselves_valid_expressions(name, expected):
    """The expression a preset stands for, parsed as an expression, gives the preset's values."""
    assert set(PRESETS) == {n for n, _ in PRESET_VALUES}
    np.testing.assert_allclose(parse_signal(PRESETS[name])(T), expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("text, expected", [
    ("1 + 0.5*sin(t)", 1 + 0.5 * np.sin(T)),
    ("2*t**2 - t/3 + 1", 2 * T ** 2 - T / 3 + 1),
    ("-exp(-t) + pi", -np.exp(-T) + np.pi),
    ("(t >= 2) * 0.3", np.where(T >= 2, 0.3, 0.0)),
    ("0 < t <= 5", ((T > 0) & (T <= 5)).astype(float)),
    ("where(t < 3, sin(t), 0)", np.where(T < 3, np.sin(T), 0.0)),
    ("maximum(t, 1) % 2", np.maximum(T, 1) % 2),
    ("abs(t) + sqrt(abs(t)) + step(t - 1)", np.abs(T) + np.sqrt(np.abs(T)) + (T >= 1)),
    ("  tanh  ", np.tanh(T)),
])
def test_expressions(text, expected):
    np.testing.assert_allclose(parse_signal(text)(T), expected, rtol=1e-15, atol=1e-15)


def test_constant_expression_broadcasts_to_the_grid():
    np.testing.assert_array_equal(parse_signal("3")(T), np.full(T.shape, 3.0))
    np.testing.assert_array_equal(parse_signal("-pi/2")(T), np.full(T.shape, -np.pi / 2))


@pytest.mark.parametrize("text, fragment", [
    ("__import__('os')", "only calls of whitelisted functions"),
    ("__import__('os').system('true')", "attribute access (.system)"),
    ("os.system('true')", "attribute access (.system)"),
    ("t.__class__", "attribute access (.__class__)"),
    ("(lambda: 1)()", "only calls of whitelisted functions"),
    ("lambda: t", "Lambda is not allowed"),
    ("[t for t in range(3)]", "not allowed"),
    ("t[0]", "Subscript is not allowed"),
    ("x + 1", "unknown name 'x'"),
    ("sin", "must be called"),
    ("sin(t, t)", "takes 1 argument"),
    ("sin(x=t)", "keyword arguments"),
    ("'abc'", "not a real number"),
    ("True + t", "not a real number"),
    ("1j * t", "not a real number"),
    ("t == 1", "comparisons"),
    ("t if t else 0", "IfExp is not allowed"),
    ("t // 2", "FloorDiv is not allowed"),
    ("sin(t", "not a valid expression"),
    ("", "empty signal"),
    ("t" + " + t" * 300, "longer than"),
])
def test_rejected_expressions_name_themselves(text, fragment):
    with pytest.raises(SignalError) as info:
        parse_signal(text, field="disturbance")
    msg = str(info.value)
    assert fragment in msg
    assert msg.startswith("disturbance: ")
    assert isinstance(info.value, DobcertError) and isinstance(info.value, ValueError)


def test_huge_powers_overflow_instead_of_hanging():
    # Numbers are float64: 10**10**10 overflows to inf (caught as non-finite), never a
    # Python big integer that would take forever.
    sig = parse_signal("10**10**10")
    with pytest.raises(SignalError, match="not finite"):
        sig(T)


def test_non_finite_samples_are_reported_with_the_time():
    sig = parse_signal("log(t)", field="reference")
    with pytest.raises(SignalError, match=r"reference: expression 'log\(t\)' is not finite at t = -1"):
        sig(T)


def test_evaluation_never_uses_eval(monkeypatch):
    import builtins

    def forbidden(*args, **kwargs):
        raise AssertionError("eval/exec must not be used")

    monkeypatch.setattr(builtins, "eval", forbidden)
    monkeypatch.setattr(builtins, "exec", forbidden)
    assert parse_signal("1 + 0.5*sin(t)")(np.array([0.0]))[0] == 1.0


def test_a_signal_checks_itself_when_built_directly():
    from dobcert.systems.signals import Signal

    with pytest.raises(SignalError, match="bad expression 'x'"):
        Signal("x", "__import__('os')", field="reference")
    assert "_tree" not in repr(Signal("ramp", "t"))
