"""The two ways of writing a plant in physical parameters (dobcert/model/physical_forms.py).

The independent reference for the normal form written as expressions is its twin written
as num/den: the same plant by two maps (a division by the fixed numerator against each
entry enclosed on its own), which must give the same enclosures to the float and the same
exact points; and the closed forms of the normal form, in exact rationals.
"""

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest

import dobcert
from dobcert.certificates.files import plant_coverage
from dobcert.core.exceptions import ModelError
from dobcert.model.config import loads
from dobcert.model.examples import config_path
from dobcert.model.expressions import Real
from dobcert.model.physical import PhysicalPlant, coefficient_loop
from dobcert.model.plant import PlantBox

MOTOR_TF = 'num = [1.0]\nden = ["J", "b", 0.0]'
MOTOR_NF = 'nu = 2\ng = "1/J"\nF2 = [0.0, "-b/J"]'
DRIVE_TF = 'num = ["k"]\nden = ["J1*J2", "J1*c", "(J1 + J2)*k", "c*k"]'
DRIVE_NF = ('nu = 3\ng = "k/(J1*J2)"\n'
            'F2 = ["-(c*k)/(J1*J2)", "-((J1 + J2)*k)/(J1*J2)", "-(J1*c)/(J1*J2)"]')


def _twins(name, tf, nf):
    text = config_path(name).read_text()
    assert tf in text
    return loads(text), loads(text.replace(tf, nf))


@pytest.fixture(scope="module")
def motors():
    return _twins("dc_motor", MOTOR_TF, MOTOR_NF)


@pytest.fixture(scope="module")
def drives():
    return _twins("two_mass", DRIVE_TF, DRIVE_NF)


def _same_box(a: PlantBox, b: PlantBox):
    for key in ("g", "F1", "F2", "G", "S"):
        x, y = getattr(a, key), getattr(b, key)
        assert x.shape == y.shape and (x == y).all(), (key, x.tolist(), y.tolist())


@pytest.mark.parametrize("which", ["motors", "drives"])
def test_the_normal_form_twin_has_the_same_enclosures_to_the_float(which, request):
    """Whole box and seeded sub-boxes: both maps enclose each entry of each grid cell by the
    same exact intervals (the entry is -d_i/d_0 either way), so the rounded boxes are equal."""
    tf, nf = request.getfixturevalue(which)
    assert [p.name for p in tf.plant.parameters] == [p.name for p in nf.plant.parameters]
    _same_box(tf.plant.enclosure(), nf.plant.enclosure())
    rng = np.random.default_rng(2501)
    for _ in range(3):
        box = {p.name: tuple(float(x) for x in sorted(rng.uniform(p.lo, p.hi, 2))) for p in tf.plant.declared}
        _same_box(tf.plant.enclosure(box), nf.plant.enclosure(box))
        _same_box(tf.plant.narrowed(box).enclosure(), nf.plant.narrowed(box).enclosure())


def test_the_normal_form_twin_has_the_same_exact_points(drives):
    """Vertices, edge points and the nominal point: the two maps agree bit for bit, and with the
    closed form g = k/(J1 J2), F2 = -[c k, (J1 + J2) k, J1 c]/(J1 J2) in rationals."""
    tf, nf = drives
    for p, q in zip([*tf.plant.vertices(), *tf.plant.edge_points(), tf.plant.center()],
                    [*nf.plant.vertices(), *nf.plant.edge_points(), nf.plant.center()]):
        assert p.to_dict() == q.to_dict()
        v = {k: Fraction(x) for k, x in p.values}
        d = v["J1"] * v["J2"]
        assert q.g == float(v["k"] / d)
        assert q.F2.tolist() == [float(-x / d) for x in (v["c"] * v["k"], (v["J1"] + v["J2"]) * v["k"], v["J1"] * v["c"])]
    assert tf.nominal.g == nf.nominal.g and tf.nominal.F2.tolist() == nf.nominal.F2.tolist()


def test_python_normal_form_is_the_config_loop(motors):
    """dobcert.PhysicalPlant.from_normal_form with dobcert.Real arithmetic gives the TOML loop."""
    _, nf = motors
    J, b = Real("J", 0.8, 1.2, nominal=1.0), Real("b", 0.05, 0.2, nominal=0.1, min=0.0)
    plant = dobcert.PhysicalPlant.from_normal_form(nu=2, g=1 / J, F2=[0.0, -b / J])
    loop = dobcert.DOBLoop(plant=plant, nominal=nf.nominal, controller=nf.controller, qfilter=nf.qfilter,
                           unmodeled=nf.unmodeled, name=nf.name)
    assert loop.fingerprint() == nf.fingerprint()
    again = loads(nf.to_toml())
    assert again.fingerprint() == nf.fingerprint() and 'g = "1.0 / J"' in nf.to_toml()


