"""Synthetic Xsens-like hand demonstrations of the chair assembly's human-only actions (the working hand:
the right one of right-handers, as in the paper's recordings; a left-hander's left hand, a choice of this
project, since the paper does not say how left-handers were tracked).

Each action is a *script* of via points taken from the workcell geometry (``pace_twin.tasks.workcell``):
the hand reaches for the very rail starts, rail slots, screw starts, screw holes that the MuJoCo scene
places. Between via points the hand follows minimum-jerk segments (optionally with a vertical arc), with
dwell times at grasps and insertions:

- ``rail_placing``: 4 reach-grasp-carry-insert cycles, rail k from ``RAIL_STARTS[k]`` to ``RAIL_SLOTS[k]``.
  A rail is pushed vertically into its seat from above, held at its top end, so the hand rises to about
  ``RAIL_LENGTH`` above the slot: one height peak per rail (about 0.4 m amplitude). A *blunder*: the rail
  falls after placing and is picked up and placed again (a fifth peak).
- ``screw_placing``: an unstructured transient (the hand adjusts the seated left side: random short
  moves on its top face), then 3 cycles from ``SCREW_STARTS[k]`` to above ``SCREW_HOLES[k]`` and down
  into it (about 0.6 m amplitude).
- ``screwing``: the hand holds the Allen key just received at ``HANDOVER_POINT``, drives the screws in
  ``SCREW_HOLES[0]`` and ``SCREW_HOLES[1]`` (per turn of the key a wrist rotation moves the hand on a small
  arc around the screw's axis, at the subject's own lever radius, height and angle, and swings it back on
  the key; a regrip, every few turns, lifts the key out and re-seats it; the screw sinks as it is driven
  and its last turns are shorter and slower), then puts the key down on the assembly table (about 0.5 m
  amplitude).

Subjects (`SubjectStyle`, drawn once per subject): a body from ANSUR II anthropometry by sex, left-handed
at the population rate (`pace_twin.data.anthropometry`: the tracked hand is the working hand); a stance
(where they stand along the assembly table and how close, how far they lean forward); a tempo (speed,
their own time per key turn) and a style (pause and hesitation habit, amplitude of lifts, how far a
carrying path bends towards the body, the forearm's angle at rest, where and how the key is held, the
wrist rotation per key turn and how many turns between regrips). The via points are where the workcell
puts them (a rail goes into its slot wherever the person stands; the wrist sits a hand-size-dependent
grip offset from what the fingers hold), while the rest pose, the carrying paths and their lifts and the
hand's place on the key follow from the body and stance. Per trial: speed, target jitter, non-uniform
timing (every segment's duration is scaled by its own random factor), pauses after and hesitations inside
scripted moves, the number of key turns (the screw needs about ``screw_rotation`` rad; one more or less),
blunders, and the Xsens-like sensor error (`pace_twin.data.sensor`: white noise, slow drift, dropped
frames).

Exact phase: every scripted segment has a nominal duration; the phase at a sample is the nominal time
elapsed along the script divided by the script's nominal total, so it runs from exactly 0 to exactly 1,
is non-decreasing, and stays constant during unscripted motion (pauses, blunder recovery).

Determinism: each trajectory draws from its own ``numpy.random.default_rng([seed, action_index, subject,
trial])`` and each subject's style from ``default_rng([seed, STYLE_STREAM, subject])``, so a trajectory
does not depend on what else is generated or in which order; a trial's draws do not depend on the
subject's style, so the same trial of the same subject standing elsewhere or working with the other hand
(``generate_trajectory(..., style=...)``) keeps its timing and exact phase. Positions and phases are
rounded to 1e-6 (micrometres), so files written with the shortest exact float text are stable and compact.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, fields, replace
from statistics import NormalDist
from typing import Any

import numpy as np

from pace_twin.data.anthropometry import ANSUR_II, Body
from pace_twin.data.sensor import XSENS_MVN, SensorModel
from pace_twin.data.trajectory import Dataset, Trajectory, min_jerk
from pace_twin.tasks import workcell as wc
from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS, check_action

__all__ = [
    "GENERATOR_VERSION",
    "DEFAULT_SEED",
    "GeneratorConfig",
    "SubjectStyle",
    "TRAIN_SUBJECTS",
    "TRAIN_TRIALS",
    "VALIDATION_TRIAL",
    "REFERENCE_SUBJECT",
    "REFERENCE_TRIAL",
    "TEST_SUBJECTS",
    "trials_in_test",
    "generate_trajectory",
    "generate_dataset",
]

#: Bumped whenever the same seed would give different numbers.
GENERATOR_VERSION = "2"
#: The built-in dataset's seed.
DEFAULT_SEED = 2025
#: Extra stream id for the per-subject style draws (distinct from action indices 0..2).
STYLE_STREAM = 1000  # (and STYLE_STREAM + 1, + 2 for the orders of the stratified speeds and turn rates)

#: The paper's protocol (docs/workcell.md): 5 training subjects x 4 trials (trials 1-3 train, trial 4 validates),
#: one extra demonstration of subject 1 as the reference, 12 test subjects x 2 trials, two of them
#: (subjects 2 and 3) also training subjects.
TRAIN_SUBJECTS = (1, 2, 3, 4, 5)
TRAIN_TRIALS = (1, 2, 3)
VALIDATION_TRIAL = 4
REFERENCE_SUBJECT = 1
REFERENCE_TRIAL = 5
TEST_SUBJECTS = (2, 3, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15)
_TEST_ONLY_SUBJECTS = tuple(s for s in TEST_SUBJECTS if s not in TRAIN_SUBJECTS)


def trials_in_test(subject: int) -> tuple[int, int]:
    """Trial numbers of a test subject's two trials: numbered after any training trials they recorded."""
    return (5, 6) if subject in TRAIN_SUBJECTS else (1, 2)



