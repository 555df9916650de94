"""Text in and out: one-line safe messages, bounded reads of input files, short intervals.

Everything dobcert prints about a user's input (a key, a value, a path) goes through
:func:`safe`, so a key holding a newline or a terminal escape sequence cannot split a
message or drive the terminal. Every input file (a TOML config, a certificate) is read
through :func:`read_text`, which refuses anything that is not a regular file (a FIFO
would block forever, ``/dev/zero`` would never end), reads at most a stated number of
bytes, and decodes strict UTF-8 without NUL bytes.

Examples
--------
>>> safe("plant.g\\n\\x1b[31mred")
'plant.g\\\\n\\\\x1b[31mred'
>>> import tempfile, os
>>> path = os.path.join(tempfile.mkdtemp(), "a.toml")
>>> _ = open(path, "w").write("x = 1\\n")
>>> read_text(path, limit=100, what="config")
'x = 1\\n'
>>> format_intervals([(0.0538, 10.0), (20, 30)])
'[0.0538, 10] ∪ [20, 30]'
>>> format_intervals([])
'none'
>>> format_plant({"g": 4.0, "F1": [], "F2": [0.0, -0.041669999999999985], "G": []})
'g = 4, F2 = [0, -0.04167]'
"""

from __future__ import annotations

import os
import stat

from dobcert.core.exceptions import ConfigError

__all__ = ["format_intervals", "format_number", "format_plant", "safe", "read_text"]

#: Significant digits of a number in text output (JSON keeps full precision).
TEXT_DIGITS = 6

#: Longest piece of untrusted text quoted in a message (it is cut with "..." after this).
QUOTE_LIMIT = 200


def safe(text, limit: int | None = None) -> str:
    """One printable line: control and other non-printable characters escaped.

    Newlines become ``\\n``, ESC becomes ``\\x1b`` and so on (Python's ``repr`` escapes),
    so the result is one line and carries no terminal control sequence. With ``limit``,
    text longer than that is cut and ends in ``...``.
    """
    out = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))
    if limit is not None and len(out) > limit:
        out = out[: max(0, limit - 3)] + "..."
    return out


def read_text(path, *, limit: int, what: str) -> str:
    """The text of a regular file of at most ``limit`` bytes, strict UTF-8.

    Parameters
    ----------
    path : str or Path
    limit : int
        Largest accepted size in bytes; a larger file is refused without reading it all.
    what : str
        What the file should be ("config", "certificate"), for the messages.

    Raises
    ------
    ConfigError
        Naming the file: not found, not a regular file (directory, FIFO, device), larger
        than ``limit``, not UTF-8 (e.g. UTF-16 or binary), or holding NUL bytes.
    """
    name = safe(os.fspath(path), QUOTE_LIMIT)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise ConfigError(name, "file", f"cannot read the {what}: {exc.strerror or exc}") from exc
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(name, "file", f"not a regular file (a directory, FIFO or device); a {what} must be a file")
    if st.st_size > limit:
        raise ConfigError(name, "file", f"{st.st_size} bytes, larger than the {limit}-byte limit for a {what}")
    try:
        # O_NONBLOCK: if the path was swapped for a FIFO after the stat, open does not block
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise ConfigError(name, "file", f"not a regular file; a {what} must be a file")
            raw = fh.read(limit + 1)
    except OSError as exc:
        raise ConfigError(name, "file", f"cannot read the {what}: {exc.strerror or exc}") from exc
    if len(raw) > limit:
        raise ConfigError(name, "file", f"larger than the {limit}-byte limit for a {what}")
    if not raw.strip():
        raise ConfigError(name, "file", f"empty; a {what} cannot be empty")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        hint = " (it looks like UTF-16)" if raw[:2] in (b"\xff\xfe", b"\xfe\xff") else ""
        raise ConfigError(name, "file", f"not UTF-8 text{hint}: invalid byte at offset {exc.start}") from exc
    if "\x00" in text:
        raise ConfigError(name, "file", f"holds NUL bytes; a {what} is text, this looks binary")
    return text


def format_intervals(intervals, digits: int = 4) -> str:
    """Intervals as text, e.g. ``[0.0538, 10] ∪ [20, 30]``; ``none`` when empty."""
    if not intervals:
        return "none"
    return " ∪ ".join(f"[{lo:.{digits}g}, {hi:.{digits}g}]" for lo, hi in intervals)


def format_number(x, digits: int = TEXT_DIGITS) -> str:
    """A number in text output: ``digits`` significant digits, no float noise.

    Examples
    --------
    >>> format_number(-0.041669999999999985), format_number(0.0), format_number(1.25e-7)
    ('-0.04167', '0', '1.25e-07')
    """
    return f"{float(x) + 0.0:.{digits}g}"  # + 0.0 turns -0.0 into 0.0


def format_plant(plant, digits: int = TEXT_DIGITS) -> str:
    """A plant point (a mapping of g, F1, F2, G, or of parameter names) as ``g = 4, F2 = [0, -2]``.

    Empty vectors are left out; each number has ``digits`` significant digits.
    """
    parts = []
    for key, value in dict(plant).items():
        if isinstance(value, (list, tuple)) or bool(getattr(value, "ndim", False)):
            values = [float(v) for v in value]
            if not values:
                continue
            parts.append(f"{key} = [" + ", ".join(format_number(v, digits) for v in values) + "]")
        else:
            parts.append(f"{key} = {format_number(value, digits)}")
    return ", ".join(parts)
