"""Step 5: the truncated ``[-1, 1]`` field of the tanh generators, and back to world units.

Stored datasets keep raw distances; :func:`scale_sdf` is applied when training.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["scale_sdf", "unscale_sdf"]


def scale_sdf(sdf: Any, truncation: float) -> np.ndarray:
    """Truncate and scale a raw field into ``[-1, 1]``: ``clip(sdf / truncation, -1, 1)``.

    The generators end in tanh, so they are trained on this form; stored datasets keep raw
    distances and record ``truncation`` (world units, :attr:`DataConfig.truncation`).

    Parameters
    ----------
    sdf : array_like of float, any shape, world units
    truncation : float > 0, the distance mapped to +-1

    Returns
    -------
    float32 array of the same shape in ``[-1, 1]``.
    """
    if not truncation > 0:
        raise ValueError(f"truncation must be positive, got {truncation}")
    return np.clip(np.asarray(sdf, dtype=np.float32) / np.float32(truncation), -1.0, 1.0)


def unscale_sdf(field: Any, truncation: float) -> np.ndarray:
    """Back to world units: ``field * truncation`` (exact where ``|sdf| < truncation``).

    Returns a float32 array of the shape of ``field``.
    """
    if not truncation > 0:
        raise ValueError(f"truncation must be positive, got {truncation}")
    return np.asarray(field, dtype=np.float32) * np.float32(truncation)
