"""Physical parameters (issue 25): expressions, the rigorous enclosure, configs, names everywhere.

The independent references here are the closed forms of the plants' normal forms
(1/(J s² + b s): g = 1/J, F2 = [0, −b/J]; the two-mass drive's coefficients divided by
J1 J2), evaluated in exact rationals, and the enclosure's containment of exact images
decided in rationals (no tolerance).
"""

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest

import dobcert
from dobcert.certificates.files import plant_coverage
from dobcert.cli import main
from dobcert.core.exceptions import ModelError
from dobcert.model.config import loads
from dobcert.model.expressions import Real, parse_expression
from dobcert.model.physical import PhysicalPoint, coefficient_loop
from dobcert.model.plant import PlantBox
from dobcert.model.transfer import UncertainTF
from dobcert.references.sampled import plant_samples

J, B = Real("J", 0.8, 1.2), Real("b", 0.05, 0.2, min=0.0)


@pytest.fixture(scope="module")
def motor():
    return dobcert.examples.dc_motor()


@pytest.fixture(scope="module")
def drive():
    return dobcert.examples.two_mass()


# ---------------------------------------------------------------- expressions


def test_expression_values_are_exact_rationals():
    e = (J * B + 2) / J ** 2 - B
    v = e.value({"J": 0.8, "b": 0.05})
    j, b = Fraction(0.8), Fraction(0.05)
    assert v == (j * b + 2) / j ** 2 - b


@pytest.mark.parametrize("text", ["__import__('os')", "J.real", "J[0]", "abs(J)", "J ** 0.5", "J ** b",
                                  "lambda: 1", "'J'", "J if b else 1", "x + 1", "J +", "J ** 99"])
def test_parser_rejects_everything_outside_the_whitelist(text):
    with pytest.raises(ModelError) as info:
        parse_expression(text, {"J": J, "b": B}, "plant.den[0]")
    assert info.value.field == "plant.den[0]"


def test_parsed_text_round_trips():
    for text in ["J*b + 2", "-(J - b) / (1 + J) ** 2", "J ** -2 * b", "0.1 * J - -3"]:
        e = parse_expression(text, {"J": J, "b": B})
        again = parse_expression(str(e), {"J": J, "b": B})
        pt = {"J": 0.9, "b": 0.07}
        assert e.value(pt) == again.value(pt)


@pytest.mark.parametrize("text", ["J*b - J**2 + 3/b", "(J - 1)**2 * b", "(J - b) / (J + b)", "-J**3 + b**-1",
                                  "(J - 1) * (b - 0.1)", "-J * b", "(1 - J) / (0.3 - b)"])
def test_enclosure_contains_the_range_exactly(text):
    """Interval arithmetic (P1): every exact value at a seeded point of the box lies in the enclosure."""
    e = parse_expression(text, {"J": J, "b": B})
    lo, hi = e.enclose({"J": (0.8, 1.2), "b": (0.05, 0.2)})
    rng = np.random.default_rng(1)
    for j, b in [*itertools.product((0.8, 1.2), (0.05, 0.2)), *rng.uniform((0.8, 0.05), (1.2, 0.2), size=(200, 2))]:
        assert lo <= e.value({"J": float(j), "b": float(b)}) <= hi


def test_division_by_an_interval_containing_zero_is_refused():
    with pytest.raises(ModelError, match="contains 0"):
        (1 / (J - 1)).enclose({"J": (0.8, 1.2)})


# ---------------------------------------------------------------- the plant and its enclosure


def test_dc_motor_normal_form_is_the_closed_form(motor):
    """g = 1/J, F2 = [0, -b/J] (divide J s^2 + b s by J), at vertices and an interior point."""
    for j, b in [(0.8, 0.05), (1.2, 0.2), (1.0, 0.1), (0.93, 0.17)]:
        pt = motor.plant.make_point({"J": j, "b": b})
        assert pt.g == float(1 / Fraction(j))
        assert pt.F2.tolist() == [0.0, float(-Fraction(b) / Fraction(j))]


