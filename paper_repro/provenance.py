"""What made an output: the git revision of the code and the resolved configuration.

Saved beside every checkpoint, dataset, sample set, evaluation and figure. Kept apart from
:mod:`paper_repro.paths` (which only names places): provenance *describes* outputs, and it
never decides their identity (a dataset's identity is what its data is, see
the "Identity" section of :mod:`paper_repro.data.build`).
"""

from __future__ import annotations

import subprocess
import warnings
from pathlib import Path
from typing import Any, Mapping

import yaml

from .config import Profile, profile_to_dict
from .errors import ReproError
from .io import atomic_write_text
from .paths import FIGURES_DIR, REPO_ROOT, RESULTS_DIR, figures_dir

__all__ = ["DirtyTreeError", "DirtyTreeWarning", "changed_files", "git_revision", "committed_figures",
           "check_clean_for_figures", "write_config"]


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, check=True,
                          timeout=10).stdout


def changed_files() -> list[str] | None:
    """Tracked files with uncommitted changes (paths relative to the repository root), or None
    outside a git checkout.

    Changes under ``figures/`` and ``results/`` do not count: they are this code's outputs,
    and ``make figures`` rewrites them as it goes, so counting them would mark every figure
    after the first as made by a dirty tree. Untracked files do not count either.
    """
    try:
        status = _git("status", "--porcelain", "--untracked-files=no", "--", ".",
                      *(f":(exclude){d.relative_to(REPO_ROOT)}" for d in (FIGURES_DIR, RESULTS_DIR)))
    except (OSError, subprocess.SubprocessError):
        return None
    return [line[3:] for line in status.splitlines() if line.strip()]  # "XY path" lines


def git_revision() -> str:
    """The repository's current commit, with ``+dirty`` when tracked files have changes
    (:func:`changed_files`), or ``"unknown"`` outside a git checkout."""
    try:
        rev = _git("rev-parse", "HEAD").strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev + ("+dirty" if changed_files() else "")


class DirtyTreeError(ReproError):
    """Committed figures would be written from code that no commit holds."""


class DirtyTreeWarning(UserWarning):
    """A committed figure was written from code that no commit holds (its revision ends in ``+dirty``)."""


def committed_figures(folder: str | Path | None = None) -> bool:
    """Whether ``folder`` (default :func:`~paper_repro.paths.figures_dir`) is the repository's
    own ``figures/``, the reference figures that git holds."""
    folder = figures_dir() if folder is None else Path(folder)
    return folder.resolve() == FIGURES_DIR.resolve()


def check_clean_for_figures(folder: str | Path | None = None, *, warn: bool = False) -> None:
    """Refuse (or, with ``warn``, warn) when figures would go into the committed ``figures/``
    from a working tree with uncommitted changes (:func:`changed_files`): each figure records
    the revision it was made at, and ``<commit>+dirty`` names code that no commit holds.

    Raises
    ------
    DirtyTreeError
        naming the first changed files and the ways out (commit, or another figures folder).
    """
    changed = changed_files() if committed_figures(folder) else None
    if not changed:
        return
    shown = ", ".join(changed[:3]) + (f" and {len(changed) - 3} more" if len(changed) > 3 else "")
    message = (f"figures/ would record a revision no commit holds: tracked files have uncommitted changes ({shown}); "
               "commit them first, or write the figures elsewhere ($PAPER_REPRO_FIGURES or --figures-dir)")
    if warn:
        warnings.warn(message, DirtyTreeWarning, stacklevel=3)
    else:
        raise DirtyTreeError(message)


def write_config(path: str | Path, profile: Profile, header: Mapping[str, Any]) -> None:
    """Write the resolved ``profile`` as YAML to ``path`` (atomically), preceded by ``header``
    (e.g. kind, class, git revision, seed) as ``# key: value`` comment lines."""
    comments = "".join(f"# {k}: {v}\n" for k, v in header.items())
    atomic_write_text(path, comments + yaml.safe_dump(profile_to_dict(profile), sort_keys=False))
