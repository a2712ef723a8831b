"""The paper's progress estimators, plus a multi-reference variant.

- ``nominal``: time only, ``phi(t) = min(1, t / t_bar)`` with sample i at ``t = i * dt`` and ``t_bar``
  the mean duration of the reference and the training trajectories.
- ``oe-dtw-eu``, ``oe-dtw-wp``: online open-end DTW (gamma = 0) with the Euclidean or windowed-Pearson
  distance (``window``).
- ``os-dtw-eu``, ``os-dtw-wp``: online open-end Soft-DTW (``gamma > 0``), same distances.
- ``os-dtw-multi``: several references tracked at once (see :class:`MultiReferenceEstimator`).

The DTW work is :class:`pace_twin.dtw.OnlineOSDTW`'s; these classes add the life cycle and checks.
"""

from __future__ import annotations

import hashlib
import math
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from pace_twin.estimators.base import BaseEstimator
from pace_twin.estimators.completion import t_bar as nominal_duration

if TYPE_CHECKING:
    from pace_twin.dtw import Metric, OnlineOSDTW

__all__ = [
    "NominalEstimator",
    "OnlineDTWEstimator",
    "OEDTWEuclidean",
    "OEDTWWindowedPearson",
    "OSDTWEuclidean",
    "OSDTWWindowedPearson",
    "MultiReferenceEstimator",
    "BUILTIN_ESTIMATORS",
    "dtw_metric",
]


def _check_gamma(gamma: Any, name: str, *, positive: bool) -> float:
    try:
        g = float(gamma)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: gamma: expected a number, got {gamma!r}") from None
    if not math.isfinite(g) or (g <= 0 if positive else g < 0):
        raise ValueError(f"{name}: gamma: expected {'> 0' if positive else '>= 0'}, got {gamma!r}")
    return g


def _check_window(window: Any, name: str) -> int:
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) and not (
            isinstance(window, float) and window.is_integer()):
        raise ValueError(f"{name}: window: expected an integer >= 2, got {window!r}")
    w = int(window)
    if w < 2:
        raise ValueError(f"{name}: window: expected an integer >= 2, got {window!r}")
    return w


def dtw_metric(metric: str, window: int | None = None) -> Metric:
    """The :mod:`pace_twin.dtw` metric for ``"euclidean"`` / ``"sqeuclidean"`` / ``"wp"`` (with window)."""
    from pace_twin.dtw import WindowedPearson

    if metric in ("euclidean", "sqeuclidean"):
        return metric
    if metric == "wp":
        if window is None:
            raise ValueError("metric 'wp': window: expected an integer >= 2, got None")
        return WindowedPearson(window=window)
    raise ValueError(f"metric: expected 'euclidean', 'sqeuclidean' or 'wp', got {metric!r}")


class NominalEstimator(BaseEstimator):
    """Time only: ``min(1, t / t_bar)``, ignoring the samples' values (they are still checked)."""

    name = "nominal"

    def __init__(self) -> None:
        super().__init__()
        self.t_bar: float | None = None
        self._i = 0

    def _prepare(self, reference: np.ndarray, training: list[np.ndarray], dt: float) -> None:
        self.t_bar = nominal_duration([(len(y) - 1) * dt for y in [reference, *training]])

    def _start(self) -> None:
        self._i = 0

    def _update(self, sample: np.ndarray) -> float:
        tau = min(1.0, self._i * cast(float, self.dt) / cast(float, self.t_bar))  # set by prepare
        self._i += 1
        return tau

    def _update_many(self, samples: np.ndarray) -> np.ndarray:
        i = self._i + np.arange(samples.shape[0])
        self._i += samples.shape[0]
        phases: np.ndarray = np.minimum(1.0, i * cast(float, self.dt) / cast(float, self.t_bar))
        return phases


