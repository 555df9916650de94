"""Output files: checked before the work starts, then written whole or not at all.

Every file dobcert writes (a certificate, a figure) goes through :func:`write_atomic`:
the content is written to a temporary file beside the target and renamed over it, so
an interrupted or failed write (a full disk, ``/dev/full``) never leaves a half-written
file, and an existing file is replaced only by a complete one. :func:`output_problem`
says, before any solve, why a path cannot receive a file: a missing directory, a
directory, a FIFO or device (writing there would block or fail), a dangling symbolic
link or a link loop. ``/dev/null`` is accepted (discarding the output is legitimate)
and written to directly.

Examples
--------
>>> import os, tempfile
>>> d = tempfile.mkdtemp()
>>> output_problem(os.path.join(d, "no-such-dir", "c.json"))  # doctest: +ELLIPSIS
'its directory ... does not exist'
>>> output_problem(d)
'a directory; name a file inside it'
>>> path = write_atomic(os.path.join(d, "c.json"), lambda tmp: open(tmp, "w").write("{}"))
>>> open(path).read(), sorted(os.listdir(d))
('{}', ['c.json'])
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from pathlib import Path
from typing import Callable

__all__ = ["output_problem", "write_atomic"]


def _is_devnull(path: str) -> bool:
    try:
        return os.path.samefile(path, os.devnull)
    except OSError:
        return False


def output_problem(path) -> str | None:
    """Why ``path`` cannot receive an output file, or None if it can (``/dev/null`` can).

    Checked without opening anything (opening a FIFO for writing would block).
    """
    p = os.fspath(path)
    if not p:
        return "an empty path; name a file"
    if _is_devnull(p):
        return None
    try:
        st: os.stat_result | None = os.lstat(p)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        return exc.strerror or str(exc)
    if st is not None and stat.S_ISLNK(st.st_mode):
        try:
            st = os.stat(p)
        except FileNotFoundError:
            return "a dangling symbolic link (its target does not exist); remove it or name another file"
        except OSError as exc:  # ELOOP: a link loop
            return f"a symbolic link that cannot be followed ({exc.strerror or exc})"
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            return "a directory; name a file inside it"
        if not stat.S_ISREG(st.st_mode):
            return "not a regular file (a FIFO, socket or device); name a regular file"
    parent = os.path.dirname(os.path.realpath(p))
    if not os.path.isdir(parent):
        return f"its directory {parent} does not exist"
    if not os.access(parent, os.W_OK | os.X_OK) or (st is not None and not os.access(p, os.W_OK)):
        return "permission denied"
    return None


def write_atomic(path, write: Callable[[str], object]) -> Path:
    """Write a file whole: ``write(tmp)`` fills a temporary file beside ``path``, which is
    then renamed over ``path`` (through a symbolic link, its target is replaced).

    The temporary file keeps ``path``'s suffix (a figure's format is read from it). On any
    error the temporary file is removed and the error propagates; ``path`` is untouched.
    ``/dev/null`` is written to directly; any other existing target that is not a regular
    file is refused (a rename would replace the device node or FIFO itself).

    Raises
    ------
    OSError
        If the file cannot be written (a full disk, permissions, a missing directory, a
        target that is not a regular file).
    """
    p = os.fspath(path)
    if _is_devnull(p):
        write(os.devnull)
        return Path(p)
    real = os.path.realpath(p)
    folder, base = os.path.split(real)
    try:
        st = os.stat(real)
        if not stat.S_ISREG(st.st_mode):  # never rename over a directory, FIFO or device node
            raise OSError(errno.EINVAL, "not a regular file (a directory, FIFO or device)", p)
        mode = stat.S_IMODE(st.st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{base}.", suffix=Path(base).suffix)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, real)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return Path(p)
