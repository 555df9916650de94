"""Validation: every bad input of issue 2 raises ModelError whose message names the field."""

import copy
import math

import numpy as np
import pytest

import dobcert
from dobcert.core.exceptions import ModelError
from dobcert.model.config import loop_from_dict, loop_to_dict


def paper_dict():
    return loop_to_dict(dobcert.examples.paper())


def build(mutate):
    d = copy.deepcopy(paper_dict())
    mutate(d)
    return loop_from_dict(d)


def _set(path, value):
    def mutate(d):
        node = d
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return mutate


def _del(path):
    def mutate(d):
        node = d
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[k]
        del node[keys[-1]]
    return mutate


CASES = [
    # (id, mutation, field named in the message, words the message must contain)
    ("F2 length", _set("plant.F2", [0.0]), "plant.F2", "length nu = 2"),
    ("G vs F1 length", _set("plant.G", [1.0]), "plant.G", "length n-nu"),
    ("S shape", _set("plant.S", [[-1.0]]), "plant.S", "shape"),
    ("controller B length", _set("controller.B", [1.0]), "controller.B", "length h = 0"),
    ("unmodeled B length", _set("unmodeled.B", [1.0]), "unmodeled.B", "length m = 2"),
    ("nominal nu", _set("nominal.F2", [0.0, 1.0, 2.0]), "nominal.F2", "nu = 2"),
    ("lo > hi", _set("plant.g", [4.0, 1.0]), "plant.g", "exceeds upper end"),
    ("lo > hi entry", _set("plant.F2", [0.0, [-2.0, -3.0]]), "plant.F2[1]", "exceeds upper end"),
    ("g <= 0", _set("plant.g", [0.0, 4.0]), "plant.g", "positive"),
    ("g negative number", _set("plant.g", -1.0), "plant.g", "positive"),
    ("NaN", _set("plant.F2", [0.0, math.nan]), "plant.F2[1]", "finite"),
    ("inf", _set("unmodeled.A", [[0.0, 1.0], [-math.inf, -2.0]]), "unmodeled.A[1][0]", "finite"),
    ("S not Hurwitz", lambda d: (d["plant"].update(F1=[1.0], G=[1.0], S=[[0.5]])), "plant.S", "Hurwitz"),
    ("A_v not Hurwitz", _set("unmodeled.A", [[0.0, 1.0], [1.0, -2.0]]), "unmodeled.A", "Hurwitz"),
    ("Q not Hurwitz", lambda d: d["qfilter"].update(a=[1.0, -2.0]), "qfilter.a", "Hurwitz"),
    ("DC gain", _set("unmodeled.C", [2.0, 0.0]), "unmodeled", "got 2"),
    ("l - k < nu", lambda d: d["qfilter"].update(c=[1.0, 0.5]), "qfilter", "l - k = 2 - 1 = 1 is below nu = 2"),
    ("c0 != a0", _set("qfilter.c", [2.0]), "qfilter.c", "c[0] must equal a[0]"),
    ("actual outside", _set("plant.actual.g", 5.0), "plant.actual.g", "outside the plant box"),
    ("actual entry outside", _set("plant.actual.F2", [0.0, -1.0]), "plant.actual.F2[1]", "outside"),
    ("tau_v_bar <= 0", _set("unmodeled.tau_max", 0.0), "unmodeled.tau_max", "positive"),
    ("nominal unstable", _set("controller.H", -3.0), "controller", "nominal closed loop (4)+(5)"),
    ("unknown key", _set("plant.gain", 1.0), "plant.gain", "unknown key"),
    ("missing key", _del("qfilter.a"), "qfilter.a", "required key"),
    ("interval in nominal", _set("nominal.F2", [0.0, [-3.0, -2.0]]), "nominal.F2[1]", "must be a number"),
    ("nu not integer", _set("plant.nu", 1.5), "plant.nu", "integer"),
]


@pytest.mark.parametrize("mutate, field, words", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_validation_error_names_field(mutate, field, words):
    with pytest.raises(ModelError) as info:
        build(mutate)
    msg = str(info.value)
    assert msg.startswith(field + ":"), msg
    assert words in msg, msg
    assert info.value.field == field


def test_model_error_is_value_error():
    with pytest.raises(ValueError):
        dobcert.PlantBox(nu=0, g=1.0, F2=())


def test_arrays_are_copied_and_read_only():
    S = np.array([[-1.0]])
    box = dobcert.PlantBox(nu=1, g=1.0, F2=[-1.0], F1=[1.0], G=[1.0], S=S)
    S[0, 0] = 5.0  # the caller's array changes; the box does not
    assert box.S[0, 0] == -1.0
    with pytest.raises(ValueError):
        box.S[0, 0] = 3.0


def test_fingerprint_changes_with_any_matrix(paper_loop):
    fp = paper_loop.fingerprint()
    assert fp == dobcert.examples.paper().fingerprint()
    assert paper_loop.with_tau_v_max(0.03).fingerprint() != fp
    other = build(_set("controller.D", 2.0))
    assert other.fingerprint() != fp
