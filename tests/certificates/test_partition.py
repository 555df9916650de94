"""Box partition certificates (dobcert.certificates.partition): cover check, leaf checks, file round trip.

The case: the paper example with one common P (``method="common"``). README's known limits
say one common P certifies nothing on the paper's whole box, while it does on narrower boxes;
here the cell [0.1, 0.12] is not certified on the whole box and a two-box partition is.
"""

import dataclasses
import json

import numpy as np
import pytest

import dobcert
from dobcert.certificates.certificate import _embedded, verify
from dobcert.certificates.certifier import certify
from dobcert.certificates.partition import (
    BoxNode,
    PartitionCertificate,
    PartitionCertifier,
    box_of,
    narrowed_loop,
    read_certificate,
    verify_partition,
)
from dobcert.cli import main
from dobcert.lmi.check import check_solution
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structure import LoopData
from dobcert.references.sampled import worst_abscissa

CELL = (0.1, 0.12)


@pytest.fixture(scope="module")
def loop():
    return dobcert.examples.paper()


@pytest.fixture(scope="module")
def pc(loop):
    return PartitionCertifier(loop, "common", max_boxes=4).partition(CELL)


def test_the_whole_box_fails_and_the_partition_certifies(loop, pc):
    assert certify(loop, CELL, method="common").status is not CellStatus.CERTIFIED
    assert pc.status is CellStatus.CERTIFIED and pc.n_boxes >= 2
    report = verify_partition(pc)
    assert report.ok and report.n_boxes == pc.n_boxes and len(report.leaves) == pc.n_boxes
    # every leaf's own certificate is for its sub-box, and the leaves' boxes tile the g range
    gs = sorted((leaf.box[0][1], leaf.box[0][2]) for leaf in pc.leaves)
    assert gs[0][0] == 1.0 and gs[-1][1] == 4.0 and all(x[1] == y[0] for x, y in zip(gs, gs[1:]))


def test_consistent_with_exact_eigenvalues(loop, pc):
    """A certified cell must be stable at every sample of it (a necessary condition)."""
    for tq in (CELL[0], (CELL[0] * CELL[1]) ** 0.5, CELL[1]):
        assert worst_abscissa(loop, tq).abscissa < 0


def test_file_round_trip_and_cli(loop, pc, tmp_path):
    path = pc.to_json(tmp_path / "p.json")
    back = read_certificate(path)
    assert isinstance(back, PartitionCertificate) and back.n_boxes == pc.n_boxes
    assert verify_partition(back).ok
    assert main(["verify", str(path)]) == 0
    # tampering with the digest-covered content fails (edited split point)
    d = json.loads(path.read_text())
    d["tree"]["at"] = d["tree"]["at"] * (1 + 1e-9)
    (tmp_path / "q.json").write_text(json.dumps(d))
    assert main(["verify", str(tmp_path / "q.json")]) == 1


def _drop_one(node: BoxNode) -> BoxNode:
    return dataclasses.replace(node, children=node.children[:1])


def test_removing_one_sub_box_fails(pc):
    broken = dataclasses.replace(pc, root=_drop_one(pc.root), digest="")
    r = verify_partition(broken)
    assert not r.ok and any("missing" in x for x in r.reasons)


def test_moved_split_point_fails_the_exact_cover(pc):
    """Children still the old halves, but the split point claims another value: not a cover."""
    moved = dataclasses.replace(pc.root, at=pc.root.at + 0.25)
    r = verify_partition(dataclasses.replace(pc, root=moved, digest=""))
    assert not r.ok and any("is not the half" in x for x in r.reasons)


def _with_box(node: BoxNode, name: str, lo: float, hi: float) -> BoxNode:
    return dataclasses.replace(node, box=tuple((n, lo, hi) if n == name else (n, a, b) for n, a, b in node.box))


