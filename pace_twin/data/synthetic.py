"""Synthetic Xsens-like right-hand demonstrations of the chair assembly's human-only actions.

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
  ``SCREW_HOLES[0]`` and ``SCREW_HOLES[1]`` (a small circular oscillation per turn of the key, around the
  screw's axis, at the subject's own lever radius, height and angle; the screw sinks as it is driven and
  its last turns are shorter and slower), then puts the key down on the assembly table (about 0.5 m
  amplitude).

Variation (all in `GeneratorConfig`): per-subject style (speed, pause habit, amplitude of lifts and
clearances, hand offset, key lever/height/angle, turns per screw), per-trial speed and target jitter,
non-uniform timing within a trial (every segment's duration is scaled by its own random factor, and
extra pauses are inserted at random), sensor noise (white + slow drift) and blunders.

Exact phase: every scripted segment has a nominal duration; the phase at a sample is the nominal time
elapsed along the script divided by the script's nominal total, so it runs from exactly 0 to exactly 1,
is non-decreasing, and stays constant during unscripted motion (pauses, blunder recovery).

Determinism: each trajectory draws from its own ``numpy.random.default_rng([seed, action_index, subject,
trial])`` and each subject's style from ``default_rng([seed, STYLE_STREAM, subject])``, so a trajectory
does not depend on what else is generated or in which order. Positions and phases are rounded to 1e-6
(micrometres), so files written with the shortest exact float text are stable and compact.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, fields, replace
from statistics import NormalDist

import numpy as np

from pace_twin.data.trajectory import Dataset, Trajectory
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
GENERATOR_VERSION = "1"
#: The built-in dataset's seed.
DEFAULT_SEED = 2025
#: Extra stream id for the per-subject style draws (distinct from action indices 0..2).
STYLE_STREAM = 1000  # (and STYLE_STREAM + 1 for the order of the stratified speeds)

#: The paper's protocol (FACTS.md): 5 training subjects x 4 trials (trials 1-3 train, trial 4 validates),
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
    deviation of a log-normal factor with mean 1.

    Attributes:
        dt: sample period, s (Xsens export at 10 Hz).
        speed_subject_std: log-sd of a subject's duration factor (users faster or slower than others).
        speed_trial_std: log-sd of one trial's duration factor.
        segment_timing_std: log-sd of each segment's own duration factor (non-uniform timing in a trial).
        pause_probability: mean probability of an extra pause after each scripted segment.
        pause_subject_std: log-sd of a subject's pause habit (multiplies ``pause_probability``).
        pause_mean_s: mean length of an extra pause (exponential), s.
        amplitude_std: log-sd of a subject's scale of lifts and clearances above the targets.
        hand_offset_std: per axis, a subject's offset of the tracked hand point from the grasp point, m.
        target_jitter_std: per axis, a trial's offset of each reached target (grasp, slot, hole), m.
        key_lever_range: (lo, hi) uniform range of a subject's key lever radius (hand to screw axis), m.
        key_height_range: (lo, hi) uniform range of a subject's hand height above the screw head, m.
        key_azimuth_spread: full width of the uniform range of a subject's key angle around the screw
            axis, centred on pointing at the human (-y), rad.
        turns_range: (lo, hi) inclusive range of a subject's typical number of key turns per screw.
        turn_angle: mean angle the key sweeps per turn, rad.
        tightening: the last turn of a screw sweeps this fraction less and lasts this fraction longer
            than the first (linear in between, mean unchanged): the screw gets tight.
        screw_travel: how far a screw sinks while it is driven (its head starts this high above the
            hole, and the key goes down with it), m.
        transient_moves: (lo, hi) inclusive range of the number of short moves in the screw-placing
            transient.
        transient_extent: half-extent (x, y, z) of the box of the transient's moves on the left side, m.
        noise_std: white sensor noise per axis, m.
        drift_std: slow sensor drift per axis (a few random sinusoids of 4-30 s period), m.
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
    amplitude_std: float = 0.08
    hand_offset_std: float = 0.012
    target_jitter_std: float = 0.006
    key_lever_range: tuple[float, float] = (0.04, 0.10)
    key_height_range: tuple[float, float] = (0.03, 0.16)
    key_azimuth_spread: float = 3.0
    turns_range: tuple[int, int] = (7, 9)
    turn_angle: float = 2.1
    tightening: float = 0.3
    screw_travel: float = 0.025
    transient_moves: tuple[int, int] = (5, 8)
    transient_extent: tuple[float, float, float] = (0.16, 0.07, 0.035)
    noise_std: float = 0.002
    drift_std: float = 0.004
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
        positive("turn_angle", allow_zero=False)
        for f in ("speed_subject_std", "speed_trial_std", "segment_timing_std", "pause_subject_std",
                  "amplitude_std", "hand_offset_std", "target_jitter_std", "key_azimuth_spread",
                  "noise_std", "drift_std", "screw_travel"):
            positive(f)
        for f in ("pause_probability", "blunder_probability", "tightening"):
            value = getattr(self, f)
            if not (0.0 <= value <= 1.0):
                raise ValueError(f"GeneratorConfig: field {f!r} must be in [0, 1], got {value!r}")
        for f in ("key_lever_range", "key_height_range", "turns_range", "transient_moves"):
            lo, hi = getattr(self, f)
            if not (0 <= lo <= hi):
                raise ValueError(f"GeneratorConfig: field {f!r} must be (lo, hi) with 0 <= lo <= hi, got {(lo, hi)}")
        if min(self.turns_range) < 1 or min(self.transient_moves) < 1:
            raise ValueError("GeneratorConfig: 'turns_range' and 'transient_moves' need at least 1")

    def with_knobs(self, **knobs) -> "GeneratorConfig":
        """A copy with some knobs changed; unknown names raise ValueError."""
        names = {f.name for f in fields(self)}
        unknown = sorted(set(knobs) - names)
        if unknown:
            raise ValueError(f"GeneratorConfig: unknown knob(s) {unknown}; known: {', '.join(sorted(names))}")
        return replace(self, **knobs)

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def _lognormal(rng: np.random.Generator, std: float, size=None):
    """Log-normal factor with mean 1 and log-sd ``std``."""
    return np.exp(rng.normal(-0.5 * std * std, std, size))


@dataclass(frozen=True)
class SubjectStyle:
    """How one subject moves (drawn once per subject, shared by all actions and trials)."""

    speed: float  # duration factor (> 1: slower)
    pause_probability: float
    amplitude: float  # scale of lifts and clearances
    hand_offset: tuple[float, float, float]  # m
    key_lever: float  # m
    key_height: float  # m
    key_azimuth: float  # rad, direction from the screw axis to the hand
    turns: int  # typical key turns per screw

    @classmethod
    def draw(cls, seed: int, subject: int, config: GeneratorConfig) -> "SubjectStyle":
        """The style of ``subject`` under ``seed``.

        The speeds of the protocol's subject groups (the 5 training subjects; the 10 test-only subjects)
        are stratified: each group's subjects take one stratum each of the population's log-normal speed
        distribution, in a seeded order, so that a group's mean speed, and with it the split's mean
        duration, stays close to the population's for every seed. Other subject ids draw freely.
        """
        rng = np.random.default_rng([seed, STYLE_STREAM, subject])
        speed = float(_lognormal(rng, config.speed_subject_std))
        for group in (TRAIN_SUBJECTS, _TEST_ONLY_SUBJECTS):
            if subject in group:
                order = np.random.default_rng([seed, STYLE_STREAM + 1, group[0]]).permutation(len(group))
                u = (order[group.index(subject)] + rng.uniform(0.05, 0.95)) / len(group)
                std = config.speed_subject_std
                speed = float(np.exp(std * NormalDist().inv_cdf(u) - 0.5 * std * std))
        return cls(
            speed=speed,
            pause_probability=float(min(0.9, config.pause_probability * _lognormal(rng, config.pause_subject_std))),
            amplitude=float(_lognormal(rng, config.amplitude_std)),
            hand_offset=tuple(float(v) for v in rng.normal(0.0, config.hand_offset_std, 3)),
            key_lever=float(rng.uniform(*config.key_lever_range)),
            key_height=float(rng.uniform(*config.key_height_range)),
            key_azimuth=float(-np.pi / 2 + rng.uniform(-0.5, 0.5) * config.key_azimuth_spread),
            turns=int(rng.integers(config.turns_range[0], config.turns_range[1] + 1)),
        )


# --- path primitives: each maps s in [0, 1] (k,) to positions (k, 3) -------------------------------------

Path = Callable[[np.ndarray], np.ndarray]


def _min_jerk(s: np.ndarray) -> np.ndarray:
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def _line(p0: np.ndarray, p1: np.ndarray, lift: float) -> Path:
    """Minimum-jerk straight move, plus a vertical arc of height ``lift`` (zero velocity at both ends)."""

    def path(s: np.ndarray) -> np.ndarray:
        out = p0 + np.outer(_min_jerk(s), p1 - p0)
        if lift:
            out[:, 2] += lift * 16.0 * (s * (1.0 - s)) ** 2
        return out

    return path


def _turn(axis: np.ndarray, radius: float, height: float, azimuth: float, sweep: float,
          sink: float = 0.0) -> Path:
    """One turn of the Allen key: sweep the lever by ``sweep`` rad clockwise (seen from above) around the
    screw axis, the screw (and the key with it) sinking by ``sink`` m, then lift slightly, swing back and
    re-seat: a small loop."""
    go = 0.6

    def path(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        forward = s < go
        u = np.where(forward, s / go, (s - go) / (1.0 - go))
        angle = np.where(forward, azimuth - sweep * _min_jerk(u), azimuth - sweep + sweep * _min_jerk(u))
        bump = np.where(forward, 0.0, np.sin(np.pi * u) ** 2)
        r = radius + 0.012 * bump
        out = np.empty((s.size, 3))
        out[:, 0] = axis[0] + r * np.cos(angle)
        out[:, 1] = axis[1] + r * np.sin(angle)
        out[:, 2] = axis[2] + height + 0.02 * bump - sink * np.where(forward, _min_jerk(u), 1.0)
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
        self.offset = np.asarray(style.hand_offset)

    def target(self, point, up: float = 0.0) -> np.ndarray:
        """A reached point: the geometry's point + the subject's hand offset + this trial's jitter."""
        jitter = self.rng.normal(0.0, self.config.target_jitter_std, 3)
        return np.asarray(point, dtype=float) + self.offset + jitter + np.array([0.0, 0.0, up])

    def _add(self, nominal: float, path: Path, end: np.ndarray, scripted: bool) -> None:
        actual = nominal * self.speed * float(_lognormal(self.rng, self.config.segment_timing_std))
        self.segments.append((actual, nominal if scripted else 0.0, path))
        self._boundary = len(self.segments)
        self.pos = end
        if scripted and self.rng.random() < self.style.pause_probability:
            self.segments.append((float(self.rng.exponential(self.config.pause_mean_s)), 0.0, _line(end, end, 0.0)))

    def move(self, target: np.ndarray, nominal: float, lift: float = 0.0, scripted: bool = True) -> None:
        target = np.asarray(target, dtype=float)
        self._add(nominal, _line(self.pos.copy(), target, lift * self.style.amplitude), target, scripted)

    def hold(self, nominal: float, scripted: bool = True) -> None:
        self._add(nominal, _line(self.pos.copy(), self.pos.copy(), 0.0), self.pos, scripted)

    def turn(self, axis: np.ndarray, sweep: float, nominal: float, sink: float) -> None:
        st = self.style
        path = _turn(axis, st.key_lever, st.key_height, st.key_azimuth, sweep, sink)
        self._add(nominal, path, path(np.array([1.0]))[0], True)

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

