"""From a recording's samples to a :class:`~pace_twin.data.Trajectory`: import limits, time checks,
resampling to the dataset's ``dt``.

Every reader (CSV and NPZ in :mod:`~pace_twin.data.io`, Xsens MVNX in :mod:`~pace_twin.data.mvnx`) ends in
:func:`recorded_trajectory`: recorded data are resampled to ``dt`` by linear interpolation on their own
time base (the grid starts at the first sample and runs while it stays within the recording), and an
imported recording must respect :class:`ImportLimits` (duration, sample count, gaps) and look like a hand
in metres and seconds (speed and distance from the origin): a recording that breaks a bound is refused
with the bound named and, for units, the likely unit suggested.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from pace_twin.data.trajectory import MIN_SAMPLES, Trajectory
from pace_twin.exceptions import ConfigurationError, DataError

__all__ = ["UNITS", "DT_RANGE", "ImportLimits", "IMPORT_LIMITS", "SPEED_WINDOW_S", "check_dt", "resample",
           "recorded_trajectory"]

#: Length units accepted on import, as metres per unit.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}

#: Sample periods a dataset may use, s (1 kHz to 1 Hz).
DT_RANGE = (0.001, 1.0)


class ImportLimits(NamedTuple):
    """Bounds an imported recording must respect; a recording beyond one is refused with the bound named.

    Attributes:
        max_duration_s: longest recording, s (``--max-duration``).
        max_samples: most samples after resampling to the dataset's ``dt``.
        max_gap_s: longest interval between two consecutive samples, s (``--max-gap``); longer gaps are
            not interpolated over.
        max_speed_m_s: fastest plausible hand, m/s (unit check).
        max_distance_m: farthest plausible hand position from the frame's origin, m (unit check).
    """

    max_duration_s: float = 3600.0
    max_samples: int = 1_000_000
    max_gap_s: float = 1.0
    max_speed_m_s: float = 10.0
    max_distance_m: float = 20.0


#: Hand speed for the unit check is measured over intervals of at least this long, s.
SPEED_WINDOW_S = 0.1
#: The default limits of :func:`import_files` and the readers.
IMPORT_LIMITS = ImportLimits()


def check_dt(dt, where: str = "--dt") -> float:
    """``dt`` as a float within :data:`DT_RANGE` s, or a ConfigurationError naming ``where``."""
    try:
        value = float(dt)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{where}: expected a sample period in seconds, got {dt!r}") from None
    lo, hi = DT_RANGE
    if not (lo <= value <= hi):  # NaN fails too
        raise ConfigurationError(f"{where}: sample period {dt!r} s is outside [{lo:g}, {hi:g}] s")
    return value


def _check_limits(where: str, times: np.ndarray, positions: np.ndarray, dt: float, limits: ImportLimits,
                  name: Callable[[int], str], check_units: bool) -> None:
    """Refuse a recording beyond ``limits`` (times already finite and increasing)."""
    step = np.diff(times)
    if len(step) and step.max() > limits.max_gap_s:
        i = int(np.argmax(step)) + 1
        hint = _ms_hint(times)
        raise DataError(f"{where}: {name(i)}: a gap of {step[i - 1]:.6g} s after the previous sample, more than "
                        f"the limit of {limits.max_gap_s:g} s (max_gap_s, --max-gap)" + (f"; {hint}" if hint else ""))
    span = float(times[-1] - times[0])
    if span > limits.max_duration_s:
        raise DataError(f"{where}: the recording spans {span:.6g} s, more than the limit of "
                        f"{limits.max_duration_s:g} s (max_duration_s, --max-duration)"
                        + (f"; {_ms_hint(times)}" if _ms_hint(times) else ""))
    n = int(np.floor(span / dt + 1e-9)) + 1
    if n > limits.max_samples:
        raise DataError(f"{where}: {span:.6g} s at dt = {dt:g} s would be {n} samples, more than the limit of "
                        f"{limits.max_samples} (max_samples)")
    if not check_units:
        return
    distance = np.linalg.norm(positions, axis=1)
    # speed over at least SPEED_WINDOW_S, so that one frame of tracking jitter does not look like a fast hand
    later = np.searchsorted(times, times + SPEED_WINDOW_S)
    start = np.nonzero(later < len(times))[0]
    if not len(start):  # a recording shorter than the window: consecutive samples
        start, later = np.arange(len(times) - 1), np.arange(1, len(times))
    else:
        later = later[start]
    speed = np.linalg.norm(positions[later] - positions[start], axis=1) / (times[later] - times[start])
    far = float(distance.max())
    fast = float(speed.max()) if len(speed) else 0.0
    if far <= limits.max_distance_m and fast <= limits.max_speed_m_s:
        return
    if far > limits.max_distance_m:
        i = int(np.argmax(distance))
        problem = f"{name(i)}: the hand is {far:.6g} m from the origin, beyond {limits.max_distance_m:g} m"
    else:
        k = int(np.argmax(speed))
        problem = (f"{name(int(later[k]))}: the hand moves at {fast:.6g} m/s, faster than "
                   f"{limits.max_speed_m_s:g} m/s")
    # the likely unit: of those that put the farthest sample 5 cm to max_distance_m from the origin and the
    # hand below max_speed_m_s, the one that puts it nearest 1 m (an arm's reach)
    plausible = [u for u in ("cm", "mm") if 0.05 <= far * UNITS[u] <= limits.max_distance_m
                 and fast * UNITS[u] <= limits.max_speed_m_s]
    likely = min(plausible, key=lambda u: abs(math.log10(max(far * UNITS[u], 1e-12))), default=None)
    hint = (f"the positions look like {'centimetres' if likely == 'cm' else 'millimetres'}: pass --units {likely}"
            if likely else "check the units and the frame of the positions")
    raise DataError(f"{where}: {problem}, implausible for metres; {hint} (or --units m to import as they are)")


def _ms_hint(times: np.ndarray) -> str:
    """A hint when times look like milliseconds (a median step of 1 to 100 'seconds')."""
    step = np.median(np.diff(times)) if len(times) > 1 else 0.0
    if 1.0 <= step <= 100.0:
        return f"the times look like milliseconds (median step {step:g}): pass --time-units ms"
    return ""


# --- resampling -----------------------------------------------------------------------------------------


def _check_times(times: np.ndarray, where: str, name: Callable[[int], str]) -> np.ndarray:
    """The steps of ``times``, checked finite and strictly increasing (the error names the sample)."""
    bad = ~np.isfinite(times)
    if bad.any():
        raise DataError(f"{where}: {name(int(np.argmax(bad)))}: time is NaN/inf")
    step = np.diff(times)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0)) + 1
        kind = "duplicate" if step[i - 1] == 0 else "non-monotonic (earlier than the one before)"
        raise DataError(f"{where}: {name(i)}: {kind} timestamp {times[i]!r} after {times[i - 1]!r}; "
                        f"times must increase strictly")
    return step


def resample(times: np.ndarray, values: np.ndarray, dt: float, *, where: str = "trajectory",
             name: Callable[[int], str] = "sample {}".format) -> np.ndarray:
    """Linear interpolation of ``values`` (k, d) sampled at ``times`` (k,) s onto ``t0 + i * dt``.

    Times must be finite and strictly increasing (the error names the first offending sample, as
    ``name(index)``: e.g. a file's line).
    The grid runs from the first time while it stays within the last (a tail shorter than ``dt`` is
    dropped). When the times already are that grid (to 1e-9 s), the values come back unchanged.
    """
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if times.ndim != 1 or values.shape[:1] != times.shape:
        raise ValueError(f"{where}: {len(times)} times for {len(values)} samples")
    step = _check_times(times, where, name)
    if len(times) and np.allclose(step, dt, rtol=0, atol=1e-9):
        return values
    span = times[-1] - times[0] if len(times) else 0.0
    m = int(np.floor(span / dt + 1e-9)) + 1
    grid = times[0] + np.arange(m) * dt
    return np.stack([np.interp(grid, times, values[:, k]) for k in range(values.shape[1])], axis=1)


def recorded_trajectory(path, action, subject, trial, dt, times, positions, phase, source, meta=None,
            name: Callable[[int], str] = "sample {}".format, what: str = "sample",
            limits: ImportLimits | None = IMPORT_LIMITS, check_units: bool = True) -> Trajectory:
    """Check ``limits`` (None: none, for our own dataset files), resample (positions, phase) to ``dt`` and
    build the Trajectory, with errors naming ``path``."""
    where = str(path)
    dt = check_dt(dt, f"{where}: dt")
    if len(times) < MIN_SAMPLES:
        raise DataError(f"{where}: too short to use: {len(times)} {what}s, need at least {MIN_SAMPLES}")
    columns = positions if phase is None else np.column_stack([positions, phase])
    if limits is not None:
        _check_times(np.asarray(times, dtype=np.float64), where, name)
        _check_limits(where, np.asarray(times, dtype=np.float64), np.asarray(positions, dtype=np.float64), dt,
                      limits, name, check_units)
    out = resample(times, columns, dt, where=where, name=name)
    if len(out) < MIN_SAMPLES:
        raise DataError(f"{where}: too short to use: {len(out)} samples at dt = {dt} s "
                        f"({times[-1] - times[0]:.3f} s), need at least {MIN_SAMPLES}")
    new_phase = None
    if phase is not None:
        new_phase = out[:, 3].copy()
        if new_phase[-1] > 0:  # the tail dropped by resampling (< dt) held the last bit of phase
            new_phase = np.clip(new_phase / new_phase[-1], 0.0, 1.0)
    try:
        return Trajectory(action, subject, trial, dt, out[:, :3], new_phase, source=source, meta=meta or {})
    except ValueError as exc:
        raise DataError(f"{where}: {exc}") from None