def test_dc_motor_enclosure_is_the_exact_hull(motor):
    """Each entry is monotone in each parameter, and each occurs once: interval arithmetic is exact here."""
    enc = motor.plant.enclosure()
    assert Fraction(enc.g[0, 0]) <= 1 / Fraction(1.2) < Fraction(enc.g[0, 0]) * (1 + Fraction(1, 2 ** 51))
    assert Fraction(enc.F2[1, 0]) <= -Fraction(0.2) / Fraction(0.8)
    assert Fraction(enc.F2[1, 1]) >= -Fraction(0.05) / Fraction(1.2)
    assert enc.F2[1, 1] - float(-Fraction(0.05) / Fraction(1.2)) <= 1e-16


def _exact_two_mass(j1, j2, k, c):
    j1, j2, k, c = (Fraction(x) for x in (j1, j2, k, c))
    d = j1 * j2
    return k / d, [-(c * k) / d, -(j1 + j2) * k / d, -(j1 * c) / d]


def test_sub_box_enclosures_contain_every_exact_image(drive):
    """(P1)-(P3): on random sub-boxes of the two-mass drive, the exact normal form of every
    vertex, edge point and random point lies in the float enclosure (decided in rationals)."""
    rng = np.random.default_rng(7)
    plant = drive.plant
    for _ in range(6):
        box = {}
        for p in plant.declared:
            a, b = sorted(rng.uniform(p.lo, p.hi, 2))
            box[p.name] = (float(a), float(b))
        enc = plant.enclosure(box)
        sub = plant.narrowed(box)
        pts = [dict(q.values) for q in [*sub.vertices(), *sub.edge_points()]]
        pts += [dict(zip(box, (rng.uniform(lo, hi) for lo, hi in box.values()))) for _ in range(30)]
        for v in pts:
            g, F2 = _exact_two_mass(v["J1"], v["J2"], v["k"], v["c"])
            assert Fraction(enc.g[0, 0]) <= g <= Fraction(enc.g[0, 1])
            for (lo, hi), f in zip(enc.F2, F2):
                assert Fraction(lo) <= f <= Fraction(hi)


def test_enclosures_shrink_towards_the_image(drive):
    """Halving a parameter never widens the enclosure (inclusion monotonicity), and the
    split chosen shrinks the larger half's enclosure."""
    plant = drive.plant
    whole = plant.enclosure()
    j = plant.split_index(range(4))
    p = plant.declared[j]
    m = (p.lo + p.hi) / 2
    for half in ((p.lo, m), (m, p.hi)):
        e = plant.enclosure({**{q.name: (q.lo, q.hi) for q in plant.declared}, p.name: half})
        for key in ("g", "F2"):
            assert np.all(getattr(e, key)[:, 0] >= getattr(whole, key)[:, 0])
            assert np.all(getattr(e, key)[:, 1] <= getattr(whole, key)[:, 1])
        assert np.any(e.F2[:, 1] - e.F2[:, 0] < whole.F2[:, 1] - whole.F2[:, 0])


def test_a_shrunk_enclosure_does_not_cover_the_physical_plant(motor):
    """What verify checks for each leaf (plant_coverage): the certificate's box must contain the
    enclosure re-derived from the expressions; a box shrunk by one ulp does not."""
    enc = motor.plant.enclosure()
    assert plant_coverage(enc, motor.plant) is None
    lo, hi = enc.g[0]
    shrunk = PlantBox(nu=2, g=(math.nextafter(lo, 2.0), hi), F2=[0.0, tuple(enc.F2[1])])
    assert "plant.g" in plant_coverage(shrunk, motor.plant)
    # and a physical certificate covers only its own expressions over a sub-box
    assert plant_coverage(motor.plant, motor.plant.narrowed({"J": (0.8, 1.0)})) is None
    assert "physical" in plant_coverage(motor.plant, enc)
    assert "not inside" in plant_coverage(motor.plant.narrowed({"J": (0.8, 1.0)}), motor.plant)


