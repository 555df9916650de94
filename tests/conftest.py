"""Shared fixtures (the built-in example loops, one factory per example, reused) and the
hypothesis profiles.

With the environment variable ``CI`` set, the ``ci`` profile is loaded: derandomized (the
examples are a function of the test, so a CI failure reproduces on any machine), no
deadline (CI machines are slow and shared; timing is not a test criterion) and no example
database. Locally the default profile keeps exploring new examples; ``--hypothesis-profile``
selects another one explicitly.
"""

import os

import pytest
from hypothesis import settings

import dobcert

settings.register_profile("ci", derandomize=True, deadline=None, database=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(scope="session")
def paper_loop():
    """The paper's Section 5 example (dobcert.examples.paper())."""
    return dobcert.examples.paper()
