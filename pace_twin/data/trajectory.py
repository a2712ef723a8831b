"""Demonstration types: one hand trajectory (`Trajectory`) and the per-action splits (`Dataset`).

A trajectory is the right hand's position in the workcell frame (metres, z up), sampled every ``dt``
seconds, for one human-only action (``rail_placing``, ``screw_placing``, ``screwing``) done by one
subject in one trial. Synthetic trajectories also carry their exact ground-truth phase.

Splits (the paper's protocol, docs/workcell.md), per action:

- ``reference``: one extra demonstration, the DTW reference;
- ``train``: 5 training subjects x 3 trials (15), trains the policy;
- ``validation``: the same 5 subjects x 1 trial (5), validates the policy;
- ``training``: ``train`` + ``validation`` (20), for estimator tuning and completion-time fitting;
- ``test``: 12 subjects x 2 trials (24), two of the subjects also training subjects.
"""

from __future__ import annotations

import copy
import hashlib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS, check_action

__all__ = ["Trajectory", "Dataset", "SPLITS", "STORED_SPLITS", "REPLAY_SPLITS", "MIN_SAMPLES", "min_jerk",
           "sample_count", "stretch"]

#: Splits stored in a dataset (each trajectory belongs to exactly one).
STORED_SPLITS = ("reference", "train", "validation", "test")
#: Every split name `Dataset.split` accepts; ``training`` is ``train`` + ``validation``.
SPLITS = ("reference", "train", "validation", "training", "test")
#: The splits whose demonstrations an episode can replay (every split but the reference).
REPLAY_SPLITS = tuple(s for s in SPLITS if s != "reference")
#: A trajectory needs at least this many samples to be usable (estimators and DTW windows need a few).
MIN_SAMPLES = 10


def min_jerk(s):
    """The minimum-jerk time scaling ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` in [0, 1] (a float or an array):
    0 to 1 with zero velocity and acceleration at both ends."""
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def sample_count(duration_s: float, dt: float) -> int:
    """Samples of a stream lasting ``duration_s`` at period ``dt``: ``round(duration / dt) + 1`` (>= 2)."""
    return max(2, int(round(duration_s / dt)) + 1)


def stretch(positions: np.ndarray, n: int) -> np.ndarray:
    """Resample ``positions`` (m, d) linearly onto ``n`` samples spanning the same (stretched) time axis.

    Sample ``i`` of the result is the demonstration at fraction ``i / (n - 1)`` of its duration, so with
    the original period kept the trajectory lasts ``(n - 1) * dt`` seconds. The first and last samples are
    kept exactly; ``n == m`` gives the samples back unchanged. Returns (n, d) float64.
    """
    positions = np.asarray(positions, dtype=np.float64)
    m = positions.shape[0]
    # np.linspace(0.0, m - 1.0, n) with its arithmetic spelled out (the same bits, without its generality:
    # this runs for every new phase stream of PaceAssembly-v0): i * step, the last sample exactly m - 1
    src = np.arange(n, dtype=np.float64)
    if n > 1:
        step = (m - 1.0) / (n - 1)
        if step == 0:
            src /= n - 1
            src *= m - 1.0
        else:
            src *= step
        src[-1] = m - 1.0
    lo = src.astype(np.int64)  # floor: src >= 0
    np.minimum(lo, m - 2, out=lo)
    w = (src - lo)[:, None]
    return positions.take(lo, axis=0) * (1.0 - w) + positions.take(lo + 1, axis=0) * w  # (take: a faster gather)