def test_zero_dynamics_and_expressions_in_F1_and_G():
    """nu = 1 with one zero: F1 and G may be expressions, S is fixed; each entry's enclosure
    contains its exact range (monotone, one occurrence each: the exact hull, rounded outward)."""
    a, c = Real("a", 1.0, 2.0), Real("c", 0.5, 1.5)
    p = PhysicalPlant.from_normal_form(nu=1, g=2 * a, F1=[-a], F2=[a - c], G=[c * c], S=[[-3.0]])
    enc = p.enclosure()
    assert p.S.tolist() == [[-3.0]] and p.nz == 1 and p.n == 2
    assert enc.g.tolist() == [[2.0, 4.0]] and enc.F1.tolist() == [[-2.0, -1.0]]
    assert enc.F2.tolist() == [[-0.5, 1.5]] and enc.G.tolist() == [[0.25, 2.25]]
    rng = np.random.default_rng(3)
    for x, y in [*itertools.product((1.0, 2.0), (0.5, 1.5)), *rng.uniform((1, 0.5), (2, 1.5), (20, 2))]:
        pt = p.point({"a": float(x), "c": float(y)})
        assert p.contains(pt) is None and enc.contains(pt, rtol=0.0) is None
        assert pt.G.tolist() == [float(Fraction(y) ** 2)]


@pytest.mark.parametrize("kwargs,field,words", [
    (dict(nu=2, g=1, F2=[0.0, "b"]), "plant.F2[1]", "expected a number"),
    (dict(nu=2, g=Real("J", -1.0, 1.0), F2=[0.0, 0.0]), "plant.g", "must be positive"),
    (dict(nu=2, g=1 / (Real("J", 0.8, 1.2) - 1) ** 2, F2=[0.0, 0.0]), "plant.g", "contains 0"),
    (dict(nu=2, g=1.0, F2=[0.0, (0.1, 0.2)]), "plant.F2[1]", "declare a parameter"),
    (dict(nu=2, g=1.0, F2=[Real("J", 0.8, 1.2)], S=[]), "plant.F2", "length nu = 2"),
    (dict(nu=1, g=1.0, F1=[Real("J", 0.8, 1.2)], F2=[0.0], G=[1.0], S=[[Real("J", 0.8, 1.2)]]), "plant.S",
     "must be numbers"),
    (dict(nu=1, g=1.0, F1=[Real("J", 0.8, 1.2)], F2=[0.0], G=[1.0], S=[[1.0]]), "plant.S", "Hurwitz"),
    (dict(nu=0, g=Real("J", 0.8, 1.2), F2=[]), "plant.nu", "integer >= 1"),
])
def test_bad_normal_form_names_the_entry(kwargs, field, words):
    with pytest.raises(ModelError) as info:
        PhysicalPlant.from_normal_form(**kwargs)
    assert info.value.field == field and words in info.value.reason, str(info.value)


def test_coverage_compares_the_form_and_rejects_a_shrunk_enclosure(motors):
    """What verify checks for each leaf: a box shrunk by one ulp below the enclosure re-derived
    from the normal-form expressions does not cover the plant; a num/den certificate does not
    cover its normal-form twin (other expressions), a sub-box of the same expressions is covered."""
    tf, nf = motors
    enc = nf.plant.enclosure()
    assert plant_coverage(enc, nf.plant) is None
    lo, hi = enc.F2[1]
    shrunk = PlantBox(nu=2, g=tuple(enc.g[0]), F2=[0.0, (lo, math.nextafter(hi, -1.0))])
    assert "plant.F2[1]" in plant_coverage(shrunk, nf.plant)
    assert "differ" in plant_coverage(tf.plant, nf.plant) and "differ" in plant_coverage(nf.plant, tf.plant)
    assert plant_coverage(nf.plant, nf.plant.narrowed({"b": (0.1, 0.2)})) is None
    assert coefficient_loop(nf).plant.g.tolist() == enc.g.tolist()


def test_the_normal_form_twin_speaks_the_physical_names(motors):
    """Samples, witnesses, the scaled box of margin and to_control are those of the num/den twin."""
    from dobcert.references.sampled import plant_samples
    from dobcert.search.comparison import refute_cell

    tf, nf = motors
    assert [p.to_dict() for p in plant_samples(nf, n_random=3)] == [p.to_dict() for p in plant_samples(tf, n_random=3)]
    assert nf.plant.scale_limit() == tf.plant.scale_limit() == 2.0
    assert nf.plant.scale_limit_reason == tf.plant.scale_limit_reason
    _same_box(nf.plant.scaled(1.5).enclosure(), tf.plant.scaled(1.5).enclosure())
    cell = (0.03, 0.031)   # below the physical box's sampled edge (README: 0.038572)
    w_nf, w_tf = refute_cell(nf, cell, None), refute_cell(tf, cell, None)
    assert w_nf is not None and w_tf is not None and w_nf.plant == w_tf.plant and {"J", "b"} <= set(w_nf.plant)
    pytest.importorskip("control")
    a = dobcert.to_control(nf, {"J": 1.2, "b": 0.2}, tau_q=0.1, tau_v=0.01)
    b = dobcert.to_control(tf, {"J": 1.2, "b": 0.2}, tau_q=0.1, tau_v=0.01)
    assert np.array_equal(a.A, b.A) and np.array_equal(a.B, b.B)


def test_a_plant_box_with_an_expression_says_what_to_build():
    """PlantBox takes numbers and intervals; an expression entry is one error naming the entry
    and the constructor that takes it."""
    J = Real("J", 0.8, 1.2)
    for kwargs, field in ((dict(g=1 / J, F2=[0.0, 0.0]), "plant.g"), (dict(g=1.0, F2=[0.0, -J]), "plant.F2[1]")):
        with pytest.raises(ModelError) as info:
            PlantBox(nu=2, **kwargs)
        assert info.value.field == field and "PhysicalPlant.from_normal_form" in info.value.reason