_HAND_UP = 0.03  # the tracked hand point (wrist) sits above what the fingers hold, m
_RAIL_GRIP = 0.02  # the hand holds a rail this far below its top end, m
_RAIL_CLEARANCE = 0.05  # the rail's foot clears its seat by this much before insertion, m
_SCREW_CLEARANCE = 0.18  # the hand carries a screw this high above its hole before pushing it in, m


def _rail_placing(sc: _Script, blunder: bool) -> dict:
    rng = sc.rng
    fallen = int(rng.integers(4)) if blunder else -1
    meta = {"blunders": int(blunder), "fallen_rail": fallen}
    hover_up = wc.RAIL_LENGTH - _RAIL_GRIP + _HAND_UP
    for k in range(4):
        start, slot = wc.RAIL_STARTS[k], wc.RAIL_SLOTS[k]
        # grasp the rail lying along y near its +y end, so it swings up to vertical while carried
        grasp = sc.target(start + np.array([0.0, wc.RAIL_LENGTH / 2 - 0.04, 0.0]), up=_HAND_UP)
        rail = f"rail_{k}"
        sc.move(grasp, 1.6 if k == 0 else 1.3, lift=0.05)
        sc.mark("grasp", rail)
        sc.hold(0.4)
        seat = sc.target(slot, up=hover_up)
        above = seat + np.array([0.0, 0.0, _RAIL_CLEARANCE * sc.style.amplitude])
        sc.move(above, 1.7, lift=0.04)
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
            sc.move(sc.target(floor, up=_HAND_UP), 1.1, scripted=False)
            sc.mark("grasp", rail)
            sc.hold(0.4, scripted=False)
            sc.move(above, 1.5, lift=0.03, scripted=False)
            sc.move(seat, 0.8, scripted=False)
            sc.hold(0.5, scripted=False)
            sc.mark("release", rail)
    sc.move(sc.target(wc.HUMAN_REST), 1.4, lift=0.03)
    return meta


