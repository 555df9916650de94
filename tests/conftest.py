"""Shared fixtures: the built-in example loops (one factory per example, reused)."""

import pytest

import dobcert


@pytest.fixture(scope="session")
def paper_loop():
    """The paper's Section 5 example (dobcert.examples.paper())."""
    return dobcert.examples.paper()
