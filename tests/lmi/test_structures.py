"""Lyapunov structures are registered objects (issue 27, item 3).

A structure registered from this test, without editing a package module, reaches the
programs, both checks, the Certifier, the partition and the certificate files: it
certifies a cell of the paper example, its file passes the independent (numpy and
rational) check, and once unregistered the same file is refused. The reference for
"behaves as common/pdlf" is the built-in structure itself: same P to the last bit.
"""

from __future__ import annotations

import numpy as np
import pytest

import dobcert
from dobcert.certificates.certifier import Certifier
from dobcert.certificates.partition import PartitionCertifier, read_certificate, verify_any
from dobcert.lmi.status import CellStatus
from dobcert.lmi.structure import BLOCKS, METHODS
from dobcert.lmi.structures import (
    COMMON,
    PDLF,
    AffineStructure,
    get_structure,
    register,
    structure_names,
    unregister,
)


@pytest.fixture
def constant_alias():
    """``common`` under another name."""
    s = register(AffineStructure("constant-test", parameter_dependent=False, description="common, renamed"))
    yield s
    unregister(s.name)


@pytest.fixture
def affine_alias():
    """``pdlf`` under another name."""
    s = register(AffineStructure("affine-test", parameter_dependent=True, description="pdlf, renamed"))
    yield s
    unregister(s.name)


def _same_terms(x, y) -> bool:
    return len(x.terms) == len(y.terms) and all(np.array_equal(a[k], b[k]) for a, b in zip(x.terms, y.terms)
                                                for k in BLOCKS)


def test_builtin_structures_are_registered_under_the_certificate_names():
    assert structure_names()[:2] == METHODS == ("common", "pdlf")
    assert get_structure("common") is COMMON and get_structure("pdlf") is PDLF
    assert COMMON.n_terms(3) == 1 and PDLF.n_terms(3) == 4
    assert COMMON.curvature_terms(3) == () and PDLF.curvature_terms(3) == ((1, 0), (2, 1), (3, 2))
    with pytest.raises(ValueError, match="must be one of"):
        get_structure("nope")


def test_a_name_cannot_be_taken_by_another_structure_and_builtins_stay():
    with pytest.raises(ValueError, match="already registered"):
        register(AffineStructure("pdlf", parameter_dependent=False))
    with pytest.raises(ValueError, match="built-in"):
        unregister("common")


def test_test_only_constant_structure_certifies_the_paper_cell_and_its_file_verifies(paper_loop, constant_alias,
                                                                                   tmp_path):
    cell = (0.1, 0.2)  # one common P does not certify it: the partition splits the g-box (README)
    ours = PartitionCertifier(paper_loop, constant_alias.name, max_boxes=8).certify(cell)
    theirs = PartitionCertifier(paper_loop, "common", max_boxes=8).certify(cell)
    assert ours.status is CellStatus.CERTIFIED and ours.method == constant_alias.name
    assert ours.n_boxes == theirs.n_boxes and ours.n_solves == theirs.n_solves
    for a, b in zip(ours.leaves, theirs.leaves):
        assert a.box == b.box and a.certificate.method == constant_alias.name
        assert _same_terms(a.certificate.lyapunov, b.certificate.lyapunov)
    path = ours.to_json(tmp_path / "alias.json")
    back = read_certificate(path)
    assert verify_any(back, paper_loop).ok and verify_any(back, paper_loop, exact=True).ok
    unregister(constant_alias.name)  # the check asks the registry: an unknown structure is refused
    try:
        assert not verify_any(read_certificate(path), paper_loop).ok
    finally:
        register(constant_alias)


def test_test_only_affine_structure_certifies_like_pdlf(paper_loop, affine_alias, tmp_path):
    cell = (0.1, 0.12)
    ours = Certifier(paper_loop, affine_alias.name).certify(cell)
    theirs = Certifier(paper_loop, "pdlf").certify(cell)
    assert ours.status is theirs.status is CellStatus.CERTIFIED
    assert ours.method == ours.lyapunov.method == affine_alias.name and ours.curvature == theirs.curvature
    assert _same_terms(ours.lyapunov, theirs.lyapunov)
    path = ours.to_json(tmp_path / "affine.json")
    back = dobcert.Certificate.from_json(path)
    assert dobcert.verify(back).ok and dobcert.verify(back, exact=True).ok
