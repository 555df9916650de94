"""Hostile inputs of issues 11 and 28, one case per class, runnable against any checkout of dobcert.

Each :class:`Case` builds its files in a fresh directory with the ``dobcert`` that is
imported (so a certificate is made and tampered in that checkout's own format) and
names the command to run. ``tests/integration/test_hostile.py`` runs every case in-process and
checks the promise it stands for. Run as a script, the cases run in subprocesses (a
timeout catches a hang, an address-space limit a runaway allocation) and a Markdown
table of what happened is printed; running it once with the old tree and once with
the new gives the before/after table::

    PYTHONPATH=/path/to/old python tests/hostile.py > before.md
    PYTHONPATH=$PWD python tests/hostile.py > after.md

The tampering needs nothing but the documented digest (SHA-256 of the canonical JSON
of every field but ``digest``; README, "How certificates are checked"), which anyone
can recompute: a sealed file is what a hostile user can always produce.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Callable

import dobcert
from dobcert.model.examples import config_path

PAPER = config_path("paper").read_text(encoding="utf-8")

#: ``dobcert.certify(paper, CELL)`` certifies (README: the main job); its P is the base of
#: every tampered certificate.
CELL = (0.1, 0.12)


# ----------------------------------------------------------------------------- files


def edit(text: str, section: str, key: str, value: str) -> str:
    """``text`` with ``key = value`` in ``[section]`` (replaced if present, else added)."""
    head = f"[{section}]"
    start = text.index(head + " ") if head + " " in text else text.index(head + "\n")
    end = text.find("\n[", start + 1)
    end = len(text) if end < 0 else end
    body = text[start:end]
    pat = re.compile(rf"^{re.escape(key)}\s*=.*$", re.M)
    new = pat.sub(lambda _: f"{key} = {value}", body, count=1) if pat.search(body) \
        else body.rstrip("\n") + f"\n{key} = {value}\n"
    return text[:start] + new + text[end:]


def seal(d: dict) -> dict:
    """``d`` with its digest recomputed (what anyone can do; it is not a signature)."""
    body = {k: v for k, v in d.items() if k != "digest"}
    d["digest"] = hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    return d


def scale_p(d: dict, k: int) -> dict:
    """A copy of certificate dict ``d`` with every P term and curvature matrix times 2**k.

    Exact while the products stay normal: a power of two changes no mantissa.
    """
    d = json.loads(json.dumps(d))
    lyap = d["lyapunov"]
    lyap["terms"] = [{b: [[x * 2.0**k for x in r] for r in m] for b, m in t.items()} for t in lyap["terms"]]
    lyap["curvature"] = [[[x * 2.0**k for x in r] for r in m] for m in lyap["curvature"]]
    return d


_BASE: dict[str, dict] = {}


def base_certificate(tau_v_max: float | None = None) -> dict:
    """The certificate of :data:`CELL` on the paper loop as a dict (cached per τ̄_v)."""
    key = repr(tau_v_max)
    if key not in _BASE:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "c.json"
            dobcert.certify(dobcert.examples.paper(), CELL, tau_v_max=tau_v_max).to_json(path)
            _BASE[key] = json.loads(path.read_text(encoding="utf-8"))
    return json.loads(json.dumps(_BASE[key]))


def failing_edge(target: float = -1e-6) -> float:
    """A left cell end ``a`` where the base P's decay margin on [a, 0.12] is about ``target`` < 0.

    Found by bisection with this checkout's own unit-scale check, so the P fails there by
    far more than any rounding bound (the margin is -1e-6, the bound about 5e-10).
    """
    from dobcert.certificates.certifier import Certificate, verify

    base = base_certificate()
    lo, hi = 0.04, CELL[0]
    for _ in range(30):
        mid = (lo + hi) / 2
        d = dict(base, tau_q=[mid, CELL[1]], margins={})
        if verify(Certificate.from_dict(seal(d))).margins()["decay"] < target:
            lo = mid
        else:
            hi = mid
    return lo


class Work:
    """A directory to build one case's files in."""

    def __init__(self, root: Path):
        self.root = Path(root)

    def write(self, name: str, data) -> str:
        path = self.root / name
        if isinstance(data, bytes):
            path.write_bytes(data)
        else:
            path.write_text(data, encoding="utf-8")
        return str(path)

    def config(self, name: str, text: str) -> str:
        return self.write(name, text)

    def cert(self, name: str, d: dict) -> str:
        return self.write(name, json.dumps(d))