def test_a_child_shrunk_in_a_coordinate_it_was_not_split_on_is_refused(loop, pc):
    """Issue 22, item 6: pc splits on g; shrinking one child in F2[1] (not split on, the last
    parameter) and resealing leaves a gap in the cover (F2[1] in (-2.5, -2] of that half), which
    only the cover check can see: the child's own certificate covers its smaller box."""
    assert pc.root.split == "g" and pc.root.box[-1][0] == "F2[1]"
    child = _with_box(pc.root.children[0], "F2[1]", -3.0, -2.5)
    assert verify(child.certificate, narrowed_loop(loop, child.box)).ok   # the leaf alone is fine
    forged = dataclasses.replace(pc, root=dataclasses.replace(pc.root, children=(child, *pc.root.children[1:])))
    r = verify_partition(forged.sealed())   # digest recomputed: only the mathematics can refuse it
    assert not r.ok and any(x.startswith("tree.0: box") and "is not the half" in x for x in r.reasons), r.reasons


@pytest.fixture(scope="module")
def last_split(loop):
    """A partition split on the last parameter, F2[1] at -2.5, one verified pdlf certificate per half."""
    box = box_of(loop)
    kids = tuple(box[:-1] + (("F2[1]", lo, hi),) for lo, hi in ((-3.0, -2.5), (-2.5, -2.0)))
    leaves = tuple(BoxNode(k, certificate=certify(narrowed_loop(loop, k), CELL, method="pdlf")) for k in kids)
    assert all(leaf.certificate.status is CellStatus.CERTIFIED for leaf in leaves)
    return PartitionCertificate(status=CellStatus.CERTIFIED, tau_q=CELL, tau_v_max=loop.tau_v_max, method="pdlf",
                                fingerprint=loop.fingerprint(), source=loop.source,
                                root=BoxNode(box, "F2[1]", -2.5, leaves), n_solves=2, loop=_embedded(loop)).sealed()


def test_a_partition_split_on_the_last_parameter_verifies_and_its_cover_is_checked(last_split):
    """Issue 22, item 6: the only partition in the tests split on the first parameter."""
    assert verify_partition(last_split).ok
    moved = dataclasses.replace(last_split.root, at=-2.25)    # children still the halves at -2.5
    r = verify_partition(dataclasses.replace(last_split, root=moved).sealed())
    assert not r.ok and any("is not the half" in x for x in r.reasons), r.reasons
    kids = last_split.root.children
    gap = (_with_box(kids[0], "F2[1]", -3.0, -2.75), kids[1])   # F2[1] in (-2.75, -2.5) uncovered
    r = verify_partition(dataclasses.replace(last_split, root=dataclasses.replace(last_split.root, children=gap)).sealed())
    assert not r.ok and any(x.startswith("tree.0: box") for x in r.reasons), r.reasons


def test_a_sub_box_P_on_the_whole_box_fails(loop, pc):
    leaf = pc.leaves[0]
    # the numeric check of the sub-box's P against the whole box's vertex conditions fails
    rep = check_solution(LoopData.from_loop(loop), leaf.certificate.lyapunov, CELL, loop.tau_v_max)
    assert not rep.ok
    # and it passes on its own sub-box (same check, other data)
    sub = narrowed_loop(loop, leaf.box)
    assert check_solution(LoopData.from_loop(sub), leaf.certificate.lyapunov, CELL, loop.tau_v_max).ok
    # a partition that claims the whole box is one leaf holding that certificate fails
    fake = dataclasses.replace(pc, root=BoxNode(pc.root.box, certificate=leaf.certificate), digest="")
    assert not verify_partition(fake).ok


def test_narrowed_loop_rejects_boxes_outside(loop):
    with pytest.raises(dobcert.ModelError, match="box.g"):
        narrowed_loop(loop, {"g": (0.5, 2.0)})


