"""Confidence intervals: ``scipy.stats.bootstrap`` with the BCa method, over resampled indices.

:func:`bootstrap_ci` is the one bootstrap of the project: an interval for the mean of an
array, or for any statistic of resampled indices (:func:`paper_repro.metrics.sets.
bootstrap_point_set_metrics` uses it on precomputed Chamfer matrices, resampling the generated
and the reference sets independently). The resampling and the interval are
``scipy.stats.bootstrap``'s; what is ours is the form (indices, so a statistic on distance
matrices can be resampled), the seeding and the degenerate cases (fewer than two values, or
replicates that are all equal: the interval is the estimate).

The method is **BCa** (bias-corrected and accelerated, :data:`METHOD`), chosen by coverage on
known distributions (``tests/test_metrics.py``: 300 data sets of 30 values each, 500
replicates, the share of 95 % intervals that hold the true value):

============  ===========  =========  ===========
method        normal mean  exp. mean  exp. median
============  ===========  =========  ===========
BCa           0.93         0.92       0.92
percentile    0.94         0.90       0.93
basic         0.93         0.89       0.86
============  ===========  =========  ===========

The basic interval misses the skewed median; BCa and the percentile interval are within
noise of each other (all undercover a little at 30 values), and BCa is the one of the two
that corrects a biased statistic: the resamples of a set metric hold about 63 % distinct
shapes, which biases MMD up and COV down, and an absolute value (the spectral error) is
skewed away from 0, which is why the evaluation's intervals used to be shifted onto the
replicates' median. That shift is not a standard interval and is gone. The interval's ends are
clipped to the statistic's range and, where BCa leaves the estimate outside (rare, for a very
skewed discrete statistic), widened to hold it.

:func:`centred_interval`, :func:`centred_bootstrap_interval` and :func:`per_sample_interval`
return plain dicts, the form stored in ``evaluation.json``; their names and parameters are
kept from the median-shift days so that callers did not change.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

__all__ = [
    "METHOD",
    "INTERVAL",
    "ConfidenceInterval",
    "bootstrap_ci",
    "centred_interval",
    "centred_bootstrap_interval",
    "per_sample_interval",
]

#: No clipping: the bounds of a statistic without a natural range.
UNBOUNDED = (-math.inf, math.inf)
#: The ``scipy.stats.bootstrap`` method of every interval (see the module docstring for why).
METHOD = "BCa"
#: How the intervals are made, in words (for a results file's settings).
INTERVAL = f"scipy.stats.bootstrap, method {METHOD}, resampling samples (and references) independently"


@dataclass(frozen=True)
class ConfidenceInterval:
    """A point estimate with a bootstrap interval.

    Attributes
    ----------
    estimate : the statistic on the original data
    low, high : the ends of the ``1 - alpha`` interval (:data:`METHOD`)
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
                 seed: int = 0, alpha: float = 0.05, *, method: str = METHOD,
                 vectorized: bool = False) -> ConfidenceInterval:
    """Bootstrap confidence interval by ``scipy.stats.bootstrap``.

    Parameters
    ----------
    statistic : (n,) array or callable
        An array: the interval is for its mean, resampling its entries. A callable
        ``statistic(*indices) -> float``: called with ``np.arange(s)`` for every ``s`` in
        ``sizes`` (the estimate), then with indices drawn with replacement, independently
        for each size (``n_boot`` times, plus ``sum(sizes)`` leave-one-out calls for BCa's
        acceleration). For MMD/COV/1-NNA the indices are those of the generated and the
        reference sets (``sizes=(N, M)``) and the callable re-evaluates on precomputed
        distance matrices, as :func:`bootstrap_point_set_metrics` does.
    sizes : sequence of int
        Required with a callable.
    n_boot : int
        Number of bootstrap replicates.
    seed : int
        Seed of the resampling; equal seeds and sizes give equal resamples.
    alpha : float
        ``1 - alpha`` is the interval's level (``alpha = 1``: both ends at the replicates'
        median, as a level-0 interval).
    method : ``"BCa"`` (:data:`METHOD`), ``"percentile"`` or ``"basic"``.
    vectorized : the callable takes index arrays of shape ``(..., s)`` (many resamples at once,
        one per leading index) and returns an array of their statistics; much faster for a
        numpy reduction (``lambda i: np.median(v[i], axis=-1)``).

    Returns
    -------
    ConfidenceInterval
        ``low == high == estimate`` and ``std == 0`` when a size is below 2 or every
        replicate is equal.
    """
    from scipy.stats import DegenerateDataWarning, bootstrap

    if not callable(statistic):
        values = np.asarray(statistic, dtype=np.float64).ravel()
        return bootstrap_ci(lambda idx: float(values[idx].mean()), (len(values),),
                            n_boot=n_boot, seed=seed, alpha=alpha, method=method)
    if sizes is None:
        raise ValueError("bootstrap_ci needs `sizes` with a callable statistic")
    sizes = tuple(int(s) for s in sizes)
    estimate = float(statistic(*(np.arange(s) for s in sizes)))
    point = ConfidenceInterval(estimate, estimate, estimate, 0.0, alpha, n_boot)
    if min(sizes) < 2:
        return point
    # All replicates equal, or BCa's acceleration 0 / 0 (no leave-one-out spread): handled below.
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", DegenerateDataWarning)
        res = bootstrap(tuple(np.arange(s) for s in sizes), _by_axis(statistic) if vectorized else statistic,
                        n_resamples=n_boot, vectorized=vectorized, paired=False, confidence_level=1.0 - alpha,
                        method=method, rng=np.random.default_rng(seed))
    low, high = (float(v) for v in res.confidence_interval)
    reps = res.bootstrap_distribution
    if np.ptp(reps) == 0:
        return point
    if not (math.isfinite(low) and math.isfinite(high)):  # BCa undefined (e.g. no jackknife spread)
        low, high = (float(q) for q in np.quantile(reps, [alpha / 2, 1 - alpha / 2]))
    return ConfidenceInterval(estimate=estimate, low=low, high=high, std=float(res.standard_error),
                              alpha=alpha, n_boot=n_boot)


