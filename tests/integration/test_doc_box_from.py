"""The docs state the box program's threshold as the code has it (issue 27: they once said 8
where ``CertifyOptions.box_from`` is 6)."""

from __future__ import annotations

import re
from pathlib import Path

from dobcert.certificates.certifier import CertifyOptions

ROOT = Path(__file__).resolve().parents[2]


def test_docs_give_the_box_from_default():
    want = CertifyOptions().box_from
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    design = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    theory = (ROOT / "docs" / "theory.md").read_text(encoding="utf-8")
    stated = [int(n) for n in re.findall(r"With (\d+) or more uncertain parameters", readme)]
    stated += [int(n) for n in re.findall(r"option `box_from`, (\d+)\)", design)]
    stated += [int(n) for n in re.findall(r"`CertifyOptions\.box_from` \((\d+)\)", theory)]
    assert len(stated) == 3, stated  # each doc states it once, in these words
    assert stated == [want] * 3