def _screw_placing(sc: _Script, blunder: bool) -> dict:
    del blunder  # only rails fall
    rng, cfg = sc.rng, sc.config
    # the transient: adjust the seated left side by pushing its top face about, unstructured
    top = wc.LEFT_SIDE_SEAT[2] + wc.CHAIR.leg_section
    centre = np.array([wc.LEFT_SIDE_SEAT[0] + 0.35, wc.LEFT_SIDE_SEAT[1] + 0.06, top + _HAND_UP])
    sc.move(sc.target(centre), 1.1, lift=0.05)
    sc.mark("adjust_start", "left_side")
    n_moves = int(rng.integers(cfg.transient_moves[0], cfg.transient_moves[1] + 1))
    weights = rng.uniform(0.6, 1.4, n_moves)
    block = 3.4  # the transient's nominal duration, shared by its moves
    extent = np.asarray(cfg.transient_extent)
    for w in weights:
        sc.move(centre + sc.offset + rng.uniform(-1.0, 1.0, 3) * extent, block * w / weights.sum())
    sc.mark("adjust_end", "left_side")
    transient_nominal = sum(n for _, n, _ in sc.segments)
    for k in range(3):
        grasp = sc.target(wc.SCREW_STARTS[k], up=_HAND_UP)
        sc.move(grasp, 1.2, lift=0.04)
        sc.mark("grasp", f"screw_{k}")
        sc.hold(0.4)
        hole = sc.target(wc.SCREW_HOLES[k], up=_HAND_UP)
        sc.move(hole + np.array([0.0, 0.0, _SCREW_CLEARANCE * sc.style.amplitude]), 1.4, lift=0.03)
        sc.move(hole, 0.7)
        sc.hold(0.4)
        sc.mark("release", f"screw_{k}")
    sc.move(sc.target(wc.HUMAN_REST), 1.2, lift=0.03)
    total_nominal = sum(n for _, n, _ in sc.segments)
    return {"transient_end_phase": round(float(transient_nominal / total_nominal), 6)}