@dataclass(frozen=True)
class GeneratorConfig:
    """Every knob of the generator. Durations in s, lengths in m, angles in rad; "log-sd" is the standard
    deviation of a log-normal factor with mean 1. Bodies come from `pace_twin.data.anthropometry` (ANSUR
    II by sex, handedness at the population rate); the ranges below that cite no source are choices of
    this project (stated in the docstring of each).

    Attributes:
        dt: sample period, s (Xsens export at 10 Hz).
        speed_subject_std: log-sd of a subject's duration factor (users faster or slower than others).
        speed_trial_std: log-sd of one trial's duration factor.
        segment_timing_std: log-sd of each segment's own duration factor (non-uniform timing in a trial).
        pause_probability: mean probability of an extra pause after each scripted segment.
        pause_subject_std: log-sd of a subject's pause habit (multiplies ``pause_probability`` and
            ``hesitation_probability``).
        pause_mean_s: mean length of an extra pause (exponential), s.
        hesitation_probability: mean probability that a scripted move stops part-way and goes on after a
            short hesitation.
        hesitation_mean_s: mean length of a hesitation (exponential), s.
        amplitude_std: log-sd of a subject's scale of lifts and clearances above the targets.
        stance_std: (along the table, towards it) standard deviation of where a subject stands relative
            to ``workcell.HUMAN_STANCE``, m.
        lean_range: (lo, hi) uniform range of a subject's forward trunk lean at the table, rad.
        rest_angle_range: (lo, hi) uniform range of the forearm's angle below horizontal in the rest pose
            (upper arm hanging, elbow flexed), rad.
        reach_pull_range: (lo, hi) uniform range of how far a subject's carrying path bends towards the
            working shoulder (fraction of the way from the straight path's midpoint to the shoulder).
        target_jitter_std: per axis, a trial's offset of each reached target (grasp, slot, hole), m.
        key_lever_range: (lo, hi) uniform range of a subject's key lever radius (hand to screw axis), m.
        key_height_range: (lo, hi) uniform range of a subject's hand height above the screw head, m.
        key_azimuth_spread: full width of the uniform range of a subject's key angle around the screw
            axis, centred on the direction to the working shoulder, rad.
        turn_sweep_range: (lo, hi) uniform range of a subject's wrist rotation per key turn, rad (bounded
            by the forearm's functional 50 + 50 deg and typical 70 + 85 deg pronation-supination range,
            Morrey 1981 / Rickert 2008).
        screw_rotation: how far a screw is turned to drive it home, rad: a subject needs about
            ``screw_rotation / sweep`` turns, one more or less per trial.
        turns_per_set_range: (lo, hi) inclusive range of a subject's key turns between regrips (within a
            set the hand swings back on the key; a regrip lifts the key out and re-seats it).
        regrip_s: nominal duration of a regrip, s.
        turn_rate_std: log-sd of a subject's own time per key turn.
        tightening: the last turn of a screw sweeps this fraction less and lasts this fraction longer
            than the first (linear in between, mean unchanged): the screw gets tight.
        screw_travel: how far a screw sinks while it is driven (its head starts this high above the
            hole, and the key goes down with it), m.
        transient_moves: (lo, hi) inclusive range of the number of short moves in the screw-placing
            transient.
        transient_extent: half-extent (x, y, z) of the box of the transient's moves on the left side, m.
        noise_std, drift_std, dropout_probability, dropout_mean_frames: the Xsens-like sensor error
            (`pace_twin.data.sensor.SensorModel`, defaults from published MVN figures).
        blunder_probability: probability that a rail-placing trial has a blunder (one rail falls and is
            placed again). Never applied to the reference demonstration.
    """

    dt: float = 0.1
    speed_subject_std: float = 0.08
    speed_trial_std: float = 0.05
    segment_timing_std: float = 0.12
    pause_probability: float = 0.08
    pause_subject_std: float = 0.5
    pause_mean_s: float = 0.6
    hesitation_probability: float = 0.05
    hesitation_mean_s: float = 0.5
    amplitude_std: float = 0.08
    stance_std: tuple[float, float] = (0.10, 0.05)
    lean_range: tuple[float, float] = (0.05, 0.35)
    rest_angle_range: tuple[float, float] = (0.25, 0.80)
    reach_pull_range: tuple[float, float] = (0.0, 0.3)
    target_jitter_std: float = 0.006
    key_lever_range: tuple[float, float] = (0.04, 0.10)
    key_height_range: tuple[float, float] = (0.03, 0.16)
    key_azimuth_spread: float = 1.6
    turn_sweep_range: tuple[float, float] = (1.5, 2.6)
    screw_rotation: float = 16.8
    turns_per_set_range: tuple[int, int] = (1, 3)
    regrip_s: float = 0.3
    turn_rate_std: float = 0.2
    tightening: float = 0.3
    screw_travel: float = 0.025
    transient_moves: tuple[int, int] = (5, 8)
    transient_extent: tuple[float, float, float] = (0.16, 0.07, 0.035)
    noise_std: float = XSENS_MVN.noise_std
    drift_std: float = XSENS_MVN.drift_std
    dropout_probability: float = XSENS_MVN.dropout_probability
    dropout_mean_frames: float = XSENS_MVN.dropout_mean_frames
    blunder_probability: float = 0.1

    def __post_init__(self) -> None:
        def positive(name: str, allow_zero: bool = True) -> None:
            value = getattr(self, name)
            ok = np.isfinite(value) and (value >= 0 if allow_zero else value > 0)
            if not ok:
                raise ValueError(f"GeneratorConfig: field {name!r} must be finite and "
                                 f"{'>= 0' if allow_zero else '> 0'}, got {value!r}")

        positive("dt", allow_zero=False)
        positive("pause_mean_s", allow_zero=False)
        positive("hesitation_mean_s", allow_zero=False)
        positive("screw_rotation", allow_zero=False)
        for f in ("speed_subject_std", "speed_trial_std", "segment_timing_std", "pause_subject_std",
                  "amplitude_std", "target_jitter_std", "key_azimuth_spread", "turn_rate_std", "regrip_s",
                  "screw_travel"):
            positive(f)
        for f in ("pause_probability", "hesitation_probability", "blunder_probability", "tightening"):
            value = getattr(self, f)
            if not (0.0 <= value <= 1.0):
                raise ValueError(f"GeneratorConfig: field {f!r} must be in [0, 1], got {value!r}")
        for f in ("lean_range", "rest_angle_range", "reach_pull_range", "key_lever_range", "key_height_range",
                  "turn_sweep_range", "turns_per_set_range", "transient_moves"):
            lo, hi = getattr(self, f)
            if not (0 <= lo <= hi):
                raise ValueError(f"GeneratorConfig: field {f!r} must be (lo, hi) with 0 <= lo <= hi, got {(lo, hi)}")
        if min(self.stance_std) < 0:
            raise ValueError(f"GeneratorConfig: field 'stance_std' must be >= 0, got {self.stance_std}")
        if min(self.turns_per_set_range) < 1 or min(self.transient_moves) < 1 or min(self.turn_sweep_range) <= 0:
            raise ValueError("GeneratorConfig: 'turns_per_set_range' and 'transient_moves' need at least 1, "
                             "'turn_sweep_range' > 0")
        self.sensor()  # checks the sensor's fields

    def sensor(self) -> SensorModel:
        """The sensor error model these knobs describe."""
        return SensorModel(noise_std=self.noise_std, drift_std=self.drift_std,
                           dropout_probability=self.dropout_probability,
                           dropout_mean_frames=self.dropout_mean_frames)

    def turns_bounds(self) -> tuple[int, int]:
        """The fewest and most key turns a screw can take under these knobs."""
        lo, hi = self.turn_sweep_range
        return max(1, round(self.screw_rotation / hi) - 1), round(self.screw_rotation / lo) + 1

    def with_knobs(self, **knobs) -> "GeneratorConfig":
        """A copy with some knobs changed; unknown names raise ValueError."""
        names = {f.name for f in fields(self)}
        unknown = sorted(set(knobs) - names)
        if unknown:
            raise ValueError(f"GeneratorConfig: unknown knob(s) {unknown}; known: {', '.join(sorted(names))}")
        return replace(self, **knobs)

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict) -> "GeneratorConfig":
        """The inverse of :meth:`to_dict` (a dataset manifest's ``generator.config``)."""
        return cls().with_knobs(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def _lognormal(rng: np.random.Generator, std: float, size=None):
    """Log-normal factor with mean 1 and log-sd ``std``."""
    return np.exp(rng.normal(-0.5 * std * std, std, size))


def _stratified(rng: np.random.Generator, seed: int, subject: int, std: float, stream: int) -> float:
    """A subject's log-normal factor (mean 1, log-sd ``std``), stratified within the protocol's subject
    groups: each subject of a group takes one stratum, the order drawn from ``stream`` (see
    `SubjectStyle.draw`); other subjects draw freely. Draws from ``rng`` the same in both cases."""
    free = float(_lognormal(rng, std))
    jitter = rng.uniform(0.05, 0.95)
    for group in (TRAIN_SUBJECTS, _TEST_ONLY_SUBJECTS):
        if subject in group:
            order = np.random.default_rng([seed, stream, group[0]]).permutation(len(group))
            u = (order[group.index(subject)] + jitter) / len(group)
            return float(np.exp(std * NormalDist().inv_cdf(u) - 0.5 * std * std))
    return free


@dataclass(frozen=True)
class SubjectStyle:
    """Who one subject is and how they move (drawn once per subject, shared by all actions and trials).

    The hand's rest pose, the bend of its carrying paths and its place on the Allen key follow from the
    body (`Body`), where the subject stands (``stance``, a floor point; they face +y) and how far they
    lean; the via points themselves (grasps, slots, holes) are where the workcell puts them.
    """

    body: Body
    stance: tuple[float, float, float]  # m, floor point
    lean: float  # rad, forward trunk pitch
    speed: float  # duration factor (> 1: slower)
    pause_probability: float
    hesitation_probability: float
    amplitude: float  # scale of lifts and clearances
    rest_angle: float  # rad, forearm below horizontal at rest
    reach_pull: float  # fraction, carrying paths bend towards the shoulder
    key_lever: float  # m
    key_height: float  # m
    key_azimuth_offset: float  # rad, from the direction to the working shoulder
    turn_sweep: float  # rad of wrist rotation per key turn
    turns_per_set: int  # key turns between regrips
    turn_rate: float  # duration factor of a key turn

    @classmethod
    def draw(cls, seed: int, subject: int, config: GeneratorConfig) -> "SubjectStyle":
        """The style of ``subject`` under ``seed``.

        The speeds and key-turn rates of the protocol's subject groups (the 5 training subjects; the 10
        test-only subjects) are stratified: each group's subjects take one stratum each of the population's
        log-normal distribution, in a seeded order, so that a group's mean, and with it the split's mean
        duration, stays close to the population's for every seed. Other subject ids draw freely.
        """
        rng = np.random.default_rng([seed, STYLE_STREAM, subject])
        speed = _stratified(rng, seed, subject, config.speed_subject_std, STYLE_STREAM + 1)
        habit = float(_lognormal(rng, config.pause_subject_std))
        body = Body.draw(rng)
        stance = np.asarray(wc.HUMAN_STANCE) + np.array([*(rng.normal(0.0, 1.0, 2) * config.stance_std), 0.0])
        return cls(
            body=body,
            stance=(float(stance[0]), float(stance[1]), float(stance[2])),
            lean=float(rng.uniform(*config.lean_range)),
            speed=speed,
            pause_probability=float(min(0.9, config.pause_probability * habit)),
            hesitation_probability=float(min(0.9, config.hesitation_probability * habit)),
            amplitude=float(_lognormal(rng, config.amplitude_std)),
            rest_angle=float(rng.uniform(*config.rest_angle_range)),
            reach_pull=float(rng.uniform(*config.reach_pull_range)),
            key_lever=float(rng.uniform(*config.key_lever_range)),
            key_height=float(rng.uniform(*config.key_height_range)),
            key_azimuth_offset=float(rng.uniform(-0.5, 0.5) * config.key_azimuth_spread),
            turn_sweep=float(rng.uniform(*config.turn_sweep_range)),
            turns_per_set=int(rng.integers(config.turns_per_set_range[0], config.turns_per_set_range[1] + 1)),
            turn_rate=_stratified(rng, seed, subject, config.turn_rate_std, STYLE_STREAM + 2),
        )

    def moved(self, dx: float = 0.0, dy: float = 0.0) -> "SubjectStyle":
        """The same subject standing ``dx`` m further along the table (+x) and ``dy`` m closer to it (+y)."""
        x, y, z = self.stance
        return replace(self, stance=(x + dx, y + dy, z))

    def mirrored(self) -> "SubjectStyle":
        """The same subject working with the other hand."""
        return replace(self, body=self.body.mirrored())

    @property
    def shoulder(self) -> np.ndarray:
        """(3,) m: the working shoulder."""
        return self.body.shoulder(np.asarray(self.stance), self.lean)

    @property
    def rest(self) -> np.ndarray:
        """(3,) m: the working hand's rest pose (the wrist): upper arm hanging from the shoulder, the
        forearm pointing forward, ``rest_angle`` below horizontal, the hand drawn 5 cm towards the body's
        midline, never lower than 5 cm above the assembly table."""
        b = self.body
        elbow = self.shoulder - np.array([0.0, 0.0, b.upper_arm])
        hand = elbow + b.forearm * np.array([-b.side * 0.05 / b.forearm, np.cos(self.rest_angle),
                                             -np.sin(self.rest_angle)])
        hand[2] = max(hand[2], wc.ASSEMBLY_TABLE.top + 0.05)
        return hand

    def grip(self, point) -> np.ndarray:
        """(3,) m: where the tracked wrist is while the hand holds something at ``point``: above it by
        ``HAND_UP`` scaled by hand length, and a tenth of a hand length back towards the shoulder."""
        point = np.asarray(point, dtype=float)
        back = self.shoulder[:2] - point[:2]
        back = back / max(np.linalg.norm(back), 1e-9)
        scale = self.body.hand_length / _MEAN_HAND_LENGTH
        return point + np.array([*(0.1 * self.body.hand_length * back), wc.HAND_UP * scale])


# --- path primitives: each maps s in [0, 1] (k,) to positions (k, 3) -------------------------------------

Path = Callable[[np.ndarray], np.ndarray]


def _turn(axis: np.ndarray, radius: float, height: float, azimuth: float, sweep: float,
          sink: float = 0.0, regrip: bool = True) -> Path:
    """One turn of the Allen key: a wrist rotation sweeps the lever by ``sweep`` rad clockwise (seen from
    above) around the screw axis, the hand on a small arc of radius ``radius``, the screw (and the key with
    it) sinking by ``sink`` m; then the hand swings back, on the key (a turn within a set) or, with
    ``regrip``, lifting the key out and re-seating it (a small loop)."""
    go = 0.6

    def path(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        forward = s < go
        u = np.where(forward, s / go, (s - go) / (1.0 - go))
        angle = np.where(forward, azimuth - sweep * min_jerk(u), azimuth - sweep + sweep * min_jerk(u))
        bump = np.where(forward, 0.0, np.sin(np.pi * u) ** 2) * (1.0 if regrip else 0.2)
        r = radius + 0.012 * bump
        out = np.empty((s.size, 3))
        out[:, 0] = axis[0] + r * np.cos(angle)
        out[:, 1] = axis[1] + r * np.sin(angle)
        out[:, 2] = axis[2] + height + 0.02 * bump - sink * np.where(forward, min_jerk(u), 1.0)
        return out

    return path


def _curve(p0: np.ndarray, p1: np.ndarray, via: np.ndarray | None, lift: float) -> Path:
    """Minimum-jerk move from ``p0`` to ``p1`` along a quadratic Bezier through control point ``via``
    (straight when None), plus a vertical arc of height ``lift`` (zero velocity at both ends)."""

    def path(s: np.ndarray) -> np.ndarray:
        u = min_jerk(s)[:, None]
        if via is None:
            out = p0 + u * (p1 - p0)
        else:
            out = (1 - u) ** 2 * p0 + 2 * u * (1 - u) * via + u * u * p1
        if lift:
            out[:, 2] += lift * 16.0 * (s * (1.0 - s)) ** 2
        return out

    return path


class _Script:
    """Builds the segment list of one trajectory: actual duration, nominal duration (0: unscripted), path."""

    def __init__(self, start: np.ndarray, rng: np.random.Generator, style: SubjectStyle,
                 trial_speed: float, config: GeneratorConfig, time_scale: float = 1.0):
        self.pos = np.asarray(start, dtype=float)
        self.rng = rng
        self.style = style
        self.config = config
        self.speed = style.speed * trial_speed * time_scale
        self.segments: list[tuple[float, float, Path]] = []
        self.marks: list[tuple[int, str, str]] = []  # (segment boundary, event, part)
        self._boundary = 0  # the boundary after the last scripted motion (before any extra pause)
        self.shoulder = style.shoulder

    def target(self, point, up: float = 0.0, *, grip: bool = True) -> np.ndarray:
        """A reached point: where the wrist is when the hand holds ``point`` (`SubjectStyle.grip`), raised
        by ``up``, plus this trial's jitter."""
        jitter = self.rng.normal(0.0, self.config.target_jitter_std, 3)
        base = self.style.grip(point) if grip else np.asarray(point, dtype=float)
        return base + jitter + np.array([0.0, 0.0, up])

    def rest(self) -> np.ndarray:
        """The subject's rest pose, with this trial's jitter."""
        return self.target(self.style.rest, grip=False)

    def _add(self, nominal: float, path: Path, end: np.ndarray, scripted: bool, rate: float = 1.0) -> None:
        actual = nominal * self.speed * rate * float(_lognormal(self.rng, self.config.segment_timing_std))
        self.segments.append((actual, nominal if scripted else 0.0, path))
        self._boundary = len(self.segments)
        self.pos = end
        if scripted and self.rng.random() < self.style.pause_probability:
            self._pause(float(self.rng.exponential(self.config.pause_mean_s)))

    def _pause(self, seconds: float) -> None:
        here = self.pos.copy()
        self.segments.append((seconds, 0.0, _curve(here, here, None, 0.0)))

    def move(self, target: np.ndarray, nominal: float, lift: float = 0.0, scripted: bool = True,
             carry: bool = False) -> None:
        """A minimum-jerk move to ``target``; a ``carry`` bends towards the working shoulder (the subject's
        ``reach_pull``). A scripted move may hesitate: stop part-way, wait, and go on (the phase stands
        still while it waits)."""
        target = np.asarray(target, dtype=float)
        start = self.pos.copy()
        via = None
        if carry:
            mid = (start + target) / 2
            via = mid + self.style.reach_pull * np.array([*(self.shoulder[:2] - mid[:2]), 0.0])
        lift = lift * self.style.amplitude * self.style.body.stature / _MEAN_STATURE
        path = _curve(start, target, via, lift)
        hesitate, where, wait = self.rng.random(), self.rng.uniform(0.3, 0.7), self.rng.exponential(
            self.config.hesitation_mean_s)
        if scripted and hesitate < self.style.hesitation_probability:
            # the hand stops at the path's point `where` of the way along, then finishes the move
            stop = path(np.array([where]))[0]
            self._add(nominal * where, _curve(start, stop, None, 0.0), stop, True)
            self._pause(float(wait))
            self._add(nominal * (1 - where), _curve(stop, target, None, 0.0), target, True)
        else:
            self._add(nominal, path, target, scripted)

    def hold(self, nominal: float, scripted: bool = True) -> None:
        self._add(nominal, _curve(self.pos.copy(), self.pos.copy(), None, 0.0), self.pos, scripted)

    def turn(self, axis: np.ndarray, sweep: float, nominal: float, sink: float, regrip: bool) -> None:
        st = self.style
        path = _turn(axis, st.key_lever, st.key_height, self.key_azimuth(axis), sweep, sink, regrip)
        self._add(nominal, path, path(np.array([1.0]))[0], True, rate=st.turn_rate)

    def key_azimuth(self, axis: np.ndarray) -> float:
        """Direction (rad) from the screw axis to the hand on the key: towards the working shoulder, turned
        by the subject's own offset."""
        d = self.shoulder[:2] - np.asarray(axis)[:2]
        return float(np.arctan2(d[1], d[0]) + self.style.key_azimuth_offset)

    def mark(self, event: str, part: str, *, now: bool = False) -> None:
        """Record ``event`` on ``part`` at the end of the last motion added (before any extra pause after
        it), or with ``now`` at the end of everything added so far (the start of the next motion)."""
        self.marks.append((len(self.segments) if now else self._boundary, event, part))

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
        """Sample at ``dt``: returns times (m,), positions (m, 3), phase (m,) and the events
        ``[[t_s, event, part], ...]`` on the sampled time base."""
        actual = np.array([a for a, _, _ in self.segments])
        nominal = np.array([n for _, n, _ in self.segments])
        edges = np.concatenate([[0.0], np.cumsum(actual)])
        nominal_edges = np.concatenate([[0.0], np.cumsum(nominal)])
        total = edges[-1]
        m = int(round(total / dt)) + 1
        u = np.linspace(0.0, total, m)
        index = np.clip(np.searchsorted(edges, u, side="right") - 1, 0, len(actual) - 1)
        s = np.clip((u - edges[index]) / actual[index], 0.0, 1.0)
        positions = np.empty((m, 3))
        for k, (_, _, path) in enumerate(self.segments):
            mask = index == k
            if mask.any():
                positions[mask] = path(s[mask])
        phase = (nominal_edges[index] + s * nominal[index]) / nominal_edges[-1]
        phase[0], phase[-1] = 0.0, 1.0
        stretch = (m - 1) * dt / total  # the samples span (m - 1) * dt, the segments total
        events = [[round(float(edges[b] * stretch), 3), event, part] for b, event, part in self.marks]
        return np.arange(m) * dt, positions, phase, events


# --- the three scripts (nominal durations in s) ---------------------------------------------------------

_MEAN_HAND_LENGTH = (ANSUR_II["male"]["hand_length"][0] + ANSUR_II["female"]["hand_length"][0]) / 2
_MEAN_STATURE = (ANSUR_II["male"]["stature"][0] + ANSUR_II["female"]["stature"][0]) / 2
_RAIL_GRIP = 0.02  # the hand holds a rail this far below its top end, m
_RAIL_CLEARANCE = 0.05  # the rail's foot clears its seat by this much before insertion, m
_SCREW_CLEARANCE = 0.18  # the hand carries a screw this high above its hole before pushing it in, m


def _rail_placing(sc: _Script, blunder: bool) -> dict:
    rng = sc.rng
    fallen = int(rng.integers(4)) if blunder else -1
    meta: dict[str, Any] = {"blunders": int(blunder), "fallen_rail": fallen}
    hover_up = wc.RAIL_LENGTH - _RAIL_GRIP
    for k in range(4):
        start, slot = wc.RAIL_STARTS[k], wc.RAIL_SLOTS[k]
        # grasp the rail lying along y near its +y end, so it swings up to vertical while carried
        grasp = sc.target(start + np.array([0.0, wc.RAIL_LENGTH / 2 - 0.04, 0.0]))
        rail = f"rail_{k}"
        sc.move(grasp, 1.6 if k == 0 else 1.3, lift=0.05, carry=True)
        sc.mark("grasp", rail)
        sc.hold(0.4)
        seat = sc.target(slot, up=hover_up)
        above = seat + np.array([0.0, 0.0, _RAIL_CLEARANCE * sc.style.amplitude])
        sc.move(above, 1.7, lift=0.04, carry=True)
        sc.move(seat, 0.8)
        sc.hold(0.5)
        sc.mark("release", rail)
        if k == fallen:
            # the rail tips over onto the side frame next to its seat; pick it up and place it again
            floor = np.array([slot[0] + rng.choice([-1.0, 1.0]) * rng.uniform(0.08, 0.16),
                              slot[1] + rng.uniform(-0.05, 0.05), slot[2] + wc.RAIL_SECTION[1] / 2])
            sc.hold(0.3, scripted=False)
            sc.mark("fall", rail)
            meta["fallen_position"] = [round(float(v), 6) for v in floor]
            sc.hold(0.3, scripted=False)
            sc.move(sc.target(floor), 1.1, scripted=False)
            sc.mark("grasp", rail)
            sc.hold(0.4, scripted=False)
            sc.move(above, 1.5, lift=0.03, scripted=False, carry=True)
            sc.move(seat, 0.8, scripted=False)
            sc.hold(0.5, scripted=False)
            sc.mark("release", rail)
    sc.move(sc.rest(), 1.4, lift=0.03, carry=True)
    return meta


def _screw_placing(sc: _Script, blunder: bool) -> dict:
    del blunder  # only rails fall
    rng, cfg = sc.rng, sc.config
    # the transient: adjust the seated left side by pushing its top face about, unstructured
    top = wc.LEFT_SIDE_SEAT[2] + wc.CHAIR.leg_section
    centre = sc.target(np.array([wc.LEFT_SIDE_SEAT[0] + 0.35, wc.LEFT_SIDE_SEAT[1] + 0.06, top]))
    sc.move(centre, 1.1, lift=0.05, carry=True)
    sc.mark("adjust_start", "left_side")
    n_moves = int(rng.integers(cfg.transient_moves[0], cfg.transient_moves[1] + 1))
    weights = rng.uniform(0.6, 1.4, n_moves)
    block = 3.4  # the transient's nominal duration, shared by its moves
    extent = np.asarray(cfg.transient_extent)
    for w in weights:
        sc.move(centre + rng.uniform(-1.0, 1.0, 3) * extent, block * w / weights.sum())
    sc.mark("adjust_end", "left_side")
    transient_nominal = sum(n for _, n, _ in sc.segments)
    for k in range(3):
        grasp = sc.target(wc.SCREW_STARTS[k])
        sc.move(grasp, 1.2, lift=0.04, carry=True)
        sc.mark("grasp", f"screw_{k}")
        sc.hold(0.4)
        hole = sc.target(wc.SCREW_HOLES[k])
        sc.move(hole + np.array([0.0, 0.0, _SCREW_CLEARANCE * sc.style.amplitude]), 1.4, lift=0.03, carry=True)
        sc.move(hole, 0.7)
        sc.hold(0.4)
        sc.mark("release", f"screw_{k}")
    sc.move(sc.rest(), 1.2, lift=0.03, carry=True)
    total_nominal = sum(n for _, n, _ in sc.segments)
    return {"transient_end_phase": round(float(transient_nominal / total_nominal), 6)}


def _screwing(sc: _Script, blunder: bool) -> dict:
    del blunder
    rng, cfg, st = sc.rng, sc.config, sc.style
    turns = []
    sc.mark("grasp", "key")  # received from the robot just before: held from the first sample
    for k in range(2):
        # the key's tip sits in the screw head, which stands out of its hole until driven in
        axis = wc.SCREW_HOLES[k] + rng.normal(0.0, cfg.target_jitter_std, 3) + np.array([0.0, 0.0, cfg.screw_travel])
        engage = _turn(axis, st.key_lever, st.key_height, sc.key_azimuth(axis), 0.0)(np.zeros(1))[0]
        sc.move(engage + np.array([0.0, 0.0, 0.04]), 1.5, lift=0.05, carry=True)
        sc.move(engage, 0.5)
        sc.mark("engage", f"screw_{k}")
        sc.hold(0.4)
        # a subject with a smaller wrist rotation needs more turns; one more or less per trial
        n = max(1, round(cfg.screw_rotation / st.turn_sweep) + int(rng.integers(-1, 2)))
        turns.append(n)
        for j in range(n):
            # the screw tightens: later turns sweep less and take longer
            tight = cfg.tightening * (j / (n - 1) - 0.5) if n > 1 else 0.0
            sweep = st.turn_sweep * float(rng.uniform(0.9, 1.1)) * (1.0 - tight)
            regrip = (j + 1) % st.turns_per_set == 0 and j < n - 1
            sc.mark("turn", f"screw_{k}", now=True)
            nominal = _TURN_S * (1.0 + tight) * st.turn_sweep / _MEAN_SWEEP + (cfg.regrip_s if regrip else 0.0)
            sc.turn(axis, sweep, nominal, cfg.screw_travel / n, regrip)
            axis = axis - np.array([0.0, 0.0, cfg.screw_travel / n])
        sc.hold(0.6)
        sc.mark("disengage", f"screw_{k}")
    # put the key down on the assembly table, beside the screw box, and go back to rest
    put = sc.target(wc.SCREW_STARTS[0] + np.array([-0.10, 0.02, 0.0]))
    sc.move(put, 1.5, lift=0.05, carry=True)
    sc.mark("release", "key")
    sc.hold(0.4)
    sc.move(sc.rest(), 1.2)
    return {"turns": turns}


_TURN_S = 1.4  # nominal duration of a key turn of the mean sweep (before regrips), s
_MEAN_SWEEP = 2.05  # rad, the middle of the default turn_sweep_range


_SCRIPTS = {"rail_placing": _rail_placing, "screw_placing": _screw_placing, "screwing": _screwing}
#: Calibration of each script's nominal durations so that the population mean duration is docs/workcell.md's
#: (22 / 18 / 40 s) with the default knobs (measured over 300 subjects: ``benchmarks/data_stats.py``).
_TIME_SCALE = {"rail_placing": 0.985, "screw_placing": 0.908, "screwing": 1.118}


def generate_trajectory(action: str, subject: int, trial: int, seed: int = DEFAULT_SEED,
                        config: GeneratorConfig | None = None, *, blunder: bool | None = None,
                        style: SubjectStyle | None = None) -> Trajectory:
    """One synthetic demonstration.

    Args:
        action: human-only action id.
        subject, trial: who and which trial (ints >= 0): they select the random streams.
        seed: the dataset seed (int >= 0).
        config: the generator's knobs (default `GeneratorConfig()`).
        blunder: force (True) or forbid (False) a blunder in rail placing; None draws it with
            ``config.blunder_probability``.
        style: the subject to use instead of ``SubjectStyle.draw(seed, subject, config)`` (e.g. the same
            subject standing elsewhere or working with the other hand); the trial's random draws are the
            same whatever the style.

    Returns:
        A `Trajectory` with positions (m, 3) m at ``config.dt`` as the sensor (``config.sensor()``)
        recorded them, the motion itself as ``clean_positions`` (m, 3), and its exact phase (m,). ``meta`` holds
        ``events``: ``[[t_s, event, part], ...]`` in time order, for a scene replaying the hand: ``grasp``
        / ``release`` of ``rail_k``, ``screw_k`` and ``key`` (a released rail or screw sits in its seat),
        ``fall`` of a rail (it then lies at ``meta["fallen_position"]``), ``adjust_start`` /
        ``adjust_end`` of the ``left_side`` (the screw-placing transient), ``engage`` / ``turn`` /
        ``disengage`` of the key on ``screw_k``. Also ``blunders`` and ``fallen_rail`` (rail placing),
        ``transient_end_phase`` (screw placing), ``turns`` per screw (screwing); ``subject``: sex, working
        hand, stature (m) and stance (m).
    """
    check_action(action)
    config = config or GeneratorConfig()
    seed = _check_seed(seed)
    subject, trial = _check_seed(subject, "subject"), _check_seed(trial, "trial")
    action_index = HUMAN_ONLY_ACTIONS.index(action)
    rng = np.random.default_rng([seed, action_index, subject, trial])
    style = style or SubjectStyle.draw(seed, subject, config)
    trial_speed = float(_lognormal(rng, config.speed_trial_std))
    draw_blunder = rng.random() < config.blunder_probability
    if blunder is None:
        blunder = draw_blunder
    start = style.grip(wc.HANDOVER_POINT) if action == "screwing" else style.rest  # the key comes from the robot
    sc = _Script(start, rng, style, trial_speed, config, _TIME_SCALE[action])
    meta = _SCRIPTS[action](sc, bool(blunder) and action == "rail_placing")
    times, positions, phase, events = sc.sample(config.dt)
    meta["events"] = events
    meta["subject"] = {"sex": style.body.sex, "hand": "left" if style.body.left_handed else "right",
                       "stature": round(style.body.stature, 4), "stance": [round(v, 4) for v in style.stance]}
    recorded = config.sensor().apply(positions, config.dt, rng)
    return Trajectory(action, subject, trial, config.dt, np.round(recorded, 6), np.round(phase, 6),
                      source="synthetic", meta=meta, clean_positions=np.round(positions, 6))


def _check_seed(value, name: str = "seed") -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name}: expected an integer >= 0, got {value!r}")
    return int(value)


def generate_dataset(seed: int = DEFAULT_SEED, config: GeneratorConfig | None = None, *,
                     actions: Iterable[str] = HUMAN_ONLY_ACTIONS, progress: bool = False, **knobs) -> Dataset:
    """The synthetic dataset of the paper's protocol: per action a reference (subject 1, trial 5), train
    (5 subjects x trials 1-3), validation (trial 4), test (12 subjects x 2 trials; subjects 2 and 3 are
    shared with training).

    Args:
        seed: int >= 0; the same seed and `GENERATOR_VERSION` give the same numbers.
        config: knobs (default `GeneratorConfig()`); ``**knobs`` override single fields, e.g.
            ``blunder_probability=1.0``.
        actions: which actions to generate.
        progress: show a tqdm bar.
    """
    seed = _check_seed(seed)
    config = (config or GeneratorConfig()).with_knobs(**knobs)
    actions = tuple(check_action(a) for a in actions)
    jobs: list[tuple[str, str, int, int, bool | None]] = []
    for action in actions:
        jobs.append((action, "reference", REFERENCE_SUBJECT, REFERENCE_TRIAL, False))
        for subject in TRAIN_SUBJECTS:
            jobs += [(action, "train", subject, t, None) for t in TRAIN_TRIALS]
        jobs += [(action, "validation", subject, VALIDATION_TRIAL, None) for subject in TRAIN_SUBJECTS]
        for subject in TEST_SUBJECTS:
            jobs += [(action, "test", subject, t, None) for t in trials_in_test(subject)]
    if progress:
        from tqdm import tqdm

        jobs = tqdm(jobs, desc="generating demonstrations", unit="traj")
    splits: dict[str, dict[str, list[Trajectory]]] = {a: {} for a in actions}
    for action, split, subject, trial, blunder in jobs:
        traj = generate_trajectory(action, subject, trial, seed, config, blunder=blunder)
        splits[action].setdefault(split, []).append(traj)
    meta = {
        "source": "synthetic",
        "generator": {"name": "pace_twin.data.synthetic", "version": GENERATOR_VERSION, "seed": seed,
                      "config": config.to_dict()},
    }
    return Dataset(splits, meta)
