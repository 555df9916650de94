""""Exact" had three meanings; each has its own word now, and the older public names still work.

* *rational*: the re-check of a certificate in rational arithmetic
  (``CertifyOptions.rational``, ``verify(..., rational=True)``, ``--rational``; older name ``exact``);
* *symbolic*: Lemma 1's set of g (``af_symbolic``; older name ``af_exact``);
* *sampled*: the eigenvalue answer (its word was already ``sampled``).

The aliases are the same objects or set the same option, and the option's older name is no
field of its own, so a ``dataclasses.replace`` that changes either name changes the one option.
"""

from __future__ import annotations

import argparse
import dataclasses

import pytest

import dobcert
from dobcert.certificates.certifier import CertifyOptions


def test_rational_option_and_its_older_name():
    assert CertifyOptions(exact=True).rational is True and CertifyOptions(rational=True).exact is True
    assert CertifyOptions(exact=True) == CertifyOptions(rational=True)
    assert CertifyOptions().rational is False and CertifyOptions(exact=False).rational is False
    assert "exact" not in {f.name for f in dataclasses.fields(CertifyOptions)}  # one field, one meaning
    on = CertifyOptions(exact=True)
    assert dataclasses.replace(on, rational=False).rational is False  # no stale copy of the older name
    assert dataclasses.replace(on, box_from=3).rational is True
    assert dataclasses.replace(CertifyOptions(), exact=True).rational is True  # what certify(**kw) does
    assert dataclasses.replace(on, exact=False).rational is False


def test_older_names_are_the_same_objects():
    from dobcert.lmi import rational
    from dobcert.references import lemma1

    assert dobcert.af_exact is dobcert.af_symbolic is lemma1.af_symbolic
    assert dobcert.AfExact is dobcert.AfSymbolic
    assert rational.exact_check is rational.rational_check and rational.ExactReport is rational.RationalReport


@pytest.mark.parametrize("command", ["certify", "verify"])
def test_cli_flag_and_its_older_name(command):
    import importlib

    module = importlib.import_module(f"dobcert.cli.{command}")
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    base = ["f.json"] if command == "verify" else ["--tau-q", "0.1", "0.12"]
    assert parser.parse_args([*base, "--rational"]).rational is True
    assert parser.parse_args([*base, "--exact"]).rational is True
    assert parser.parse_args(base).rational is False


@pytest.fixture(scope="module")
def paper_cert(paper_loop):
    return dobcert.certify(paper_loop, (0.1, 0.12))


def test_verify_takes_both_names(paper_cert):
    """Both names run the rational re-check (the report's ``exact`` field, JSON key ``exact``)."""
    assert paper_cert.status.value == "certified"
    assert dobcert.verify(paper_cert).exact is None
    assert dobcert.verify(paper_cert, rational=True).exact is True
    assert dobcert.verify(paper_cert, exact=True).exact is True
