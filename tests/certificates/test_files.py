"""Coverage of a transfer-function plant's certificate (issue 22, item 1): the family, never its hull.

The loop: g (s + 2) / (s³ + d₂ s² + 5 s + d₀) with g ∈ [1, 2], d₂ ∈ [3, 4], d₀ ∈ [1, 2]
(tests/systems/test_control.py's plant with a zero). In the normal form one coefficient moves
several entries together (d₂ moves F2[0], F2[1] and F1[0]), so the family is a thin slice
of its entrywise interval hull, and the hull holds plants the family does not: at the hull
vertex g = 1, F1 = [5], F2 = [−1, −2] the closed loop is unstable on the cell certified
below (spectral abscissa +0.12, decided beyond rounding by dobcert.core.spectra). A
certificate for the family must then be refused for the hull in all three places that
bind a certificate to a loop: ``verify --config``, a partition's leaves against its
embedded loop, and the map/sweep client's re-check of a worker's record.
"""

import dataclasses

import pytest

import dobcert
from dobcert.batch.jobs import BisectJob, accept
from dobcert.certificates.certificate import _embedded, verify
from dobcert.certificates.certifier import certify
from dobcert.certificates.files import coverage, plant_coverage
from dobcert.certificates.partition import BoxNode, PartitionCertificate, box_of, narrowed_loop, verify_partition
from dobcert.cli import main
from dobcert.core.spectra import spectral_abscissa
from dobcert.lmi.status import CellStatus
from dobcert.model.config import loads
from dobcert.model.plant import PlantBox

CELL = (0.1, 0.11)

TF_LOOP = """
name = "tf with a zero"
[plant]
num = [[1.0, 2.0], [2.0, 4.0]]
den = [1.0, [3.0, 4.0], 5.0, [1.0, 2.0]]
[nominal]
g = 2.0
F1 = [5.0]
F2 = [-2.0, -1.0]
G = [1.0]
S = [[-3.0]]
[controller]
A = [[0.0]]
B = [1.0]
C = [1.0]
E = [1.0]
D = 1.0
H = 1.0
[qfilter]
a = [1.0, 2.0]
c = [1.0]
[unmodeled]
A = [[-1.0]]
B = [1.0]
C = [1.0]
tau_max = 0.01
"""

#: The hull vertex that is unstable on CELL (not a plant of the family: d₀ would be outside [1, 2]).
UNSTABLE = {"g": 1.0, "F1": [5.0], "F2": [-1.0, -2.0], "G": [1.0]}


def hull_of(loop):
    """The same loop with the plant replaced by the entrywise interval hull of its family (normal form)."""
    pl = loop.plant
    hull = PlantBox(nu=pl.nu, g=tuple(pl.g[0]), F1=[tuple(r) for r in pl.F1], F2=[tuple(r) for r in pl.F2],
                    G=[float(r[0]) for r in pl.G], S=pl.S)
    return dataclasses.replace(loop, plant=hull, actual=None, name="the hull")


@pytest.fixture(scope="module")
def tf():
    return loads(TF_LOOP)


@pytest.fixture(scope="module")
def hull(tf):
    return hull_of(tf)


@pytest.fixture(scope="module")
def cert(tf):
    c = certify(tf, CELL, method="common")
    assert c.status is CellStatus.CERTIFIED and verify(c).ok
    return c


def test_the_hull_holds_a_plant_that_is_unstable_in_the_cell(tf, hull):
    """What makes the forgeries below meaningful: the family is stable on the cell, its hull is not."""
    pt = hull.point(UNSTABLE)
    assert hull.plant.contains(pt) is None and tf.plant.contains(pt) is not None
    # spectral_abscissa's sign is decided beyond eigenvalue rounding (dobcert.core.spectra)
    assert spectral_abscissa(dobcert.closed_loop(hull, CELL[0], tf.tau_v_max, pt)) > 0.1
    for v in tf.plant.vertices():  # and the family's vertices are stable there
        assert spectral_abscissa(dobcert.closed_loop(tf, CELL[0], tf.tau_v_max, v)) < 0


def test_verify_config_refuses_the_hull(cert, hull, tf, tmp_path, capsys):
    path = cert.to_json(tmp_path / "c.json")
    cfg = tmp_path / "hull.toml"
    cfg.write_text(hull.to_toml())
    assert main(["verify", str(path), "--config", str(cfg)]) == 1
    out = capsys.readouterr().out
    assert "verified        no" in out and "affine family" in out and "box of independent" in out
    same = tmp_path / "tf.toml"
    same.write_text(tf.to_toml())
    assert main(["verify", str(path), "--config", str(same)]) == 0   # the honest case


