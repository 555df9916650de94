"""The CLI's ``--method`` choices come from the structure registry (issue 27), not from literals.

A structure registered at run time is a choice of every command that takes ``--method``,
with its own description in the help; no command module writes the names itself.
"""

from __future__ import annotations

import argparse
import ast
import importlib
from pathlib import Path

import pytest

from dobcert.lmi.structures import AffineStructure, register, structure_names, unregister

CLI = Path(__file__).resolve().parents[2] / "dobcert" / "cli"
METHOD_COMMANDS = ("bisect", "certify", "margin", "recovery", "map", "sweep")


def _method_action(command: str) -> argparse.Action:
    parser = argparse.ArgumentParser()
    importlib.import_module(f"dobcert.cli.{command}").add_arguments(parser)
    return next(a for a in parser._actions if "--method" in a.option_strings)


@pytest.fixture
def extra_structure():
    s = register(AffineStructure("testonly", False, "a structure only this test registers"))
    yield s
    unregister(s.name)


@pytest.mark.parametrize("command", METHOD_COMMANDS)
def test_method_choices_are_the_registry(command, extra_structure):
    action = _method_action(command)
    assert tuple(action.choices)[:len(structure_names())] == structure_names()
    assert "testonly" in action.choices and "a structure only this test registers" in action.help
    assert action.default == "pdlf"
    assert set(action.choices) - set(structure_names()) == ({"both"} if command == "bisect" else set())


@pytest.mark.parametrize("command", METHOD_COMMANDS)
def test_unregistered_structure_leaves_the_choices(command):
    assert "testonly" not in _method_action(command).choices


@pytest.mark.parametrize("path", sorted(CLI.glob("*.py")), ids=lambda p: p.name)
def test_no_literal_list_of_structure_names(path):
    """No tuple or list literal in cli/ holds a structure name next to another one."""
    names = {"common", "pdlf"}
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            strings = {e.value for e in node.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)}
            assert not names <= strings, f"{path.name}:{node.lineno}: a literal list of structure names"


def test_recovery_channel_sets_are_the_complete_sets_a_certificate_may_carry():
    """``dobcert recovery --channels`` lists the sets verify accepts, spelled out so --help loads no numpy."""
    from dobcert.certificates.recovery_certificate import COMPLETE
    from dobcert.cli.recovery import CHANNEL_SETS

    assert sorted(CHANNEL_SETS.values()) == sorted(COMPLETE)