# ----------------------------------------------------------------------------- issue 28 files


def base_partition() -> dict:
    """A two-box partition certificate of :data:`CELL` (one common P fails; each half certifies)."""
    if "partition" not in _BASE:
        from dobcert.certificates.partition import PartitionCertifier

        pc = PartitionCertifier(dobcert.examples.paper(), "common", max_boxes=4).partition(CELL)
        _BASE["partition"] = pc.to_dict()
    return json.loads(json.dumps(_BASE["partition"]))


#: The recovery certificate's cell (README's example); certifying it takes about 20 s.
RECOVERY_CELL = (0.1, 0.105)


def base_recovery() -> dict:
    """The recovery certificate of :data:`RECOVERY_CELL` on the paper loop as a dict (cached)."""
    if "recovery" not in _BASE:
        from dobcert.certificates.recovery_certificate import certify_recovery

        _BASE["recovery"] = certify_recovery(dobcert.examples.paper(), RECOVERY_CELL).to_dict()
    return json.loads(json.dumps(_BASE["recovery"]))


def _file(base, mutate, *, reseal=True):
    """``dobcert verify`` on ``base()`` edited by ``mutate`` (and resealed: a hostile user can)."""
    def build(w):
        d = mutate(base())
        return ["verify", w.cert("c.json", seal(d) if reseal else d)]
    return build


def _raw_file(base, edit_text):
    """``dobcert verify`` on the JSON text of ``base()`` edited as text (duplicate keys, huge integers)."""
    def build(w):
        return ["verify", w.write("c.json", edit_text(json.dumps(base())))]
    return build


def _leaf(d: dict) -> dict:
    return d["tree"]["children"][0]


def _chan(d: dict) -> dict:
    return d["channels"][0]


def _out_fifo(w):
    path = w.root / "out.json"
    os.mkfifo(path)
    return str(path)


def _out_dangling(w):
    path = w.root / "out.json"
    path.symlink_to(w.root / "nowhere" / "target.json")
    return str(path)


def _out_loop(w):
    a, b = w.root / "a.json", w.root / "b.json"
    a.symlink_to(b)
    b.symlink_to(a)
    return str(a)


def _out_dir(w):
    (w.root / "sub").mkdir()
    return str(w.root / "sub")


def _certify_out(where):
    return lambda w: ["certify", "--tau-q", *CELL, "--out", where(w)]


def _plot_out(where):
    return lambda w: ["simulate", "--tau-q", "0.1", "--t-final", "1", "--dt", "0.01", "--plot", where(w)]


def _api(code: str):
    return lambda w: ("python", code)


# ----------------------------------------------------------------------------- running


def run_cli(argv):
    """(exit status, stdout, stderr) of ``dobcert ARGV`` in this process."""
    from dobcert.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def assert_one_line_error(rc, out, err, *, names=None):
    """Exit 2, one printable line on stderr (no traceback, no control character), naming ``names``."""
    assert rc == 2, (rc, out, err)
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err[:-1].isprintable(), repr(err)
    assert "Traceback" not in err and out == ""
    if names is not None:
        assert names in err, err


# ----------------------------------------------------------------------------- cases


@dataclasses.dataclass(frozen=True)
class Case:
    """One hostile input: the issue's class, a name, how to build it and what must happen.

    ``build(work)`` returns the command-line arguments (``dobcert ARGS``), or
    ``("python", code)`` for an API-level case. ``expect`` is the exit status the new code
    must give; ``kind`` says what else is checked: ``"error"`` (one line on stderr, no
    traceback), ``"verdict"`` (a reason line on stdout), ``"json"`` (stdout is exactly
    one JSON object), ``"clean"`` (stdout holds no control character).
    """

    bullet: str
    name: str
    build: Callable[[Work], list]
    expect: int
    kind: str = "error"
    keys: tuple = ()


