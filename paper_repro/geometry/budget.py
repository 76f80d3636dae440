"""A time budget for one :func:`~paper_repro.geometry.mesh_to_sdf` call, and what it saw.

:class:`Budget` is handed down the stages of the SDF (distance, winding, certificate, pairs,
split, classify, refine, distance to the pieces): each stage names itself on entry and the
long loops check the clock, so a mesh past ``max_seconds`` stops within one step of a loop
with :class:`SdfTooSlow`, which names the stage. It is not a :class:`MeshError`: the mesh is
not bad, only slow, and can be rebuilt with a larger budget or the ``"faces"`` mode of
:func:`~paper_repro.geometry.mesh_to_sdf`. The seconds per stage and the counts (pieces the
clipping made) stay on the budget for benches and progress lines.
"""

from __future__ import annotations

import time
from typing import Callable

from ..errors import ReproError

__all__ = ["Budget", "SdfTooSlow"]


class SdfTooSlow(ReproError):
    """A mesh's SDF ran past its time budget; ``stage`` names the step that was running."""

    def __init__(self, stage: str, seconds: float, max_seconds: float):
        super().__init__(f"too slow: past the budget of {max_seconds:g} s after {seconds:.1f} s, in stage "
                         f"'{stage}' (rebuild with a larger --max-seconds, or with --sdf-mode faces: paper-repro sdf "
                         "and paper-repro data)")
        self.stage, self.seconds, self.max_seconds = stage, seconds, max_seconds


class Budget:
    """Clock, stage and counts of one SDF computation.

    Parameters
    ----------
    max_seconds : float, optional
        Raise :class:`SdfTooSlow` at the first check past this many seconds from creation.
    progress : callable ``(stage: str, seconds: float) -> None``, optional
        Called on entering each stage (e.g. to print a line when a mesh takes long).

    Attributes: ``stages`` {stage: seconds spent}, ``counts`` {name: int} (``"pieces"``: the
    triangles the clipping made and classified), ``stage`` the current stage.
    """

    def __init__(self, max_seconds: float | None = None, progress: Callable[[str, float], None] | None = None):
        self.max_seconds, self.progress = max_seconds, progress
        self.start = self._since = time.perf_counter()
        self.stage_name = "start"
        self.stages: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def stage(self, name: str, check: bool = True) -> None:
        """Enter stage ``name`` (after checking the clock, unless ``check`` is False)."""
        now = time.perf_counter()
        self.stages[self.stage_name] = self.stages.get(self.stage_name, 0.0) + now - self._since
        if check:
            self.check()
        self.stage_name, self._since = name, now
        if self.progress is not None:
            self.progress(name, now - self.start)

    def check(self) -> None:
        """Raise :class:`SdfTooSlow` if past the budget."""
        if self.max_seconds is not None and self.elapsed() > self.max_seconds:
            raise SdfTooSlow(self.stage_name, self.elapsed(), self.max_seconds)

    def count(self, name: str, value: int) -> None:
        self.counts[name] = int(value)

    def finish(self) -> None:
        """Close the current stage's time (a finished field is never thrown away for its time)."""
        self.stage("done", check=False)
