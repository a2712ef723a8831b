"""Local distances delta(a_i, b_j): Euclidean, squared Euclidean and windowed Pearson (paper Eq. 1).

A metric is ``"euclidean"``, ``"sqeuclidean"`` or a :class:`WindowedPearson` instance. Each distance is
available per pair (:func:`pair_distance`), per row (:func:`distance_row`: one query sample, with its
history for the windowed Pearson, against a whole reference) and as a full matrix
(:func:`distance_matrix`). Streams use the O(n d) sliding form inside :class:`~pace_twin.dtw.OnlineOSDTW`.
The numba kernels are imported by the functions that compute (so a metric can be named, e.g. by an
estimator whose phase streams all come from the cache, without loading numba).
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral
from typing import Union

import numpy as np
from numpy.typing import ArrayLike

from ._checks import as_series


@dataclass(frozen=True)
class WindowedPearson:
    """Windowed-Pearson distance with window ``window`` (samples, >= 2), summed over the d dimensions.

    ``delta(a_i, b_j) = sum_k 1 - Cov(A_k, B_k) / sqrt((Var(A_k) + 1e-12) (Var(B_k) + 1e-12))`` with
    ``A = a[i-w+1 : i+1]`` and ``B = b[j-w+1 : j+1]`` the causal windows ending at the samples, signals
    padded at the front with their first value, and sample (co)variances (ddof = 1, as ``numpy.cov``).
    Dimensionless, in [0, 2d]; invariant to adding a constant to a signal or scaling it by a positive
    factor.
    """

    window: int

    def __post_init__(self) -> None:
        w = self.window
        if isinstance(w, bool) or not isinstance(w, Integral) or w < 2:
            raise ValueError(f"window: expected an integer >= 2 (samples), got {w!r}")
        object.__setattr__(self, "window", int(w))


Metric = Union[str, WindowedPearson]
METRICS = ("euclidean", "sqeuclidean")


def metric_code(metric: Metric) -> tuple[int, int]:
    """(kernel metric code, window) for a metric; window is 0 for the Euclidean metrics."""
    from . import _kernels

    if isinstance(metric, WindowedPearson):
        return _kernels.WINDOWED_PEARSON, metric.window
    if isinstance(metric, str):
        if metric == "sqeuclidean":
            return _kernels.SQEUCLIDEAN, 0
        if metric == "euclidean":
            return _kernels.EUCLIDEAN, 0
    raise ValueError(
        f"metric: expected 'euclidean', 'sqeuclidean' or WindowedPearson(window=w), got {metric!r}"
    )


def reference_pack(reference: np.ndarray, metric: Metric) -> tuple[np.ndarray, int, int]:
    """The validated (n, d) reference prepared for the kernels: (pack, metric code, window)."""
    from . import _kernels

    code, w = metric_code(metric)
    if code == _kernels.WINDOWED_PEARSON:
        pack = _kernels.wp_reference_pack(reference, w)
    else:
        pack = np.ascontiguousarray(reference.T)[None]
    return pack, code, w


def _padded_window(series: np.ndarray, w: int) -> np.ndarray:
    """The last w samples of ``series`` (k, d), front-padded with its first sample when k < w."""
    k = series.shape[0]
    if k >= w:
        return np.ascontiguousarray(series[k - w :])
    pad = np.repeat(series[:1], w - k, axis=0)
    return np.ascontiguousarray(np.concatenate([pad, series], axis=0))


def pair_distance(a: ArrayLike, b: ArrayLike, metric: Metric = "sqeuclidean") -> float:
    """delta between two samples.

    Euclidean metrics: ``a`` and ``b`` are samples (d,). Windowed Pearson: ``a`` and ``b`` are the
    histories (k, d) and (l, d) whose last rows are the two samples (only the last w rows are used;
    shorter histories are front-padded with their first sample).
    """
    from . import _kernels

    code, w = metric_code(metric)
    if code == _kernels.WINDOWED_PEARSON:
        ha = as_series(a, "a")
        hb = as_series(b, "b", dim=ha.shape[1])
        return float(_kernels.wp_direct_row(_padded_window(ha, w), _padded_window(hb, w), w)[-1])
    if np.ndim(a) != 1 or np.ndim(b) != 1:
        raise ValueError(f"a, b: expected two samples of shape (d,), got {np.shape(a)} and {np.shape(b)}")
    va = as_series(np.asarray(a, dtype=np.float64).reshape(1, -1), "a")
    vb = as_series(np.asarray(b, dtype=np.float64).reshape(1, -1), "b", dim=va.shape[1])
    sq = float(np.sum((va[0] - vb[0]) ** 2))
    return sq if code == _kernels.SQEUCLIDEAN else float(np.sqrt(sq))


def distance_row(query: ArrayLike, reference: ArrayLike, metric: Metric = "sqeuclidean") -> np.ndarray:
    """delta(a_i, b_j) for j = 0..n-1, with a_i the last sample of ``query``: (n,).

    ``query`` is a sample (d,) or a history (k, d) ending at the current sample (the windowed Pearson
    uses its last w rows, front-padded when k < w: the direct O(n w d) formula). ``reference``: (n, d).
    """
    from . import _kernels

    code, w = metric_code(metric)
    ref = as_series(reference, "reference")
    hist = as_series(query, "query", dim=ref.shape[1]) if np.ndim(query) == 2 else as_series(
        np.reshape(query, (1, -1)), "query", dim=ref.shape[1])
    if code == _kernels.WINDOWED_PEARSON:
        row: np.ndarray = _kernels.wp_direct_row(_padded_window(hist, w), ref, w)
        return row
    pack = np.ascontiguousarray(ref.T)[None]
    out = np.empty((1, ref.shape[0]))
    _kernels.distance_matrix(np.ascontiguousarray(hist[-1:]), pack, code, 0, out)
    first: np.ndarray = out[0]
    return first


def distance_matrix(x: ArrayLike, y: ArrayLike, metric: Metric = "sqeuclidean") -> np.ndarray:
    """D[i, j] = delta(x_i, y_j) for a query x (m, d) and a reference y (n, d): (m, n).

    The windowed Pearson uses the O(m n d) sliding co-moments (equal to the direct formula within 1e-9,
    tested, inside and outside the padding region).
    """
    from . import _kernels

    xq = as_series(x, "x")
    yr = as_series(y, "y", dim=xq.shape[1])
    pack, code, w = reference_pack(yr, metric)
    out = np.empty((xq.shape[0], yr.shape[0]))
    _kernels.distance_matrix(xq, pack, code, w, out)
    return out
