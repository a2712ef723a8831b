"""Resampling the stream on its time code to the estimator's period ``dt``, online.

The estimators take one sample every ``dt`` seconds (10 Hz for the shipped ones); the suit streams at
its own rate (60-240 Hz typically) and the network may lose samples. :class:`TimeCodeResampler` puts
out the hand position at the time codes ``k * dt`` (the MVN time code counts from the start of the
recording, so the grid does not depend on which sample happened to arrive first), from the first grid
time at or after the first sample received, linearly interpolated between the two received samples
around it as soon as the later one arrives (the rule of :func:`pace_twin.data.resample` for files). A
received sample whose time is on the grid (to 1 us) is put out as it is, so a stream already at the
estimator's rate, with time codes on that grid, passes through unchanged.

Gaps: the estimator's timeline follows the time code, so a grid point that falls inside a gap is still
put out, interpolated across the gap (the estimator's contract is one finite sample per ``dt``); it is
flagged ``filled`` when its two neighbours are not consecutive samples. A sample whose time code is not
after the previous one (a sender restart, a wrap) is skipped and counted in :attr:`skipped`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pace_twin.estimators.base import check_dt
from pace_twin.live.receiver import StreamSample

__all__ = ["GridSample", "TimeCodeResampler"]

_ON_GRID_S = 1e-6


class GridSample(NamedTuple):
    """One estimator sample: grid time ``t`` (s, stream time code), position (3,) m, the stream sample
    at or just after it (its counter and arrival time), and whether it was interpolated across a gap."""

    k: int
    t: float
    position: np.ndarray
    sample_counter: int
    received_ns: int
    filled: bool


class TimeCodeResampler:
    """Stream samples in (sample-counter order), grid samples at period ``dt`` out (see the module)."""

    def __init__(self, dt: float):
        self.dt = check_dt(dt, "dt")
        self._prev: StreamSample | None = None
        self._k = 0
        self.skipped = 0

    @property
    def next_index(self) -> int:
        """Grid index ``k`` of the next grid sample to put out (it counts the samples put out)."""
        return self._k

    def reset(self) -> None:
        """Start again at the next sample."""
        self._prev, self._k = None, 0

    def _grid(self, k: int) -> float:
        return k * self.dt

    def push(self, sample: StreamSample) -> list[GridSample]:
        """Consume one stream sample; return the grid samples now known (possibly none)."""
        out: list[GridSample] = []
        prev = self._prev
        if prev is None:
            self._k = int(np.ceil((sample.t - _ON_GRID_S) / self.dt))
            if abs(self._grid(self._k) - sample.t) <= _ON_GRID_S:
                out.append(GridSample(self._k, self._grid(self._k), sample.position, sample.sample_counter,
                                      sample.received_ns, False))
                self._k += 1
            self._prev = sample
            return out
        if sample.t <= prev.t:
            self.skipped += 1
            return out
        filled = sample.sample_counter != prev.sample_counter + 1
        span = sample.t - prev.t
        while True:
            tk = self._grid(self._k)
            if tk > sample.t + _ON_GRID_S:
                break
            if abs(tk - sample.t) <= _ON_GRID_S:
                position, gap = sample.position, False
            else:
                w = (tk - prev.t) / span
                position, gap = prev.position * (1.0 - w) + sample.position * w, filled
            out.append(GridSample(self._k, tk, position, sample.sample_counter, sample.received_ns, gap))
            self._k += 1
        self._prev = sample
        return out