def test_a_partition_whose_embedded_loop_is_the_hull_is_refused(cert, hull):
    """Forged: the hull's box as one leaf holding the family's certificate; digest recomputed."""
    forged = PartitionCertificate(status=CellStatus.CERTIFIED, tau_q=CELL, tau_v_max=cert.tau_v_max,
                                  method=cert.method, fingerprint=hull.fingerprint(), source="forged",
                                  root=BoxNode(box_of(hull), certificate=cert), n_solves=1,
                                  loop=_embedded(hull)).sealed()
    r = verify_partition(forged)
    assert not r.ok
    assert any(x.startswith("leaf 0 ") and "covers:" in x and "affine family" in x for x in r.reasons), r.reasons


def test_a_split_forged_partition_on_the_hull_is_refused(cert, hull):
    """The same with a real split of the hull's box (the cover is exact, the leaves are the family's)."""
    box = box_of(hull)
    name, lo, hi = box[0]
    at = (lo + hi) / 2
    kids = tuple(BoxNode(box[:0] + ((name, a, b),) + box[1:], certificate=cert) for a, b in ((lo, at), (at, hi)))
    forged = PartitionCertificate(status=CellStatus.CERTIFIED, tau_q=CELL, tau_v_max=cert.tau_v_max,
                                  method=cert.method, fingerprint=hull.fingerprint(), source="forged",
                                  root=BoxNode(box, name, at, kids), n_solves=2, loop=_embedded(hull)).sealed()
    r = verify_partition(forged)
    assert not r.ok and sum("affine family" in x for x in r.reasons) == 2, r.reasons
    assert not any("is not the half" in x for x in r.reasons)   # the cover itself is sound: refused for coverage


def _forged_record(job, cert):
    """A worker record well formed for ``job`` (so the structural review passes and only the
    certificate re-check can refuse it) that claims ``cert`` certifies the job's cell."""
    from dobcert.core.log import version

    return {"key": job.key(), "version": version(), "certificates": [cert.to_dict()],
            "worker": {"host": "forger", "pid": 1},
            "result": {"method": job.method, "tau_v_max": job.tv, "rtol": job.rtol, "tau_q_range": list(job.tau_q_range),
                       "cells": [{"tau_q": list(CELL), "status": "certified"}], "sampled_stable": [list(CELL)],
                       "analytic": {}, "n_solves": 1, "finished": True}}


def test_the_client_demotes_a_forged_worker_record_for_the_hull(cert, hull, tf):
    job = BisectJob(hull, CELL, method="common")
    row = accept(job, _forged_record(job, cert))
    assert row.certified == () and row.n_demoted == 1
    assert "affine family" in row.cells[0].note and row.cells[0].status == CellStatus.INCONCLUSIVE.value
    honest = BisectJob(tf, CELL, method="common")   # the same record for the family's own job is accepted
    row = accept(honest, _forged_record(honest, cert))
    assert row.certified == (CELL,) and row.n_demoted == 0


def test_honest_coverage_is_accepted(cert, tf):
    """The same loop, a sub-box of the same family, the hull certificate's view of the family."""
    assert coverage(tf, tf, tf.tau_v_max) is None
    sub = narrowed_loop(tf, {"den[1]": (3.25, 3.5), "num[0]": (1.0, 1.5)})
    r = verify(cert, sub)
    assert r.ok, r.reasons
    # a box of independent entries covers any family whose exact hull lies inside it
    assert plant_coverage(hull_of(tf).plant, tf.plant) is None
    assert plant_coverage(hull_of(sub).plant, tf.plant) is not None    # a smaller box does not


def test_normal_form_coverage_is_unchanged():
    paper = dobcert.examples.paper()
    sub = narrowed_loop(paper, {"g": (1.5, 3.0)})
    assert coverage(paper, sub, 0.02) is None
    assert "plant.g[0] = [1, 4] is not inside" in coverage(sub, paper, 0.02)


def test_a_family_with_other_directions_or_base_is_refused(tf):
    pl = tf.plant
    other = dataclasses.replace(pl, directions=pl.directions * 1.0000001, origin=None)
    assert "plant.directions[0]" in plant_coverage(pl, other)
    shifted = dataclasses.replace(pl, base=pl.base + 1e-12, origin=None)
    assert "plant.base" in plant_coverage(pl, shifted)
    wider = dataclasses.replace(pl, hi=pl.hi + [0.0, 0.0, 1e-9], origin=None)
    assert "plant.den[3]" in plant_coverage(pl, wider) and "not inside" in plant_coverage(pl, wider)
