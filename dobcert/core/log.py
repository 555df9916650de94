"""The ``dobcert`` logger and the installed version.

The package logs to the ``dobcert`` logger (and its children, one per module), which
carries a :class:`logging.NullHandler`, as a library should: nothing is printed unless
the application configures logging. Solver fallbacks, retries and skipped cells are
logged at INFO, recoverable oddities at WARNING.

The version has one source, the installed package metadata (set in ``pyproject.toml``).

Examples
--------
>>> import logging
>>> get_logger("dobcert.lmi.solvers").name
'dobcert.lmi.solvers'
>>> any(isinstance(h, logging.NullHandler) for h in logging.getLogger("dobcert").handlers)
True
"""

from __future__ import annotations

import logging

__all__ = ["get_logger", "version", "LOGGER_NAME"]

LOGGER_NAME = "dobcert"
logging.getLogger(LOGGER_NAME).addHandler(logging.NullHandler())


def get_logger(name: str = LOGGER_NAME) -> logging.Logger:
    """The logger ``name``, a child of ``dobcert`` (pass ``__name__``)."""
    if name != LOGGER_NAME and not name.startswith(LOGGER_NAME + "."):
        name = f"{LOGGER_NAME}.{name}"
    return logging.getLogger(name)


def version() -> str:
    """The installed version of dobcert, from its package metadata."""
    from importlib import metadata  # here, not at import: it costs the command line's start-up ~30 ms

    try:
        return metadata.version("dobcert")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare source tree
        return "0+unknown"
