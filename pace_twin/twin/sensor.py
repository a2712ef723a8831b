"""A simulated Xsens hand-position sensor between the twin's hand and the progress estimator.

A MuJoCo ``framepos`` sensor on the hand body (:func:`add_hand_sensor`, called by ``scene.build_spec``)
gives the physical hand position every physics step; :class:`HandSensor` samples it at the tracker's
output rate, adds the errors of :class:`pace_twin.data.sensor.SensorModel` (white noise, slow drift,
dropped frames; the same model and defaults as the synthetic demonstrations), delays every frame by the
stream's latency, and :meth:`HandSensor.reading` gives what the estimator, sampling at its own 10 Hz,
sees at a time: the newest frame delivered by then (a dropped frame repeats the last received one, as
``SensorModel.apply`` does).

Figures:

- 60 Hz output: Xsens MVN's common output rates are 60-240 Hz (MVN real-time network streaming protocol
  specification, Xsens doc MV0305P rev N, 2018, section 2.4); 60 Hz is also the standard real-time
  streaming rate of Xsens DOT trackers (Xsens DOT user manual, output rates table). The lowest common rate
  is used since the estimator reads only 10 Hz of it.
- latency 1/30 s (two 60 Hz frames): no published end-to-end latency of the MVN network stream was found
  (Skogstad et al., "OSC Implementation and Evaluation of the Xsens MVN suit", NIME 2011, evaluate the
  stream but no figure could be read). On the tracker itself Xsens states "several milliseconds" from a
  physical event to the output (Xsens knowledge base, "Timing of data streams onboard the MTi"); the
  default adds one frame of on-board fusion and one of network and receiver buffering. An assumption.
- noise, drift and dropped frames: :mod:`pace_twin.data.sensor` (sources there).

All random draws come from the ``numpy.random.Generator`` the caller passes: the drift's periods and
phases at :meth:`HandSensor.reset`, then per block of ``BLOCK_FRAMES`` frames 3 normal, one uniform and
one geometric draw per frame, whatever the settings (so one knob's level does not move another's random
numbers). The drift is evaluated at the frames' time stamps.
"""

from __future__ import annotations

from bisect import bisect_right
from typing import cast

import mujoco
import numpy as np

from pace_twin.data.sensor import XSENS_MVN, SensorModel

__all__ = ["SENSOR_NAME", "HAND_BODY", "SENSOR_RATE_HZ", "ESTIMATOR_RATE_HZ", "DEFAULT_LATENCY_S",
           "add_hand_sensor", "HandSensor"]

#: The ``framepos`` sensor's name in the scene, and the body it tracks.
SENSOR_NAME = "hand_position"
HAND_BODY = "human_hand"
SENSOR_RATE_HZ = 60.0
#: The progress estimator's sampling rate (the demonstrations' 0.1 s).
ESTIMATOR_RATE_HZ = 10.0
DEFAULT_LATENCY_S = 2.0 / SENSOR_RATE_HZ
#: Frames whose errors are drawn at once (10 s at 60 Hz): drawing per frame would cost more than the rest.
BLOCK_FRAMES = 600


def add_hand_sensor(spec: mujoco.MjSpec, body: str = HAND_BODY, name: str = SENSOR_NAME) -> None:
    """Add a ``framepos`` sensor reading the world position (3,) m of ``body``'s frame origin (for the mocap
    hand: its tracked position, ``mocap_pos``)."""
    spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=mujoco.mjtObj.mjOBJ_XBODY,
                    objname=body)


