"""What made an output: the git revision of the code and the resolved configuration.

Saved beside every checkpoint, dataset, sample set, evaluation and figure. Kept apart from
:mod:`paper_repro.paths` (which only names places): provenance *describes* outputs, and it
never decides their identity (a dataset's identity is what its data is, see
the "Identity" section of :mod:`paper_repro.data.build`).
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any, Mapping

import yaml

from .config import Profile, profile_to_dict
from .io import atomic_write_text
from .paths import FIGURES_DIR, REPO_ROOT, RESULTS_DIR

__all__ = ["git_revision", "write_config"]


def git_revision() -> str:
    """The repository's current commit (with ``+dirty`` when tracked files have changes), or
    ``"unknown"`` outside a git checkout.

    Changes under ``figures/`` and ``results/`` do not count: they are this code's outputs,
    and ``make figures`` rewrites them as it goes, so counting them would mark every figure
    after the first as made by a dirty tree.
    """
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
             *(f":(exclude){d.relative_to(REPO_ROOT)}" for d in (FIGURES_DIR, RESULTS_DIR))], cwd=REPO_ROOT,
            capture_output=True, text=True, timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev + ("+dirty" if dirty else "")


def write_config(path: str | Path, profile: Profile, header: Mapping[str, Any]) -> None:
    """Write the resolved ``profile`` as YAML to ``path`` (atomically), preceded by ``header``
    (e.g. kind, class, git revision, seed) as ``# key: value`` comment lines."""
    comments = "".join(f"# {k}: {v}\n" for k, v in header.items())
    atomic_write_text(path, comments + yaml.safe_dump(profile_to_dict(profile), sort_keys=False))
