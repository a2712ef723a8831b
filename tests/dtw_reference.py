"""A plain-Python accumulated-cost matrix: the independent oracle the DTW tests compare against."""

import numpy as np


def accumulated_cost(dm: np.ndarray, gamma: float) -> np.ndarray:
    """R of docs/methods.md section 1 from a distance matrix ``dm`` (m, n), with its infinite boundary.

    Returns the (m + 1, n + 1) matrix whose entry [i + 1, j + 1] is R[i, j]; gamma = 0 is classic DTW.
    """
    m, n = dm.shape
    r = np.full((m + 1, n + 1), np.inf)
    r[0, 0] = 0.0
    for i in range(1, m + 1):
        for j in range(1, n + 1):
            v = np.array([r[i - 1, j - 1], r[i - 1, j], r[i, j - 1]])
            mu = v.min()
            soft = mu if gamma == 0 else mu - gamma * np.log(np.exp(-(v - mu) / gamma).sum())
            r[i, j] = dm[i - 1, j - 1] + soft
    return r