def _screwing(sc: _Script, blunder: bool) -> dict:
    del blunder
    rng, cfg = sc.rng, sc.config
    turns = []
    sc.mark("grasp", "key")  # received from the robot just before: held from the first sample
    for k in range(2):
        # the key's tip sits in the screw head, which stands out of its hole until driven in
        axis = sc.target(wc.SCREW_HOLES[k]) - sc.offset + np.array([0.0, 0.0, cfg.screw_travel])
        engage = _turn(axis, sc.style.key_lever, sc.style.key_height, sc.style.key_azimuth, 0.0)(np.zeros(1))[0]
        sc.move(engage + np.array([0.0, 0.0, 0.04]), 1.5, lift=0.05)
        sc.move(engage, 0.5)
        sc.mark("engage", f"screw_{k}")
        sc.hold(0.4)
        n = max(1, sc.style.turns + int(rng.integers(-1, 2)))
        turns.append(n)
        for j in range(n):
            # the screw tightens: later turns sweep less and take longer
            tight = cfg.tightening * (j / (n - 1) - 0.5) if n > 1 else 0.0
            sweep = cfg.turn_angle * float(rng.uniform(0.85, 1.15)) * (1.0 - tight)
            sc.mark("turn", f"screw_{k}", now=True)
            sc.turn(axis, sweep, 1.75 * (1.0 + tight), cfg.screw_travel / n)
            axis = axis - np.array([0.0, 0.0, cfg.screw_travel / n])
        sc.hold(0.6)
        sc.mark("disengage", f"screw_{k}")
    # put the key down on the assembly table, beside the screw box, and go back to rest
    put = sc.target(wc.SCREW_STARTS[0] + np.array([-0.10, 0.02, 0.0]), up=_HAND_UP)
    sc.move(put, 1.5, lift=0.05)
    sc.mark("release", "key")
    sc.hold(0.4)
    sc.move(sc.target(wc.HUMAN_REST), 1.2)
    return {"turns": turns}


