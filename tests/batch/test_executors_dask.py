"""`dobcert map --scheduler` on a real dask.distributed cluster on 127.0.0.1.

The cluster is a :class:`distributed.LocalCluster` with two worker *processes* (one
thread each, under nannies), bound to 127.0.0.1 and started once per module. Nothing is
mocked: jobs are pickled to the workers, run there, and come back over TCP.

What is shown here:

* the rows of a map run through ``--scheduler`` equal those of the serial executor
  (:class:`~dobcert.batch.executors.InlineExecutor`, this process): the same
  deterministic job (Clarabel, seeded sampler) in another process;
* every cell a worker calls certified is verified again on the client, and a worker
  that lies about a cell does not get it counted;
* a worker killed (SIGKILL) mid-job costs no row: the scheduler reruns its job;
* a run killed (SIGKILL of the command) loses nothing: the same command resumes from
  the checkpoint, runs only the missing rows and ends with the serial executor's rows.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

import dobcert  # noqa: E402
from dobcert.batch.executors import DaskExecutor, InlineExecutor, make_executor  # noqa: E402
from dobcert.batch.jobs import JobFailure, JobStatus  # noqa: E402
from dobcert.batch.maps import stability_map  # noqa: E402
from dobcert.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
# tau_v_max = 0.03 puts the sampled boundary (0.0898) inside the tau_q range, so the rows
# hold refuted cells beside the certified ones; rtol 0.1 keeps each row near a second.
MAP = dict(tau_q_range=(0.04, 0.4), tau_v_range=(0.005, 0.03), rows=3, rtol=0.1)
ARGS = ["--tau-q-range", "0.04", "0.4", "--tau-v-range", "0.005", "0.03", "--rows", "3", "--rtol", "0.1"]
SAME = ("tau_v_max", "certified", "sampled_stable", "analytic", "status_counts", "status", "key")


def same(rows):
    """The parts of a row that must not depend on where it ran (not time, worker, resumed)."""
    return [{k: r[k] for k in SAME} for r in rows]


def _wait_for(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise TimeoutError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster: scheduler and two single-thread worker processes on 127.0.0.1."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  scheduler_port=0, dashboard_address=None, silence_logs=logging.ERROR) as c:
        with distributed.Client(c, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=120)
        assert c.scheduler_address.startswith("tcp://127.0.0.1:")
        yield c


@pytest.fixture(scope="module")
def serial():
    """The reference: the same map, every row in this process, one after another."""
    m = stability_map(dobcert.examples.paper(), executor=InlineExecutor(), **MAP)
    assert [r.status for r in m.rows] == [JobStatus.DONE] * 3
    return m.to_dict()["rows"]


def run_cli(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["map", *argv])
    return code, out.getvalue()


def test_map_through_scheduler_equals_the_serial_map(cluster, serial):
    code, out = run_cli(*ARGS, "--scheduler", cluster.scheduler_address, "--json")
    assert code == 0
    m = json.loads(out)
    assert m["executor"] == "dask" and m["workers"] == 2
    assert same(m["rows"]) == same(serial)
    assert {r["worker"].split(":")[1] for r in m["rows"]} - {str(os.getpid())}  # ran elsewhere
    # every certified cell came back with a certificate that verified here, none demoted
    for r in m["rows"]:
        assert r["rechecked"] == r["status_counts"].get("certified", 0) and r["demoted"] == 0
    assert sum(r["rechecked"] for r in m["rows"]) > 0
    # a worker compiles the program on its first job only: at most one build per worker
    assert m["built_certifiers"] <= 2


def test_scheduler_from_the_environment(cluster, monkeypatch):
    monkeypatch.setenv("DOBCERT_SCHEDULER", cluster.scheduler_address)
    with make_executor() as ex:
        assert isinstance(ex, DaskExecutor) and ex.workers == 2


class LyingWorkers:
    """Real Dask execution whose records are altered on the way back, as a faulty worker's
    would be: every other cell is relabelled certified (with no certificate), and the first
    genuinely certified cell is widened over its left (or right) neighbour (its certificate no
    longer covers it; the cells still partition the range, which the client checks first)."""

    kind = "dask"

    def __init__(self, inner):
        self.inner = inner
        self.workers = inner.workers

    def run(self, fn, jobs):
        for i, out in self.inner.run(fn, jobs):
            if not isinstance(out, JobFailure):
                out = copy.deepcopy(out)
                cells = out["result"]["cells"]
                k = next(i for i, c in enumerate(cells) if c["status"] == "certified")
                a, b = (k - 1, k) if k else (0, 1)  # over the right neighbour when it is the first cell
                cells[a:b + 1] = [dict(cells[k], tau_q=[cells[a]["tau_q"][0], cells[b]["tau_q"][1]])]
                for c in cells:
                    c["status"] = "certified"
            yield i, out


def test_the_client_does_not_trust_a_worker_that_says_certified(cluster, serial):
    with DaskExecutor(cluster.scheduler_address) as ex:
        m = stability_map(dobcert.examples.paper(), executor=LyingWorkers(ex), **MAP)
    for got, ref in zip(m.rows, serial):
        honest = ref["status_counts"]["certified"]
        assert got.n_rechecked == len(got.cells) == sum(ref["status_counts"].values()) - 1  # it claims every cell
        cells = [c["status"] for c in ref["cells"]]
        k = cells.index("certified")
        merged = cells[k - 1:k + 1] if k else cells[:2]  # the cells the widened one swallowed (as LyingWorkers does)
        honest_left = honest - merged.count("certified")
        assert got.n_demoted == len(got.cells) - honest_left  # the unproven ones and the widened one
        # what survives the client's check lies inside the honest certified set, never outside it
        (h_lo, h_hi), = ref["certified"]
        assert all(h_lo <= lo and hi <= h_hi for lo, hi in got.certified)
        assert not any(c.certified and c.lo < h_lo for c in got.cells)


def _busy_worker(client):
    """(address, pid) of a worker that is running a task now, or None."""
    for addr, tasks in client.processing().items():
        if tasks:
            return addr
    return None


@pytest.mark.slow
def test_a_worker_killed_mid_job_costs_no_row(cluster, serial, capsys):
    """SIGKILL the process of a worker while it runs a row; the map still has every row, equal."""
    address = cluster.scheduler_address
    result, killed = {}, {}

    def run():
        with DaskExecutor(address) as ex:
            result["map"] = stability_map(dobcert.examples.paper(), executor=ex, **MAP)

    t = threading.Thread(target=run)
    with distributed.Client(address, set_as_default=False) as watch:
        pids = watch.run(os.getpid)
        t.start()
        try:
            _wait_for(lambda: _busy_worker(watch) is not None, 120, "a worker to start a row")
            # kill a worker that is still on its row a moment after it was seen on it (a paper
            # row now takes well under a second, so the moment is short and the watch repeats)
            deadline = time.monotonic() + 120
            while t.is_alive() and "worker" not in killed and time.monotonic() < deadline:
                addr = _busy_worker(watch)
                if addr is not None:
                    time.sleep(0.05)  # into the job: imports, the program's assembly, solves
                    if _busy_worker(watch) == addr:
                        killed["task"] = sorted(watch.processing()[addr])
                        os.kill(pids[addr], signal.SIGKILL)
                        killed["worker"] = addr
                time.sleep(0.01)
        finally:
            t.join(timeout=600)
        watch.wait_for_workers(2, timeout=120)  # the nanny restarts it for the next tests
    assert killed.get("worker") is not None, "no worker was busy long enough to be killed"
    m = result["map"]
    with capsys.disabled():
        print(f"\nkilled worker {killed['worker']} (pid {pids[killed['worker']]}) while it ran {killed['task']}")
        for r in m.rows:
            print(f"  {r!r} ran on {r.worker}")
    assert [r.status for r in m.rows] == [JobStatus.DONE] * 3  # none dropped, none unresolved
    assert same(m.to_dict()["rows"]) == same(serial)


@pytest.mark.slow
def test_a_killed_run_resumes_from_its_checkpoint_and_loses_nothing(cluster, serial, tmp_path, capsys):
    """SIGKILL the command once a row is checkpointed; the same command finishes the rest."""
    ck = tmp_path / "ck.jsonl"
    cmd = [sys.executable, "-m", "dobcert", "map", *ARGS, "--scheduler", cluster.scheduler_address, "--json",
           "--checkpoint", str(ck)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}

    def records():
        return len(ck.read_text().splitlines()) - 1 if ck.exists() else 0

    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        _wait_for(lambda: records() >= 1 or p.poll() is not None, 300, "the first checkpointed row")
        p.send_signal(signal.SIGKILL)  # no cleanup, no flush: as a lost machine or `kill -9`
        p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    before = ck.read_text().splitlines()
    done_before = len(before) - 1
    assert p.returncode == -signal.SIGKILL and 1 <= done_before < 3, "the run was not cut mid-way"
    q = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert q.returncode == 0, q.stderr
    res = json.loads(q.stdout)
    with capsys.disabled():
        print(f"\nkilled after {done_before} of 3 rows; resumed: ran {res['ran']}, from the checkpoint "
              f"{res['resumed']}, unresolved {res['unresolved']}")
    assert (res["resumed"], res["ran"], res["unresolved"]) == (done_before, 3 - done_before, 0)
    assert [r["resumed"] for r in res["rows"]].count(True) == done_before
    assert ck.read_text().splitlines()[: len(before)] == before  # finished rows kept, not rewritten
    assert same(res["rows"]) == same(serial)  # nothing lost, nothing changed


@pytest.mark.slow
def test_a_lost_scheduler_leaves_unresolved_rows_that_a_rerun_completes(cluster, serial, tmp_path, capsys):
    """SIGKILL the scheduler (a `dask scheduler` process) mid-run: the rows without a record
    are reported unresolved (exit 3), never certified; the same command pointed at a live
    scheduler resumes from the checkpoint and ends with the serial executor's rows."""
    ck, sfile = tmp_path / "ck.jsonl", tmp_path / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    quiet = dict(env=env, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(sfile)], **quiet)]
    try:
        _wait_for(lambda: sfile.exists() and sfile.stat().st_size > 0, 120, "the scheduler file")
        address = json.loads(sfile.read_text())["address"]
        # one worker, so the rows run one after another and some are still to come
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                       "--no-dashboard", "--host", "127.0.0.1"], **quiet))

        def cmd(addr):
            return [sys.executable, "-m", "dobcert", "map", *ARGS, "--scheduler", addr, "--json", "--checkpoint", str(ck)]

        def records():
            return len(ck.read_text().splitlines()) - 1 if ck.exists() else 0

        p = subprocess.Popen(cmd(address), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        try:
            _wait_for(lambda: records() >= 1 or p.poll() is not None, 300, "the first checkpointed row")
            procs[0].kill()  # the scheduler is gone
            out, err = p.communicate(timeout=300)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    finally:
        for q in procs:
            q.kill()
            q.wait(timeout=60)
    assert p.returncode == 3, err
    lost = json.loads(out)
    done_before = records()
    assert 1 <= done_before < 3 and lost["unresolved"] == 3 - done_before
    for r in lost["rows"]:
        assert (r["status"] == "done") == (not r["status_counts"].get("unresolved"))
        if r["status"] == "unresolved":
            assert r["certified"] == [] and "scheduler" in r["note"]  # says why: the connection was lost
    q = subprocess.run(cmd(cluster.scheduler_address), capture_output=True, text=True, env=env, timeout=600)
    assert q.returncode == 0, q.stderr
    res = json.loads(q.stdout)
    with capsys.disabled():
        print(f"\nscheduler killed after {done_before} of 3 rows: exit {p.returncode}, unresolved "
              f"{lost['unresolved']} ({next(r['note'] for r in lost['rows'] if r['status'] == 'unresolved')}); "
              f"rerun: ran {res['ran']}, from the checkpoint {res['resumed']}, unresolved {res['unresolved']}")
    assert (res["resumed"], res["ran"], res["unresolved"]) == (done_before, 3 - done_before, 0)
    assert same(res["rows"]) == same(serial)
