"""tools/mutants.py keeps working through refactors: every code fragment its mutants patch
is still in the package, so a moved fragment fails here, in the quick suite, and not only
when somebody runs the (slow, not-CI) mutant script. The script itself does not run this
file on its mutated copies (it would fail there by construction)."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def load_mutants():
    spec = importlib.util.spec_from_file_location("dobcert_mutants", ROOT / "tools" / "mutants.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


MUTANTS = load_mutants()


@pytest.mark.parametrize("mutant", MUTANTS.MUTANTS, ids=lambda m: m.name)
def test_every_fragment_of_the_mutant_is_in_the_code(mutant):
    for patch in mutant.patches:
        text = (ROOT / patch.path).read_text(encoding="utf-8")
        assert patch.old in text, f"mutant {mutant.name}: fragment not found in {patch.path}: {patch.old!r}"
        assert patch.new != patch.old


def test_the_table_names_the_mutants_of_issue_16_once_each():
    names = [m.name for m in MUTANTS.MUTANTS]
    assert len(names) == len(set(names))
    for required in ("certify-everything", "tau-v-vertex", "tau-q-vertex", "multiconvexity-dropped",
                     "pe-check-dropped", "rounding-bound-zero", "margin-sign-flipped", "p-structure",
                     "sub-cell-accepted"):
        assert any(required in n for n in names), required


def test_this_file_is_excluded_from_the_mutated_runs():
    this = Path(__file__).resolve().relative_to(ROOT).as_posix()
    assert this in MUTANTS.SELF_TESTS
    assert f"--ignore={this}" in MUTANTS.pytest_args(["tests"], True)


def test_the_tests_a_mutant_runs_first_exist():
    """A renamed test file would silently drop out of the first pass (pytest would error)."""
    assert MUTANTS.FIRST
    for name in MUTANTS.FIRST:
        assert (ROOT / name).is_file(), name
