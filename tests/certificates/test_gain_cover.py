"""A gain certified over a cover of the plant box × τ_q cell (dobcert/certificates/gain_cover.py).

On the ``gap`` example (g ∈ [1, 5], whose worst |T_d| is at an interior g) the single-box
γ_d is 1.6× its sampled value at [0.01, 0.0105]; the refinement lowers it. The refined
file verifies, is never below the sampled lower bound nor above the single-box γ, and
each tampering the cover check exists for is refused: a missing sub-box, a shrunk sub-box,
a shrunk root, a γ below the largest leaf's, a leaf whose solution does not check.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

import dobcert
from dobcert.certificates.gain_cover import TAU_Q, GainNode, RefineOptions, claimed_gamma
from dobcert.certificates.recovery_certificate import RecoveryCertificate, certify_recovery, verify_recovery
from dobcert.core.exceptions import ModelError
from dobcert.references.recovery import sampled_gains

CELL = (0.01, 0.0105)
PAIR = ("d_dot", "yr_dot")


@pytest.fixture(scope="module")
def refined():
    loop = dobcert.examples.gap()
    single = certify_recovery(loop, CELL, channels=PAIR)
    cert = certify_recovery(loop, CELL, channels=PAIR,
                            refine=RefineOptions(max_boxes=2, target=1.01, channels=("d_dot",), n_random=0))
    sampled = sampled_gains(loop, CELL, loop.tau_v_max, n_random=4, n_tau_v=6, channels=("d_dot",))["d_dot"]
    return loop, single, cert, sampled


def _with_cover(cert, cover, gamma=None):
    ch = cert.channel("d_dot")
    new = replace(ch, cover=cover, gamma=ch.gamma if gamma is None else gamma)
    return replace(cert, channels=tuple(new if c.channel == "d_dot" else c for c in cert.channels)).sealed()


def test_refined_cover_verifies_and_lies_between_sampled_and_single(refined):
    loop, single, cert, sampled = refined
    ch = cert.channel("d_dot")
    assert ch.cover is not None and len(ch.cover.leaves()) >= 2 and ch.solution is None
    assert ch.cover.box[-1] == (TAU_Q, *CELL)
    rep = verify_recovery(RecoveryCertificate.from_dict(cert.to_dict()))  # through the file's dict
    assert rep.ok, rep.reasons
    assert any(".cover[1]." in c.name for c in rep.conditions)
    assert sampled.value <= ch.gamma <= single.gains["d_dot"], (sampled.value, ch.gamma, single.gains["d_dot"])
    assert ch.gamma == claimed_gamma(ch.cover.gamma2)
    assert cert.channel("yr_dot").cover is None  # not asked for: the single-box answer, unchanged
    assert cert.gains["yr_dot"] == single.gains["yr_dot"]


def test_missing_sub_box_is_refused(refined):
    _, _, cert, _ = refined
    cover = cert.channel("d_dot").cover
    kept = replace(cover, children=cover.children[:1])  # one half of the root dropped
    rep = verify_recovery(_with_cover(cert, kept))
    assert not rep.ok and any("sub-box is missing" in r for r in rep.reasons), rep.reasons


def test_shrunk_sub_box_is_refused(refined):
    _, _, cert, _ = refined
    cover = cert.channel("d_dot").cover
    left = cover.children[0]
    j = [n for n, _, _ in cover.box].index(cover.split)
    name, lo, hi = left.box[j]
    shrunk_box = left.box[:j] + ((name, lo, lo + (hi - lo) / 2),) + left.box[j + 1:]
    shrunk = replace(cover, children=(_rebox(left, shrunk_box), *cover.children[1:]))
    rep = verify_recovery(_with_cover(cert, shrunk))
    assert not rep.ok and any("is not the half" in r for r in rep.reasons), rep.reasons


def _rebox(node: GainNode, box) -> GainNode:
    """The node with another box (its solution or children kept)."""
    return replace(node, box=tuple(box))


def test_cover_of_part_of_the_box_is_refused(refined):
    """A root (and every node) narrowed consistently: each leaf checks on its own box, only the
    comparison with the loop's box sees that g ∈ [4.5, 5] is left out."""
    _, _, cert, _ = refined
    cover = cert.channel("d_dot").cover

    def narrow(node):
        (name, lo, hi), rest = node.box[0], node.box[1:]
        box = ((name, lo, min(hi, 4.5)), *rest)
        return replace(node, box=box, children=tuple(narrow(c) for c in node.children))

    rep = verify_recovery(_with_cover(cert, narrow(cover)))
    assert not rep.ok and any("is not the loop's box" in r for r in rep.reasons), rep.reasons


def test_gamma_below_the_largest_leaf_is_refused(refined):
    _, _, cert, _ = refined
    ch = cert.channel("d_dot")
    lowered = max((x.solution.gamma2 for x in ch.cover.leaves()), default=0.0) ** 0.5 * 0.99
    rep = verify_recovery(_with_cover(cert, ch.cover, gamma=lowered))
    assert not rep.ok and any("below sqrt of the cover's largest" in r for r in rep.reasons), rep.reasons


def test_leaf_whose_solution_fails_its_check_is_refused(refined):
    """A leaf's γ² lowered (and the channel's γ with it): the leaf's BRL check fails."""
    _, _, cert, _ = refined
    cover = cert.channel("d_dot").cover
    leaves = cover.leaves()
    worst = max(leaves, key=lambda x: x.solution.gamma2)

    def lower(node):
        if node.children:
            return replace(node, children=tuple(lower(c) for c in node.children))
        if node is worst:
            return replace(node, solution=replace(node.solution, gamma2=node.solution.gamma2 * 0.25))
        return node

    forged = lower(cover)
    rep = verify_recovery(_with_cover(cert, forged, gamma=claimed_gamma(forged.gamma2)))
    assert not rep.ok and any("d_dot.cover leaf" in r and "brl" in r for r in rep.reasons), rep.reasons


def test_refine_options_are_checked():
    for bad in ({"max_boxes": 0}, {"target": 1.0}, {"max_seconds": 0}, {"n_random": -1}, {"channels": ["n_y"]}):
        with pytest.raises(ModelError):
            RefineOptions(**bad)
    with pytest.raises(ModelError, match="refine.channels"):
        certify_recovery(dobcert.examples.paper(), (0.1, 0.105), refine=RefineOptions(channels=("x",)))
