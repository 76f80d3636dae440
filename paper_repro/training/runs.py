"""The run folder: what it holds, who may write it, when a run may start, and its log.

Files of a run folder (names from :mod:`paper_repro.paths`): ``checkpoint.pt`` (the full
resumable state, :mod:`paper_repro.training.checkpoint`), ``generator.pt`` (exported
inference weights), ``config.yaml`` (the resolved profile with the run's provenance as
comments, loadable with :func:`~paper_repro.config.load_profile`), ``log.csv``
(:data:`LOG_COLUMNS`), ``.lock`` while a run writes and, with TensorBoard installed,
``tensorboard/``.

Rules (:func:`check_run_start`), so that nothing trained is lost by a slip of the hand:

- ``resume``: the folder must hold ``checkpoint.pt``; a missing folder (a mistyped ``--out``)
  or a folder without a checkpoint is a :class:`NothingToResumeError` naming it.
- a new run: the folder must not hold a run (:data:`RUN_FILES`), unless ``overwrite``; else
  a :class:`RunExistsError`. A trained ``generator.pt`` or a ``log.csv`` is never replaced
  silently.
- one writer: the folder's lock (:func:`paper_repro.locks.folder_lock`) is held for the whole
  run; a second run on the same folder fails at once, naming the holder's PID.
"""

from __future__ import annotations

import contextlib
import csv
import os
from pathlib import Path
from typing import Iterator

from tqdm.auto import tqdm

from ..errors import ReproError
from ..io import atomic_write_text
from ..locks import folder_lock
from ..paths import CHECKPOINT_NAME, LOG_NAME, TENSORBOARD_DIRNAME, WEIGHTS_NAME
from .gan import StepStats

__all__ = [
    "LOG_COLUMNS",
    "RUN_FILES",
    "RunExistsError",
    "NothingToResumeError",
    "check_run_start",
    "run_folder_lock",
    "RunLog",
]

LOG_COLUMNS = ("step", "loss_d", "loss_g", "loss_l1", "d_acc", "d_skipped", "skip_rate", "seconds")
#: A folder holding any of these holds a run, which only ``resume`` or ``overwrite`` may touch.
RUN_FILES = (CHECKPOINT_NAME, WEIGHTS_NAME, LOG_NAME)


class RunExistsError(ReproError, FileExistsError):
    """A new run was asked for in a folder that holds one (neither resume nor overwrite)."""


class NothingToResumeError(ReproError, FileNotFoundError):
    """``resume`` was asked for, but the folder holds no checkpoint (or does not exist)."""


def check_run_start(out_dir: str | os.PathLike, *, resume: bool, overwrite: bool) -> None:
    """Refuse to start a run in ``out_dir`` where it would lose work (see the module rules).

    Reads only; creates nothing.

    Raises
    ------
    NothingToResumeError
        ``resume`` and ``out_dir`` holds no ``checkpoint.pt``.
    RunExistsError
        not ``resume``, not ``overwrite``, and ``out_dir`` holds one of :data:`RUN_FILES`.
    """
    out_dir = Path(out_dir)
    if resume:
        if not (out_dir / CHECKPOINT_NAME).is_file():
            where = "the folder does not exist" if not out_dir.exists() else f"it holds no {CHECKPOINT_NAME}"
            raise NothingToResumeError(
                f"run folder {out_dir}: nothing to resume, {where}; check --out, or leave out --resume "
                f"to start a new run"
            )
        return
    found = [name for name in RUN_FILES if (out_dir / name).exists()]
    if found and not overwrite:
        raise RunExistsError(
            f"run folder {out_dir} holds a run ({', '.join(found)}): pass resume=True (--resume) to continue "
            f"it, or overwrite=True (--overwrite) to start afresh"
        )


@contextlib.contextmanager
def run_folder_lock(out_dir: str | os.PathLike, *, resume: bool, overwrite: bool, hold: bool = True
                    ) -> Iterator[None]:
    """Hold ``out_dir``'s lock (creating the folder) and check, under it, that the run may start.

    ``hold=False`` (ranks other than 0, which write nothing) only yields.

    Raises
    ------
    paper_repro.locks.FolderLockedError
        another live process writes into ``out_dir``.
    paper_repro.locks.OutputFolderError
        ``out_dir`` cannot be created or written.
    NothingToResumeError, RunExistsError
        as :func:`check_run_start`.
    """
    if not hold:
        yield
        return
    with folder_lock(out_dir, what="run folder"):
        # Checked again now that no other writer can change the folder under us.
        check_run_start(out_dir, resume=resume, overwrite=overwrite)
        yield


class RunLog:
    """``log.csv`` (line-buffered; rows after ``start_step`` from a killed run are dropped
    on resume), optional TensorBoard, and a tqdm bar. Inert on ranks other than 0."""

    def __init__(self, out_dir: Path, start_step: int, total: int, desc: str, *, enabled: bool,
                 progress: bool) -> None:
        self._fh = None
        self._writer = None
        self._tb = None
        self._bar = tqdm(total=total, initial=start_step, desc=desc, disable=not (enabled and progress),
                         dynamic_ncols=True)
        if not enabled:
            return
        path = out_dir / LOG_NAME
        kept = self._rows_through(path, start_step)
        atomic_write_text(path, "".join(",".join(r) + "\n" for r in [list(LOG_COLUMNS), *kept]))
        self._fh = open(path, "a", buffering=1, newline="")
        self._writer = csv.writer(self._fh, lineterminator="\n")
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            return
        self._tb = SummaryWriter(str(out_dir / TENSORBOARD_DIRNAME), purge_step=start_step + 1)

    @staticmethod
    def _rows_through(path: Path, step: int) -> list[list[str]]:
        if not path.is_file():
            return []
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
        return [r for r in rows[1:] if r and r[0].isdigit() and int(r[0]) <= step]

    def write(self, stats: StepStats) -> None:
        self._bar.set_postfix(d=f"{stats.loss_d:.3f}", g=f"{stats.loss_g:.3f}", acc=f"{stats.d_acc:.2f}",
                              skip=f"{stats.skip_rate:.2f}", refresh=False)
        if self._writer is not None:
            self._writer.writerow(stats.row())
        if self._tb is not None:
            for name in LOG_COLUMNS[1:-1]:
                self._tb.add_scalar(f"train/{name}", float(getattr(stats, name)), stats.step)

    def advance(self) -> None:
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()
        if self._fh is not None:
            self._fh.close()
        if self._tb is not None:
            self._tb.close()