class OnlineDTWEstimator(BaseEstimator):
    """Online open-end (Soft-)DTW against the reference: ``tau_i = argmin_j R[i, j] / (n - 1)``.

    ``gamma`` = 0 is classic DTW; ``metric`` is "euclidean", "sqeuclidean" or "wp" (with ``window``).
    ``confidence`` is the tracker's (:attr:`pace_twin.dtw.OnlineOSDTW.confidence`).
    """

    name = "online-dtw"

    def __init__(self, *, gamma: float, metric: str, window: int | None = None) -> None:
        super().__init__()
        self.gamma = _check_gamma(gamma, self.name, positive=False)
        self.window = None if window is None else _check_window(window, self.name)
        self.metric = metric
        self._metric = dtw_metric(metric, self.window)
        self.params = {"gamma": self.gamma, **({"window": self.window} if self.window is not None else {})}
        self._tracker: OnlineOSDTW | None = None

    def _prepare(self, reference: np.ndarray, training: list[np.ndarray], dt: float) -> None:
        from pace_twin.dtw._checks import as_series

        as_series(reference, "reference", min_length=2)  # the tracker's own check, without running a kernel
        self._tracker = None  # built at the first start(): a process whose phase streams all come from
        # the cache never loads the numba kernels

    def _start(self) -> None:
        if self._tracker is None:
            from pace_twin.dtw import OnlineOSDTW

            self._tracker = OnlineOSDTW(cast(np.ndarray, self.reference), self.gamma, self._metric)
        else:
            self._tracker.reset()

    def _update(self, sample: np.ndarray) -> float:
        return float(cast("OnlineOSDTW", self._tracker).update(sample))  # built by start()

    def _update_many(self, samples: np.ndarray) -> np.ndarray:
        return np.asarray(cast("OnlineOSDTW", self._tracker).update_many(samples), dtype=np.float64)

    def _batch_phases(self, streams: list[np.ndarray]) -> list[np.ndarray]:
        """Phases of whole streams [(m_k, d)] at once, in parallel across streams: equal to ``start()`` then
        ``update_many`` for each (used by :func:`~pace_twin.estimators.estimate_phases`)."""
        from pace_twin.dtw import batch_open_end_phases

        if self.reference is None:
            raise RuntimeError(f"{self.name}: call prepare(reference, training, dt) first")
        return batch_open_end_phases(streams, self.reference, self.gamma, self._metric)

    @property
    def confidence(self) -> float | None:
        if self._tracker is None or not self._started or self._tracker.n_steps == 0:
            return None
        return float(self._tracker.confidence)


class OEDTWEuclidean(OnlineDTWEstimator):
    """``oe-dtw-eu``: open-end DTW (gamma = 0), Euclidean distance. No parameters."""

    name = "oe-dtw-eu"

    def __init__(self) -> None:
        super().__init__(gamma=0.0, metric="euclidean")
        self.params = {}


class OEDTWWindowedPearson(OnlineDTWEstimator):
    """``oe-dtw-wp``: open-end DTW (gamma = 0), windowed-Pearson distance over ``window`` samples."""

    name = "oe-dtw-wp"

    def __init__(self, window: int = 10) -> None:
        super().__init__(gamma=0.0, metric="wp", window=window)
        self.params = {"window": self.window}


class OSDTWEuclidean(OnlineDTWEstimator):
    """``os-dtw-eu``: open-end Soft-DTW, Euclidean distance, smoothing ``gamma > 0`` (metres)."""

    name = "os-dtw-eu"

    def __init__(self, gamma: float = 0.05) -> None:
        _check_gamma(gamma, self.name, positive=True)
        super().__init__(gamma=gamma, metric="euclidean")


class OSDTWWindowedPearson(OnlineDTWEstimator):
    """``os-dtw-wp``: open-end Soft-DTW, windowed-Pearson distance, ``gamma > 0`` and ``window``."""

    name = "os-dtw-wp"

    def __init__(self, gamma: float = 0.5, window: int = 10) -> None:
        _check_gamma(gamma, self.name, positive=True)
        super().__init__(gamma=gamma, metric="wp", window=window)


def _digest(x: np.ndarray) -> bytes:
    return hashlib.blake2b(np.ascontiguousarray(x).tobytes() + repr(x.shape).encode(), digest_size=16).digest()


_SOFT_DTW_MEMO: dict[tuple[Any, ...], float] = {}


