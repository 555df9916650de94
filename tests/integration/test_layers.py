"""The package's import graph points one way and has no cycle.

Layers, lowest first: ``core → model → systems → references → lmi → certificates → search → batch →
report → cli``. A module may import from its own layer or a lower one, never a higher one. Every
import counts, including those inside functions (a lazy import is still a dependency),
and the module-level graph must be acyclic. The package's ``__init__`` is the public
facade and sits above every layer.

One kind of upward import is allowed, by name: a convenience method that only forwards
to the stage implementing it (python-control's ``sys.step_response`` pattern), imported
inside the method so that the lower layer never loads the higher one by itself. Each is
listed in :data:`FORWARDS`, and the test fails if such an import moves to module level.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "dobcert"
LAYERS = ("core", "model", "systems", "references", "lmi", "certificates", "search", "batch", "report", "cli")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Every dobcert module that ``path`` imports, anywhere in the file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    me = _module_name(path).split(".")
    package = me if path.name == "__init__.py" else me[:-1]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "dobcert")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "dobcert":
                continue
            found.add(mod)
            for a in node.names:  # "from dobcert.x import y" may import the submodule y
                if (PACKAGE.parent / (mod.replace(".", "/") + "/" + a.name + ".py")).exists() or \
                        (PACKAGE.parent / (mod.replace(".", "/") + "/" + a.name)).is_dir():
                    found.add(f"{mod}.{a.name}")
    return found


def _layer(module: str) -> int:
    parts = module.split(".")
    if len(parts) == 1:
        return len(LAYERS)  # the facade
    if parts[1] == "__main__":
        return len(LAYERS)
    assert parts[1] in LAYERS, f"{module} is in no layer; place it in one of {LAYERS}"
    return LAYERS.index(parts[1])


GRAPH = {_module_name(p): _imports(p) for p in sorted(PACKAGE.rglob("*.py"))}

#: Upward imports allowed inside one function only: (module, function) -> imported module.
FORWARDS = {("dobcert.model.loop", "to_control"): "dobcert.systems.control"}


def _function_imports(path: Path, function: str) -> set[str]:
    """The dobcert modules imported inside the function (or method) named ``function``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)) and fn.name == function:
            out |= {n.module for n in ast.walk(fn) if isinstance(n, ast.ImportFrom) and n.module}
    return out


def _module_level_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {n.module for n in tree.body if isinstance(n, ast.ImportFrom) and n.module}


def _forwarded(module: str, target: str) -> bool:
    path = PACKAGE.parent / (module.replace(".", "/") + ".py")
    return any(m == module and t == target and target in _function_imports(path, fn)
               and target not in _module_level_imports(path) for (m, fn), t in FORWARDS.items())


