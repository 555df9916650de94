"""Certificates over a physical box (issue 25): a cover of enclosures, verified independently.

The cell lies below the coefficient box's sampled edge: at τ_q = 0.0386 the coefficient box
(the hull of g = 1/J, F2 = -b/J) holds an unstable plant that no (J, b) gives (g = 1.25,
F2 = [0, -0.0417]: J = 0.8 with b = 0.033), so the whole enclosure cannot be certified there
and the physical box must be split. Soundness is
checked against closed-loop eigenvalues of the implementable realization (6)-(9) at the
physical box's vertices, edge points and seeded interior points (tests/soundness.py's
rounding tolerance), independent of the descriptor form and of the enclosures.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

import dobcert
from dobcert.certificates.partition import BoxNode, PartitionCertifier, read_certificate, verify_partition
from dobcert.cli import main
from dobcert.lmi.status import CellStatus
from dobcert.model.config import loop_from_dict
from dobcert.model.physical import coefficient_loop

from soundness import rounding_tol

pytestmark = pytest.mark.slow

CELL = (0.0386, 0.0387)


@pytest.fixture(scope="module")
def motor():
    return dobcert.examples.dc_motor()


@pytest.fixture(scope="module")
def cover(motor):
    return PartitionCertifier(motor, "pdlf", max_boxes=8).partition(CELL)


def _physical_samples(loop, rng, n_random=40):
    plant = loop.plant
    pts = plant.vertices() + plant.edge_points(per_edge=3)
    names = [p.name for p in plant.declared]
    pts += [plant.point_from_fraction(dict(zip(names, rng.uniform(0, 1, len(names))))) for _ in range(n_random)]
    return pts


def test_the_cover_certifies_what_the_whole_enclosure_cannot(motor, cover):
    from dobcert.search.comparison import refute_cell

    witness = refute_cell(coefficient_loop(motor), CELL, None)   # the coefficient box is sampled unstable here
    assert witness is not None and witness.abscissa > 0 and witness.plant["F2"][1] > -0.05 / 0.8 + 1e-9
    assert cover.status is CellStatus.CERTIFIED and cover.n_boxes >= 2
    assert verify_partition(cover).ok


def test_every_certified_cell_has_no_unstable_physical_sample(motor, cover):
    assert cover.status is CellStatus.CERTIFIED
    rng = np.random.default_rng(25)
    tv = motor.tau_v_max
    taus = [*CELL, *np.geomspace(*CELL, 4), *np.exp(rng.uniform(*np.log(CELL), 3))]
    tau_vs = [tv, *(tv * np.geomspace(1e-3, 1, 5))]
    worst = -math.inf
    for pt in _physical_samples(motor, rng):
        for tq in taus:
            for t in tau_vs:
                A = dobcert.closed_loop(motor, float(tq), float(t), plant=pt)
                alpha = float(np.linalg.eigvals(A).real.max())
                assert alpha <= rounding_tol(A), (dict(pt.values), tq, t, alpha)
                worst = max(worst, alpha)
    assert worst < 0


def _leaf_tampered(cover, change):
    """The cover with its first leaf certificate's embedded loop changed by ``change`` (a dict edit),
    re-fingerprinted and re-sealed, as a forger who can run the code would do."""
    leaf = cover.leaves[0]
    d = json.loads(json.dumps(leaf.certificate.loop))
    change(d)
    forged = dataclasses.replace(leaf.certificate, loop=d, fingerprint=loop_from_dict(d).fingerprint()).sealed()

    def swap(node):
        if node is leaf:
            return dataclasses.replace(node, certificate=forged)
        return dataclasses.replace(node, children=tuple(swap(c) for c in node.children))

    return dataclasses.replace(cover, root=swap(cover.root)).sealed()


def test_a_hand_shrunk_enclosure_is_rejected(cover):
    """A leaf whose certified coefficient box is shrunk below the enclosure of its physical
    sub-box (rigorously re-derived from the expressions by verify) fails verification."""
    def shrink(d):
        lo, hi = d["plant"]["g"]
        d["plant"]["g"] = [lo + 1e-3 * (hi - lo), hi]

    report = verify_partition(_leaf_tampered(cover, shrink))
    assert not report.ok and any("covers" in r and "plant.g" in r for r in report.reasons), report.reasons


def test_a_tampered_cover_is_rejected(cover):
    """A missing sub-box (a split node with one child), or a split point moved, fails the exact cover check."""
    node = next(n for n in [cover.root] if n.children)
    one = dataclasses.replace(cover, root=dataclasses.replace(node, children=node.children[:1])).sealed()
    assert not verify_partition(one).ok
    moved = dataclasses.replace(cover, root=BoxNode(node.box, node.split, node.at * (1 + 1e-6), node.children)).sealed()
    assert not verify_partition(moved).ok


def test_cli_certify_writes_a_cover_that_verify_accepts(tmp_path, capsys):
    from dobcert.model.examples import config_path

    out = tmp_path / "motor.json"
    assert main(["certify", str(config_path("dc_motor")), "--tau-q", "0.05", "0.06", "--out", str(out)]) == 0
    assert "J in [0.8, 1.2], b in [0.05, 0.2]: certified" in capsys.readouterr().out
    assert main(["verify", str(out)]) == 0
    assert read_certificate(out).leaves[0].certificate.loop["plant"]["g"][0] <= 1 / 1.2


@pytest.fixture(scope="module")
def nf_cover(motor):
    """The same motor with its plant written in normal form (g = "1/J", F2 = [0, "-b/J"])."""
    from dobcert.model.config import loads
    from dobcert.model.examples import config_path

    text = config_path("dc_motor").read_text().replace('num = [1.0]\nden = ["J", "b", 0.0]',
                                                       'nu = 2\ng = "1/J"\nF2 = [0.0, "-b/J"]')
    loop = loads(text)
    return loop, PartitionCertifier(loop, "pdlf", max_boxes=8).partition(CELL)


def test_the_normal_form_twin_gets_the_same_cover(cover, nf_cover):
    """Written in normal form with expressions, the motor gets the same answer on the cell as its
    num/den twin: the same status, the same sub-boxes, each certified over the same enclosure."""
    loop, nf = nf_cover
    assert nf.status is cover.status is CellStatus.CERTIFIED
    assert [leaf.box for leaf in nf.leaves] == [leaf.box for leaf in cover.leaves]
    for a, b in zip(nf.leaves, cover.leaves):
        assert {k: a.certificate.loop["plant"][k] for k in ("g", "F2")} == \
               {k: b.certificate.loop["plant"][k] for k in ("g", "F2")}
    assert verify_partition(nf).ok and verify_partition(nf, loop).ok


def test_a_hand_shrunk_enclosure_of_the_normal_form_twin_is_rejected(nf_cover):
    """verify re-derives each leaf's enclosure from the normal-form expressions: a leaf whose
    certified F2[1] interval is shrunk below it fails."""
    def shrink(d):
        lo, hi = d["plant"]["F2"][1]
        d["plant"]["F2"][1] = [lo, hi - 1e-3 * (hi - lo)]

    report = verify_partition(_leaf_tampered(nf_cover[1], shrink))
    assert not report.ok and any("covers" in r and "plant.F2[1]" in r for r in report.reasons), report.reasons
