"""Doctest examples respect the layers too (issue 27): an example in a module of one layer
imports nothing from a higher layer, and calls no facade name (``dobcert.certify``, ...)
defined in one. tests/integration/test_layers.py reads the code's imports; the examples are text, so
they are read here with doctest's own parser.
"""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

import dobcert

PACKAGE = Path(__file__).resolve().parents[2] / "dobcert"
LAYERS = ("core", "model", "systems", "references", "lmi", "certificates", "search", "batch", "report", "cli")


def _layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def _upward_in(module: str, text: str) -> list[str]:
    """What the examples in ``text`` (the source of ``module``) reach in a higher layer."""
    mine = _layer(module)
    if mine is None:
        return []
    out = []
    for ex in doctest.DocTestParser().get_examples(text):
        for m in re.finditer(r"(?:from|import)\s+(dobcert(?:\.\w+)+)", ex.source):
            if (_layer(m.group(1)) or 0) > mine:
                out.append(m.group(1))
        for m in re.finditer(r"\bdobcert\.(\w+)\b", ex.source):
            target = dobcert._LAZY.get(m.group(1))
            if target and (_layer(target) or 0) > mine:
                out.append(f"dobcert.{m.group(1)} ({target})")
    return out


def _upward(path: Path) -> list[str]:
    return _upward_in(".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts), path.read_text(encoding="utf-8"))


def test_the_reader_sees_an_upward_example():
    """Not vacuous: an lmi example that certifies through the facade or imports a search is caught,
    and the same text is allowed in the search layer's own module."""
    text = ('"""\n>>> import dobcert\n>>> dobcert.certify(loop, (0.1, 0.2))\n'
            '>>> from dobcert.search.intervals import bisect\n"""\n')
    assert _upward_in("dobcert.lmi.check", text) == ["dobcert.certify (dobcert.certificates.certifier)",
                                                     "dobcert.search.intervals"]
    assert _upward_in("dobcert.search.tau_v", text) == []


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_examples_point_down(path):
    assert _upward(path) == []
