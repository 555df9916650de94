"""Exceptions raised by dobcert.

Every exception subclasses a built-in, so callers may catch ``ValueError`` or
``RuntimeError`` without knowing dobcert (the pattern of python-control's
``control/exception.py``).

Examples
--------
>>> from dobcert.core.exceptions import ModelError
>>> issubclass(ModelError, ValueError)
True
"""

from __future__ import annotations

__all__ = [
    "DobcertError",
    "ModelError",
    "ConfigError",
    "ArgumentTypeError",
    "SolverFailure",
    "VerificationError",
]


class DobcertError(Exception):
    """Base class of every error dobcert raises on purpose."""


class ModelError(DobcertError, ValueError):
    """A loop description is invalid.

    Parameters
    ----------
    field : str
        The dotted name of the offending field, e.g. ``"plant.g"`` or
        ``"unmodeled.A"``. It is prefixed to the message.
    message : str
        What is wrong, and where possible how to fix it.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.reason = message
        super().__init__(f"{field}: {message}")


class ConfigError(ModelError):
    """A configuration file is invalid; names the file and the key."""

    def __init__(self, path: str, key: str, message: str):
        self.path = str(path)
        self.key = key
        self.reason = message
        self.field = key
        ValueError.__init__(self, f"{self.path}: {key}: {message}")


class ArgumentTypeError(DobcertError, TypeError):
    """A Python API argument has the wrong type (a string where a loop belongs, a bool as a
    number); names the argument, like :class:`ModelError`.

    >>> str(ArgumentTypeError("loop", "must be a DOBLoop, got str"))
    'loop: must be a DOBLoop, got str'
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.reason = message
        super().__init__(f"{field}: {message}")


class SolverFailure(DobcertError, RuntimeError):
    """A convex solver raised, or returned no usable solution."""


class VerificationError(DobcertError, RuntimeError):
    """A certificate cannot be verified at all (e.g. it does not match the loop)."""
