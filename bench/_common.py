"""Helpers shared by the benchmark scripts (imported as ``from _common import ...``: each
script runs as ``python bench/<name>.py``, which puts this folder on ``sys.path``).

Nothing here runs when the file itself is executed.
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path
from typing import Any, Mapping

__all__ = ["machine", "write_json", "parse_with_quick"]


def machine() -> str:
    """The processor name for a report header (the architecture where the name is unknown)."""
    return platform.processor() or platform.machine()


def write_json(path: Path | None, obj: Any) -> None:
    """Write a benchmark's numbers to ``path`` (``--json``) as indented JSON; nothing when None.

    The parent folder is created; values JSON does not know (tuples in keys aside, e.g. a
    shape or a ``torch.dtype``) are written as ``str``.
    """
    if path is None:
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2, default=str) + "\n")


def parse_with_quick(parser: argparse.ArgumentParser, argv: list[str] | None, quick: Mapping[str, Any]):
    """Add ``--quick`` to ``parser`` and parse ``argv``.

    ``--quick`` runs every code path of the bench at a size of seconds, so that a bench that
    breaks fails CI (``tests/test_bench.py`` runs each one so); its numbers mean nothing.
    It sets the ``quick`` defaults (``dest`` names of the parser's options); options given on
    the command line still win.
    """
    shown = " ".join(f"--{k.replace('_', '-')} {v}" for k, v in quick.items() if not isinstance(v, bool))
    parser.add_argument("--quick", action="store_true",
                        help=f"seconds, not minutes, every path once, for CI; numbers mean nothing ({shown})")
    args = parser.parse_args(argv)
    if args.quick:
        parser.set_defaults(**quick)
        args = parser.parse_args(argv)
    return args
