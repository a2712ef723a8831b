"""An Xsens-MVN-like error model of a tracked hand position: white noise, a slow drift of the global
position, and dropped frames. One implementation for the synthetic demonstrations, the robustness suite's
sensor perturbations and the twin's hand sensor (``pace_twin.twin.sensor``, which adds latency).

Defaults from published figures (none of them is a hand-position error of MVN against optical capture,
which was not found):

- white noise 2 mm per axis: the sensor's orientation repeatability of 0.2 deg (Xsens MTi/MTx User Manual
  MT0100P rev N, section 4.2) over a 0.6 m shoulder-to-wrist lever (ANSUR II acromion-radiale plus
  radiale-stylion, about 0.55-0.60 m) is 2.1 mm;
- slow drift 10 mm per axis (standard deviation): the sensor's static heading accuracy of 1.0 deg (same
  manual; roll/pitch 0.5 deg) over the same lever is 10.5 mm. The hand at an assembly table moves slowly
  and mostly stays near one place, so the static figure is used rather than the dynamic 2 deg RMS (21
  mm), which stays in reach of the robustness suite's drift levels; the about 35 mm mean arm-position
  error of IMU methods against Vicon (Filippeschi A. et al., *Sensors* 17(6):1257, 2017) bounds both from
  above. Modelled as a few sinusoids of 4-30 s period per axis (the error of a fused orientation wanders
  slowly; its spectrum is not published). (A 20 mm default was tried first: replayed in the twin, the
  recorded hand then missed screw seats by up to 7 cm, more than any person misses a hole she is
  pushing a screw into, since the twin replays the recording as the physical hand.)
- dropped frames 1 % (starts of a gap per frame), gaps of 2 frames on average: Awinda buffers and resends
  missed packets and bridges longer gaps on board (MVN User Manual MV0319P rev N, section 19.12), so a
  recording has few; a live network stream can lose far more (30-50 % reported for old MVN Analyze
  Network Streamer versions, ``pysio-hermes-mvn`` notes), which the robustness suite's levels cover. A
  dropped frame repeats the last received one (what a fixed-rate consumer of the stream sees).

:meth:`SensorModel.ideal` is the error-free sensor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SensorModel", "XSENS_MVN"]


@dataclass(frozen=True)
class SensorModel:
    """Errors of a tracked position. Lengths in m, periods in s.

    Attributes:
        noise_std: white noise per axis.
        drift_std: standard deviation per axis of the slow drift (three sinusoids per axis, periods
            uniform in ``drift_periods``, random phases).
        drift_periods: (lo, hi) range of the drift's periods.
        dropout_probability: per frame, the probability that a gap of dropped frames starts.
        dropout_mean_frames: mean length of a gap (geometric, >= 1 frame).
    """

    noise_std: float = 0.002
    drift_std: float = 0.01
    drift_periods: tuple[float, float] = (4.0, 30.0)
    dropout_probability: float = 0.01
    dropout_mean_frames: float = 2.0

    def __post_init__(self) -> None:
        for name in ("noise_std", "drift_std"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"SensorModel: field {name!r} must be finite and >= 0, got {value!r}")
        if not 0.0 <= self.dropout_probability < 1.0:
            raise ValueError(f"SensorModel: field 'dropout_probability' must be in [0, 1), got "
                             f"{self.dropout_probability!r}")
        if not self.dropout_mean_frames >= 1.0:
            raise ValueError(f"SensorModel: field 'dropout_mean_frames' must be >= 1, got {self.dropout_mean_frames!r}")
        lo, hi = self.drift_periods
        if not 0 < lo <= hi:
            raise ValueError(f"SensorModel: field 'drift_periods' must be (lo, hi) with 0 < lo <= hi, got {(lo, hi)}")

    @classmethod
    def ideal(cls) -> "SensorModel":
        """The error-free sensor: :meth:`apply` returns its input unchanged."""
        return cls(noise_std=0.0, drift_std=0.0, dropout_probability=0.0)

    def drift_waves(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """The drift's random draws: periods (3 axes, 3 waves) s and phases (3, 3) rad."""
        periods = rng.uniform(*self.drift_periods, (3, 3))
        phases = rng.uniform(0.0, 2 * np.pi, (3, 3))
        return periods, phases

    def drift_at(self, waves: tuple[np.ndarray, np.ndarray], times: np.ndarray) -> np.ndarray:
        """(m, 3) slow drift at ``times`` (m,) s for the draws ``waves`` of :meth:`drift_waves`."""
        periods, phases = waves
        sines = np.sin(2 * np.pi * np.asarray(times, dtype=float)[:, None, None] / periods + phases)  # (m, axis, wave)
        return self.drift_std * np.sqrt(2.0 / 3.0) * sines.sum(axis=2)

    def drift(self, rng: np.random.Generator, times: np.ndarray) -> np.ndarray:
        """(m, 3) slow drift at ``times`` (m,) s."""
        return self.drift_at(self.drift_waves(rng), times)

    def dropped(self, rng: np.random.Generator, m: int) -> np.ndarray:
        """(m,) bool: which of ``m`` frames are lost (never the first)."""
        lost = np.zeros(m, dtype=bool)
        starts = rng.random(m) < self.dropout_probability
        lengths = rng.geometric(1.0 / self.dropout_mean_frames, m)
        for k in np.flatnonzero(starts[1:]) + 1:
            lost[k:k + lengths[k]] = True
        return lost

    def apply(self, positions: np.ndarray, dt: float, rng: np.random.Generator) -> np.ndarray:
        """``positions`` (m, 3) m sampled every ``dt`` s as this sensor records them: plus noise and drift,
        and each dropped frame replaced by the last received one. The draws are made whatever the
        settings (so one knob's level does not change another's random numbers); the ideal sensor returns
        an unchanged copy."""
        positions = np.array(positions, dtype=float, copy=True)
        m = len(positions)
        noise = rng.normal(0.0, 1.0, positions.shape)
        drift = self.drift(rng, np.arange(m) * dt)
        lost = self.dropped(rng, m)
        if self.noise_std:
            positions += self.noise_std * noise
        if self.drift_std:
            positions += drift
        if lost.any():
            kept = np.flatnonzero(~lost)
            positions = positions[kept[np.searchsorted(kept, np.arange(m), side="right") - 1]]
        return positions


#: The default model (see the module docstring for the sources).
XSENS_MVN = SensorModel()