def _cfg(section, key, value, *, run="check"):
    def build(w):
        cmd = [run] if isinstance(run, str) else list(run)
        return [cmd[0], w.config("loop.toml", edit(PAPER, section, key, value)), *cmd[1:]]
    return build


def _cert(mutate, *, extra=()):
    def build(w):
        d = base_certificate()
        return ["verify", w.cert("c.json", mutate(d)), *extra]
    return build


def _raw_cert(data):
    return lambda w: ["verify", w.write("c.json", data)]


def _fifo(w):
    path = w.root / "fifo.toml"
    os.mkfifo(path)
    return ["check", str(path)]


def _subnormal(w):
    d = base_certificate()
    d["tau_q"], d["margins"] = [failing_edge(), CELL[1]], {}
    # 2**-1056 puts P's entries at about 1e-318, subnormal: the old relative bound was 0 there
    return ["verify", w.cert("c.json", seal(scale_p(d, -1056)))]


def _tau_mismatch(w):
    d = base_certificate(tau_v_max=0.01)  # certified for tau_v <= 0.01 only
    return ["verify", w.cert("c.json", d), "--config", str(config_path("paper"))]  # tau_max = 0.02


def _source_passwd(w):
    d = base_certificate()
    d["source"] = "/etc/passwd"
    return ["verify", w.cert("c.json", seal(d))]


def _no_digest_tampered(w):
    d = base_certificate()
    d.pop("digest")
    # an edit that leaves the mathematics intact, which only the digest could catch
    d["solver"], d["compile_time"] = "EDITED", 0.0
    return ["verify", w.cert("c.json", d)]


def _lambda(c):
    """The base P with every curvature matrix Λ_j = -c·I: valid, its deficit is charged to decay."""
    def build(w):
        d = base_certificate()
        t0 = d["lyapunov"]["terms"][0]
        n = sum(len(t0[k]) for k in ("P11", "P22", "P33"))
        d["lyapunov"]["curvature"] = [[[-c if i == j else 0.0 for j in range(n)] for i in range(n)]
                                      for _ in d["lyapunov"]["terms"][1:]]
        d["margins"] = {}
        return ["verify", w.cert("c.json", seal(d)), "--exact"]
    return build


def _nested_json(w):
    return ["verify", w.write("c.json", "[" * 100000 + "]" * 100000)]


