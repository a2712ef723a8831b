"""Confidence intervals honest for their sample size: Student t, BCa bootstrap, paired differences.

- :func:`t_interval`: ``mean ± t_{n-1} s / sqrt(n)`` (``scipy.stats.t``); at n = 3 the 95 % factor is
  4.30, not the normal 1.96.
- :func:`bootstrap_interval`: the bias-corrected and accelerated bootstrap of the mean
  (``scipy.stats.bootstrap``, seeded), for skewed samples such as waits that are mostly 0.
- :func:`mean_interval`: picks one of the two (:data:`SKEW_LIMIT`, :data:`BOOTSTRAP_MIN_N`) and says which
  in :attr:`Interval.method`.
- :func:`paired_difference`: the interval of ``a - b`` over the seeds both samples share (policies that
  ran on the same seeds are compared seed by seed, which removes the between-world variance).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["Interval", "t_interval", "bootstrap_interval", "mean_interval", "paired_difference",
           "SKEW_LIMIT", "BOOTSTRAP_MIN_N", "METHODS_NOTE"]

#: Above this absolute sample skewness (and with at least :data:`BOOTSTRAP_MIN_N` values) the interval is
#: the BCa bootstrap; a t interval assumes a roughly symmetric sampling distribution of the mean.
SKEW_LIMIT = 1.0
#: Fewer values than this give too few distinct resamples for a bootstrap: t interval.
BOOTSTRAP_MIN_N = 20
#: One sentence for reports.
METHODS_NOTE = (f"95 % intervals: Student t for the mean, or the BCa bootstrap of the mean (9999 resamples, "
                f"seeded) where |skewness| > {SKEW_LIMIT:g} and n >= {BOOTSTRAP_MIN_N}; policy comparisons are "
                f"paired differences over the seeds both policies ran.")


class Interval(NamedTuple):
    """A mean and its confidence interval.

    Attributes:
        mean: sample mean.
        lo, hi: interval bounds (equal to ``mean`` when n = 1 or every value is the same).
        n: sample size.
        method: ``"t"``, ``"bootstrap-bca"`` or ``"none"`` (n = 1: no interval).
    """

    mean: float
    lo: float
    hi: float
    n: int
    method: str

    @property
    def half_width(self) -> float:
        return (self.hi - self.lo) / 2

    def to_dict(self) -> dict:
        return {"mean": self.mean, "ci95": [self.lo, self.hi], "n": self.n, "method": self.method}


def _values(values) -> np.ndarray:
    x = np.asarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        raise ValueError("interval: expected at least one value, got none")
    return x


def _degenerate(x: np.ndarray) -> Interval | None:
    mean = float(x.mean())
    if x.size == 1:
        return Interval(mean, mean, mean, 1, "none")
    if float(x.std()) == 0.0:  # every value the same: zero width under any method
        return Interval(mean, mean, mean, int(x.size), "t")
    return None


def t_interval(values: Sequence[float] | np.ndarray, confidence: float = 0.95) -> Interval:
    """Student-t interval of the mean of ``values`` (1-D, any unit)."""
    from scipy import stats

    x = _values(values)
    if (d := _degenerate(x)) is not None:
        return d
    n = int(x.size)
    mean = float(x.mean())
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * float(x.std(ddof=1)) / math.sqrt(n)
    return Interval(mean, mean - half, mean + half, n, "t")


def bootstrap_interval(values: Sequence[float] | np.ndarray, confidence: float = 0.95, *, seed: int = 0,
                       n_resamples: int = 9999) -> Interval:
    """BCa bootstrap interval of the mean of ``values`` (``scipy.stats.bootstrap``, ``seed``-ed)."""
    from scipy import stats

    x = _values(values)
    if (d := _degenerate(x)) is not None:
        return d
    res = stats.bootstrap((x,), np.mean, confidence_level=confidence, n_resamples=n_resamples, method="BCa",
                          rng=np.random.default_rng(seed))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if not (math.isfinite(lo) and math.isfinite(hi)):  # BCa undefined (e.g. nearly constant data)
        return t_interval(x, confidence)
    return Interval(float(x.mean()), lo, hi, int(x.size), "bootstrap-bca")


def mean_interval(values: Sequence[float], confidence: float = 0.95, *, seed: int = 0) -> Interval:
    """The t interval, or the BCa bootstrap where the sample is skewed (see the module docstring)."""
    from scipy import stats

    x = _values(values)
    if x.size >= BOOTSTRAP_MIN_N and float(x.std()) > 0:
        skew = float(stats.skew(x, bias=False))
        if math.isfinite(skew) and abs(skew) > SKEW_LIMIT:
            return bootstrap_interval(x, confidence, seed=seed)
    return t_interval(x, confidence)


def paired_difference(a: Mapping[int, float], b: Mapping[int, float], confidence: float = 0.95, *,
                      seed: int = 0) -> Interval:
    """Interval of the mean of ``a[s] - b[s]`` over the seeds ``s`` in both mappings (seed -> value)."""
    shared = sorted(set(a) & set(b))
    if not shared:
        raise ValueError("paired difference: the two samples share no seed")
    return mean_interval([a[s] - b[s] for s in shared], confidence, seed=seed)
