"""The executors and the client-side check of worker records (dobcert.batch.executors, .jobs).

Real processes throughout (concurrent.futures with spawn); the Dask cluster tests are in
test_executors_dask.py. The record-tampering tests start from a record a real job produced and
change one thing, as a faulty or hostile worker would.
"""

from __future__ import annotations

import copy
import os

import pytest

import dobcert
from dobcert.batch.executors import InlineExecutor, JobFailure, LocalExecutor, make_executor
from dobcert.batch.jobs import BisectJob, JobStatus, accept, run_job, run_jobs
from dobcert.core.exceptions import ModelError


def _boom(x):
    raise RuntimeError(f"job {x} failed")


def _die(x):
    if x == 1:
        os._exit(3)  # the process vanishes mid-job, as a killed worker does
    return x


@pytest.fixture(scope="module")
def job():
    # Narrow range and loose rtol keep the job under a second; at tau_v_max = 0.03 the
    # sampled boundary (0.0898) lies inside, so the record has certified and refuted cells.
    return BisectJob(dobcert.examples.paper(), (0.04, 0.4), tau_v_max=0.03, rtol=0.1)


@pytest.fixture(scope="module")
def record(job):
    return run_job(job)


def test_every_job_gets_exactly_one_answer_even_when_its_process_dies():
    with LocalExecutor(workers=2) as ex:
        out = dict(ex.run(_die, [0, 1, 2, 3]))
    assert sorted(out) == [0, 1, 2, 3]  # none dropped
    assert isinstance(out[1], JobFailure) and "BrokenProcessPool" in out[1].reason
    # the others either finished before the pool broke or are failures too; never a wrong value
    assert all(out[i] == i or isinstance(out[i], JobFailure) for i in (0, 2, 3))


def test_an_exception_is_a_failure_not_a_result():
    out = dict(InlineExecutor().run(_boom, [7]))
    assert isinstance(out[0], JobFailure) and "job 7 failed" in out[0].reason


def test_the_certifier_is_built_once_per_worker_not_once_per_job(job):
    jobs = [BisectJob(job.loop, (0.1, 0.2), tau_v_max=tv, rtol=0.5) for tv in (0.005, 0.01, 0.02)]
    with LocalExecutor(workers=1) as ex:
        rows, stats = run_jobs(jobs, ex)
    assert [r.status for r in rows] == [JobStatus.DONE] * 3
    assert len({r.worker for r in rows}) == 1      # one process ...
    assert stats.built_certifiers == 1             # ... compiled the program once for three jobs


def test_flags_both_given_are_refused():
    with pytest.raises(ModelError, match="--workers"):
        make_executor(workers=2, scheduler="tcp://127.0.0.1:1")
    with pytest.raises(ModelError, match="workers"):
        LocalExecutor(workers=0)


def test_a_genuine_record_is_accepted_and_its_certificates_rechecked(job, record):
    row = accept(job, record)
    assert row.status is JobStatus.DONE and row.n_demoted == 0
    assert row.n_rechecked == row.status_counts["certified"] > 0
    # the certified set lies inside the sampled stable set (a necessary condition), up to the
    # sampled ends' own tolerance (sampled_stability's rtol 1e-3)
    (lo, hi), = row.certified
    (slo, shi), = row.sampled_stable
    assert slo / (1 + 1e-3) <= lo and hi <= shi * (1 + 1e-3)


def test_a_cell_claimed_certified_without_certificate_is_demoted(job, record):
    forged = copy.deepcopy(record)
    refuted = [c for c in forged["result"]["cells"] if c["status"] == "refuted"]
    refuted[-1]["status"] = "certified"  # a worker claims a cell the sampled analysis refutes
    row = accept(job, forged)
    assert row.n_demoted == 1
    assert row.certified == accept(job, record).certified


def test_an_edited_certificate_is_demoted(job, record):
    forged = copy.deepcopy(record)
    cells = forged["result"]["cells"]
    k = next(i for i, c in enumerate(cells) if c["status"] == "certified")
    assert k > 0 and cells[k - 1]["status"] != "certified"
    # the first certified cell swallows its (refuted) left neighbour, and its certificate is widened
    # to match: the cells still partition the range, so only the re-check can refuse it
    wide = [cells[k - 1]["tau_q"][0], cells[k]["tau_q"][1]]
    cells[k - 1:k + 1] = [dict(cells[k], tau_q=wide)]
    cert = next(d for d in forged["certificates"] if d["tau_q"][0] == record["result"]["cells"][k]["tau_q"][0])
    cert["tau_q"] = wide
    row = accept(job, forged)
    assert row.status is JobStatus.DONE and row.n_demoted == 1
    assert all(a >= accept(job, record).certified[0][0] for a, _ in row.certified)


def test_a_cell_that_overlaps_its_neighbour_rejects_the_record(job, record):
    forged = copy.deepcopy(record)
    c = next(c for c in forged["result"]["cells"] if c["status"] == "certified")
    c["tau_q"] = [c["tau_q"][0] / 2, c["tau_q"][1]]  # no longer a partition of the range
    row = accept(job, forged)
    assert row.status is JobStatus.UNRESOLVED and row.certified == () and "partition" in row.note


def test_a_certificate_for_a_smaller_tau_v_does_not_count(job, record):
    other = BisectJob(job.loop, job.tau_q_range, tau_v_max=0.05, rtol=job.rtol)
    forged = copy.deepcopy(record)
    forged["key"] = other.key()  # replay the 0.03 answer as the answer at 0.05
    row = accept(other, forged)
    assert row.status is JobStatus.UNRESOLVED and row.certified == () and "tau_v_max" in row.note
    forged["result"]["tau_v_max"] = 0.05  # the result edited to match: its certificates still do not count
    row = accept(other, forged)
    assert row.certified == () and row.n_demoted == row.n_rechecked > 0


def test_a_record_of_another_job_is_unresolved(job, record):
    other = BisectJob(job.loop, (0.05, 0.5), tau_v_max=0.03, rtol=0.1)
    row = accept(other, record)
    assert row.status is JobStatus.UNRESOLVED and row.certified == ()