class HandSensor:
    """The hand sensor's stream: frames sampled from the ``framepos`` sensor, with errors and latency.

    Args:
        model: a compiled model with the sensor ``sensor_name`` (:func:`add_hand_sensor`).
        rng: the generator of every random draw (derive it from the episode's seed).
        errors: noise, drift and dropped frames (default the Xsens MVN model; ``SensorModel.ideal()``
            for none).
        latency_s: delay from a frame's sample time to its delivery, s (>= 0).
        rate_hz: the sensor's output rate.
        sensor_name: the ``framepos`` sensor to read.

    Call :meth:`sample` every physics step (after ``mj_step``, with the twin's time), :meth:`reading` at
    the estimator's ticks, :meth:`reset` at the start of an episode.
    """

    def __init__(self, model: mujoco.MjModel, rng: np.random.Generator, errors: SensorModel = XSENS_MVN, *,
                 latency_s: float = DEFAULT_LATENCY_S, rate_hz: float = SENSOR_RATE_HZ,
                 sensor_name: str = SENSOR_NAME):
        sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, sensor_name)
        if sensor < 0:
            raise ValueError(f"HandSensor: the model has no sensor {sensor_name!r} (add it with add_hand_sensor)")
        if model.sensor_type[sensor] != mujoco.mjtSensor.mjSENS_FRAMEPOS:
            raise ValueError(f"HandSensor: sensor {sensor_name!r} must be a framepos sensor")
        if not (np.isfinite(latency_s) and latency_s >= 0):
            raise ValueError(f"HandSensor: latency_s must be finite and >= 0 s, got {latency_s!r}")
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"HandSensor: rate_hz must be > 0, got {rate_hz!r}")
        adr = int(model.sensor_adr[sensor])
        self._slice = slice(adr, adr + 3)
        self.sensor_name = sensor_name
        self.body = model.body(int(model.sensor_objid[sensor])).name
        self.errors = errors
        self.latency_s = float(latency_s)
        self.rate_hz = float(rate_hz)
        self.reset(rng)

    @classmethod
    def ideal(cls, model: mujoco.MjModel, rng: np.random.Generator, **kwargs) -> "HandSensor":
        """The error-free sensor without latency: readings are the physical positions at the sample times."""
        return cls(model, rng, SensorModel.ideal(), latency_s=0.0, **kwargs)

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new stream (no frames) drawing from ``rng``."""
        self.rng = rng
        self._waves = self.errors.drift_waves(rng)
        self._t0: float | None = None
        self._next = 0
        self._lost_until = 0
        #: per frame: its time stamp ``t0 + k / rate_hz`` (s), the time of the physics step that read it (s),
        #: the physical position (3,) m, the received (erroneous) position (3,) m, whether it was dropped
        self.stamps: list[float] = []
        self.times: list[float] = []
        self.true_positions: list[np.ndarray] = []
        self.positions: list[np.ndarray] = []
        self.dropped: list[bool] = []

    def sample(self, data: mujoco.MjData, t: float) -> bool:
        """Take a frame if one is due at time ``t`` (s; the first call sets the stream's time origin). Returns
        whether a frame was taken. Frame k (time stamp ``t0 + k / rate_hz``) is read at the first call with
        ``t >= t0 + k / rate_hz``: the physics step nearest after its stamp (within one step, 2 ms)."""
        if self._t0 is None:
            self._t0 = float(t)
        k = self._next
        if t < self._t0 + k / self.rate_hz - 1e-9:
            return False
        self._next = k + 1
        true = np.array(data.sensordata[self._slice], dtype=float)
        j = k % BLOCK_FRAMES
        if j == 0:
            self._draw_block(k)
        if k > 0 and self._starts[j]:  # a gap starts here (never at the first frame), as SensorModel.dropped
            self._lost_until = max(self._lost_until, k + int(self._lengths[j]))
        lost = k < self._lost_until
        if lost:
            measured = self.positions[-1]
        else:
            measured = true + self._error[j]
        self.stamps.append(self._t0 + k / self.rate_hz)
        self.times.append(float(t))
        self.true_positions.append(true)
        self.positions.append(measured)
        self.dropped.append(lost)
        return True

    def _draw_block(self, k: int) -> None:
        """The errors of frames k .. k + BLOCK_FRAMES - 1: noise, gap starts and lengths (drawn whatever the
        settings), and the drift at the frames' time stamps."""
        e, rng = self.errors, self.rng
        noise = rng.normal(0.0, 1.0, (BLOCK_FRAMES, 3))
        self._starts = rng.random(BLOCK_FRAMES) < e.dropout_probability
        self._lengths = rng.geometric(1.0 / e.dropout_mean_frames, BLOCK_FRAMES)
        error = np.zeros((BLOCK_FRAMES, 3))
        if e.noise_std:
            error += e.noise_std * noise
        if e.drift_std:
            t0 = cast(float, self._t0)  # set by the stream's first frame
            error += e.drift_at(self._waves, t0 + (k + np.arange(BLOCK_FRAMES)) / self.rate_hz)
        self._error = error

    def reading(self, t: float) -> np.ndarray | None:
        """(3,) m: what the estimator sees at time ``t``: the newest frame delivered by then (time stamp at or
        before ``t - latency_s``); None before the first frame arrives."""
        k = bisect_right(self.stamps, t - self.latency_s + 1e-9)
        return None if k == 0 else self.positions[k - 1].copy()

    def describe(self) -> dict:
        """The sensor for the twin's JSON summary (key ``sensor``): every parameter, units in the keys."""
        e = self.errors
        ideal = e == SensorModel.ideal() and self.latency_s == 0.0
        return {
            "model": "ideal" if ideal else ("xsens-mvn" if e == XSENS_MVN else "custom"),
            "kind": "framepos",
            "body": self.body,
            "rate_hz": self.rate_hz,
            "estimator_rate_hz": ESTIMATOR_RATE_HZ,
            "latency_s": self.latency_s,
            "noise_std_m": e.noise_std,
            "drift_std_m": e.drift_std,
            "drift_period_min_s": e.drift_periods[0],
            "drift_period_max_s": e.drift_periods[1],
            "dropout_probability": e.dropout_probability,
            "dropout_mean_frames": e.dropout_mean_frames,
        }
