"""The test tree mirrors the package, as python-control's tests mirror its modules (issue 27).

``tests/<layer>/`` holds the tests of ``dobcert/<layer>/``, and ``tests/<layer>/test_<module>.py``
those of ``dobcert/<layer>/<module>.py``; a second file on one module adds an aspect after the
module's name (``tests/search/test_intervals_soundness.py`` beside ``test_intervals.py``), so a
reader finds every test of a module next to its name. ``tests/integration/`` holds the checks
that cross the layers (README, import graph, mutant table, fuzzing, hostile input end to end);
the shared helpers (``strategies``, ``doubles``, ``soundness``, ``hostile``) and ``conftest``
stay in ``tests/`` itself, where no test file may be. A file that tests no single module is
listed in :data:`ALLOWED` with the reason.

Every folder is a package (``__init__.py``): without it two folders could not both hold, say,
``test_recovery.py`` (pytest's default import mode would refuse the second).
"""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: The folder of the checks that belong to no single layer.
INTEGRATION = "integration"

#: Test files that name no module of their layer, each with the reason (paths below tests/).
ALLOWED = {
    "cli/test_exit_codes.py": "the exit status of every command: dobcert.cli.EXIT_CODES, in the package's __init__",
    "cli/test_startup.py": "the lazy command registry (dobcert.cli.REGISTRY, in the package's __init__): "
                           "which modules each command loads",
    "cli/test_references.py": "`dobcert af` (cli/af.py) and `dobcert analytic` (cli/analytic.py), the references "
                              "layer's two commands, share one bad-input table",
}


def modules(package: Path) -> set[str]:
    """The modules and subpackages of one layer of the package (``__init__`` excluded)."""
    return ({p.stem for p in package.glob("*.py") if p.stem != "__init__"}
            | {p.name for p in package.iterdir() if (p / "__init__.py").is_file()})


def misplaced(tests: Path, package: Path, allowed: dict[str, str]) -> list[str]:
    """Every way the tree ``tests`` fails to mirror ``package``, one line each (empty: it mirrors)."""
    problems = [f"{p.relative_to(tests)}: a test file outside the layer folders" for p in sorted(tests.glob("test_*.py"))]
    for folder in sorted(p for p in tests.iterdir() if p.is_dir() and not p.name.startswith((".", "__"))):
        if not (folder / "__init__.py").is_file():
            problems.append(f"{folder.name}/: no __init__.py")
        if folder.name == INTEGRATION:
            continue
        if not (package / folder.name / "__init__.py").is_file():
            problems.append(f"{folder.name}/: names no subpackage of {package.name}/")
            continue
        names = modules(package / folder.name)
        for test in sorted(folder.glob("test_*.py")):
            rel = test.relative_to(tests).as_posix()
            stem = test.stem.removeprefix("test_")
            if any(stem == m or stem.startswith(m + "_") for m in names):
                if rel in allowed:
                    problems.append(f"{rel}: names a module, so it needs no place in the allow-list")
            elif rel not in allowed:
                problems.append(f"{rel}: names no module of {package.name}/{folder.name}/ "
                                f"(rename it test_<module>.py or test_<module>_<aspect>.py)")
    problems += [f"{rel}: in the allow-list but not in the tree" for rel in allowed if not (tests / rel).is_file()]
    return problems


def test_the_tests_mirror_the_package():
    assert misplaced(ROOT / "tests", ROOT / "dobcert", ALLOWED) == []


def test_every_layer_of_the_package_has_its_tests():
    layers = {p.name for p in (ROOT / "dobcert").iterdir() if (p / "__init__.py").is_file()}
    assert sorted(layers - {p.name for p in (ROOT / "tests").iterdir() if p.is_dir()}) == []


def test_every_exception_says_why():
    assert all(len(reason) > 20 for reason in ALLOWED.values())


@pytest.fixture
def tree(tmp_path):
    """A small package ``pkg/lmi/{box,plan}.py`` and its mirrored tests, to be broken one way per test."""
    package, tests = tmp_path / "pkg", tmp_path / "tests"
    for path in ("pkg/__init__.py", "pkg/lmi/__init__.py", "pkg/lmi/box.py", "pkg/lmi/plan.py",
                 "tests/__init__.py", "tests/strategies.py", "tests/lmi/__init__.py", "tests/lmi/test_box.py",
                 "tests/lmi/test_box_vertices.py", "tests/integration/__init__.py", "tests/integration/test_readme.py"):
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text("")
    assert misplaced(tests, package, {}) == []
    return tests, package


@pytest.mark.parametrize("path, words", [
    ("lmi/test_nonsense.py", "names no module of pkg/lmi/"),
    ("lmi/test_boxes.py", "names no module of pkg/lmi/"),  # a prefix of a name is not the name
    ("test_box.py", "outside the layer folders"),
    ("nonsense/__init__.py", "names no subpackage"),
])
def test_a_misplaced_file_is_named(tree, path, words):
    tests, package = tree
    (tests / path).parent.mkdir(exist_ok=True)
    (tests / path).write_text("")
    assert [line for line in misplaced(tests, package, {}) if words in line and path.split("/")[0] in line]


def test_a_folder_without_init_is_named(tree):
    tests, package = tree
    (tests / "lmi" / "__init__.py").unlink()
    assert misplaced(tests, package, {}) == ["lmi/: no __init__.py"]


def test_the_allow_list_admits_only_what_it_lists_and_nothing_stale(tree):
    tests, package = tree
    (tests / "lmi" / "test_solver_matrix.py").write_text("")
    assert len(misplaced(tests, package, {})) == 1
    assert misplaced(tests, package, {"lmi/test_solver_matrix.py": "why"}) == []
    assert misplaced(tests, package, {"lmi/test_solver_matrix.py": "why", "lmi/test_box.py": "why"}) == [
        "lmi/test_box.py: names a module, so it needs no place in the allow-list"]
    assert misplaced(tests, package, {"lmi/test_solver_matrix.py": "why", "lmi/test_gone.py": "why"}) == [
        "lmi/test_gone.py: in the allow-list but not in the tree"]
