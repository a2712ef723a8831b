"""The MuJoCo twin mirroring the live stream: the mocap hand follows it, the robot acts on live decisions.

:class:`LiveTwinRunner` is a :class:`pace_twin.policies.twin.TwinRunner` whose human is the stream instead of a
drawn demonstration (:class:`StreamTwin`, a :class:`pace_twin.twin.Twin`): during a human-only action
the mocap hand follows the stream's positions (linear between samples, :class:`StreamPath`), the
estimator reads the hand from physics every 0.1 s as in every twin episode, and the action ends by the
end-of-action rule (the phase reaching ``end_phase``, :mod:`pace_twin.live.pipeline`) instead of at the
end of a recording. The rails and screws are seated by the hand in physics as usual; a live human's
blunders happen in the stream (nothing is scheduled). Joint actions keep the twin's scripted hand
motion with the robot (co-transport, key hand-over), the physical events the twin models; after one the
hand moves on to where the stream is.

Time: episode time 0 is the first stream sample; :meth:`LiveTwinRunner.advance` pulls stream samples
until the stream is ahead of the target time, then steps physics to it, so the twin runs at the stream's
pace (real time on a live stream, as fast as it can on ``--replay``) and lags it by at most one stream
sample. The robot's decisions come from the policy at its decision points, on the live observation. A
joint action under way when the stream ends is finished (its hand motion is the twin's own).
Renderers (:func:`pace_twin.render.episode.render_runners`) drive it like any runner.
"""

from __future__ import annotations

import collections
import functools
import time
from typing import Iterator, cast

import mujoco
import numpy as np

from pace_twin.live.pipeline import DEFAULT_END_PHASE
from pace_twin.live.receiver import StreamSample
from pace_twin.policies.twin import TwinRunner, resolve, twin_options
from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS
from pace_twin.twin.hand import HandPath
from pace_twin.twin.human_side import HumanSide
from pace_twin.twin.runner import Twin
from pace_twin.twin.states import HumanState

__all__ = ["StreamPath", "StreamHuman", "StreamTwin", "LiveTwinRunner"]

_NEVER = 1 << 62


class StreamPath(HandPath):
    """The hand at the stream's samples (physics time s, position m), linear between two, held at the
    newest. Keeps the last ``keep`` samples only."""

    def __init__(self, keep: int = 64):
        self._t: collections.deque[float] = collections.deque(maxlen=keep)
        self._p: collections.deque[np.ndarray] = collections.deque(maxlen=keep)
        self.start, self.end = 0.0, float("inf")

    def push(self, t: float, position: np.ndarray) -> None:
        if self._t and t <= self._t[-1]:
            return
        self._t.append(float(t))
        self._p.append(np.asarray(position, dtype=float))

    @property
    def latest(self) -> tuple[float, np.ndarray] | None:
        return (self._t[-1], self._p[-1]) if self._t else None

    @property
    def newest(self) -> tuple[float, np.ndarray]:
        """:attr:`latest` where the stream has a sample already (after the runner's first pull)."""
        return cast("tuple[float, np.ndarray]", self.latest)

    def position(self, t: float, data=None) -> np.ndarray:
        ts, ps = self._t, self._p
        if not ts:
            raise RuntimeError("StreamPath: no stream sample yet")
        if t >= ts[-1]:
            return ps[-1]
        if t <= ts[0]:
            return ps[0]
        i = len(ts) - 1
        while ts[i - 1] > t:
            i -= 1
        w = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
        return ps[i - 1] * (1.0 - w) + ps[i] * w


class StreamHuman(HumanSide):
    """A :class:`~pace_twin.twin.human_side.HumanSide` whose hand follows ``stream`` in the human-only actions
    and whose action ends when the estimated phase reaches ``end_phase``."""

    def __init__(self, stream: StreamPath, end_phase: float, **kwargs):
        self.stream = stream
        self.end_phase = end_phase
        super().__init__(**kwargs)

    def motion(self, action: str, n: int):
        return self.stream, _NEVER, {}

    def next_start(self, j: int) -> np.ndarray:
        return self.stream.newest[1]

    def sample_hand(self, n: int) -> None:
        super().sample_hand(n)
        if self.phase >= self.end_phase:  # the human's part is done: the action ends at this step
            self.replay_end = n


