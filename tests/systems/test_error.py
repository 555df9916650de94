"""The error system of performance recovery (dobcert/systems/error.py) on a physical plant.

Its θ box must be the box of the coordinates its descriptor is in: for a plant in physical
parameters, the normal-form enclosure (coefficient_loop), not the physical (J, b) box.
The reference is the error system of the enclosure's loop, built independently of the
physical plant.
"""

import numpy as np

import dobcert
from dobcert.model.physical import coefficient_loop
from dobcert.systems.error import error_system


def test_a_physical_plant_gives_the_error_system_of_its_enclosure():
    motor = dobcert.examples.dc_motor()
    es, ref = error_system(motor), error_system(coefficient_loop(motor))
    enc = motor.plant.enclosure()
    assert es.descriptor.names == ref.descriptor.names == ("g", "F2[1]")
    assert es.lo == ref.lo == (enc.g[0, 0], enc.F2[1, 0]) and es.hi == ref.hi == (enc.g[0, 1], enc.F2[1, 1])
    for a, b in ((es.descriptor.M0, ref.descriptor.M0), (es.C, ref.C), *zip(es.descriptor.Mj, ref.descriptor.Mj)):
        assert np.array_equal(a, b)
    for c, d in zip(es.channels, ref.channels):
        assert np.array_equal(c.z_ss, d.z_ss)
