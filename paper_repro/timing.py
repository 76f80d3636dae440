"""Wall-clock seconds per named step, accumulated: the one timer of the pipeline.

:class:`Timings` replaces pairs of ``time.perf_counter()`` calls: ``with timings("mesh"):``
adds the block's seconds to ``timings.seconds["mesh"]`` (also when the block raises, or leaves
a loop by ``continue``). The standard library has no accumulating timer; ``timeit`` repeats
one statement, which is not what a pipeline's report needs.
"""

from __future__ import annotations

import contextlib
import time
from typing import Iterator

__all__ = ["Timings"]


class Timings:
    """Seconds spent in each named step.

    Parameters
    ----------
    names : the steps, in report order, each starting at 0.0 (a step timed later that is not
        named here is appended).

    Example
    -------
    >>> t = Timings("load", "mesh")
    >>> with t("mesh"):
    ...     pass
    >>> list(t.seconds)
    ['load', 'mesh']
    """

    def __init__(self, *names: str) -> None:
        self.seconds: dict[str, float] = dict.fromkeys(names, 0.0)

    @contextlib.contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start
