"""The docs name modules that exist, by their current paths (issue 27 moved several).

Every ``dobcert/...py`` file path and every dotted ``dobcert.x.y`` name in README.md,
CONTRIBUTING.md, benchmarks/README.md and docs/*.md resolves (a module, or a name in one),
and none is an old path that only the facade's import hook keeps alive
(``dobcert._MOVED``): those work for old code, the docs show the new ones. CHANGELOG.md
is history and keeps the names of its time.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

import dobcert

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", ROOT / "benchmarks" / "README.md",
        *sorted((ROOT / "docs").glob("*.md"))]
LAYERS = "lmi|search|batch|certificates|core|model|systems|references|report|cli"


def _resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        try:
            for attr in parts[k:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False
        return True
    return False


def _problems(text: str) -> list[str]:
    out = []
    for m in re.finditer(r"\bdobcert((?:/\w+)+\.py)\b", text):
        if not (ROOT / ("dobcert" + m.group(1))).exists():
            out.append(f"no file dobcert{m.group(1)}")
    for m in re.finditer(rf"(?<![\w/.])((?:{LAYERS})/\w+\.py)\b", text):
        if not (ROOT / "dobcert" / m.group(1)).exists():
            out.append(f"no file dobcert/{m.group(1)}")
    for m in re.finditer(r"\b(dobcert(?:\.\w+)+)", text):
        name = m.group(1)
        if any(name == old or name.startswith(old + ".") for old in dobcert._MOVED):
            out.append(f"old path {name}")
        elif not _resolves(name):
            out.append(f"nothing named {name}")
    return out


def test_the_reader_flags_old_and_missing_paths():
    text = "see `dobcert.lmi.certificate.Certifier`, dobcert/search/jobs.py, `lmi/record.py`, dobcert.lmi.nothing"
    assert _problems(text) == ["no file dobcert/search/jobs.py", "no file dobcert/lmi/record.py",
                               "old path dobcert.lmi.certificate.Certifier", "nothing named dobcert.lmi.nothing"]
    assert _problems("`dobcert.certificates.certifier.Certifier`, dobcert/lmi/check.py") == []


@pytest.mark.parametrize("path", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_docs_name_current_paths(path):
    assert _problems(path.read_text(encoding="utf-8")) == []
