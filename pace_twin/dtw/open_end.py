"""Open-end (Soft-)DTW over whole queries (the paper's Algorithm 1), one or many streams at a time."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from . import _kernels
from ._checks import as_series, check_gamma
from .distances import Metric, reference_pack


def open_end_phases(query: ArrayLike, reference: ArrayLike, gamma: float, metric: Metric = "sqeuclidean") -> np.ndarray:
    """Phase at every query step: tau_i = argmin_j R[i, j] / (n - 1), (m,) in [0, 1].

    OE-DTW for ``gamma = 0``, OS-DTW for ``gamma > 0``. ``query`` (m, d), ``reference`` (n, d), n >= 2.
    O(m n d) time, O(n) memory; rows are rebased (row minimum subtracted), which leaves every argmin
    unchanged; ties go to the smallest j. Equal to feeding the query to :class:`OnlineOSDTW`.
    """
    g = check_gamma(gamma)
    ref = as_series(reference, "reference", min_length=2)
    q = as_series(query, "query", dim=ref.shape[1])
    pack, code, w = reference_pack(ref, metric)
    n: int = ref.shape[0]
    d: int = ref.shape[1]
    hist, qstat, comom = _kernels._new_state(d, n, code, w)
    out = np.empty(q.shape[0], dtype=np.int64)
    _kernels.stream(q, 0, 0, pack, code, w, g, hist, qstat, comom, np.empty(n), np.empty(n), np.empty(5 * n),
                    out)
    return out / (n - 1)


def batch_open_end_phases(
    queries: Sequence[ArrayLike], reference: ArrayLike, gamma: float, metric: Metric = "sqeuclidean"
) -> list[np.ndarray]:
    """:func:`open_end_phases` for many queries (list of (m_k, d)) against one reference, in parallel
    across queries (numba ``prange``; threads set by ``numba.set_num_threads``). Returns [(m_k,)]."""
    g = check_gamma(gamma)
    ref = as_series(reference, "reference", min_length=2)
    if isinstance(queries, np.ndarray) and queries.ndim == 2:
        raise ValueError("queries: expected a sequence of (m_k, d) arrays, got one 2-D array")
    qs = [as_series(q, f"queries[{k}]", dim=ref.shape[1]) for k, q in enumerate(queries)]
    pack, code, w = reference_pack(ref, metric)
    if not qs:
        return []
    offsets = np.zeros(len(qs) + 1, dtype=np.int64)
    np.cumsum([q.shape[0] for q in qs], out=offsets[1:])
    idx: np.ndarray = _kernels.batch_open_end(np.concatenate(qs, axis=0), offsets, pack, code, w, g)
    n: int = ref.shape[0]
    return [idx[offsets[k] : offsets[k + 1]] / (n - 1) for k in range(len(qs))]
