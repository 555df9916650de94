"""The controller as engineers write it (issue 24, item 6): C(s) = num/den and the PID
shorthand in TOML, realised as the paper's (5) in error feedback, checked against C(jω)
evaluated directly from the formula; errors name the key and say what to write."""

import math
import re

import numpy as np
import pytest

from dobcert.core.exceptions import ConfigError, ModelError
from dobcert.model.config import loads
from dobcert.model.controller_tf import controller_from_table, controller_from_tf

LOOP = """
name = "motor with PID"
[plant]
num = [[1.0, 4.0]]
den = [1.0, [2.0, 3.0], 0.0]
[nominal]
g = 1.0
F2 = [0.0, -3.0]
[controller]
{controller}
[qfilter]
{qfilter}
[unmodeled]
A = [[0.0, 1.0], [-1.0, -2.0]]
B = [0.0, 1.0]
C = [1.0, 0.0]
tau_max = 0.02
"""
PID = "kp = 3.0\nki = 0.5\nkd = 0.3\ntf = 0.05"
Q2 = "a = [1.0, 2.0]\nc = [1.0]"


def _response(c, s: complex, channel: str = "E") -> complex:
    """The transfer from −y to u_r of (5) at s: H + C (sI − A)^-1 E (from y_r: D, B)."""
    feed, col = (c.H, c.E) if channel == "E" else (c.D, c.B)
    if c.h == 0:
        return complex(feed)
    return complex(feed + c.C @ np.linalg.solve(s * np.eye(c.h) - c.A, col))


@pytest.mark.parametrize("gains", [dict(kp=3.0, ki=0.5, kd=0.3, tf=0.05), dict(kp=2.0, kd=0.4, tf=0.1),
                                   dict(kp=1.5, ki=2.0), dict(kp=4.0), dict(ki=1.0)])
def test_pid_realises_its_formula_in_error_feedback(gains):
    c = controller_from_table(gains)
    kp, ki, kd, tf = (gains.get(k, 0.0) for k in ("kp", "ki", "kd", "tf"))
    assert c.h == bool(ki) + bool(kd)   # one state per dynamic term, no cancelled pole at 0
    for w in (0.01, 0.7, 3.0, 50.0):
        s = 1j * w
        want = kp + ki / s + (kd * s / (tf * s + 1) if kd else 0)
        for channel in ("E", "B"):      # error feedback: y_r and -y see the same C(s)
            assert abs(_response(c, s, channel) - want) <= 1e-12 * abs(want)


def test_transfer_function_controller_matches_its_coefficients():
    num, den = [2.0, 3.0, 1.0], [1.0, 5.0, 0.0]      # (2s^2 + 3s + 1)/(s^2 + 5s)
    c = controller_from_tf(num, den)
    for w in (0.1, 2.0, 40.0):
        s = 1j * w
        assert abs(_response(c, s) - np.polyval(num, s) / np.polyval(den, s)) <= 1e-12 * abs(_response(c, s))


def test_toml_pid_is_the_same_loop_as_its_num_den_and_as_python_control():
    control = pytest.importorskip("control")
    import dobcert

    num, den = [3.0 * 0.05 + 0.3, 3.0 + 0.5 * 0.05, 0.5], [0.05, 1.0, 0.0]   # the PID over s (0.05 s + 1)
    pid = loads(LOOP.format(controller=PID, qfilter=Q2))
    tf = loads(LOOP.format(controller=f"num = {num}\nden = {den}", qfilter=Q2))
    s = control.tf("s")
    pc = dobcert.from_control(dobcert.UncertainTF(num=[[1, 4]], den=[1, [2, 3], 0]), nominal=1 / (s**2 + 3 * s),
                              controller=control.tf(num, den), qfilter=1 / (s + 1) ** 2,
                              unmodeled=1 / (s + 1) ** 2, tau_max=0.02)
    for other in (tf, pc):
        for key in ("A", "B", "C", "E"):
            assert np.allclose(getattr(pid.controller, key), getattr(other.controller, key), rtol=1e-12, atol=1e-12)
        assert math.isclose(pid.controller.D, other.controller.D, rel_tol=1e-12)


@pytest.mark.parametrize("controller, field, words", [
    ("kp = 3.0\nkd = 0.3", "controller.tf", "needs a filter, kd s/(tf s + 1) with tf > 0"),
    ("kp = 3.0\nkd = 0.3\ntf = 0.0", "controller.tf", "got tf = 0"),
    ("kp = 3.0\ntf = 0.1", "controller.tf", "it needs kd"),
    ("num = [1.0, 0.0]\nden = [1.0]", "controller.num", "must be proper"),
    ("num = [1.0]\nden = [0.0]", "controller.den", "nonzero denominator"),
    ("num = [1.0]", "controller.den", "required key is missing"),
    ("kp = 3.0\nnum = [1.0]\nden = [1.0]", "controller.kp", "either as num, den or as kp, ki, kd, tf"),
    ("kp = 3.0\nD = 3.0\nH = 3.0", "controller.D", "cannot be mixed"),
    ('kp = "3"', "controller.kp", "must be a number"),
    ("kp = -3.0", "controller", "nominal closed loop (4)+(5) must be exponentially stable"),
])
def test_bad_controller_names_the_key(controller, field, words):
    with pytest.raises(ConfigError) as e:
        loads(LOOP.format(controller=controller, qfilter=Q2), "loop.toml")
    assert e.value.field == field and words in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("qfilter, nu_plant", [("a = [1.0]\nc = [1.0]", 2), ("a = [1.0, 2.0]\nc = [1.0, 0.5]", 2)])
def test_low_order_q_filter_is_refused_with_a_template_that_loads(qfilter, nu_plant):
    """c = [1.0] cannot be shortened: the message gives the order needed and a Q that works."""
    with pytest.raises(ConfigError) as e:
        loads(LOOP.format(controller=PID, qfilter=qfilter), "loop.toml")
    msg = str(e.value)
    assert e.value.field == "qfilter" and f"is below nu = {nu_plant}" in msg and "shorten c" not in msg
    template = re.search(r"e\.g\. (a = \[[^\]]*\]), (c = \[[^\]]*\])", msg)
    loop = loads(LOOP.format(controller=PID, qfilter="\n".join(template.groups())))
    assert loop.qfilter.relative_degree >= nu_plant


def test_controller_from_table_refuses_an_improper_pid_in_python():
    with pytest.raises(ModelError, match="tf > 0"):
        controller_from_table({"kd": 1.0})
