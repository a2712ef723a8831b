"""Input validation at the public boundary of `pace_twin.dtw` (the kernels trust their inputs). Imports no
numba: naming a metric or checking an input never loads the kernels."""

from __future__ import annotations

import math
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike

#: Largest accepted |value| of a sample or reference coordinate. With |a|, |b| <= 1e100 a squared distance
#: is at most 4e200 d and a windowed-Pearson co-moment at most 4e200 w, so distances, rebased
#: accumulated-cost rows (each entry grows by at most one distance per step) and soft minima stay finite
#: for any stream shorter than ~1e100 steps; larger values would overflow (|x| = 1.35e154 already
#: squares to inf in three dimensions).
MAX_ABS = 1e100


def as_series(x: ArrayLike, name: str, *, min_length: int = 1, dim: int | None = None) -> np.ndarray:
    """A finite float64 C-contiguous (m, d) array; 1-D input is a univariate series (m,) -> (m, 1)."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a numeric array of shape (m, d), got {type(x).__name__}") from exc
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name}: expected an array of shape (m, d), got {a.ndim} dimensions {a.shape}")
    if a.shape[0] < min_length:
        raise ValueError(f"{name}: expected at least {min_length} samples, got {a.shape[0]}")
    if a.shape[1] < 1:
        raise ValueError(f"{name}: expected at least 1 dimension, got shape {a.shape}")
    if dim is not None and a.shape[1] != dim:
        raise ValueError(f"{name}: expected dimension d = {dim} (as the reference), got {a.shape[1]}")
    # one reduction checks both: the largest |value| is NaN if any value is NaN, and > MAX_ABS if any is
    # infinite or too large (the offline soft-DTW's inputs are checked on every call)
    if a.size and not np.abs(a).max() <= MAX_ABS:
        if not np.isfinite(a).all():
            raise ValueError(f"{name}: expected finite values, found NaN or inf")
        i = int(np.argmax(np.abs(a).max(axis=1) > MAX_ABS))
        raise ValueError(f"{name}: expected |values| <= {MAX_ABS:g} (larger ones would overflow the distances), "
                         f"row {i} is {a[i].tolist()}")
    return np.ascontiguousarray(a)


def magnitude_error(name: str, x: np.ndarray) -> ValueError:
    """The error for a sample that is NaN, infinite or beyond ``MAX_ABS``."""
    if not np.isfinite(x).all():
        return ValueError(f"{name}: expected finite values, got {x.tolist()}")
    return ValueError(f"{name}: expected |values| <= {MAX_ABS:g} (larger ones would overflow the distances), "
                      f"got {x.tolist()}")


def check_gamma(gamma: object) -> float:
    """gamma as a float >= 0 (0 is classic DTW)."""
    if isinstance(gamma, bool) or not isinstance(gamma, Real):
        raise ValueError(f"gamma: expected a real number >= 0, got {gamma!r}")
    g = float(gamma)
    if not math.isfinite(g) or g < 0.0:
        raise ValueError(f"gamma: expected a finite number >= 0, got {gamma!r}")
    return g