_SCRIPTS = {"rail_placing": _rail_placing, "screw_placing": _screw_placing, "screwing": _screwing}
_STARTS = {"rail_placing": wc.HUMAN_REST, "screw_placing": wc.HUMAN_REST, "screwing": wc.HANDOVER_POINT}
#: Calibration of each script's nominal durations so that the population mean duration is FACTS.md's
#: (22 / 18 / 40 s) with the default knobs (measured over 300 subjects: ``benchmarks/data_stats.py``).
_TIME_SCALE = {"rail_placing": 0.995, "screw_placing": 0.93, "screwing": 1.036}


def _drift(rng: np.random.Generator, times: np.ndarray, std: float) -> np.ndarray:
    """(m, 3) slow drift: per axis three sinusoids of 4-30 s period, total standard deviation ``std``."""
    periods = rng.uniform(4.0, 30.0, (3, 3))
    phases = rng.uniform(0.0, 2 * np.pi, (3, 3))
    waves = np.sin(2 * np.pi * times[:, None, None] / periods + phases)  # (m, axis, wave)
    return std * np.sqrt(2.0 / 3.0) * waves.sum(axis=2)


def generate_trajectory(action: str, subject: int, trial: int, seed: int = DEFAULT_SEED,
                        config: GeneratorConfig | None = None, *, blunder: bool | None = None) -> Trajectory:
    """One synthetic demonstration.

    Args:
        action: human-only action id.
        subject, trial: who and which trial (ints >= 0): they select the random streams.
        seed: the dataset seed (int >= 0).
        config: the generator's knobs (default `GeneratorConfig()`).
        blunder: force (True) or forbid (False) a blunder in rail placing; None draws it with
            ``config.blunder_probability``.

    Returns:
        A `Trajectory` with positions (m, 3) m at ``config.dt`` and its exact phase (m,). ``meta`` holds
        ``events``: ``[[t_s, event, part], ...]`` in time order, for a scene replaying the hand: ``grasp``
        / ``release`` of ``rail_k``, ``screw_k`` and ``key`` (a released rail or screw sits in its seat),
        ``fall`` of a rail (it then lies at ``meta["fallen_position"]``), ``adjust_start`` /
        ``adjust_end`` of the ``left_side`` (the screw-placing transient), ``engage`` / ``turn`` /
        ``disengage`` of the key on ``screw_k``. Also ``blunders`` and ``fallen_rail`` (rail placing),
        ``transient_end_phase`` (screw placing), ``turns`` per screw (screwing).
    """
    check_action(action)
    config = config or GeneratorConfig()
    seed = _check_seed(seed)
    subject, trial = _check_seed(subject, "subject"), _check_seed(trial, "trial")
    action_index = HUMAN_ONLY_ACTIONS.index(action)
    rng = np.random.default_rng([seed, action_index, subject, trial])
    style = SubjectStyle.draw(seed, subject, config)
    trial_speed = float(_lognormal(rng, config.speed_trial_std))
    draw_blunder = rng.random() < config.blunder_probability
    if blunder is None:
        blunder = draw_blunder
    sc = _Script(_STARTS[action] + style.hand_offset, rng, style, trial_speed, config, _TIME_SCALE[action])
    meta = _SCRIPTS[action](sc, bool(blunder) and action == "rail_placing")
    times, positions, phase, events = sc.sample(config.dt)
    meta["events"] = events
    positions = positions + rng.normal(0.0, config.noise_std, positions.shape)
    positions = positions + _drift(rng, times, config.drift_std)
    return Trajectory(action, subject, trial, config.dt, np.round(positions, 6), np.round(phase, 6),
                      source="synthetic", meta=meta)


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
    jobs = []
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
