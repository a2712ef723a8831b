"""Ground-truth phase of a trajectory, in the reference's terms (what an estimator estimates).

Three kinds (``truth=``):

- ``"linear"``: ``tau_i = i / (m - 1)`` (paper 2.2.2);
- ``"soft-dtw"``: the offline Soft-DTW alignment of the whole trajectory with the reference,
  ``tau_i = (sum_j E[i, j] j) / (sum_j E[i, j]) / (n - 1)`` (:func:`pace_twin.dtw.alignment_phase`),
  with a per-action gamma and metric (the paper picked gamma by inspection and used windowed Pearson for
  screwing; our settings are in the ``truth`` section of ``params.json``). This is the paper's truth;
- ``"exact"``: the generator's phase, where the data source supplies one. The estimators report
  ``j / (n - 1)`` for the matched reference sample j, so the exact truth is the query's true progress
  mapped through the reference's own exact phase: ``tau_i = j(p_i) / (n - 1)`` with ``j(p)`` the
  (interpolated) reference index whose exact phase is p. Where the reference has no exact phase its
  progress is taken as linear, and the query's phase is used as it is.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

__all__ = ["TRUTHS", "DEFAULT_SOFT_DTW_TRUTH", "phase_truth", "select_soft_dtw_truth"]

TRUTHS = ("exact", "soft-dtw", "linear")

#: Offline soft-DTW truth settings used where ``params.json`` has none for the action.
DEFAULT_SOFT_DTW_TRUTH: dict[str, Any] = {"gamma": 0.3, "metric": "sqeuclidean"}


def _positions(x: Any, where: str) -> np.ndarray:
    arr = np.asarray(getattr(x, "positions", x), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] < 2:
        raise ValueError(f"{where}: expected a Trajectory or an (m, d) array with m >= 2, got shape {arr.shape}")
    return arr


def _reference_index_of_phase(ref_phase: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Fractional reference index (0..n-1) whose exact phase is p; flat stretches map to their middle."""
    values, inverse = np.unique(ref_phase, return_inverse=True)
    index = np.bincount(inverse, weights=np.arange(ref_phase.size)) / np.bincount(inverse)
    out: np.ndarray = np.interp(p, values, index)
    return out


def phase_truth(trajectory: Any, reference: Any, truth: str = "exact", *, gamma: float | None = None,
                metric: str | None = None, window: int | None = None) -> np.ndarray:
    """Ground-truth phase (m,) in [0, 1] of ``trajectory`` against ``reference``.

    ``trajectory``/``reference``: :class:`pace_twin.data.Trajectory` (``positions``, ``phase``) or (m, d)
    arrays (arrays have no exact phase). ``gamma``, ``metric`` ("sqeuclidean", "euclidean" or "wp") and
    ``window`` configure the "soft-dtw" truth; they default to :data:`DEFAULT_SOFT_DTW_TRUTH`.
    """
    query = _positions(trajectory, "trajectory")
    ref = _positions(reference, "reference")
    m, n = query.shape[0], ref.shape[0]
    if truth == "linear":
        linear: np.ndarray = np.arange(m) / (m - 1)
        return linear
    if truth == "exact":
        phase = getattr(trajectory, "phase", None)
        if phase is None:
            raise ValueError(f"truth 'exact': trajectory {getattr(trajectory, 'name', '(array)')} has no exact "
                             "phase (recorded data); use truth 'soft-dtw' or 'linear'")
        phase = np.asarray(phase, dtype=np.float64)
        ref_phase = getattr(reference, "phase", None)
        if ref_phase is None:
            return phase.copy()
        mapped: np.ndarray = np.clip(_reference_index_of_phase(np.asarray(ref_phase, dtype=np.float64), phase)
                                     / (n - 1), 0, 1)
        return mapped
    if truth == "soft-dtw":
        from pace_twin.dtw import alignment_phase, soft_dtw_alignment
        from pace_twin.estimators.builtin import dtw_metric

        g = DEFAULT_SOFT_DTW_TRUTH["gamma"] if gamma is None else float(gamma)
        metric_obj = dtw_metric(DEFAULT_SOFT_DTW_TRUTH["metric"] if metric is None else metric, window)
        E, _ = soft_dtw_alignment(query, ref, g, metric_obj)
        return np.clip(np.asarray(alignment_phase(E), dtype=np.float64), 0.0, 1.0)
    raise ValueError(f"truth: expected one of {', '.join(TRUTHS)}, got {truth!r}")


def select_soft_dtw_truth(trajectories: Iterable[Any], reference: Any, gammas: Iterable[float], *, metric: str = "sqeuclidean",
                          window: int | None = None) -> tuple[float, dict[float, float]]:
    """The gamma whose offline soft-DTW truth best matches the exact truth (mean MSE) on trajectories
    that carry an exact phase: how this project picks the per-action soft-DTW truth settings (the
    paper picked gamma by inspecting the alignments). Returns ``(best gamma, {gamma: mean MSE})``.
    """
    scores: dict[float, float] = {}
    for g in gammas:
        scores[float(g)] = float(np.mean([
            np.mean((phase_truth(t, reference, "soft-dtw", gamma=g, metric=metric, window=window)
                     - phase_truth(t, reference, "exact")) ** 2) for t in trajectories]))
    return min(scores, key=scores.__getitem__), scores
