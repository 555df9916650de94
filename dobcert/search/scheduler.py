"""The Dask scheduler address: read strictly, then reached within a timeout, before any job.

:func:`parse_address` accepts what ``dask scheduler`` prints, ``tcp://HOST:PORT`` (or
``HOST:PORT``, which Dask reads as TCP; an IPv6 host in brackets), and refuses anything
else in one line naming where the text came from (``--scheduler`` or
``$DOBCERT_SCHEDULER``): a bare word, another scheme (``http://``, ``inproc://``, which
only exists inside one process, ``tls://``, which needs certificates the command line does
not take, ``ucx://`` and the like, which need packages of their own), an unclosed IPv6
bracket, a missing or out-of-range port, a path, a query. That is
:class:`dobcert.core.exceptions.ModelError`: exit status 2.

:func:`probe` then opens one TCP connection itself, with a timeout, before
``distributed.Client`` is trusted with it. A Dask scheduler speaks first: on accepting a
connection it writes its handshake, one message of a few hundred bytes preceded by its
length as an 8-byte integer (``distributed.comm.tcp``). So the probe refuses a host that
does not resolve, a refused or unroutable connection, a server that stays silent for the
timeout (an HTTP server waits for a request), and a server whose first 8 bytes announce
more than :data:`GREETING_LIMIT` (garbage bytes or a "huge frame", which Dask would try
to allocate: exabytes). Each is :class:`SchedulerUnavailable`, exit status 3, with the
address and what was tried. A server that passes the probe but then fails the real
handshake is refused the same way by the caller (:class:`~dobcert.search.executors.DaskExecutor`).

Examples
--------
>>> parse_address("127.0.0.1:8786")
'tcp://127.0.0.1:8786'
>>> parse_address("http://127.0.0.1:8787")
Traceback (most recent call last):
...
dobcert.core.exceptions.ModelError: --scheduler: 'http://127.0.0.1:8787' is not a Dask scheduler address (http:// ...
"""

from __future__ import annotations

import socket
import sys
import time
from urllib.parse import urlsplit

from dobcert.core.exceptions import DobcertError, ModelError

__all__ = ["SchedulerUnavailable", "parse_address", "probe", "GREETING_LIMIT", "DASK_SCHEMES"]

#: Largest first message accepted from a scheduler (its handshake is well under 1 kB).
GREETING_LIMIT = 1 << 16
#: Schemes Dask knows but this command line cannot use, and why.
DASK_SCHEMES = {"tls": "needs TLS certificates, which the command line does not take",
                "inproc": "only reaches a scheduler inside the same process",
                "ucx": "needs the ucx package", "ucxx": "needs the ucxx package",
                "ws": "needs the websocket extra", "wss": "needs the websocket extra and TLS certificates"}
_FIX = "give the tcp://HOST:PORT that `dask scheduler` prints"


class SchedulerUnavailable(DobcertError, ConnectionError):
    """The scheduler cannot be reached, is not a Dask scheduler, or has no worker (exit status 3)."""

    exit_status = 3


def parse_address(text: object, where: str = "--scheduler") -> str:
    """``tcp://HOST:PORT`` from ``text``, or a :class:`ModelError` naming ``where`` and the fix."""
    if not isinstance(text, str):
        raise ModelError(where, f"must be an address such as tcp://127.0.0.1:8786, got {type(text).__name__}")
    raw = text.strip()
    shown = repr(raw[:80])
    if not raw or not raw.isprintable() or len(raw) > 512:
        raise ModelError(where, f"{shown} is not an address; {_FIX}")
    scheme = raw.split("://", 1)[0].lower() if "://" in raw else ""
    if scheme and scheme != "tcp":
        why = DASK_SCHEMES.get(scheme, f"{scheme}:// is not served by Dask")
        raise ModelError(where, f"{shown} is not a Dask scheduler address ({why}); {_FIX}")
    try:
        parts = urlsplit(raw if scheme else f"tcp://{raw}")
        host, port = parts.hostname, parts.port
    except ValueError as exc:  # an unclosed IPv6 bracket, a port that is not a number or out of range
        raise ModelError(where, f"{shown} is not an address ({exc}); {_FIX}") from None
    if not host or port is None or parts.path not in ("", "/") or parts.query or parts.fragment or parts.username:
        raise ModelError(where, f"{shown} is not an address (it needs a host and a port, and nothing else); {_FIX}")
    if port == 0:
        raise ModelError(where, f"{shown}: port 0 is not a port a scheduler listens on; {_FIX}")
    return f"tcp://[{host}]:{port}" if ":" in host else f"tcp://{host}:{port}"


def _host_port(address: str) -> tuple[str, int]:
    parts = urlsplit(parse_address(address))
    return str(parts.hostname), int(parts.port or 0)


def _recv_exactly(sock: socket.socket, n: int, deadline: float) -> bytes:
    data = b""
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise socket.timeout("timed out")
        sock.settimeout(left)
        chunk = sock.recv(min(n - len(data), 65536))
        if not chunk:
            raise ConnectionResetError("the server closed the connection")
        data += chunk
    return data


def probe(address: str, timeout: float) -> None:
    """Connect to ``address`` (from :func:`parse_address`) and read the scheduler's greeting.

    Raises
    ------
    SchedulerUnavailable
        With the address and what was tried, if no Dask scheduler greets within ``timeout``.
    """
    host, port = _host_port(address)
    tried = f"tried a TCP connection to {host} port {port} with a {timeout:g} s timeout"
    try:
        socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise SchedulerUnavailable(f"scheduler {address}: the host does not resolve ({exc}); {tried}") from None
    deadline = time.monotonic() + timeout
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        what = "no answer" if isinstance(exc, socket.timeout) else (exc.strerror or type(exc).__name__)
        raise SchedulerUnavailable(f"scheduler {address}: cannot connect ({what}); {tried}; "
                                   "is `dask scheduler` running there?") from None
    with sock:
        try:
            size = int.from_bytes(_recv_exactly(sock, 8, deadline), sys.byteorder)
            if not 0 < size <= GREETING_LIMIT:
                raise SchedulerUnavailable(f"scheduler {address}: the server's first message announces {size} bytes, "
                                           f"not a Dask handshake (at most {GREETING_LIMIT}); {tried}: "
                                           "it is not a Dask scheduler")
            _recv_exactly(sock, size, deadline)
        except SchedulerUnavailable:
            raise
        except socket.timeout:
            raise SchedulerUnavailable(f"scheduler {address}: connected, but the server sent no Dask greeting "
                                       f"within {timeout:g} s; {tried}: it is not a Dask scheduler") from None
        except OSError as exc:
            raise SchedulerUnavailable(f"scheduler {address}: the connection failed during the greeting "
                                       f"({exc.strerror or exc}); {tried}") from None