def _soft_dtw_cached(x: np.ndarray, kx: bytes, y: np.ndarray, ky: bytes, gamma: float, metric: Metric) -> float:
    """``soft_dtw(x, y)`` (symmetric in x and y for our metrics), memoised by content: tuning prepares
    ``os-dtw-multi`` on overlapping training subsets, each needing the same pairwise values."""
    from pace_twin.dtw import soft_dtw

    key = (min(kx, ky), max(kx, ky), gamma, repr(metric))
    value = _SOFT_DTW_MEMO.get(key)
    if value is None:
        if len(_SOFT_DTW_MEMO) > 50_000:
            _SOFT_DTW_MEMO.clear()
        value = _SOFT_DTW_MEMO[key] = float(soft_dtw(x, y, gamma, metric))
    return value


def _k_medoids(dist: np.ndarray, k: int) -> list[int]:
    """Deterministic k-medoids (PAM: greedy build, then best swaps) on a symmetric (N, N) matrix."""
    n = dist.shape[0]
    medoids = [int(np.argmin(dist.sum(axis=1)))]
    while len(medoids) < k:
        nearest = dist[:, medoids].min(axis=1)
        gains = [np.maximum(nearest - dist[:, c], 0).sum() if c not in medoids else -1.0 for c in range(n)]
        medoids.append(int(np.argmax(gains)))

    def total(ms: list[int]) -> Any:  # a NumPy float
        return dist[:, ms].min(axis=1).sum()

    best = total(medoids)
    improved = True
    while improved:
        improved = False
        for slot in range(k):
            for c in range(n):
                if c in medoids:
                    continue
                trial = medoids.copy()
                trial[slot] = c
                cost = total(trial)
                if cost < best - 1e-12:
                    medoids, best, improved = trial, cost, True
    return sorted(medoids)