def test_python_api_gives_the_config_loop(motor):
    """dobcert.Real in UncertainTF, then from_control-style assembly, is the TOML loop."""
    plant = UncertainTF(num=[1.0], den=[Real("J", 0.8, 1.2, nominal=1.0), Real("b", 0.05, 0.2, nominal=0.1, min=0.0),
                                        0.0]).to_box()
    assert [p.name for p in plant.parameters] == ["J", "b"]
    loop = dobcert.DOBLoop(plant=plant, nominal=motor.nominal, controller=motor.controller, qfilter=motor.qfilter,
                           unmodeled=motor.unmodeled, name=motor.name)
    assert loop.fingerprint() == motor.fingerprint()
    assert loads(motor.to_toml()).fingerprint() == motor.fingerprint()


def test_from_control_takes_an_uncertain_tf_in_physical_parameters(motor):
    control = pytest.importorskip("control")
    s = control.tf("s")
    loop = dobcert.from_control(UncertainTF(num=[1.0], den=[J, B, 0.0]), 1 / (s ** 2 + 0.1 * s),
                                4 + 3 * s / (0.05 * s + 1), (3 * s + 1) / (s + 1) ** 3, 1 / (s + 1), 0.05)
    assert [p.name for p in loop.plant.parameters] == ["J", "b"]
    assert coefficient_loop(loop).plant.g.tolist() == motor.plant.enclosure().g.tolist()


def test_to_control_takes_physical_names(motor):
    pytest.importorskip("control")
    by_name = dobcert.to_control(motor, {"J": 1.2, "b": 0.2}, tau_q=0.1, tau_v=0.01)
    by_form = dobcert.to_control(coefficient_loop(motor), {"g": 1 / 1.2, "F2": [0.0, -0.2 / 1.2]}, tau_q=0.1,
                                 tau_v=0.01)
    np.testing.assert_allclose(by_name.A, by_form.A, rtol=1e-14, atol=1e-12)   # the same plant up to rounding
    with pytest.raises(ModelError, match="unknown key"):
        motor.point({"j": 1.0})
    with pytest.raises(ModelError, match="disagrees"):
        motor.point({"J": 1.0, "g": 2.0})


def test_samples_are_physical_points(motor):
    """The sampled reference samples the physical box: vertices, edge midpoints, interior."""
    pts = plant_samples(motor, n_random=5)
    assert all(isinstance(p, PhysicalPoint) for p in pts)
    vals = [dict(p.values) for p in pts]
    assert len(vals) == 4 + 4 + 5
    assert {(v["J"], v["b"]) for v in vals[:4]} == set(itertools.product((0.8, 1.2), (0.05, 0.2)))
    assert all(0.8 <= v["J"] <= 1.2 and 0.05 <= v["b"] <= 0.2 for v in vals)
    assert pts[0].to_dict()["J"] == 0.8   # a witness names J and b


def test_margin_scales_about_the_nominal_point_and_stops_at_declared_bounds(motor):
    """b = 0.1 nominal, lo 0.05, declared min 0: the scaled box reaches b = 0 at k = 2."""
    assert motor.plant.scale_limit() == 2.0 and motor.plant.scale_limit_reason.startswith("b reaches its declared min 0")
    s = motor.plant.scaled(1.5)
    np.testing.assert_allclose([(p.lo, p.hi) for p in s.declared], [(0.7, 1.3), (0.025, 0.25)], rtol=1e-15)
    with pytest.raises(ModelError, match="min"):
        motor.plant.scaled(2.5)


def test_check_lists_the_physical_names(capsys):
    from dobcert.model.examples import config_path

    assert main(["check", str(config_path("dc_motor"))]) == 0
    out = capsys.readouterr().out
    assert "J in [0.8, 1.2], b in [0.05, 0.2]" in out and "enclosure       g in [0.833333, 1.25]" in out


# ---------------------------------------------------------------- configs (the bad ones: test_physical_config.py)

GOOD = """
[parameters]
J = [0.8, 1.2]
b = {interval = [0.05, 0.2], min = 0.0}
[plant]
num = [1.0]
den = ["J", "b", 0.0]
[nominal]
J = 1.0
b = 0.1
[controller]
D = 1.0
H = 1.0
[qfilter]
a = [1.0, 3.0, 3.0]
c = [1.0, 3.0]
[unmodeled]
A = [[-1.0]]
B = [1.0]
C = [1.0]
tau_max = 0.05
"""