def _freeze(value):
    """Lists (e.g. JSON arrays) become tuples, all the way down, so metadata cannot be changed in place."""
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, Mapping):
        return MappingProxyType({k: _freeze(v) for k, v in value.items()})
    return value


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=np.float64, copy=True)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One demonstration of one action: right-hand positions sampled every ``dt`` seconds.

    Attributes:
        action: human-only action id (``rail_placing``, ``screw_placing``, ``screwing``).
        subject: subject id (int >= 0).
        trial: trial number of that subject (int >= 0).
        dt: sample period, s (> 0).
        positions: (m, 3) right-hand position, m, workcell frame (z up); finite, m >= MIN_SAMPLES.
        phase: (m,) exact ground-truth phase in [0, 1], non-decreasing, 0 first and 1 last; or None when
            unknown (recorded data).
        source: where it came from (``"synthetic"``, a file path, ...).
        meta: extra facts (for synthetic data: ``blunders``, the number of rails dropped and placed again).
        clean_positions: (m, 3) the hand's true positions before the sensor's errors, m (synthetic data:
            the generated motion; ``positions`` is what the sensor recorded of it), or None when unknown
            (recorded data). What the twin's hand should replay, its simulated sensor
            (``pace_twin.twin.sensor``) adding the errors; a trajectory without it is replayed as recorded.
            Not part of :meth:`Dataset.fingerprint`.

    The arrays are read-only copies. Invalid values raise ValueError naming the field.
    """

    action: str
    subject: int
    trial: int
    dt: float
    positions: np.ndarray
    phase: np.ndarray | None = None
    source: str = "synthetic"
    meta: Mapping = field(default_factory=dict)
    clean_positions: np.ndarray | None = None

    def __post_init__(self) -> None:
        where = f"trajectory {self.source} ({self.action}, subject {self.subject}, trial {self.trial})"
        check_action(self.action, where=where)
        for name in ("subject", "trial"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{where}: field {name!r} must be an integer >= 0, got {value!r}")
            object.__setattr__(self, name, int(value))
        dt = float(self.dt)
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"{where}: field 'dt' must be a finite period > 0 s, got {self.dt!r}")
        object.__setattr__(self, "dt", dt)
        positions = np.asarray(self.positions, dtype=np.float64)
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise ValueError(f"{where}: field 'positions' must have shape (m, 3), got {positions.shape}")
        if positions.shape[0] < MIN_SAMPLES:
            raise ValueError(
                f"{where}: too short to use: {positions.shape[0]} samples, need at least {MIN_SAMPLES}"
            )
        bad = ~np.isfinite(positions).all(axis=1)
        if bad.any():
            raise ValueError(f"{where}: field 'positions' has NaN/inf at sample {int(np.argmax(bad))}")
        object.__setattr__(self, "positions", _frozen(positions))
        if self.phase is not None:
            phase = np.asarray(self.phase, dtype=np.float64)
            if phase.shape != (positions.shape[0],):
                raise ValueError(
                    f"{where}: field 'phase' must have shape ({positions.shape[0]},), got {phase.shape}"
                )
            if not np.isfinite(phase).all():
                raise ValueError(f"{where}: field 'phase' has NaN/inf at sample {int(np.argmax(~np.isfinite(phase)))}")
            if phase[0] != 0.0 or phase[-1] != 1.0:
                raise ValueError(f"{where}: field 'phase' must start at 0 and end at 1, got {phase[0]}..{phase[-1]}")
            drops = np.diff(phase) < 0
            if drops.any():
                raise ValueError(f"{where}: field 'phase' decreases at sample {int(np.argmax(drops)) + 1}")
            object.__setattr__(self, "phase", _frozen(phase))
        if self.clean_positions is not None:
            clean = np.asarray(self.clean_positions, dtype=np.float64)
            if clean.shape != positions.shape:
                raise ValueError(f"{where}: field 'clean_positions' must have shape {positions.shape}, got {clean.shape}")
            if not np.isfinite(clean).all():
                raise ValueError(f"{where}: field 'clean_positions' has NaN/inf")
            object.__setattr__(self, "clean_positions", _frozen(clean))
        object.__setattr__(self, "meta", MappingProxyType({k: _freeze(v) for k, v in dict(self.meta).items()}))

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    def __deepcopy__(self, memo: dict) -> "Trajectory":
        """Itself: a trajectory is immutable (``gym.make`` deep-copies its keyword arguments)."""
        return self

    @property
    def n_samples(self) -> int:
        """m, the number of samples."""
        return len(self)

    @property
    def duration(self) -> float:
        """``(m - 1) * dt``, seconds."""
        return (len(self) - 1) * self.dt

    @property
    def times(self) -> np.ndarray:
        """(m,) sample times from 0, seconds."""
        return np.arange(len(self)) * self.dt

    @property
    def name(self) -> str:
        """A short id, e.g. ``rail_placing/s01_t02``."""
        return f"{self.action}/s{self.subject:02d}_t{self.trial:02d}"

    def warped(self, duration: float) -> "Trajectory":
        """This demonstration time-warped (uniformly) to last ``duration`` seconds at the same ``dt``.

        The sample count is ``sample_count(duration, dt)``, so the result lasts ``(n - 1) * dt``, at most
        ``dt / 2`` off ``duration``: exactly the stretched demonstration whose samples ``PaceAssembly-v0``
        reveals to its estimator (:func:`stretch`, linear), so a twin replaying it with an ideal sensor
        feeds the estimator the POMDP's samples. Positions, clean positions and phase are resampled with :func:`stretch`
        (the phase stays 0 first, 1 last, non-decreasing); the times of ``meta["events"]`` are scaled by
        the same factor, and ``meta["warped_from_s"]`` records the original duration. Other fields are
        kept (``fallen_position`` and ``transient_end_phase`` do not depend on time).

        The twin calls it as ``trajectory.warped(draw.human_duration(action))`` with the draw of
        ``pace_twin.tasks.timeline.draw_episode``; an unstretched replay uses the trajectory itself.

        Raises:
            ValueError: ``duration`` not a finite number of seconds > 0, or too short for ``MIN_SAMPLES``
                samples at this ``dt``.
        """
        where = f"Trajectory.warped ({self.name})"
        if isinstance(duration, bool) or not isinstance(duration, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"{where}: field 'duration' must be a finite number of seconds > 0, got {duration!r}")
        n = sample_count(float(duration), self.dt)
        if n < MIN_SAMPLES:
            raise ValueError(f"{where}: field 'duration' must give at least {MIN_SAMPLES} samples at dt = "
                             f"{self.dt} s (>= {(MIN_SAMPLES - 1.5) * self.dt:.3g} s), got {duration!r} s")
        factor = (n - 1) / (len(self) - 1)
        meta = dict(self.meta)
        if "events" in meta:
            meta["events"] = [[float(event[0]) * factor, *event[1:]] for event in meta["events"]]
        meta.setdefault("warped_from_s", self.duration)
        # a * (1 - w) + a * w can round 1 ulp below a on a hold: keep the phase non-decreasing
        phase = None if self.phase is None else np.maximum.accumulate(stretch(self.phase[:, None], n)[:, 0])
        clean = None if self.clean_positions is None else stretch(self.clean_positions, n)
        return Trajectory(self.action, self.subject, self.trial, self.dt, stretch(self.positions, n), phase,
                          self.source, meta, clean_positions=clean)

    def __repr__(self) -> str:
        return (f"Trajectory({self.name}, m={len(self)}, dt={self.dt}, duration={self.duration:.1f} s, "
                f"phase={'yes' if self.phase is not None else 'no'}, source={self.source!r})")


class Dataset:
    """Demonstrations per action and split.

    Args:
        splits: ``{action: {split: [Trajectory, ...]}}`` with split in ``STORED_SPLITS``; the
            ``reference`` split holds at most one trajectory. Missing splits are empty.
        meta: provenance (generator version, seed, knobs, source) carried into manifests.

    ``split(action, name)`` also accepts ``training`` (``train`` + ``validation``, in that order).
    """

    def __init__(self, splits: Mapping[str, Mapping[str, Iterable[Trajectory]]], meta: Mapping | None = None):
        self._splits: dict[str, dict[str, tuple[Trajectory, ...]]] = {}
        dts = set()
        for action in splits:
            check_action(action, where="dataset")
        for action in HUMAN_ONLY_ACTIONS:
            if action not in splits:
                continue
            given = splits[action]
            unknown = set(given) - set(STORED_SPLITS)
            if unknown:
                raise ValueError(f"dataset, action {action!r}: unknown split(s) {sorted(unknown)}; "
                                 f"expected {', '.join(STORED_SPLITS)}")
            per = {}
            for name in STORED_SPLITS:
                items = tuple(given.get(name, ()))
                for traj in items:
                    if not isinstance(traj, Trajectory):
                        raise ValueError(f"dataset, {action}/{name}: expected Trajectory, got {type(traj).__name__}")
                    if traj.action != action:
                        raise ValueError(f"dataset, {action}/{name}: holds a {traj.action!r} trajectory ({traj.name})")
                    dts.add(traj.dt)
                per[name] = items
            if len(per["reference"]) > 1:
                raise ValueError(f"dataset, action {action!r}: at most one reference, got {len(per['reference'])}")
            if any(per.values()):
                self._splits[action] = per
        if len(dts) > 1:
            raise ValueError(f"dataset: trajectories must share one dt, got {sorted(dts)}")
        self.dt: float | None = dts.pop() if dts else None
        self._meta = copy.deepcopy(dict(meta or {}))

    @property
    def meta(self) -> dict:
        """Provenance (a copy): ``source``, and for synthetic data ``generator`` (name, version, seed, config)."""
        return copy.deepcopy(self._meta)

    @property
    def actions(self) -> tuple[str, ...]:
        """The actions that have demonstrations, in task order."""
        return tuple(self._splits)

    def _action(self, action: str) -> dict[str, tuple[Trajectory, ...]]:
        check_action(action)
        if action not in self._splits:
            raise ValueError(f"dataset has no demonstrations of action {action!r}; it has {', '.join(self.actions) or 'none'}")
        return self._splits[action]

    def reference(self, action: str) -> Trajectory:
        """The DTW reference demonstration of ``action``."""
        refs = self._action(action)["reference"]
        if not refs:
            raise ValueError(f"dataset has no reference demonstration of action {action!r}")
        return refs[0]

    def split(self, action: str, name: str) -> list[Trajectory]:
        """The trajectories of ``action`` in split ``name`` (one of ``SPLITS``)."""
        if name not in SPLITS:
            raise ValueError(f"split: unknown split {name!r}; expected one of {', '.join(SPLITS)}")
        per = self._action(action)
        if name == "training":
            return list(per["train"] + per["validation"])
        return list(per[name])

    def episode_trajectories(self, draw, split: str, *, unstretched: bool = False) -> dict[str, Trajectory]:
        """``{action: Trajectory}``: what an episode replays for each human-only action, given ``draw``
        (a :class:`pace_twin.tasks.timeline.EpisodeDraw`, e.g. ``draw_episode(seed, ...)``) and the replay
        ``split`` it was drawn for: demonstration ``draw.demonstrations[action]`` of the split, warped to
        ``draw.human_duration(action)`` (:meth:`Trajectory.warped`), or as recorded with ``unstretched``."""
        out = {}
        for action, index in draw.demonstrations.items():
            demos = self.split(action, split)
            if not 0 <= index < len(demos):
                raise ValueError(f"episode_trajectories: demonstration {index} of {action!r} is not in split "
                                 f"{split!r} ({len(demos)} demonstrations): was the draw made for this split?")
            out[action] = demos[index] if unstretched else demos[index].warped(draw.human_duration(action))
        return out

    def trajectories(self, action: str | None = None) -> Iterator[tuple[str, Trajectory]]:
        """Yield ``(split, trajectory)`` over stored splits, for one action or all."""
        for act in (self.actions if action is None else (action,)):
            per = self._action(act)
            for name in STORED_SPLITS:
                for traj in per[name]:
                    yield name, traj

    def __len__(self) -> int:
        return sum(1 for _ in self.trajectories())

    def fingerprint(self) -> str:
        """sha256 (16 hex digits) over every trajectory's action, split, name, dt, positions and phase: equal
        for equal data, whichever object holds it (computed once: trajectories are read-only)."""
        memo = self.__dict__.get("_fingerprint")
        if memo is None:
            h = hashlib.sha256()
            for split, traj in self.trajectories():
                h.update(f"{traj.action}|{split}|{traj.name}|{traj.dt!r}|".encode())
                h.update(np.ascontiguousarray(traj.positions, dtype=np.float64).tobytes())
                if traj.phase is not None:
                    h.update(np.ascontiguousarray(traj.phase, dtype=np.float64).tobytes())
            memo = self.__dict__["_fingerprint"] = h.hexdigest()[:16]
        return memo

    def __repr__(self) -> str:
        counts = ", ".join(
            f"{a}: " + "/".join(str(len(self._splits[a][s])) for s in STORED_SPLITS) for a in self.actions
        )
        return f"Dataset({counts} [reference/train/validation/test], dt={self.dt})"