class MultiReferenceEstimator(BaseEstimator):
    """``os-dtw-multi``: Open-end Soft-DTW against k references at once, combined by alignment cost.

    ``prepare`` picks the k medoids of the training trajectories (the reference is added to the pool
    when there are fewer than k) under the length-normalised soft-DTW divergence
    ``(sdtw(x, y) - (sdtw(x, x) + sdtw(y, y)) / 2) / (m_x + m_y)`` with the same gamma and metric.
    Each medoid gets its own :class:`pace_twin.dtw.OnlineOSDTW`. A medoid's own time axis is not the
    reference's, so its matched index ``j`` is mapped into the reference's phase through the medoid's
    offline Soft-DTW alignment with the reference (same gamma and metric):
    ``map_r = alignment_phase(soft_dtw_alignment(medoid_r, reference))`` (made non-decreasing). At step i,
    tracker r has phase ``tau_r = map_r[j_r(i)]`` and normalised cost ``c_r = min_j R_r[i, j] / (i + 1)``,
    its best accumulated (soft) alignment cost per query sample. The tracker rebases its cost rows
    (subtracts each row's minimum), but column 0 of R is known in closed form (``R[i, 0] = sum_{s <= i}
    delta(a_s, b_0)``), so ``min_j R[i, j] = sum_{s <= i} delta(a_s, b_0) - cost_row[0]`` exactly. The
    estimate is ``sum_r w_r tau_r`` with softmin
    weights ``w_r = exp(-(c_r - min c) / temperature) / sum exp(...)`` (temperature in the metric's
    units). ``confidence`` is ``sum_r w_r conf_r``.

    This answers the paper's first limitation (a single reference): a user whose speed profile or
    style differs from the reference is followed by whichever medoid matches best.
    """

    name = "os-dtw-multi"

    def __init__(self, gamma: float = 0.05, k: int = 3, temperature: float = 0.01, metric: str = "euclidean",
                 window: int | None = None) -> None:
        super().__init__()
        self.gamma = _check_gamma(gamma, self.name, positive=True)
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"{self.name}: k: expected an integer >= 1, got {k!r}")
        self.k = int(k)
        try:
            self.temperature = float(temperature)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name}: temperature: expected a number > 0, got {temperature!r}") from None
        if not math.isfinite(self.temperature) or self.temperature <= 0:
            raise ValueError(f"{self.name}: temperature: expected a number > 0, got {temperature!r}")
        self.window = None if window is None else _check_window(window, self.name)
        self.metric = metric
        self._metric = dtw_metric(metric, self.window)
        self.params = {"gamma": self.gamma, "k": self.k, "temperature": self.temperature, "metric": metric,
                       **({"window": self.window} if self.window is not None else {})}
        self.medoids: list[np.ndarray] = []
        self.phase_maps: list[np.ndarray] = []
        self._trackers: list[OnlineOSDTW] = []
        self._column0 = np.zeros(0)
        self._weights: np.ndarray | None = None

    def _prepare(self, reference: np.ndarray, training: list[np.ndarray], dt: float) -> None:
        from pace_twin.dtw import OnlineOSDTW, alignment_phase, soft_dtw_alignment

        pool = list(training) if len(training) >= self.k else [reference, *training]
        if len(pool) <= self.k:
            chosen = list(range(len(pool)))
        else:
            n = len(pool)
            keys = [_digest(x) for x in pool]
            self_cost = [_soft_dtw_cached(x, kx, x, kx, self.gamma, self._metric) for x, kx in zip(pool, keys)]
            dist = np.zeros((n, n))
            for a in range(n):
                for b in range(a + 1, n):
                    sab = _soft_dtw_cached(pool[a], keys[a], pool[b], keys[b], self.gamma, self._metric)
                    div = (sab - 0.5 * (self_cost[a] + self_cost[b])) / (len(pool[a]) + len(pool[b]))
                    dist[a, b] = dist[b, a] = max(div, 0.0)
            chosen = _k_medoids(dist, self.k)
        self.medoids = [pool[c] for c in chosen]
        self.phase_maps = []
        for m in self.medoids:
            if m is reference:
                self.phase_maps.append(np.linspace(0.0, 1.0, len(m)))
            else:
                expected, _ = soft_dtw_alignment(m, reference, self.gamma, self._metric)
                self.phase_maps.append(np.maximum.accumulate(np.clip(alignment_phase(expected), 0.0, 1.0)))
        self._trackers = [OnlineOSDTW(m, self.gamma, self._metric) for m in self.medoids]

    def _start(self) -> None:
        for tr in self._trackers:
            tr.reset()
        self._column0 = np.zeros(len(self._trackers))  # R[i, 0] of each tracker: sum of delta(a_s, b_0)
        self._weights = None

    def _combine(self, phases: np.ndarray, costs: np.ndarray) -> float:
        self._costs = costs
        z = -(costs - costs.min()) / self.temperature
        w = np.exp(z)
        w /= w.sum()
        self._weights = w
        return float(min(1.0, max(0.0, float(w @ phases))))

    def _update(self, sample: np.ndarray) -> float:
        phases = np.empty(len(self._trackers))
        best = np.empty(len(self._trackers))
        for r, (tr, phase_map) in enumerate(zip(self._trackers, self.phase_maps)):
            j = int(round(tr.update(sample) * (len(phase_map) - 1)))
            phases[r] = phase_map[j]
            self._column0[r] += tr.distance_row[0]
            best[r] = self._column0[r] - tr.cost_row[0]  # min_j R[i, j] (the row is rebased to min 0)
        return self._combine(phases, best / self._trackers[0].n_steps)

    @property
    def costs(self) -> np.ndarray | None:
        """Each medoid tracker's normalised cost ``min_j R[i, j] / (i + 1)`` (k,), or None before a sample."""
        return None if self._weights is None else self._costs.copy()

    @property
    def weights(self) -> np.ndarray | None:
        """The current weight of each medoid (k,), or None before the first sample."""
        return None if self._weights is None else self._weights.copy()

    @property
    def confidence(self) -> float | None:
        if self._weights is None:
            return None
        return float(self._weights @ np.array([tr.confidence for tr in self._trackers]))


#: Registry names of the built-in estimators.
BUILTIN_ESTIMATORS = {
    cls.name: cls
    for cls in (NominalEstimator, OEDTWEuclidean, OEDTWWindowedPearson, OSDTWEuclidean, OSDTWWindowedPearson,
                MultiReferenceEstimator)
}