@pytest.mark.slow
def test_gap_example_cell_near_the_edge_needs_a_partition():
    """Issue 15, defect 2: on the ``gap`` example a 10 % cell at 1e-3 (about 1.4x the
    worst-case edge) is not certified by one P(g) over g in [1, 5]; split g-boxes certify it,
    and every point of the cell is stable on a dense g grid (an independent necessary check)."""
    import numpy as np

    gap = dobcert.examples.gap()
    cell = (1e-3, 1.1e-3)
    pc = PartitionCertifier(gap, "pdlf", max_boxes=8)
    first = pc._certifiers[pc.root_box].certify(cell)
    assert first.status is not CellStatus.CERTIFIED
    cert = pc.partition(cell, first=first)
    assert cert.status is CellStatus.CERTIFIED and cert.n_boxes >= 2
    assert verify_partition(cert).ok
    dense = [{"g": float(g)} for g in np.linspace(1.0, 5.0, 801)]
    for tq in (cell[0], (cell[0] * cell[1]) ** 0.5, cell[1]):
        assert worst_abscissa(gap, tq, plants=dense, n_tau_v=24).abscissa < 0


def test_cli_certify_partitions_a_failing_cell(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["certify", "--tau-q", *map(str, CELL), "--method", "common", "--max-boxes", "1"]) == 1
    assert main(["certify", "--tau-q", *map(str, CELL), "--method", "common", "--max-boxes", "4",
                 "--out", str(out)]) == 0
    assert "box partition" in capsys.readouterr().out
    assert isinstance(read_certificate(out), PartitionCertificate)
    assert main(["verify", str(out)]) == 0
    assert main(["certify", "--tau-q", *map(str, CELL), "--max-boxes", "0"]) == 2
    assert "--max-boxes" in capsys.readouterr().err


def test_a_partition_embeds_its_loop_and_needs_its_digest(tmp_path):
    """Format 2: verify reads the loop from the file, a missing or stale digest fails it."""
    from dobcert.certificates.partition import PartitionCertifier, read_certificate, verify_partition

    loop = dobcert.examples.paper()
    cert = PartitionCertifier(loop, "common", max_boxes=4).partition((0.3, 0.31))
    assert cert.status.value == "certified" and cert.n_boxes >= 2 and cert.loop and cert.digest
    path = cert.to_json(tmp_path / "p.json")
    back = read_certificate(path)
    assert verify_partition(back).ok
    assert not verify_partition(dataclasses.replace(back, digest="")).ok
    d = json.loads(path.read_text())
    d["tau_v_max"] = 0.01                      # edited after it was sealed
    path.write_text(json.dumps(d))
    assert any("digest" in r for r in verify_partition(read_certificate(path)).reasons)


def test_partition_header_fields_are_read_strictly():
    """As for cell certificates (issue 11): a number written as a string is refused, naming the field."""
    import pytest as _pytest

    from dobcert.certificates.partition import PartitionCertificate, PartitionCertifier
    from dobcert.core.exceptions import VerificationError

    cert = PartitionCertifier(dobcert.examples.paper(), "common", max_boxes=4).partition((0.3, 0.31))
    d = cert.to_dict()
    d["tau_v_max"] = "0.02"
    with _pytest.raises(VerificationError, match="tau_v_max"):
        PartitionCertificate.from_dict(d)
    d = cert.to_dict()
    del d["loop"]
    with _pytest.raises(VerificationError, match="loop"):
        PartitionCertificate.from_dict(d)


# --------------------------------------------------------------------------- transfer-function plants (issue 22, item 4)

#: The paper example with its plant written as the transfer function g / (s² + f s) (θ = (g, f)).
TF_PAPER = dobcert.examples.paper().to_toml().replace(
    "nu = 2", "num = [[1.0, 4.0]]\nden = [1.0, [2.0, 3.0], 0.0]").replace(
    'g = [1.0, 4.0]\nF1 = []\nF2 = [0.0, [-3.0, -2.0]]\nG = []\nS = []\n', "", 1)


def tf_loop(text=TF_PAPER):
    from dobcert.model.config import loads

    loop = loads(text)
    assert hasattr(loop.plant, "directions"), "the plant must be an affine family (a transfer function)"
    return loop


