"""The checkpoint of a map or sweep run: JSON lines, refused before anything is written.

A checkpoint is a header naming the run, then one record per finished job
(:mod:`dobcert.search.jobs`). :meth:`Checkpoint.open` decides, before any work starts
and before a single byte is written, whether the file may be used:

* a path that does not exist is created (exclusively) with the header, which also proves
  that its directory is writable;
* an existing file must be a regular file (not a directory, FIFO or device) whose first
  line is a dobcert checkpoint header for this very run; anything else (a text file, a
  certificate, a binary file, the checkpoint of another run) is refused with one line,
  and the file is left exactly as it was (bytes and modification time);
* an existing checkpoint must open for appending, checked by opening it.

Nothing is ever truncated or rewritten: a last line cut off by an interrupted write is
ignored when reading and closed by a newline before the next record is appended; a line
that is not JSON is skipped. Which records are trusted is the job module's business
(:func:`dobcert.search.records.review`); this module only reads and appends lines.

Examples
--------
>>> import tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "run.jsonl"
>>> with Checkpoint(path, "map", ["k1", "k2"]) as ck:
...     ck.records
...     ck.append({"key": "k1", "x": 1})
{}
>>> with Checkpoint(path, "map", ["k1", "k2"]) as ck:
...     sorted(ck.records)
['k1']
>>> _ = path.with_name("notes.txt").write_text("my notes")
>>> Checkpoint(path.with_name("notes.txt"), "map", ["k1"]).open()
Traceback (most recent call last):
...
dobcert.search.checkpoints.CheckpointError: ...notes.txt: not a dobcert checkpoint (left untouched); ...
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import stat
from pathlib import Path
from typing import Sequence

from dobcert.core.exceptions import DobcertError
from dobcert.core.log import get_logger
from dobcert.core.serial import jsonable

__all__ = ["Checkpoint", "CheckpointError", "CHECKPOINT_FORMAT", "HEADER_LIMIT"]

CHECKPOINT_FORMAT = "dobcert-checkpoint/1"
#: Bytes read to find the header line of an existing file (a header is about 150 bytes).
HEADER_LIMIT = 4096

_log = get_logger(__name__)


class CheckpointError(DobcertError):
    """A checkpoint file cannot be used: another run's, not a checkpoint, or not writable."""


def _why(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


class Checkpoint:
    """JSON lines: a header naming the run, then one record per finished job.

    The run is identified by the SHA-256 of its command and its job keys, so resuming with
    other flags, another config or another τ_q range is refused (:class:`CheckpointError`).
    Use :meth:`open` (or ``with``) before the work starts; :attr:`records` then holds every
    record read back, by key, in file order (a key may have several: a re-run appends).
    """

    def __init__(self, path, command: str, keys: Sequence[str]):
        self.path = Path(path)
        self.command = command
        self.run_id = hashlib.sha256(json.dumps([command, sorted(keys)]).encode()).hexdigest()
        self._keys = set(keys)
        self._fd: int | None = None
        self._needs_newline = False
        self.records: dict[str, list[dict]] = {}
        self.skipped = 0

    def _header(self) -> dict:
        return {"format": CHECKPOINT_FORMAT, "command": self.command, "run": self.run_id, "jobs": len(self._keys)}

    def _refuse(self, what: str, fix: str = "choose another --checkpoint file") -> CheckpointError:
        return CheckpointError(f"{self.path}: {what}; {fix}")

    def open(self) -> "Checkpoint":
        """Check the file and open it for appending; read its records. Writes only a new file's header."""
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            self._create()
            return self
        except OSError as exc:
            raise self._refuse(f"cannot be used as a checkpoint ({_why(exc)})") from exc
        if not stat.S_ISREG(st.st_mode):
            kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
            raise self._refuse(f"is {kind}", "give --checkpoint a file path")
        if st.st_size == 0:  # an empty file holds nothing to lose: it becomes the checkpoint
            self._open_append()
            self._write(self._header())
            return self
        head = self._read(HEADER_LIMIT)
        try:
            header = json.loads(head[: head.index(b"\n")].decode("utf-8"))
        except (ValueError, UnicodeDecodeError):
            header = None
        if not isinstance(header, dict) or header.get("format") != CHECKPOINT_FORMAT:
            raise self._refuse("not a dobcert checkpoint (left untouched)")
        if header.get("run") != self.run_id:
            raise self._refuse(f"was written for another run ({str(header.get('command'))[:20]}, "
                               f"{str(header.get('jobs'))[:20]} jobs; left untouched)",
                               "use the same command to resume, or another file")
        self._open_append()
        self._load(self._read(None))
        return self

    def _create(self) -> None:
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND, 0o644)
        except OSError as exc:
            fix = ("the path is a dangling symbolic link; give --checkpoint a file path"
                   if exc.errno == errno.EEXIST else "choose a --checkpoint path in a writable directory")
            raise self._refuse(f"cannot be created ({_why(exc)})", fix) from exc
        self._write(self._header())

    def _open_append(self) -> None:
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        except OSError as exc:
            raise self._refuse(f"cannot be appended to ({_why(exc)})",
                               "make it writable or choose another --checkpoint file") from exc

    def _read(self, limit: int | None) -> bytes:
        try:
            with open(self.path, "rb") as fh:
                return fh.read() if limit is None else fh.read(limit)
        except OSError as exc:
            raise self._refuse(f"cannot be read ({_why(exc)})") from exc

    def _load(self, raw: bytes) -> None:
        lines = raw.split(b"\n")
        self._needs_newline = lines[-1] != b""  # an interrupted write: closed before the next record
        for line in lines[1:-1]:
            try:
                rec = json.loads(line.decode("utf-8"))
            except (ValueError, UnicodeDecodeError, RecursionError):
                self.skipped += 1
                continue
            if isinstance(rec, dict) and isinstance(rec.get("key"), str) and rec["key"] in self._keys:
                self.records.setdefault(rec["key"], []).append(rec)
            else:
                self.skipped += 1
        if self.skipped or self._needs_newline:
            _log.warning("%s: %d line(s) skipped (not a record of this run), last line %s", self.path, self.skipped,
                         "incomplete" if self._needs_newline else "complete")

    def opened(self) -> "Checkpoint":
        """This checkpoint, opened (:meth:`open`) if it is not yet."""
        return self if self._fd is not None else self.open()

    def load(self) -> dict:
        """Open if needed, and return the last record of each key (the older API)."""
        return {k: v[-1] for k, v in self.opened().records.items()}

    def _write(self, obj: dict) -> None:
        line = json.dumps(jsonable(obj), separators=(",", ":")) + "\n"
        data = (b"\n" if self._needs_newline else b"") + line.encode("utf-8")
        if self._fd is None:
            raise CheckpointError(f"{self.path}: not open; call Checkpoint.open() first")
        try:
            while data:
                data = data[os.write(self._fd, data):]
            os.fsync(self._fd)
        except OSError as exc:
            raise self._refuse(f"a record could not be appended ({_why(exc)})",
                               "free space or choose another --checkpoint file, then resume") from exc
        self._needs_newline = False

    def append(self, record: dict) -> None:
        """Append one record, written and fsynced before returning."""
        self._write(record)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "Checkpoint":
        return self.opened()

    def __exit__(self, *exc) -> None:
        self.close()
