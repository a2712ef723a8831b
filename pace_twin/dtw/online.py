"""Online Open-end Soft-DTW (the paper's Algorithm 2): one accumulated-cost row, updated per sample."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from . import _kernels
from ._checks import as_series, check_gamma, magnitude_error
from .distances import Metric, reference_pack

_online_update = _kernels.online_update


class OnlineOSDTW:
    """Streaming phase estimator against a fixed reference (n, d), n >= 2.

    ``update(sample)`` costs O(n d) for every metric (the windowed Pearson keeps sliding co-moments, so
    the cost does not grow with the window); memory is O(n d + w d). Each accumulated-cost row is
    rebased (its minimum subtracted), so a stream of any length stays finite and the argmin is that of
    Algorithm 1 (same kernel as :func:`~pace_twin.dtw.open_end_phases`).

    ``temperature``: temperature of the soft-argmin distribution behind :attr:`confidence`; default
    ``gamma`` when gamma > 0, else the mean of the current distance row (the cost of one step, so the
    confidence does not depend on the metric's units).
    """

    def __init__(self, reference: ArrayLike, gamma: float, metric: Metric = "sqeuclidean", *,
                 temperature: float | None = None):
        self._gamma = check_gamma(gamma)
        self._reference = as_series(reference, "reference", min_length=2)
        if temperature is not None and not (
            isinstance(temperature, (int, float)) and math.isfinite(temperature) and temperature > 0
        ):
            raise ValueError(f"temperature: expected a finite number > 0 or None, got {temperature!r}")
        self._temperature = None if temperature is None else float(temperature)
        self._metric = metric
        self._pack, self._code, self._window = reference_pack(self._reference, metric)
        self._n: int = self._reference.shape[0]
        self._d: int = self._reference.shape[1]
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the stream (the next sample is query step 0)."""
        # one flat buffer (header, reference pack, distances, row, scratch, window state: see
        # _kernels._state_views): the kernel unboxes two arrays per call, not five arguments
        self._state: np.ndarray = _kernels.new_online_state(self._pack, self._code, self._window, self._gamma)
        n = self._n
        o: int = _kernels.HEADER + self._pack.size
        self._dist: np.ndarray = self._state[o : o + n]  # views of the state
        self._row: np.ndarray = self._state[o + n : o + 2 * n]

    def _check_sample(self, sample: ArrayLike) -> np.ndarray:
        try:
            x = np.asarray(sample, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"sample: expected a numeric array of shape ({self._d},), got {sample!r}") from exc
        if x.shape != (self._d,):
            raise ValueError(f"sample: expected shape ({self._d},) (the reference's dimension), got {x.shape}")
        return x if x.flags.carray else np.array(x)  # C-contiguous, aligned, writeable: one kernel type

    def update(self, sample: ArrayLike) -> float:
        """Feed one sample (d,); return the phase in [0, 1]. A rejected sample (wrong shape, NaN or inf,
        or a magnitude above ``MAX_ABS`` = 1e100, beyond which the distances would overflow) raises
        ValueError and leaves the state unchanged."""
        try:  # the kernel takes exactly a writeable C-contiguous float64 vector (it checks shape and values)
            j: int = _online_update(sample, self._state)
        except TypeError:  # anything else: converted (or rejected) first
            j = _online_update(self._check_sample(sample), self._state)
        if j < 0:
            x = self._check_sample(sample)  # raises when not of shape (d,)
            raise magnitude_error("sample", x)
        return j / (self._n - 1)

    def update_many(self, samples: ArrayLike) -> np.ndarray:
        """Feed samples (k, d) in order; return their phases (k,). All-or-nothing: if any sample is bad,
        ValueError and the state is unchanged."""
        q = as_series(samples, "samples", min_length=0, dim=self._d)
        out = np.empty(q.shape[0], dtype=np.int64)
        if q.shape[0] == 0:
            return out / (self._n - 1)
        _kernels.online_stream(q, self._state, out)
        return out / (self._n - 1)

    # ------------------------------------------------------------------ read-outs
    @property
    def reference(self) -> np.ndarray:
        """The reference (n, d) (a copy)."""
        return self._reference.copy()

    @property
    def gamma(self) -> float:
        return self._gamma

    @property
    def metric(self) -> Metric:
        return self._metric

    @property
    def n_steps(self) -> int:
        """Samples consumed since the last reset."""
        return int(self._state[_kernels._STEP])

    @property
    def phase(self) -> float:
        """argmin_j r[j] / (n - 1) of the current row; 0 before the first sample."""
        return int(self._state[_kernels._ARGMIN]) / (self._n - 1)

    @property
    def cost_row(self) -> np.ndarray:
        """Current accumulated-cost row r (n,), rebased so its minimum is 0 (+inf before any sample)."""
        return self._row.copy()

    @property
    def distance_row(self) -> np.ndarray:
        """Distances d[j] = delta(a_i, b_j) of the last sample (n,) (+inf before any sample)."""
        return self._dist.copy()

    @property
    def confidence(self) -> float:
        """1 - H(p) / log(n) in [0, 1], with p = softmax(-r / T) the soft-argmin distribution over the
        reference (T: see the class docstring). 1: all mass on one reference index; 0: uniform (and
        before the first sample)."""
        if self._state[_kernels._STEP] == 0:
            return 0.0
        t = self._temperature
        if t is None:
            t = self._gamma if self._gamma > 0 else float(np.mean(self._dist))
        z = -self._row / t if t > 0 else np.where(self._row == 0.0, 0.0, -np.inf)
        z = z - z.max()
        p = np.exp(z)
        p /= p.sum()
        nz = p[p > 0]
        h = float(-(nz * np.log(nz)).sum())
        return float(min(1.0, max(0.0, 1.0 - h / math.log(self._n))))