class StreamTwin(Twin):
    """A :class:`Twin` whose human follows ``stream`` (see the module docstring).

    ``phase`` is whether the *policy* sees the phase; the estimators always run (the end-of-action rule
    needs them).
    """

    def __init__(self, *, stream: StreamPath, end_phase: float = DEFAULT_END_PHASE, phase: bool = True, **kwargs):
        if not 0.0 < end_phase <= 1.0:
            raise ValueError(f"--end-phase: expected a phase in (0, 1], got {end_phase!r}")
        self.stream = stream
        self.end_phase = float(end_phase)
        self.policy_phase = bool(phase)
        kwargs["sensor"] = "ideal"  # the stream is the sensor: the estimator reads it as it comes
        super().__init__(phase=True, **kwargs)

    def _human_side(self, **kwargs) -> HumanSide:
        return StreamHuman(self.stream, self.end_phase, **kwargs)

    def human_state(self):
        j, elapsed, end = super().human_state()
        return j, elapsed, (end if self.human.state != HumanState.REPLAY else None)

    def phase_true(self):
        return None  # a live human has no ground-truth phase

    def phase_estimate(self) -> float:
        return super().phase_estimate() if self.policy_phase or HUMAN_ACTIONS[self.human.j].is_joint else 0.0

    def observation(self) -> np.ndarray:
        from pace_twin.tasks.observation import encode_observation

        j, elapsed, _ = self.human_state()
        return encode_observation(self._last_robot_action, j, elapsed, self.phase_estimate(), self.policy_phase)


class LiveTwinRunner(TwinRunner):
    """``live twin``: a twin episode whose human is ``samples`` (stream samples, e.g. from
    :func:`pace_twin.live.sources.network_samples`). Builds the twin, then blocks until the first sample.

    Args:
        policy: a policy name or object; its estimator and options are read as by
            :func:`pace_twin.policies.twin_runner`.
        seed, estimator, dataset, lam: as for :class:`~pace_twin.twin.TwinRunner` (the seed draws the
            tray and the robot's first move).
        samples: the stream.
        end_phase: the end-of-action rule's threshold.
    """

    def __init__(self, policy, samples: Iterator[StreamSample], seed: int = 0, *, end_phase: float = DEFAULT_END_PHASE,
                 **kwargs):
        self.samples = samples
        self.stream = StreamPath()
        self.stream_ended = False
        self.t0: float | None = None
        self.received = 0
        # the twin is built and reset first (the stream waits in the receiver's queue meanwhile); the
        # first sample then becomes episode time 0, before any physics step of the human's action
        self.twin_factory = functools.partial(StreamTwin, stream=self.stream, end_phase=end_phase)
        policy = resolve(policy)
        options = twin_options(policy, kwargs.pop("estimator", None), kwargs.pop("estimator_params", None))
        super().__init__(policy, seed, **options, **kwargs)
        self._origin_s = self.twin.robot_offset
        first = self._pull()
        if first is None:
            raise ValueError("live twin: the stream ended before its first sample (check --port / --timeout)")
        # before time 0 the hand held the drawn demonstration's start; the hand is visual only (no
        # contacts), so showing it where the stream is changes nothing physical
        self.twin.data.mocap_pos[self.twin.scene.hand_mocap] = first.position
        mujoco.mj_kinematics(self.twin.model, self.twin.data)
        self._wall_start = time.perf_counter()

    def _pull(self) -> StreamSample | None:
        try:
            sample = next(self.samples)
        except StopIteration:
            self.stream_ended = True
            return None
        if self.t0 is None:
            self.t0 = sample.t
        self.received += 1
        self.stream.push(self._origin_s + sample.t - self.t0, sample.position)
        return sample

    @property
    def done(self) -> bool:
        return super().done or (self.stream_ended and self.twin.time >= self._stream_time() - 1e-9
                                and not self._scripted())

    def _scripted(self) -> bool:
        """The human is in a joint action, whose hand motion the twin scripts: it goes on without the stream."""
        return self.twin.human_activity in (HumanState.REACHING, HumanState.WAITING, HumanState.JOINT)

    def _stream_time(self) -> float:
        """Episode time of the newest stream sample."""
        return self.stream.newest[0] - self._origin_s

    def advance(self, seconds: float) -> None:
        """Take in the stream up to ``seconds`` ahead, then step the twin there (less at its end)."""
        target = self.twin.time + max(0.0, float(seconds))
        while not self.stream_ended and self._stream_time() < target:
            self._pull()
        end = target if (self.stream_ended and self._scripted()) else min(target, self._stream_time())
        super().advance(max(0.0, end - self.twin.time))

    def run(self, seconds: float | None = None) -> dict:
        """Follow the stream to its end (or ``seconds`` of it); returns :meth:`summary`."""
        while not self.done and (seconds is None or self.time < seconds - 1e-9):
            self.advance(0.1 if seconds is None else min(0.1, seconds - self.time))
        return self.summary()

    def summary(self) -> dict:
        out = super().summary()
        wall = time.perf_counter() - self._wall_start
        out.update({"source": "live stream", "stream_samples": self.received,
                    "stream_seconds": round(self._stream_time(), 4), "wall_since_first_sample_s": round(wall, 3)})
        return out