def test_every_module_is_in_a_layer():
    for module in GRAPH:
        _layer(module)


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_imports_point_down(module):
    mine = _layer(module)
    upward = sorted(t for t in GRAPH[module] if _layer(t) > mine and not _forwarded(module, t))
    assert not upward, f"{module} (layer {LAYERS[mine] if mine < len(LAYERS) else 'facade'}) imports a higher layer: {upward}"


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle among the package's modules, or None (iterative DFS)."""
    state: dict[str, int] = {}
    for start in graph:
        if state.get(start):
            continue
        stack = [(start, iter(sorted(graph[start])))]
        path = [start]
        state[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next((t for t in it if t in graph), None)
            if nxt is None:
                state[node] = 2
                stack.pop(); path.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif not state.get(nxt):
                state[nxt] = 1
                stack.append((nxt, iter(sorted(graph[nxt])))); path.append(nxt)
    return None


def _without_parents(graph):
    """Drop the edge from a module to its own package ``__init__`` (Python runs it first anyway)."""
    return {m: {t for t in ts if not m.startswith(t + ".")} for m, ts in graph.items()}


def test_forwards_are_lazy_and_still_needed():
    for (module, fn), target in FORWARDS.items():
        path = PACKAGE.parent / (module.replace(".", "/") + ".py")
        assert target in _function_imports(path, fn), f"{module}.{fn} no longer forwards to {target}: drop it from FORWARDS"
        assert target not in _module_level_imports(path), f"{module} imports {target} at module level"


def test_no_import_cycle():
    graph = {m: {t for t in ts if not _forwarded(m, t)} for m, ts in _without_parents(GRAPH).items()}
    cycle = _cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_checks_can_fail():
    """The cycle finder and the layer rule flag a planted violation (the test is not vacuous)."""
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None
    assert _layer("dobcert.cli.main") > _layer("dobcert.model.loop")
    assert _layer("dobcert.batch.maps") > _layer("dobcert.search.intervals")  # search must not import batch
    assert not _forwarded("dobcert.model.loop", "dobcert.certificates.certifier")   # not listed: still an upward import
    assert not _forwarded("dobcert.model.plant", "dobcert.systems.control")


def test_facade_types_the_lazy_names():
    """Each lazy name of the facade is also imported under TYPE_CHECKING, from the module that
    defines it, so that type checkers see the real signature (``dobcert.certify`` is not Any)."""
    import dobcert

    tree = ast.parse((PACKAGE / "__init__.py").read_text(encoding="utf-8"))
    typed = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for imp in node.body:
                if isinstance(imp, ast.ImportFrom):
                    typed.update({a.asname or a.name: imp.module for a in imp.names})
    modules = {name: path.rpartition(".")[0] for name, path in dobcert._LAZY_MODULES.items()}  # from pkg import mod
    assert typed == {**dobcert._LAZY, **modules}


def test_moved_modules_keep_their_old_paths():
    """Two moves of issue 27: ``dobcert.search.{maps, ...}`` to ``dobcert.batch``, and the
    certificate modules of ``dobcert.lmi`` to ``dobcert.certificates`` (renamed: the old
    ``lmi.certificate`` held the Certifier, ``lmi.record`` the Certificate). The old paths are
    the same module objects (the facade's import hook), each the module holding its old
    contents; importing ``dobcert.search`` or ``dobcert.lmi`` alone loads nothing of the layer
    above; the alias table names exactly the moved layers' modules, and no old path has a file
    left. A fresh interpreter, so that no earlier import has already placed the modules."""
    import dobcert

    new = {"dobcert.batch.design", "dobcert.certificates.gain_cover",  # written after the moves (issues 23, 26): no old path
           "dobcert.certificates.screen", "dobcert.certificates.subbox"}
    moved = {f"dobcert.{layer}.{p.stem}" for layer in ("batch", "certificates")
             for p in (PACKAGE / layer).glob("*.py") if p.stem != "__init__"} - new | {"dobcert.core.validate"}
    assert set(dobcert._MOVED.values()) == moved
    assert len(set(dobcert._MOVED.values())) == len(dobcert._MOVED)  # one old path per module
    assert not [old for old in dobcert._MOVED if (PACKAGE.parent / (old.replace(".", "/") + ".py")).exists()]
    assert {old.rpartition(".")[0] for old in dobcert._MOVED} == {"dobcert.search", "dobcert.lmi", "dobcert.model"}
    assert dobcert._MOVED["dobcert.lmi.certificate"] == "dobcert.certificates.certifier"
    assert dobcert._MOVED["dobcert.lmi.record"] == "dobcert.certificates.certificate"
    code = (
        "import importlib, sys, json\n"
        "import dobcert.search\n"
        "assert not [m for m in sys.modules if m.startswith('dobcert.batch')], 'search loaded batch'\n"
        "import dobcert.lmi, dobcert.lmi.check, dobcert.lmi.plan\n"
        "assert not [m for m in sys.modules if m.startswith('dobcert.certificates')], 'lmi loaded certificates'\n"
        "from dobcert.search.maps import stability_map\n"
        "from dobcert.search import executors\n"
        "import dobcert.batch.maps\n"
        "assert stability_map is dobcert.batch.maps.stability_map\n"
        "assert executors is importlib.import_module('dobcert.batch.executors')\n"
        "from dobcert.lmi.certificate import Certifier, CertifyOptions\n"
        "from dobcert.lmi.record import Certificate\n"
        "from dobcert.lmi import verification, certfile\n"
        "import dobcert.certificates.certifier as cf, dobcert.certificates.certificate as cc\n"
        "assert Certifier is cf.Certifier and CertifyOptions is cf.CertifyOptions\n"
        "assert Certificate is cc.Certificate is dobcert.Certificate\n"
        "assert verification.verify is dobcert.verify\n"
        "assert certfile is importlib.import_module('dobcert.certificates.files')\n"
        "out = {}\n"
        "for old, new in json.loads(sys.argv[1]).items():\n"
        "    m = importlib.import_module(old)\n"
        "    out[old] = [m is importlib.import_module(new), m.__name__, m.__spec__.name]\n"
        "for missing in ('dobcert.search.no_such_module', 'dobcert.lmi.no_such_module'):\n"
        "    try:\n"
        "        importlib.import_module(missing)\n"
        "    except ModuleNotFoundError:\n"
        "        out[missing] = 'refused'\n"
        "print(json.dumps(out))\n"
    )
    p = subprocess.run([sys.executable, "-c", code, json.dumps(dobcert._MOVED)], cwd=PACKAGE.parent,
                       capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(PACKAGE.parent)})
    assert p.returncode == 0, p.stderr[-2000:]
    out = json.loads(p.stdout)
    assert out.pop("dobcert.search.no_such_module") == out.pop("dobcert.lmi.no_such_module") == "refused"
    assert out == {old: [True, new, new] for old, new in dobcert._MOVED.items()}