BAD = [
    ('den = ["J", "b", 0.0]', 'den = ["J", "q", 0.0]', "plant.den[1]", "unknown name 'q'"),
    ('den = ["J", "b", 0.0]', 'den = ["J", "b(", 0.0]', "plant.den[1]", "not valid syntax"),
    ('den = ["J", "b", 0.0]', 'den = ["J", "__import__(1)", 0.0]', "plant.den[1]", "got a call"),
    ('den = ["J", "b", 0.0]', 'den = ["J", [0.1, 0.2], 0.0]', "plant.den[1]", "declare a parameter"),
    ('den = ["J", "b", 0.0]', 'den = ["J", 0.1, 0.0]', "parameters.b", "declared but the plant does not use it"),
    ('den = ["J", "b", 0.0]', 'den = ["J - 1", "b", 0.0]', "plant.den[0]", "contains 0"),
    ('num = [1.0]', 'num = ["J", 1.0]', "plant.num[0]", "zeros must be fixed"),
    ("J = [0.8, 1.2]", "J = [1.2, 0.8]", "parameters.J", "lo < hi"),
    ("J = [0.8, 1.2]", "J = 0.8", "parameters.J", "interval [lo, hi]"),
    ("J = [0.8, 1.2]", 'J = {interval = [0.8, 1.2], mode = 1}', "parameters.J.mode", "unknown key"),
    ("min = 0.0}", "min = 0.1}", "parameters.b", "declared min"),
    ("J = 1.0\nb = 0.1", "J = 2.0\nb = 0.1", "nominal.J", "outside"),
    ("J = 1.0\nb = 0.1", "J = 1.0", "nominal.b", "every parameter"),
    ('den = ["J", "b", 0.0]', 'den = ["J", "b", 0.0]\nnu = 2', "plant.nu", "transfer function"),
]


def test_good_physical_config_and_expressions_without_parameters(tmp_path, capsys):
    path = tmp_path / "motor.toml"
    path.write_text(GOOD)
    assert main(["check", str(path)]) == 0
    capsys.readouterr()
    path.write_text(GOOD.split("[plant]")[0].replace("[parameters]\nJ = [0.8, 1.2]\nb = {interval = [0.05, 0.2], "
                                                      "min = 0.0}\n", "") + "[plant]" + GOOD.split("[plant]")[1]
                    .replace("J = 1.0\nb = 0.1", "g = 1.0\nF2 = [0.0, -0.1]"))
    assert main(["check", str(path)]) == 2
    assert "needs a [parameters] table" in capsys.readouterr().err


def test_margin_stops_at_the_declared_bound(motor):
    """With a certify-everything double (the LMI path is tested elsewhere), the margin search on the
    physical box runs into b's declared min at k = 2 instead of growing into negative damping."""
    from types import SimpleNamespace

    from dobcert.lmi.status import CellStatus
    from dobcert.search.margin import LimitKind

    seen = []

    def factory(lp):
        seen.append(min(p.lo for p in lp.plant.declared if p.name == "b"))
        return SimpleNamespace(method="double", certify=lambda cell, tau_v_max=None: SimpleNamespace(
            tau_q=cell, tau_v_max=tau_v_max, status=CellStatus.CERTIFIED))

    r = dobcert.stability_margin(motor, (0.06, 0.08), certifier_factory=factory, rtol=1e-2)
    assert r.limit.kind is LimitKind.DECLARED_BOUND and r.limit.scale == 2.0
    assert "b reaches its declared min 0" in r.limit.reason
    assert seen and min(seen) >= 0.0   # no scaled box with negative damping was ever asked


def test_actual_plant_as_a_point_of_the_parameters_round_trips():
    loop = loads(GOOD + "[plant.actual]\nJ = 1.1\nb = 0.15\n")
    assert dict(loop.actual.values) == {"J": 1.1, "b": 0.15}
    assert loop.default_point().g == float(1 / Fraction(1.1))
    again = loads(loop.to_toml())
    assert again.fingerprint() == loop.fingerprint() and dict(again.actual.values) == {"J": 1.1, "b": 0.15}
    with pytest.raises(Exception, match="plant.actual"):
        loads(GOOD + "[plant.actual]\nJ = 1.3\nb = 0.15\n")
