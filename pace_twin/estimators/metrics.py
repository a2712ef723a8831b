"""Error metrics per quartile of a trajectory (the layout of the paper's Fig. 9 and Table 1).

A trajectory of m samples is split by the fraction ``i / (m - 1)`` of its duration into four quartiles:
Q1 = [0, 0.25), Q2 = [0.25, 0.5), Q3 = [0.5, 0.75), Q4 = [0.75, 1]. Per-quartile errors are averaged
over the samples inside each quartile; "overall" over all samples.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["QUARTILES", "quartile_index", "nanmean", "per_quartile_mean", "phase_mse", "absolute_error_per_quartile"]

#: Column names of per-quartile tables.
QUARTILES = ("q1", "q2", "q3", "q4")


def quartile_index(m: int) -> np.ndarray:
    """Quartile (0..3) of each of m samples, by the fraction ``i / (m - 1)`` of the trajectory's duration."""
    if m < 1:
        raise ValueError(f"m: expected at least 1 sample, got {m}")
    if m == 1:
        return np.zeros(1, dtype=np.int64)
    frac = np.arange(m) / (m - 1)
    return np.minimum((frac * 4.0).astype(np.int64), 3)


def nanmean(values: Iterable[float]) -> float:
    """Mean of the non-NaN ``values``; NaN (without a warning) when there is none."""
    v = np.asarray(list(values), dtype=np.float64)
    v = v[~np.isnan(v)]
    return float(v.mean()) if v.size else float("nan")


def per_quartile_mean(values: ArrayLike) -> dict[str, float]:
    """Mean of per-sample ``values`` (m,) over each quartile and overall: keys q1..q4 and "overall".

    A quartile with no sample (m < 4) is NaN.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1 or v.size == 0:
        raise ValueError(f"values: expected a non-empty (m,) array, got shape {v.shape}")
    q = quartile_index(v.size)
    out = {}
    for k, name in enumerate(QUARTILES):
        sel = v[q == k]
        out[name] = float(sel.mean()) if sel.size else float("nan")
    out["overall"] = float(v.mean())
    return out


def phase_mse(estimate: ArrayLike, truth: ArrayLike) -> dict[str, float]:
    """Phase mean squared error per quartile and overall (q1..q4, "overall") of one trajectory.

    ``estimate`` and ``truth`` are (m,) phases in [0, 1].
    """
    e = np.asarray(estimate, dtype=np.float64)
    t = np.asarray(truth, dtype=np.float64)
    if e.shape != t.shape or e.ndim != 1:
        raise ValueError(f"estimate/truth: expected two (m,) arrays of one length, got {e.shape} and {t.shape}")
    return per_quartile_mean((e - t) ** 2)


def absolute_error_per_quartile(predicted: ArrayLike, actual: float) -> dict[str, float]:
    """Mean absolute error (s) of per-step completion-time predictions (m,) against ``actual`` (s)."""
    p = np.asarray(predicted, dtype=np.float64)
    return per_quartile_mean(np.abs(p - float(actual)))