def with_zero(num: str):
    """k (s + z) / (s³ + d₂ s² + 5 s + d₀), d₂ in [3, 4], d₀ in [1, 2]: one coefficient moves several entries."""
    text = TF_PAPER.replace("num = [[1.0, 4.0]]", f"num = {num}").replace(
        "den = [1.0, [2.0, 3.0], 0.0]", "den = [1.0, [3.0, 4.0], 5.0, [1.0, 2.0]]")
    return tf_loop(text[:text.index("[plant.actual]")] + text[text.index("[nominal]"):])


def test_the_box_partition_works_on_a_transfer_function_loop(tmp_path, capsys):
    """`certify TF --method common --tau-q 0.15 0.2 --max-boxes 4` ended in KeyError 'theta' (exit 1):
    now the family is split in its own coefficients and the file verifies, also in rationals."""
    path = tmp_path / "tf.toml"
    path.write_text(TF_PAPER)
    out = tmp_path / "p.json"
    assert main(["certify", str(path), "--method", "common", "--tau-q", "0.15", "0.2", "--max-boxes", "4",
                 "--out", str(out)]) == 0
    assert "box partition" in capsys.readouterr().out
    cert = read_certificate(out)
    assert isinstance(cert, PartitionCertificate) and cert.n_boxes >= 2
    assert {n for leaf in cert.leaves for n, _, _ in leaf.box} == {"num[0]", "den[1]"}
    assert verify_partition(cert, tf_loop(), exact=True).ok
    assert main(["verify", str(out), "--config", str(path)]) == 0


def test_bisect_partitions_a_transfer_function_loop():
    """bisect reached the same crash; on [0.1, 0.2] the paper family is stable (its sampled set) and
    one common P does not certify every cell, so the partition must run and its cells verify."""
    from dobcert.certificates.verify import verify
    from dobcert.search.intervals import bisect

    loop = tf_loop()
    res = bisect(loop, (0.1, 0.2), "common", max_boxes=4)
    assert res.intervals == ((0.1, 0.2),)
    parts = [c.certificate for c in res.cells if c.certified and isinstance(c.certificate, PartitionCertificate)]
    assert parts, "no cell needed a partition: the test would not reach narrowed_loop"
    assert all(verify(p, loop).ok for p in parts)


def test_narrowing_a_transfer_function_keeps_its_family_and_config_form():
    """Narrowed in any coefficient, the family has the same base and directions, and its config
    (what a certificate embeds) rebuilds it bit for bit (the same fingerprint)."""
    from dobcert.model.config import loop_from_dict, loop_to_dict

    loop = with_zero("[[1.0, 2.0], [2.0, 4.0]]")
    for box in ({"num[0]": (1.25, 1.5)}, {"den[1]": (3.0, 3.125)}, {"den[3]": (1.5, 2.0), "num[0]": (1.0, 1.5)}):
        sub = narrowed_loop(loop, box)
        for key in ("base", "directions", "S"):
            assert np.array_equal(getattr(sub.plant, key), getattr(loop.plant, key))
        assert loop_from_dict(loop_to_dict(sub)).fingerprint() == sub.fingerprint()


def test_a_numerator_split_moves_off_a_midpoint_it_cannot_write_exactly():
    """num = k (s + 0.7), k in [1, 2]: at k = 1.5, fl(0.7 * 1.5) / 1.5 != 0.7, so the narrowed
    function would have another zero; the split moves to the nearest float that works."""
    from dobcert.certificates.partition import halves

    loop = with_zero("[[1.0, 2.0], [0.7, 1.4]]")
    assert (0.7 * 1.5) / 1.5 != 0.7
    with pytest.raises(dobcert.ModelError, match="box.num"):
        narrowed_loop(loop, {"num[0]": (1.5, 2.0)})   # its lower end is the one the zero is read from
    box = box_of(loop)
    at, kids = halves(loop, box, 0)
    assert at != 1.5 and abs(at - 1.5) < 1e-14 and kids[0][0] == ("num[0]", 1.0, at)
    for k in kids:
        assert np.array_equal(narrowed_loop(loop, k).plant.S, loop.plant.S)
