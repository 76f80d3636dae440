"""Confidence intervals: the percentile bootstrap and the evaluation's median-centred form.

:func:`bootstrap_ci` is the plain percentile bootstrap of a mean or of any statistic of
resampled indices (:func:`paper_repro.metrics.sets.bootstrap_point_set_metrics` uses it on
precomputed Chamfer matrices). The evaluation reports every interval **shifted so that the
replicates' median sits on the estimate** (:func:`centred_interval`,
:func:`centred_bootstrap_interval`, :func:`per_sample_interval`): resamples with repeated
shapes bias MMD up and COV down, and an absolute value (the spectral error) biases a statistic
up, so an unshifted interval can miss its own estimate. These return plain dicts, the form
stored in ``evaluation.json``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

__all__ = [
    "ConfidenceInterval",
    "bootstrap_ci",
    "centred_interval",
    "centred_bootstrap_interval",
    "per_sample_interval",
]

#: No clipping: the bounds of a statistic without a natural range.
UNBOUNDED = (-math.inf, math.inf)


@dataclass(frozen=True)
class ConfidenceInterval:
    """A point estimate with a percentile bootstrap interval.

    Attributes
    ----------
    estimate : the statistic on the original data
    low, high : the ``alpha / 2`` and ``1 - alpha / 2`` quantiles of the bootstrap replicates
    std : standard deviation of the replicates (bootstrap standard error)
    alpha, n_boot : the interval's level and the number of replicates
    """

    estimate: float
    low: float
    high: float
    std: float
    alpha: float
    n_boot: int


def bootstrap_ci(statistic, sizes: Sequence[int] | None = None, n_boot: int = 1000,
                 seed: int = 0, alpha: float = 0.05) -> ConfidenceInterval:
    """Percentile bootstrap confidence interval.

    Parameters
    ----------
    statistic : (n,) array or callable
        An array: the interval is for its mean, resampling its entries. A callable
        ``statistic(*indices) -> float``: called once with ``np.arange(s)`` for every ``s``
        in ``sizes`` (the estimate), then ``n_boot`` times with indices drawn with
        replacement, independently for each size. For MMD/COV/1-NNA the indices are those of
        the generated and the reference sets (``sizes=(N, M)``) and the callable re-evaluates
        on precomputed distance matrices, as :func:`bootstrap_point_set_metrics` does.
    sizes : sequence of int
        Required with a callable.
    n_boot : int
        Number of bootstrap replicates.
    seed : int
        Seed of the resampling; equal seeds and sizes give equal resamples.
    alpha : float
        ``1 - alpha`` is the interval's coverage.

    Returns
    -------
    ConfidenceInterval
    """
    if not callable(statistic):
        values = np.asarray(statistic, dtype=np.float64).ravel()
        return bootstrap_ci(lambda idx: float(values[idx].mean()), (len(values),),
                            n_boot=n_boot, seed=seed, alpha=alpha)
    if sizes is None:
        raise ValueError("bootstrap_ci needs `sizes` with a callable statistic")
    rng = np.random.default_rng(seed)
    estimate = float(statistic(*(np.arange(s) for s in sizes)))
    reps = np.array([statistic(*(rng.integers(0, s, size=s) for s in sizes))
                     for _ in range(n_boot)], dtype=np.float64)
    low, high = np.quantile(reps, [alpha / 2, 1 - alpha / 2])
    return ConfidenceInterval(estimate=estimate, low=float(low), high=float(high),
                              std=float(reps.std(ddof=1)), alpha=alpha, n_boot=n_boot)


def centred_interval(estimate: float, low: float, high: float, std: float, median: float,
                     sizes: Sequence[int], bounds: tuple[float, float] = UNBOUNDED) -> dict:
    """A percentile interval shifted so that the replicates' median sits on the estimate.

    Parameters
    ----------
    estimate, low, high, std : the statistic and its percentile interval and bootstrap
        standard error (as :class:`ConfidenceInterval`).
    median : median of the bootstrap replicates.
    sizes : numbers resampled: ``(n,)`` samples, or ``(n, n_reference)``.
    bounds : the statistic's range; the shifted ends are clipped to it, and never cross the
        estimate.

    Returns
    -------
    dict ``estimate``, ``low``, ``high``, ``std`` (floats), ``n`` and, for two sizes,
    ``n_reference`` (ints): one interval as ``evaluation.json`` stores it.
    """
    shift = estimate - median
    lo, hi = bounds
    out = {
        "estimate": float(estimate),
        "low": float(min(max(low + shift, lo), estimate)),
        "high": float(max(min(high + shift, hi), estimate)),
        "std": float(std),
        "n": int(sizes[0]),
    }
    if len(sizes) > 1:
        out["n_reference"] = int(sizes[1])
    return out


def centred_bootstrap_interval(statistic: Callable[..., float], sizes: Sequence[int], n_boot: int,
                               seed: int, bounds: tuple[float, float] = UNBOUNDED,
                               alpha: float = 0.05) -> dict | None:
    """:func:`bootstrap_ci` of ``statistic(*indices)``, median-centred (:func:`centred_interval`).

    Returns None when the statistic on the original data is not finite (e.g. a spectral error
    without a resolved band): n/a rather than a NaN interval.
    """
    values: list[float] = []

    def record(*idx):
        v = float(statistic(*idx))
        values.append(v)
        return v

    if not math.isfinite(float(statistic(*(np.arange(s) for s in sizes)))):
        return None
    ci = bootstrap_ci(record, sizes, n_boot=n_boot, seed=seed, alpha=alpha)
    reps = np.asarray(values[1:])  # the first call is the estimate
    return centred_interval(ci.estimate, ci.low, ci.high, ci.std, float(np.median(reps)), sizes, bounds)


def per_sample_interval(values, n_boot: int, seed: int, bounds: tuple[float, float] = UNBOUNDED,
                        reduce: Callable[[np.ndarray], float] = np.mean) -> dict | None:
    """Median-centred interval of ``reduce`` (the mean, or e.g. ``np.median``) of per-sample
    ``values``, resampling the samples; non-finite entries are left out.

    Parameters
    ----------
    values : (n,) float array, one value per sample (NaN: no value, e.g. no surface).

    Returns
    -------
    dict as :func:`centred_interval`, or None when no value is finite.
    """
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    if len(values) == 0:
        return None
    return centred_bootstrap_interval(lambda idx: reduce(values[idx]), (len(values),), n_boot, seed, bounds)