def _by_axis(statistic):
    """``statistic`` in the form scipy calls a vectorized one (an ``axis`` keyword, always -1 here)."""

    def call(*idx, axis=-1):
        return statistic(*idx)

    return call


def centred_interval(estimate: float, low: float, high: float, std: float,
                     sizes: Sequence[int], bounds: tuple[float, float] = UNBOUNDED) -> dict:
    """One interval as ``evaluation.json`` stores it: its ends clipped to ``bounds`` and
    holding the estimate.

    Parameters
    ----------
    estimate, low, high, std : the statistic, its interval and bootstrap standard error (as
        :class:`ConfidenceInterval`).
    sizes : numbers resampled: ``(n,)`` samples, or ``(n, n_reference)``.
    bounds : the statistic's range.

    Returns
    -------
    dict ``estimate``, ``low``, ``high``, ``std`` (floats), ``n`` and, for two sizes,
    ``n_reference`` (ints).
    """
    lo, hi = bounds
    out = {
        "estimate": float(estimate),
        "low": float(min(max(low, lo), estimate)),
        "high": float(max(min(high, hi), estimate)),
        "std": float(std),
        "n": int(sizes[0]),
    }
    if len(sizes) > 1:
        out["n_reference"] = int(sizes[1])
    return out


def centred_bootstrap_interval(statistic: Callable[..., float], sizes: Sequence[int], n_boot: int,
                               seed: int, bounds: tuple[float, float] = UNBOUNDED,
                               alpha: float = 0.05) -> dict | None:
    """:func:`bootstrap_ci` of ``statistic(*indices)`` as :func:`centred_interval`'s dict.

    Returns None when the statistic on the original data is not finite (e.g. a spectral error
    without a resolved band): n/a rather than a NaN interval.
    """
    if not math.isfinite(float(statistic(*(np.arange(s) for s in sizes)))):
        return None
    ci = bootstrap_ci(statistic, sizes, n_boot=n_boot, seed=seed, alpha=alpha)
    return centred_interval(ci.estimate, ci.low, ci.high, ci.std, sizes, bounds)


def per_sample_interval(values, n_boot: int, seed: int, bounds: tuple[float, float] = UNBOUNDED,
                        reduce: Callable[[np.ndarray], float] = np.mean) -> dict | None:
    """Interval of ``reduce`` (the mean, or e.g. ``np.median``) of per-sample ``values``,
    resampling the samples; non-finite entries are left out.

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
