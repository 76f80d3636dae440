"""The one base class of every error a user can cause (bad input, bad arguments, bad files).

The command line (:mod:`paper_repro.cli`) turns a :class:`ReproError` into a one-line message
and a non-zero exit status, without a traceback (``--debug`` shows it); anything else is a bug
or a fault of the environment and is reported as such. Each stage defines its own subclass
beside the code that raises it (``ConfigError`` in config, ``MeshError`` in geometry, ...),
so a library user can catch either the precise class or this one.
"""

from __future__ import annotations

__all__ = ["ReproError"]


class ReproError(Exception):
    """Base class of the errors a user can cause and fix: the message names the file or
    argument and the problem."""