def _truncated(w):
    text = json.dumps(base_certificate())
    return ["verify", w.write("c.json", text[: len(text) // 2])]


def _scs_json(w):
    code = ("import json, dobcert\n"
            "from dobcert.lmi.solvers import CvxpySolver\n"
            "c = dobcert.certify(dobcert.examples.paper(), (0.06, 0.065), solver=CvxpySolver('SCS'))\n"
            "print(json.dumps({'status': c.status.value}))\n")
    return ("python", code)


CASES = [
    # 1. scale
    Case("1 scale", "failing P rescaled to subnormal entries (x 2^-1056)", _subnormal, 1, "verdict"),
    # margins scale with P, so the recorded ones are dropped (they are optional)
    Case("1 scale", "valid P x 2^-960 (tiny, still normal) still verifies",
         _cert(lambda d: seal(scale_p(d, -960) | {"margins": {}})), 0, "verdict"),
    Case("1 scale", "valid P x 2^1000 still verifies",
         _cert(lambda d: seal(scale_p(d, 1000) | {"margins": {}})), 0, "verdict"),
    Case("1 scale", "P11 entries set to 1e308 (overflow)",
         _cert(lambda d: seal(d | {"margins": {}, "lyapunov": d["lyapunov"] | {"terms": [
             t | {"P11": [[1e308, 0.0], [0.0, 1e308]]} for t in d["lyapunov"]["terms"]]}})), 1, "verdict"),
    # 2. binding
    Case("2 binding", "tau_v_max 0.01 certificate, --config with tau_max 0.02", _tau_mismatch, 1, "verdict"),
    Case("2 binding", "source = /etc/passwd", _source_passwd, 0, "verdict"),
    Case("2 binding", "verify --json carries cell, tau_v_max, method, fingerprint",
         _cert(lambda d: d, extra=("--json",)), 0, "json", keys=("ok", "tau_q", "tau_v_max", "method", "fingerprint")),
    # 3. digest
    Case("3 digest", "digest removed, then the solver field edited", _no_digest_tampered, 1, "verdict"),
    Case("3 digest", "digest empty", _cert(lambda d: d | {"digest": ""}), 1, "verdict"),
    # 5. completeness of the exact check
    Case("5 exact", "valid pdlf P with Lambda_j = -1000 I, verify --exact", _lambda(1000.0), 0, "verdict"),
    # 4. malformed certificates
    Case("4 exit codes", "margins given as a list", _cert(lambda d: d | {"margins": [1, 2, 3]}), 2),
    Case("4 exit codes", "tau_v_max written as a string", _cert(lambda d: d | {"tau_v_max": "0.02"}), 2),
    Case("4 exit codes", "integer too large for a float (tau_v_max = 10^400)",
         lambda w: ["verify", w.write("c.json", json.dumps(base_certificate() | {"tau_v_max": 0}).replace(
             '"tau_v_max": 0', '"tau_v_max": 1' + "0" * 400))], 2),
    Case("4 exit codes", "JSON nested 100000 deep", _nested_json, 2),
    Case("4 exit codes", "truncated certificate", _truncated, 2),
    Case("4 exit codes", "empty certificate", _raw_cert(b""), 2),
    Case("4 exit codes", "UTF-16 certificate", lambda w: ["verify", w.write(
        "c.json", json.dumps(base_certificate()).encode("utf-16"))], 2),
    Case("4 exit codes", "binary certificate", _raw_cert(bytes(range(256)) * 4), 2),
    Case("4 exit codes", "P block as a string", _cert(lambda d: d | {"lyapunov": d["lyapunov"] | {"terms": [
        t | {"P11": "[[1, 0], [0, 1]]"} for t in d["lyapunov"]["terms"]]}}), 2),
    # 6. config reading
    Case("6 reading", "config not UTF-8 (latin-1 name)", lambda w: ["check", w.write(
        "loop.toml", PAPER.replace('"paper example"', '"caf\xe9"').encode("latin-1"))], 2),
    Case("6 reading", "binary config", lambda w: ["check", w.write("loop.toml", bytes(range(256)))], 2),
    Case("6 reading", "ragged matrix", _cfg("unmodeled", "A", "[[0.0, 1.0], [-1.0]]"), 2),
    Case("6 reading", "non-numeric matrix", _cfg("unmodeled", "A", '[[0.0, "x"], [-1.0, -2.0]]'), 2),
    Case("6 reading", "date where a number belongs", _cfg("unmodeled", "tau_max", "1979-05-27"), 2),
    Case("6 reading", "integer too large for a float", _cfg("controller", "D", "1" + "0" * 400), 2),
    Case("6 reading", "arrays nested 5000 deep", _cfg("qfilter", "c", "[" * 5000 + "1" + "]" * 5000), 2),
    Case("6 reading", "a FIFO as CONFIG", _fifo, 2),
    Case("6 reading", "/dev/zero as CONFIG", lambda w: ["check", "/dev/zero"], 2),
    # 7. coercion
    Case("7 coercion", 'g = "14"', _cfg("plant", "g", '"14"'), 2),
    Case("7 coercion", 'tau_max = "0.02"', _cfg("unmodeled", "tau_max", '"0.02"'), 2),
    Case("7 coercion", "D = true", _cfg("controller", "D", "true"), 2),
    Case("7 coercion", 'nominal F2 = ["0", "-3"]', _cfg("nominal", "F2", '["0", "-3"]'), 2),
    # 8. messages
    Case("8 messages", "key with a newline", _cfg("plant", '"bad\\nkey"', "1.0"), 2),
    Case("8 messages", "key with a terminal escape", _cfg("plant", '"\\u001b[31mred"', "1.0"), 2),
    Case("8 messages", "loop name with ESC[2J and a newline, printed by check", lambda w: ["check", w.config(
        "loop.toml", PAPER.replace('name = "paper example"', 'name = "evil\\u001b[2J\\nsecond line"'))],
         0, "clean"),
    Case("8 messages", "file name with a newline and ESC[31m (and an unknown key)", lambda w: ["check", w.config(
        "bad\n\x1b[31mname.toml", edit(PAPER, "controller", "zzz", "1.0"))], 2),
    Case("8 messages", "--tau-v-max -1 names the flag",
         lambda w: ["analytic", "--tau-v-max", "-1"], 2),
    Case("8 messages", "verify error names the file", _cert(lambda d: d | {"method": 7}), 2),
    # 9. magnitudes
    Case("9 magnitudes", "H = 1e308, then analytic", _cfg("controller", "H", "1e308", run="analytic"), 2),
    Case("9 magnitudes", "g = [1, 1e308], then analytic", _cfg("plant", "g", "[1.0, 1e308]", run="analytic"), 2),
    Case("9 magnitudes", "H = 1e6 (at the limit), then simulate", _cfg(
        "controller", "H", "1e6", run=["simulate", "--tau-q", "0.1", "--t-final", "1", "--dt", "0.01"]), 0, "clean"),
    # 10. simulation
    Case("10 simulation", "--t-final 1e9", lambda w: ["simulate", "--tau-q", "0.1", "--t-final", "1e9"], 2),
    Case("10 simulation", "--t-final 1e5", lambda w: ["simulate", "--tau-q", "0.1", "--t-final", "1e5"], 2),
    Case("10 simulation", "--tau-q 1e-300", lambda w: ["simulate", "--tau-q", "1e-300", "--t-final", "1"], 2),
    # 11. clean stdout
    Case("11 stdout", "SCS solve, then one JSON line on stdout", lambda w: _scs_json(w), 0, "json",
         keys=("status",)),
]


# issue 28: the surfaces added since (map, sweep, recovery, margin, partition and recovery files, the API)
CASES_28 = [
    # 3. sizes: capped, naming the flag and the limit
    Case("28.3 sizes", "map --rows 10^9", lambda w: ["map", "--rows", "1000000000"], 2),
    Case("28.3 sizes", "map --workers 10^20", lambda w: ["map", "--workers", "1" + "0" * 20], 2),
    Case("28.3 sizes", "recovery --samples 10^9", lambda w: ["recovery", "--tau-q", "0.1", "0.12", "--samples",
                                                             "1000000000"], 2),
    Case("28.3 sizes", "recovery --sweep --cells 10^9", lambda w: ["recovery", "--tau-q", "0.1", "0.12", "--sweep",
                                                                   "--cells", "1000000000"], 2),
    # 3. output paths: refused before the work, one line
    Case("28.3 outputs", "--out into a missing directory", _certify_out(lambda w: str(w.root / "no" / "c.json")), 2),
    Case("28.3 outputs", "--out onto a directory", _certify_out(_out_dir), 2),
    Case("28.3 outputs", "--out onto a FIFO (must not hang)", _certify_out(_out_fifo), 2),
    Case("28.3 outputs", "--out onto a dangling symlink", _certify_out(_out_dangling), 2),
    Case("28.3 outputs", "--out onto a symlink loop", _certify_out(_out_loop), 2),
    Case("28.3 outputs", "--out /dev/full", _certify_out(lambda w: "/dev/full"), 2),
    Case("28.3 outputs", "--plot /dev/full", _plot_out(lambda w: "/dev/full"), 2),
    Case("28.3 outputs", "--plot with an unknown format", _plot_out(lambda w: str(w.root / "p.xyz")), 2),
    Case("28.3 outputs", "--plot /dev/null (discarding is legitimate)", _plot_out(lambda w: "/dev/null"), 0, "clean"),
    # 3. margin
    Case("28.3 margin", "margin on a cell unstable at the box centre", lambda w: ["margin", "--tau-q", "0.01", "0.012"],
         1, "clean"),
    # 3. extreme values: refused by the model's limits, at once
    Case("28.3 extremes", "margin --tau-q 1e300 1e300", lambda w: ["margin", "--tau-q", "1e300", "1e300"], 2),
    Case("28.3 extremes", "margin --tau-q 1e-300 1e-300", lambda w: ["margin", "--tau-q", "1e-300", "1e-300"], 2),
    Case("28.3 extremes", "margin --rtol 1e-300", lambda w: ["margin", "--tau-q", "0.1", "0.12", "--rtol", "1e-300"], 2),
    Case("28.3 extremes", "margin --tau-v-max 1e300", lambda w: ["margin", "--tau-q", "0.1", "0.12", "--tau-v-max",
                                                                 "1e300"], 2),
    Case("28.3 extremes", "recovery --tau-q 1e300 1e300", lambda w: ["recovery", "--tau-q", "1e300", "1e300"], 2),
    Case("28.3 extremes", "recovery --tau-v-max 1e-300", lambda w: ["recovery", "--tau-q", "0.1", "0.12",
                                                                    "--tau-v-max", "1e-300"], 2),
    Case("28.3 extremes", "map --tau-v-range 1e299 1e300", lambda w: ["map", "--tau-v-range", "1e299", "1e300"], 2),
    Case("28.3 extremes", "map --tau-q-range 1e-300 1e-299", lambda w: ["map", "--tau-q-range", "1e-300", "1e-299"], 2),
    Case("28.3 extremes", "map --rtol 1e-300", lambda w: ["map", "--rtol", "1e-300"], 2),
    Case("28.3 extremes", "certify --tau-q 1e300 1e300", lambda w: ["certify", "--tau-q", "1e300", "1e300"], 2),
    # 4. partition files: strict types, duplicate keys, derived fields
    Case("28.4 partition", "a box end as a string", _file(base_partition, lambda d: d | {"tree": d["tree"] | {
        "box": [[n, str(lo), hi] for n, lo, hi in d["tree"]["box"]]}}), 2),
    Case("28.4 partition", "the split point as a string", _file(base_partition, lambda d: d | {"tree": d["tree"] | {
        "at": str(d["tree"]["at"])}}), 2),
    Case("28.4 partition", "tau_q as strings", _file(base_partition, lambda d: d | {"tau_q": [str(x) for x in d["tau_q"]]}),
         2),
    Case("28.4 partition", "n_boxes edited (digest kept)", _file(base_partition, lambda d: d | {"n_boxes": 7},
                                                                 reseal=False), 1, "verdict"),
    Case("28.4 partition", "n_boxes edited and resealed", _file(base_partition, lambda d: d | {"n_boxes": 7}), 1,
         "verdict"),
    Case("28.4 partition", "duplicate key tau_q", _raw_file(base_partition, lambda t: t.replace(
        '"tau_q": [', '"tau_q": [0.04, 0.12], "tau_q": [', 1)), 2),
    Case("28.4 partition", "n_solves a 400-digit integer", _raw_file(base_partition, lambda t: re.sub(
        r'"n_solves": \d+', '"n_solves": 1' + "0" * 400, t)), 2),
    Case("28.4 partition", "an unknown top-level field", _file(base_partition, lambda d: d | {"verified": True}), 2),
    Case("28.4 partition", "a leaf certificate as a list", _file(base_partition, lambda d: d | {"tree": d["tree"] | {
        "children": [_leaf(d) | {"certificate": [1, 2]}, d["tree"]["children"][1]]}}), 2),
    Case("28.4 partition", "unedited partition still verifies", _file(base_partition, lambda d: d, reseal=False), 0,
         "verdict"),
]

#: Recovery-file cases: their base certificate takes about 20 s to make (tests/integration/test_hostile.py marks them slow).
RECOVERY_CASES = [
    Case("28.4 recovery", "gains edited, digest kept", _file(base_recovery, lambda d: d | {"gains": {
        k: v / 2 for k, v in d["gains"].items()}}, reseal=False), 1, "verdict"),
    Case("28.4 recovery", "gains edited and resealed", _file(base_recovery, lambda d: d | {"gains": {
        k: v / 2 for k, v in d["gains"].items()}}), 1, "verdict"),
    Case("28.4 recovery", "a channel's gamma as a string", _file(base_recovery, lambda d: d | {"channels": [
        _chan(d) | {"gamma": str(_chan(d)["gamma"])}, *d["channels"][1:]]}), 2),
    Case("28.4 recovery", "a channel's gamma = true", _file(base_recovery, lambda d: d | {"channels": [
        _chan(d) | {"gamma": True}, *d["channels"][1:]]}), 2),
    Case("28.4 recovery", 'a channel\'s gamma = "nan"', _file(base_recovery, lambda d: d | {"channels": [
        _chan(d) | {"gamma": "nan"}, *d["channels"][1:]]}), 2),
    Case("28.4 recovery", "a negative gamma", _file(base_recovery, lambda d: d | {"channels": [
        _chan(d) | {"gamma": -1.0}, *d["channels"][1:]]}), 2),
    Case("28.4 recovery", "gamma^2 = 1e300", _file(base_recovery, lambda d: d | {"channels": [
        _chan(d) | {"gamma": 1e150, "solution": _chan(d)["solution"] | {"gamma2": 1e300}}, *d["channels"][1:]]}), 2),
    Case("28.4 recovery", "gamma2 a 400-digit integer", _raw_file(base_recovery, lambda t: re.sub(
        r'"gamma2": [0-9.e+-]+', '"gamma2": 1' + "0" * 400, t, count=1)), 2),
    Case("28.4 recovery", "channels an object", _file(base_recovery, lambda d: d | {"channels": {"d_dot": 1}}), 2),
    Case("28.4 recovery", "duplicate key gains", _raw_file(base_recovery, lambda t: t.replace(
        '"gains": {', '"gains": {"d_dot": 1e-9, "yr_dot": 1e-9}, "gains": {', 1)), 2),
    Case("28.4 recovery", "unedited recovery certificate still verifies", _file(base_recovery, lambda d: d,
                                                                                  reseal=False), 0, "verdict"),
]


# ----------------------------------------------------------------------------- the table


def _describe(rc, out: str, err: str, case: Case) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if "Traceback" in err:
        last = lines[-1] if lines else ""
        return f"traceback ({len(lines)} lines): {last[:70]}"
    if "MemoryError" in err or rc in (-9, 137):
        return "out of memory"
    head = f"exit {rc}"
    if case.kind == "json":
        try:
            obj = json.loads(out)
            missing = [k for k in case.keys if k not in obj]
            return head + (f", one JSON object lacking {missing}" if missing else ", one JSON object")
        except ValueError:
            return head + f", stdout not one JSON object ({len(out.splitlines())} lines)"
    if case.kind == "clean":
        raw = [ln for ln in out.splitlines() if not ln.isprintable()]
        return head + (f", {len(raw)} stdout line(s) with raw control characters: {raw[0][:50]!r}" if raw
                       else ", stdout printable")
    if case.kind == "verdict" or rc in (0, 1):
        verdict = next((ln for ln in out.splitlines() if ln.startswith("verified")), "")
        reason = next((ln[16:] for ln in out.splitlines() if ln.startswith("reason")), "")
        extra = "; ".join(x for x in (" ".join(verdict.split()), reason[:70], lines[0][:70] if lines else "") if x)
        return f"{head}: {extra}" if extra else head
    return f"{head}, {len(lines)} line(s): {lines[0][:90] if lines else ''}"


def run_case(case: Case, timeout: float = 60.0, memory: int = 6 << 30) -> str:
    """What ``case`` does in a subprocess of the current interpreter and PYTHONPATH."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = case.build(Work(Path(tmp)))
        cmd = [sys.executable, "-c", argv[1]] if argv[0] == "python" else [sys.executable, "-m", "dobcert",
                                                                          *map(str, argv)]

        def limit():
            import resource
            resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp, env=env,
                               preexec_fn=limit, errors="backslashreplace")
        except subprocess.TimeoutExpired:
            return f"hangs (killed after {timeout:g} s)"
        return _describe(r.returncode, r.stdout, r.stderr, case)


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", help="run only cases whose class or name contains one of these (comma-separated)")
    p.add_argument("--timeout", type=float, default=60.0)
    args = p.parse_args(argv)
    print(f"dobcert from {Path(dobcert.__file__).parent.parent}\n")
    print("| class | input | outcome |\n|---|---|---|")
    for case in CASES + CASES_28 + RECOVERY_CASES:
        if args.only and not any(w in f"{case.bullet} {case.name}" for w in args.only.split(",")):
            continue
        outcome = run_case(case, timeout=args.timeout).replace("|", "\\|")
        print(f"| {case.bullet} | {case.name} | {outcome} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
