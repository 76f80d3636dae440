"""Helpers shared by the benchmark scripts (imported as ``from _common import ...``: each
script runs as ``python bench/<name>.py``, which puts this folder on ``sys.path``).

Nothing here runs when the file itself is executed.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path
from typing import Any

__all__ = ["machine", "write_json"]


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
