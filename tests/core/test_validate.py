"""The shared argument checks live in the lowest layer, under public names (issue 27).

``dobcert.core.validate`` is read by every layer (model fields, the simulator, the
references, the searches, the certificates), so it sits in ``core``; what other modules
import from it has a public name; its old path ``dobcert.model.validate`` is the same
module, so old imports and monkeypatches agree.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

from dobcert.core.exceptions import ModelError

PACKAGE = Path(__file__).resolve().parents[2] / "dobcert"


def test_old_path_is_the_same_module():
    new = importlib.import_module("dobcert.core.validate")
    old = importlib.import_module("dobcert.model.validate")
    assert old is new
    from dobcert.model.validate import check_range

    assert check_range is new.check_range
    assert not (PACKAGE / "model" / "validate.py").exists()


def test_no_module_imports_a_private_check():
    """Every name imported from the checks by another module is public (and in ``__all__``)."""
    from dobcert.core import validate

    imported = set()
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module in ("dobcert.core.validate", "dobcert.model.validate"):
                imported |= {a.name for a in node.names}
    assert imported, "nothing imports the checks: the scan found no import"
    assert sorted(n for n in imported if n.startswith("_")) == []
    assert imported <= set(validate.__all__)


def test_public_model_parsers_keep_their_checks():
    from dobcert.core.validate import check_hurwitz, check_number, companion_matrix, finite_array, parse_bounds

    assert parse_bounds("plant.g", 2.0) == (2.0, 2.0)
    with pytest.raises(ModelError, match="plant.g: interval lower end 3 exceeds upper end 1"):
        parse_bounds("plant.g", [3.0, 1.0])
    with pytest.raises(ModelError, match="x: must be a number"):
        check_number("x", True)
    with pytest.raises(ModelError, match="contains NaN or inf"):
        finite_array("plant.S", [[float("nan")]], 2)
    a = companion_matrix([2.0, 3.0])  # s^2 + 3 s + 2 = (s + 1)(s + 2): Hurwitz
    assert a.tolist() == [[0.0, 1.0], [-2.0, -3.0]]
    check_hurwitz("qfilter.a", a, "A_q")
    with pytest.raises(ModelError, match="qfilter.a: A_q must be Hurwitz"):
        check_hurwitz("qfilter.a", companion_matrix([-2.0, 1.0]), "A_q")  # s^2 + s - 2 has the root 1
