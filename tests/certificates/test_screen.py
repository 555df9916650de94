"""The partition screen (dobcert/certificates/screen.py): it skips a partition only where the
partition fails, lets through the one the gap example needs, and its tiny box is a sub-box."""

import pytest

import dobcert
from dobcert.certificates.certificate import Certificate
from dobcert.certificates.partition import PartitionCertificate, PartitionCertifier, verify_partition
from dobcert.certificates.screen import WorstPlantScreen, point_box
from dobcert.lmi.status import CellStatus

from soundness import abscissa


def test_point_box_is_a_small_sub_box_holding_the_point():
    loop = dobcert.examples.paper()
    (g, f2) = loop.plant.parameters
    for theta in [(2.0, -2.5), (g.lo, f2.hi), (g.hi, f2.lo)]:
        box = point_box(loop, theta)
        for p, v in zip(loop.plant.parameters, theta):
            lo, hi = box[p.name]
            assert p.lo <= lo < hi <= p.hi and lo <= v <= hi and hi - lo <= 2.1e-6 * (p.hi - p.lo)


def test_the_screen_skips_only_a_partition_that_fails():
    """Paper example, cell [0.0536, 0.2] (from just above the sampled edge 0.05356): one P
    cannot hold over that τ_q range even for the worst plant alone, so the screen says no, and
    the partition run anyway (4 boxes, no screen) does not certify the cell either. The worst
    plant is stable at the cell's end (exact eigenvalues), so the cell is not refuted: the
    screen saves solves on a cell the search will split in τ_q."""
    loop = dobcert.examples.paper()
    cell = (0.0536, 0.2)
    answer = WorstPlantScreen(loop, "pdlf")(cell)
    assert not answer.pays and answer.status is not CellStatus.CERTIFIED
    assert abscissa(loop, answer.tau_q, 0.02, loop.point(answer.plant)) < 0
    forced = PartitionCertifier(loop, "pdlf", max_boxes=4, screen=False).partition(cell)
    assert forced.status is not CellStatus.CERTIFIED
    pc = PartitionCertifier(loop, "pdlf", max_boxes=4)
    cert = pc.certify(cell)
    assert isinstance(cert, Certificate) and cert.status is not CellStatus.CERTIFIED
    assert [a.pays for a in pc.screened] == [False]


@pytest.mark.slow
def test_the_screen_lets_the_gap_partition_through():
    """The gap example's cell near its edge needs split g-boxes (test_partition.py); the screen's
    worst plant certifies alone, so certify() still partitions and the cover verifies."""
    pc = PartitionCertifier(dobcert.examples.gap(), "pdlf", max_boxes=8)
    cert = pc.certify((1e-3, 1.1e-3))
    assert [a.pays for a in pc.screened] == [True]
    assert isinstance(cert, PartitionCertificate) and cert.status is CellStatus.CERTIFIED
    assert verify_partition(cert).ok
