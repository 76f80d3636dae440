"""The one base class of every error a user can cause (bad input, bad arguments, bad files).

The command line (:mod:`paper_repro.cli`) turns a :class:`ReproError` into a one-line message
and a non-zero exit status, without a traceback (``--debug`` shows it); anything else is a bug
or a fault of the environment and is reported as such. Each stage defines its own subclass
beside the code that raises it (``ConfigError`` in config, ``MeshError`` in geometry, ...),
so a library user can catch either the precise class or this one.
"""

from __future__ import annotations

import os

__all__ = ["BadDataError", "ReproError", "printable", "shorten"]


class ReproError(Exception):
    """Base class of the errors a user can cause and fix: the message names the file or
    argument and the problem.

    ``exit_status`` is the command line's exit status for it: 2, a bad argument (a value out
    of range, a file or folder that does not exist, a run that does not fit the command); the
    content of a file refused is a :class:`BadDataError`, 1.
    """

    exit_status = 2


class BadDataError(ReproError):
    """A file's content is refused: an unreadable or degenerate mesh, a corrupt or foreign
    checkpoint, an edited or damaged dataset. Exit status 1 (as a fault of the environment,
    which the message tells apart: "error" here, "environment error" there)."""

    exit_status = 1


def printable(name: str | os.PathLike) -> str:
    """A file name for a message or a JSON record: bytes that are not UTF-8 (which Python
    holds as surrogates) become ``\\xNN`` escapes, so printing or encoding it cannot fail."""
    return os.fsencode(name).decode("utf-8", errors="backslashreplace")


def shorten(text: str, limit: int = 200) -> str:
    """``text`` cut to at most ``limit`` characters (with ``...`` and the length), so that a
    message quoting a value from a file stays one readable line whatever the file holds."""
    text = str(text)
    return text if len(text) <= limit else f"{text[: limit - 30]}... ({len(text)} characters)"
