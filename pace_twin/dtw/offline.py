"""Offline (Soft-)DTW: value, expected alignment (Cuturi & Blondel 2017) and the phase an alignment gives."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import _kernels
from ._checks import as_series, check_gamma
from .distances import Metric, reference_pack


def soft_dtw(x: ArrayLike, y: ArrayLike, gamma: float, metric: Metric = "sqeuclidean") -> float:
    """Soft-DTW value R[m-1, n-1] between x (m, d) and y (n, d); classic DTW for ``gamma = 0``.

    With ``metric="sqeuclidean"`` this is tslearn's ``soft_dtw``. Units: those of the metric (summed
    along the alignment path). O(m n d) time, O(n) memory.
    """
    g = check_gamma(gamma)
    xq = as_series(x, "x")
    yr = as_series(y, "y", dim=xq.shape[1])
    pack, code, w = reference_pack(yr, metric)
    return float(_kernels.soft_dtw_value(xq, pack, code, w, g))


def soft_dtw_alignment(x: ArrayLike, y: ArrayLike, gamma: float, metric: Metric = "sqeuclidean") -> tuple[np.ndarray, float]:
    """(E, value): the expected alignment E (m, n) (gradient of the value w.r.t. the distance matrix,
    Cuturi & Blondel's backward recursion; rows of E need not sum to 1) and the Soft-DTW value.

    For ``gamma = 0``, E is the 0/1 indicator of the classic DTW path backtracked from (m-1, n-1)
    (ties prefer the diagonal, then the vertical, then the horizontal step). O(m n) memory.
    """
    g = check_gamma(gamma)
    xq = as_series(x, "x")
    yr = as_series(y, "y", dim=xq.shape[1])
    pack, code, w = reference_pack(yr, metric)
    m, n = xq.shape[0], yr.shape[0]
    e = np.empty((m, n))
    value = _kernels.soft_dtw_alignment(xq, pack, code, w, g, _kernels.alignment_scratch(m, n), e)
    return e, float(value)


def alignment_phase(E: ArrayLike) -> np.ndarray:
    """Phase tau_i = (sum_j E[i, j] j) / (sum_j E[i, j]) / (n - 1) in [0, 1] for each query step: (m,).

    ``E`` (m, n), n >= 2: an expected alignment or a 0/1 path (then the mean reference index matched
    to i).
    """
    e = np.asarray(E, dtype=np.float64)
    if e.ndim != 2 or e.shape[0] < 1 or e.shape[1] < 2:
        raise ValueError(f"E: expected an alignment matrix of shape (m, n) with n >= 2, got {e.shape}")
    if not np.isfinite(e).all() or (e < 0).any():
        raise ValueError("E: expected finite, non-negative alignment weights")
    mass = e.sum(axis=1)
    if (mass <= 0).any():
        raise ValueError(f"E: row {int(np.argmax(mass <= 0))} has no alignment weight (expected > 0)")
    j = np.arange(e.shape[1], dtype=np.float64)
    phase: np.ndarray = np.clip((e @ j) / mass / (e.shape[1] - 1), 0.0, 1.0)
    return phase
