"""Issue 28's hostile inputs to the batch runner: map and sweep, their checkpoints, the scheduler.

One test per class of the issue (parametrized over its cases), all real: files in a
temporary directory, a real ``dobcert map`` process and its pool for SIGTERM, socket
servers in threads on 127.0.0.1 and a real Dask scheduler with no worker. The issue's
classes:

1. a user's file given as ``--checkpoint`` is never destroyed, an unusable path is
   refused before any work, and SIGTERM leaves no worker and loses no finished row;
2. a checkpoint record is shown only if it passes the client's strict review; each
   forgery of the issue is re-run instead, and the row equals the honest one;
3. ``--scheduler`` values that are not a usable Dask scheduler: one line, exit 2 (the text
   is not an address) or exit 3 (nothing usable answers there), never a hang or a traceback;
6. a point box (a plant box of zero width) that certifies is not demoted by the client.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import dobcert
from dobcert.batch import executors
from dobcert.batch.checkpoints import Checkpoint
from dobcert.batch.executors import InlineExecutor
from dobcert.batch.jobs import BisectJob, JobStatus, run_jobs
from dobcert.batch.maps import map_jobs

from hostile import PAPER, assert_one_line_error, base_certificate, edit, run_cli

ROOT = Path(__file__).resolve().parents[2]
#: One row at tau_v_max = 0.01 on a narrow range: the map's cheapest honest run.
MAP_ARGS = ["--tau-q-range", "0.1", "0.2", "--tau-v-range", "0.01", "0.02", "--rows", "1", "--rtol", "0.5",
            "--workers", "1"]


def one_line(err: str) -> str:
    assert err.endswith("\n") and err.count("\n") == 1 and err[:-1].isprintable(), err
    assert "Traceback" not in err
    return err


# ----------------------------------------------------------------------------- class 1


def _user_files(tmp: Path) -> dict[str, bytes]:
    cert = json.dumps(base_certificate(), indent=1).encode()
    return {"text file without a final newline": b"my notes on the loop, 26 b",
            "text file": b"line one\nline two\n",
            "certificate": cert,
            "binary file": bytes(range(256)) * 4,
            "JSON lines of another format": b'{"format": "something-else"}\n{"key": "x"}\n'}


@pytest.mark.parametrize("name", list(_user_files(Path("."))))
def test_class1_a_file_that_is_not_a_checkpoint_is_refused_and_left_untouched(name, tmp_path):
    path = tmp_path / "mine.dat"
    path.write_bytes(_user_files(tmp_path)[name])
    os.utime(path, ns=(1_000_000_000_000_000_000, 1_000_000_000_000_000_000))
    before = (path.read_bytes(), path.stat().st_mtime_ns)
    rc, out, err = run_cli(["map", *MAP_ARGS, "--checkpoint", path])
    assert_one_line_error(rc, out, err, names=str(path))
    assert "not a dobcert checkpoint" in err and "--checkpoint" in err  # the file and the fix
    assert (path.read_bytes(), path.stat().st_mtime_ns) == before


def _directory(tmp):
    (tmp / "ck").mkdir()
    return tmp / "ck"


def _under_a_file(tmp):
    (tmp / "notes.txt").write_text("x")
    return tmp / "notes.txt" / "ck.jsonl"


def _fifo(tmp):
    os.mkfifo(tmp / "ck")
    return tmp / "ck"


def _dangling(tmp):
    (tmp / "ck").symlink_to(tmp / "missing" / "ck.jsonl")
    return tmp / "ck"


def _loop(tmp):
    (tmp / "a").symlink_to(tmp / "b")
    (tmp / "b").symlink_to(tmp / "a")
    return tmp / "a"


UNUSABLE = {"a directory": _directory, "a path under a regular file": _under_a_file, "a FIFO (would block)": _fifo,
            "a dangling symlink": _dangling, "a symlink loop": _loop,
            # sysfs refuses new files even to root: an unwritable directory whoever runs the tests
            "a directory no one may create files in (/sys)": lambda tmp: Path("/sys/dobcert-test-ck.jsonl"),
            "/dev/null": lambda tmp: Path("/dev/null")}


@pytest.mark.parametrize("name", list(UNUSABLE))
def test_class1_an_unusable_checkpoint_path_is_refused_before_any_work(name, tmp_path):
    path = UNUSABLE[name](tmp_path)
    rc, out, err = run_cli(["map", *MAP_ARGS, "--checkpoint", path])
    assert_one_line_error(rc, out, err, names=str(path))
    assert "--checkpoint" in err
    assert not Path("/sys/dobcert-test-ck.jsonl").exists()


def _open_as_nobody(path, keys) -> tuple[int, str]:
    """(status, message) of ``Checkpoint(path).open()`` in a forked child that is user 65534 (nobody)
    when the tests run as root, since root may write any file; 2 means CheckpointError."""
    from dobcert.batch.checkpoints import CheckpointError

    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: drop root, try, report through the pipe, never return into pytest
        status = 3
        try:
            if os.geteuid() == 0:
                os.setgid(65534)
                os.setuid(65534)
            Checkpoint(path, "map", keys).open().close()
            status = 0
        except CheckpointError as exc:
            os.write(w, str(exc).encode()[:4000])
            status = 2
        finally:
            os._exit(status)
    os.close(w)
    with os.fdopen(r, "rb") as fh:
        message = fh.read().decode()
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]), message


def test_class1_a_read_only_checkpoint_is_refused_before_any_work(tmp_path):
    """A checkpoint of this very run that its user may not append to (mode 0444, opened by a user
    who is not root): refused when opened, before any job, and left as it was."""
    import tempfile

    d = Path(tempfile.mkdtemp(dir="/tmp"))
    try:
        d.chmod(0o755)
        path = d / "ck.jsonl"
        keys = [j.key() for j in map_jobs(dobcert.examples.paper(), (0.1, 0.2), (0.01, 0.02), 1, rtol=0.5)]
        Checkpoint(path, "map", keys).open().close()  # the header of this run
        path.chmod(0o444)
        before = path.read_bytes()
        status, message = _open_as_nobody(path, keys)
        assert status == 2 and "cannot be appended to (Permission denied)" in message and str(path) in message
        assert path.read_bytes() == before
        path.chmod(0o644)  # the control: the same file, writable by that user, is accepted
        if os.geteuid() == 0:
            os.chown(path, 65534, 65534)
        assert _open_as_nobody(path, keys) == (0, "")
    finally:
        for p in d.iterdir():
            p.unlink()
        d.rmdir()


def _children(pid: int) -> list[int]:
    import psutil

    return [c.pid for c in psutil.Process(pid).children(recursive=True)]


def _alive(pid: int) -> bool:
    import psutil

    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


@pytest.mark.slow
def test_class1_sigterm_leaves_no_worker_and_loses_no_finished_row(tmp_path):
    """SIGTERM to a running ``dobcert map`` with two real pool processes, after its first row."""
    ck = tmp_path / "ck.jsonl"
    args = ["map", "--tau-q-range", "0.1", "0.2", "--tau-v-range", "0.005", "0.02", "--rows", "6", "--rtol", "0.5",
            "--json", "--checkpoint", str(ck)]
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    p = subprocess.Popen([sys.executable, "-m", "dobcert", *args, "--workers", "2"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 120
        while not (ck.exists() and len(ck.read_bytes().splitlines()) >= 2):  # the header and one row
            assert p.poll() is None and time.monotonic() < deadline, "the run ended before its first row"
            time.sleep(0.05)
        kids = _children(p.pid)
        assert len(kids) >= 2  # the pool's processes (and multiprocessing's resource tracker)
        os.kill(p.pid, signal.SIGTERM)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130 and "interrupted" in one_line(err), (p.returncode, err)
    deadline = time.monotonic() + 10
    while any(_alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [k for k in kids if _alive(k)]
    # every record in the file is whole, and the same command resumes from all of them
    saved = [json.loads(line) for line in ck.read_text().splitlines()[1:]]
    assert saved
    r = subprocess.run([sys.executable, "-m", "dobcert", *args, "--workers", "1"], capture_output=True, text=True,
                       env=env, timeout=300)
    again = json.loads(r.stdout)
    assert r.returncode == 0 and again["resumed"] == len(saved) and again["ran"] == 6 - len(saved)


# ----------------------------------------------------------------------------- class 2


@pytest.fixture(scope="module")
def genuine(tmp_path_factory):
    """A real checkpoint of one job with refuted and certified cells, and its honest row."""
    job = BisectJob(dobcert.examples.paper(), (0.04, 0.4), tau_v_max=0.03, rtol=0.5)
    path = tmp_path_factory.mktemp("ck") / "ck.jsonl"
    (row,), stats = run_jobs([job], InlineExecutor(), checkpoint=Checkpoint(path, "map", [job.key()]))
    assert stats.ran == 1 and row.status is JobStatus.DONE and row.certified and row.n_demoted == 0
    header, record = path.read_text().splitlines()
    statuses = [c["status"] for c in json.loads(record)["result"]["cells"]]
    assert "refuted" in statuses and "certified" in statuses and json.loads(record)["result"]["analytic"]["interval"] is None
    return job, header, json.loads(record), row


def _certified(rec):
    return [c for c in rec["result"]["cells"] if c["status"] == "certified"]


def _reversed(rec):
    c = _certified(rec)[0]
    c["tau_q"] = [0.19, 0.08]


def _theorem2(rec):
    rec["result"]["analytic"]["interval"] = [0.05, 0.3]  # the real one is empty at tau_v_max = 0.03


def _sampled(rec):
    rec["result"]["sampled_stable"] = [[0.04, 0.4]]  # "stable everywhere": the refuted cells say otherwise


def _invented_witness(rec):
    c = _certified(rec)[-1]  # a certified (stable) cell relabelled refuted, with a made-up unstable sample
    c["status"] = "refuted"
    c["witness"] = {"tau_q": (c["tau_q"][0] * c["tau_q"][1]) ** 0.5, "tau_v": 0.02, "plant": {}, "abscissa": 0.5}


def _witness_outside(rec):
    c = next(c for c in rec["result"]["cells"] if c["status"] == "refuted")
    c["witness"]["tau_q"] = 0.3  # a real witness's numbers, moved outside its cell


def _uncertified(rec):
    rec["certificates"] = []  # a certified cell whose certificate is gone


def _duplicates(rec):
    rec["result"]["cells"] = [copy.deepcopy(_certified(rec)[0]) for _ in range(4000)]


def _garbage(rec):
    for k in list(rec):
        if k not in ("key", "version"):  # bound to the job and this version, and nothing else is right
            rec[k] = "garbage"


def _version(rec):
    rec["version"] = "0.0.1"


#: Each forgery, and the words of the reason the client gives for refusing it.
FORGERIES = {"reversed certified cell [0.19, 0.08]": (_reversed, "is not ordered"),
             "Theorem 2 interval where the real one is empty": (_theorem2, "Theorem 2"),
             "forged sampled set": (_sampled, "sampled stable set is not the one recomputed"),
             "refuted label with an invented witness": (_invented_witness, "witness not confirmed unstable"),
             "refuted cell's witness outside its cell": (_witness_outside, "outside the cell"),
             "certified cell without its certificate": (_uncertified, "no certificate returned"),
             "4000 duplicate cells": (_duplicates, "cells must be a non-empty list of at most"),
             "garbage under the job's key": (_garbage, "result must be an object"),
             "another dobcert version": (_version, "written by dobcert 0.0.1")}

SHOWN = ("certified", "sampled_stable", "analytic_interval", "status_counts")


@pytest.mark.parametrize("name", list(FORGERIES))
def test_class2_a_forged_checkpoint_record_is_rerun_never_shown(name, genuine, tmp_path):
    job, header, record, honest = genuine
    forged = copy.deepcopy(record)
    forge, reason = FORGERIES[name]
    forge(forged)
    path = tmp_path / "ck.jsonl"
    path.write_text(f"{header}\n{json.dumps(forged)}\nnot json at all\n")
    (row,), stats = run_jobs([job], InlineExecutor(), checkpoint=Checkpoint(path, "map", [job.key()]))
    assert stats.rejected == 1 and stats.resumed == 0 and stats.ran == 1
    assert row.status is JobStatus.DONE and not row.resumed and "re-run" in row.note and reason in row.note
    assert {k: getattr(row, k) for k in SHOWN} == {k: getattr(honest, k) for k in SHOWN}  # what was computed
    # the re-run's record was appended after the forged one; the next run resumes from it
    (again,), stats = run_jobs([job], InlineExecutor(), checkpoint=Checkpoint(path, "map", [job.key()]))
    assert stats.resumed == 1 and stats.rejected == 0 and again.resumed
    assert {k: getattr(again, k) for k in SHOWN} == {k: getattr(honest, k) for k in SHOWN}


# ----------------------------------------------------------------------------- class 3


BAD_ADDRESSES = ["scheduler", "http://127.0.0.1:8787", "tcp://[::1:8786", "inproc://10.0.0.1/1234/1",
                 "ucx://127.0.0.1:8786", "tls://127.0.0.1:8786", "tcp://127.0.0.1", "tcp://127.0.0.1:99999",
                 "tcp://127.0.0.1:8786/path?q=1", "tcp://127.0.0.1:port", "tcp://bad\x1bhost:8786", ""]


@pytest.mark.parametrize("source, address", [*(("--scheduler", a) for a in BAD_ADDRESSES),
                                             *(("$DOBCERT_SCHEDULER", a) for a in BAD_ADDRESSES if a)])
def test_class3_a_scheduler_value_that_is_not_an_address_is_one_line_and_exit_2(source, address, monkeypatch):
    if source == "--scheduler":
        rc, out, err = run_cli(["map", "--scheduler", address])
    else:  # an empty variable means no scheduler, so it is not among these
        monkeypatch.setenv("DOBCERT_SCHEDULER", address)
        rc, out, err = run_cli(["map"])
    where = source
    assert_one_line_error(rc, out, err, names=where)
    assert "tcp://HOST:PORT" in err


class Server:
    """A TCP server on 127.0.0.1 in a thread: ``talk(conn)`` is what it does with each connection."""

    def __init__(self, talk):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.talk, self.stop = talk, threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while not self.stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            with conn:
                try:
                    self.talk(conn, self.stop)
                except OSError:
                    pass

    def close(self):
        self.stop.set()
        self.thread.join(5)
        self.sock.close()


def _silent(conn, stop):
    stop.wait(3)


def _http(conn, stop):  # an HTTP server: waits for a request line, then answers
    conn.settimeout(3)
    if conn.recv(4096):
        conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")


def _garbage_bytes(conn, stop):
    conn.sendall(os.urandom(4096))
    stop.wait(3)


def _huge_frame(conn, stop):  # announces a 3 EiB message, as the server did
    conn.sendall((3 << 60).to_bytes(8, sys.byteorder))
    stop.wait(3)


def _plausible_then_garbage(conn, stop):  # passes the greeting's size check, then is not Dask
    conn.sendall((64).to_bytes(8, sys.byteorder) + b"\xff" * 64)
    conn.settimeout(3)
    conn.recv(65536)
    conn.sendall(os.urandom(256))
    stop.wait(3)


def _refused():
    s = socket.create_server(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    return f"tcp://127.0.0.1:{port}"


SERVERS = {"silent": _silent, "HTTP": _http, "garbage bytes": _garbage_bytes, "a huge frame": _huge_frame,
           "a plausible greeting, then garbage": _plausible_then_garbage}


@pytest.fixture
def short_timeouts(monkeypatch):
    monkeypatch.setattr(executors, "CONNECT_TIMEOUT", 1.0)
    monkeypatch.setattr(executors, "WORKERS_TIMEOUT", 1.0)


def _unreachable(rc, out, err, address):
    assert rc == 3 and out == "", (rc, out, err)
    assert address in one_line(err) and "tried" in err  # the address and what was tried


@pytest.mark.parametrize("name", [*SERVERS, "nothing listening", "a host that does not resolve"])
def test_class3_a_server_that_is_not_a_dask_scheduler_is_one_line_and_exit_3(name, short_timeouts):
    pytest.importorskip("distributed")
    server = Server(SERVERS[name]) if name in SERVERS else None
    address = server.address if server else (_refused() if name == "nothing listening" else "tcp://no-such-host.invalid:8786")
    try:
        rc, out, err = run_cli(["map", *MAP_ARGS[:-2], "--scheduler", address])
    finally:
        if server:
            server.close()
    _unreachable(rc, out, err, address)


def test_class3_a_real_dask_scheduler_without_workers_times_out_with_exit_3(short_timeouts):
    distributed = pytest.importorskip("distributed")
    import logging

    with distributed.LocalCluster(n_workers=0, host="127.0.0.1", scheduler_port=0, dashboard_address=None,
                                  silence_logs=logging.ERROR) as cluster:
        rc, out, err = run_cli(["map", *MAP_ARGS[:-2], "--scheduler", cluster.scheduler_address])
    _unreachable(rc, out, err, cluster.scheduler_address)
    assert "no worker joined within 1 s" in err and "dask worker" in err


# ----------------------------------------------------------------------------- class 6


def test_class6_a_point_box_that_certifies_is_not_demoted(tmp_path):
    """g and F2 fixed at the actual plant: a plant box of zero width (no θ, so no curvature condition:
    its margin is +inf exactly on both sides). The map's client re-check and ``verify`` accept it."""
    from dobcert.certificates.certificate import _margin_holds

    text = edit(edit(PAPER, "plant", "g", "4.0"), "plant", "F2", "[0.0, -2.0]")
    path = tmp_path / "point.toml"
    path.write_text(text, encoding="utf-8")
    loop = dobcert.load(path)
    (row,), _ = run_jobs([BisectJob(loop, (0.1, 0.2), tau_v_max=0.01, rtol=0.5)], InlineExecutor())
    assert row.certified == ((0.1, 0.2),) and row.n_rechecked == 1 and row.n_demoted == 0
    cert = dobcert.certify(loop, (0.1, 0.2))
    assert cert.margins["curvature"] == float("inf")
    cert_path = tmp_path / "c.json"
    cert.to_json(cert_path)
    rc, out, err = run_cli(["verify", cert_path, "--config", path])
    assert rc == 0 and "verified        yes" in out, (rc, out, err)
    # the comparison is not loosened: +inf is accepted only against +inf, NaN never, finite ones within rtol
    assert _margin_holds(float("inf"), float("inf"), 1e-6)
    assert not _margin_holds(float("inf"), 1.0, 1e-6) and not _margin_holds(float("nan"), float("nan"), 1e-6)
    assert _margin_holds(1.0 + 1e-7, 1.0, 1e-6) and not _margin_holds(1.0 + 1e-5, 1.0, 1e-6)
