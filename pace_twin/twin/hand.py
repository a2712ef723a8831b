"""The human in the twin: a mocap hand replaying a demonstration, scripted joint-action motions, and the
parts the hand carries.

A :class:`HandPath` is the hand's position (3,) m as a function of time over ``[start, end]`` s:

- :class:`ReplayPath` replays a :class:`~pace_twin.data.Trajectory` (10 Hz samples) with a clamped cubic
  spline through the samples (zero velocity at both ends), evaluated at the physics rate: it passes
  through every sample exactly, so at sample times the hand is where the recording says;
- :class:`MinJerkPath` moves from one point to another with a minimum-jerk profile (scripted reaches);
- :class:`FollowPath` follows a point of the scene (e.g. the left side's handle while it is carried).

:class:`PlacingLogic` moves parts with the hand during the placing actions, from what ``MjData`` says: a
part is picked up when the hand is at it (within ``grasp_radius`` of its grasp point, which moves with
the part; then a weld to the hand, whose pose turns from how the part lay into the carry pose within
``turn_s``), and it is seated in the nearest free seat when the part's pose is within ``seat_tolerance``
(position) and ``angle_tolerance`` (orientation) of that seat's (the seat's weld engages only then,
holding a part already in place). Nothing is seated by force when the action ends: a part still in the
hand is let go where it is and every part not in a seat is reported (``unseated`` events).
A demonstration's blunder is replayed too
(:meth:`PlacingLogic.schedule_falls`): at the time of its ``fall`` event a seated rail leaves its seat and
tips over about its foot, within ``fall_s``, onto the side frame, lying flat at the demonstration's
``fallen_position`` (a kinematic fall: the part's ``rest`` weld, to the world, is moved along the tipping
path, since chair parts touch only the fingers); it is then a waiting part again, grasped where it lies
and seated like the others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import cast

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from pace_twin.data.trajectory import min_jerk
from pace_twin.tasks import workcell as wc
from pace_twin.tasks.workcell import HAND_UP

__all__ = [
    "HandPath",
    "ReplayPath",
    "MinJerkPath",
    "FollowPath",
    "HoldPath",
    "PlacingLogic",
    "GRASP_RADIUS",
    "SEAT_TOLERANCE",
    "ANGLE_TOLERANCE",
    "rail_placing_logic",
    "screw_placing_logic",
    "HAND_UP",
]

#: The hand picks a part up when the tracked wrist is within this distance of where it grasps the part, m.
GRASP_RADIUS = 0.06
#: A carried part is seated when its origin is within this distance of its seat's, m: the capture range of
#: a hand guiding a part into a slot or hole.
#: Both are choices, set by the replayed demonstrations: at a grasp or a release their recorded hand is 2
#: to 5 cm from the part's or seat's hand point (the wrist sits about 2 cm behind what the fingers hold,
#: plus each trial's target jitter and the recording's sensor errors). With 6 cm every part of the 44 rail
#: placing and 44 screw placing demonstrations of the built-in dataset is picked up and seated; with 5 cm,
#: 2 of the 132 screws are not (measured 2026-12-16 by replaying each in the scene).
SEAT_TOLERANCE = 0.06
#: ... and its orientation within this angle of the seat's, rad (15 deg; a choice).
ANGLE_TOLERANCE = math.radians(15.0)


class HandPath:
    """Hand position over time ``[start, end]`` s; before ``start`` / after ``end`` it holds the end points."""

    start: float
    end: float

    def position(self, t: float, data: mujoco.MjData | None = None) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    @property
    def duration(self) -> float:
        return self.end - self.start


class ReplayPath(HandPath):
    """A demonstration replayed from ``start`` s: ``positions`` (m, 3) sampled every ``dt`` s.

    Positions at the physics rate are precomputed once (``step`` s apart, vectorised spline evaluation)
    and looked up per step.
    """

    def __init__(self, positions: np.ndarray, dt: float, start: float, step: float):
        positions = np.asarray(positions, dtype=float)
        if positions.ndim != 2 or positions.shape[1] != 3 or positions.shape[0] < 2:
            raise ValueError(f"ReplayPath positions: expected (m >= 2, 3), got shape {positions.shape}")
        if not dt > 0 or not step > 0:
            raise ValueError(f"ReplayPath: dt and step must be > 0 s, got {dt}, {step}")
        self.samples = positions
        self.dt = float(dt)
        self.start = float(start)
        self.end = self.start + (len(positions) - 1) * self.dt
        self.spline = CubicSpline(np.arange(len(positions)) * self.dt, positions, bc_type="clamped", axis=0)
        self.step = float(step)
        n = int(np.floor((self.end - self.start) / self.step + 1e-9)) + 1
        self._table = self.spline(np.minimum(np.arange(n) * self.step, self.end - self.start))

    def position(self, t: float, data=None) -> np.ndarray:
        k = (t - self.start) / self.step
        i = int(round(k))
        if abs(k - i) < 1e-6 and 0 <= i < len(self._table):
            return self._table[i]
        return self.spline(min(max(t - self.start, 0.0), self.end - self.start))


class MinJerkPath(HandPath):
    """From ``p0`` (3,) to ``p1`` (3,) m over ``[start, start + duration]`` s, minimum-jerk timing."""

    def __init__(self, p0, p1, start: float, duration: float):
        if not duration > 0:
            raise ValueError(f"MinJerkPath duration: expected > 0 s, got {duration}")
        self.p0 = np.asarray(p0, dtype=float).copy()
        self.p1 = np.asarray(p1, dtype=float).copy()
        self.start, self.end = float(start), float(start) + float(duration)

    def position(self, t: float, data=None) -> np.ndarray:
        s = min(max((t - self.start) / (self.end - self.start), 0.0), 1.0)
        return self.p0 + (self.p1 - self.p0) * min_jerk(s)


class HoldPath(HandPath):
    """Stay at ``p`` (3,) m over ``[start, end]``."""

    def __init__(self, p, start: float, end: float):
        self.p = np.asarray(p, dtype=float).copy()
        self.start, self.end = float(start), float(end)

    def position(self, t: float, data=None) -> np.ndarray:
        return self.p


class FollowPath(HandPath):
    """Follow site ``site_id`` of the scene, ``offset`` (3,) m above it, over ``[start, end]``."""

    def __init__(self, site_id: int, start: float, end: float, offset=(0.0, 0.0, HAND_UP)):
        self.site_id = int(site_id)
        self.offset = np.asarray(offset, dtype=float)
        self.start, self.end = float(start), float(end)

    def position(self, t: float, data=None) -> np.ndarray:
        return data.site_xpos[self.site_id] + self.offset


@dataclass
class PlacingLogic:
    """Parts the hand picks up and seats during one human-only action.

    Attributes:
        parts: part body names, e.g. the four rails.
        grasp_points: (P, 3) where the hand is when it grasps each part at its start, m.
        seat_points: (S, 3) where the hand is when a part sits in each seat, m.
        seat_relposes: (S, 7) the part's pose in the seat body's frame for each seat.
        carry_relpose: (7,) the part's pose in the hand's frame while carried.
        grasp_radius: the hand (the tracked wrist) picks a part up within this distance of its grasp
            point, which moves with the part (read from ``MjData``), m.
        seat_tolerance: a carried part is seated when its origin is within this distance of a free
            seat's pose, m ...
        angle_tolerance: ... and its orientation within this angle of the seat's, rad.
        turn_s: after a pick-up the part turns from how it lay into its carry pose in this time, s.
        fall_s: a part that falls (:meth:`schedule_falls`) tips over from its seat onto where it lies in
            this time, s.
        foot: (3,) the point of a part, in its own frame, that it tips over about when it falls, m (None:
            its origin).
    """

    parts: tuple[str, ...]
    grasp_points: np.ndarray
    seat_points: np.ndarray
    seat_relposes: np.ndarray
    carry_relpose: np.ndarray
    grasp_radius: float = GRASP_RADIUS
    seat_tolerance: float = SEAT_TOLERANCE
    angle_tolerance: float = ANGLE_TOLERANCE
    turn_s: float = 0.6
    fall_s: float = 0.35
    foot: np.ndarray | None = None  # (3,) the point a part tips over about, in its frame, m
    carried: str | None = None
    placed: dict[str, int] = field(default_factory=dict)  # part -> seat index
    events: list[tuple[str, str, int]] = field(default_factory=list)  # (kind, part, seat or -1)
    falls: list[tuple[float, str, np.ndarray]] = field(default_factory=list)  # (time s, part, lying at (3,) m)
    fallen: set[str] = field(default_factory=set)  # parts that fell at least once
    unseated: list[str] = field(default_factory=list)  # parts not in a seat when the action ended
    _falling: dict | None = None  # the fall in progress
    _grasp_local: np.ndarray | None = None  # (P, 3) each grasp point in its part's frame, m

    def free_seats(self) -> list[int]:
        return [s for s in range(len(self.seat_points)) if s not in self.placed.values()]

    def schedule_falls(self, meta, start: float) -> int:
        """Replay the blunders of a demonstration whose replay starts at physics time ``start`` s.

        ``meta`` is the trajectory's ``meta``: each ``[t_s, "fall", part]`` of ``meta["events"]`` (``t_s``
        from the demonstration's start) makes ``part`` fall at ``start + t_s``, to lie at
        ``meta["fallen_position"]`` (3,) m. A trajectory without events (recorded data) schedules
        nothing. Returns the number of falls scheduled.
        """
        falls = [(float(t), str(part)) for t, kind, part in meta.get("events", ()) if kind == "fall"]
        falls = [(t, part) for t, part in falls if part in self.parts]
        if not falls:
            return 0
        position = np.asarray(meta.get("fallen_position", ()), dtype=float)
        if position.shape != (3,) or not np.isfinite(position).all():
            raise ValueError(f"trajectory meta: field 'fallen_position' must be 3 finite numbers (m) when "
                             f"'events' has a fall, got {meta.get('fallen_position')!r}")
        self.falls = sorted(self.falls + [(float(start) + t, part, position) for t, part in falls],
                            key=lambda f: f[0])
        return len(falls)

    def _start_fall(self, scene, data: mujoco.MjData, part: str, position: np.ndarray) -> None:
        """``part`` leaves its seat (or the hand) and starts tipping over towards ``position``."""
        if part in self.placed:
            del self.placed[part]
        elif self.carried == part:
            self.carried = None
        else:  # still lying at its start: nothing to fall from
            return
        self._end_fall(scene)
        pose = scene.pose(data, part)
        foot = np.zeros(3) if self.foot is None else np.asarray(self.foot, dtype=float)
        pivot = pose[:3] + _rotate(pose[3:], foot)
        scene.attach(data, part, "rest", relpose=pose)  # held by the world where it stands, then moved
        # a weld to the world does not wake a sleeping part: it stays awake while it falls
        tree = int(scene.model.body_treeid[scene.body[part]])
        policy = int(scene.model.tree_sleep_policy[tree])
        scene.model.tree_sleep_policy[tree] = int(mujoco.mjtSleepPolicy.mjSLEEP_NEVER)
        # it tips about the horizontal axis across the direction it falls in, rolling onto its flat side
        q0, q1 = pose[3:].copy(), _lying_quat(position - pivot)
        long0, long1 = _rotate(q0, [0.0, 0.0, 1.0]), _rotate(q1, [0.0, 0.0, 1.0])
        axis = np.cross(long0, long1)
        tip = float(np.arctan2(np.linalg.norm(axis), np.dot(long0, long1)))
        axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-9 else np.array([1.0, 0.0, 0.0])
        roll = _mul(_conj(_mul(_axis_angle(axis, tip), q0)), q1)  # what remains: about its long axis
        self._falling = {"part": part, "start": float(data.time), "pivot": pivot, "foot": foot, "from": q0,
                         "axis": axis, "tip": tip, "roll": roll, "to": q1,
                         "at": np.asarray(position, dtype=float), "tree": tree, "policy": policy}
        # grasped where it comes to lie: HAND_UP above its origin, in its own (lying) frame
        self._grasp_offsets(scene, data)[self.parts.index(part)] = _rotate(_conj(q1), [0.0, 0.0, HAND_UP])
        self.fallen.add(part)
        self.events.append(("fall", part, -1))

    def _fall_step(self, scene, data: mujoco.MjData) -> None:
        f = cast(dict, self._falling)  # a part is falling
        u = min(1.0, (float(data.time) - f["start"]) / self.fall_s)
        w = u * u  # it accelerates as it tips, until it lies
        q = _mul(_mul(_axis_angle(f["axis"], w * f["tip"]), f["from"]), _slerp([1.0, 0.0, 0.0, 0.0], f["roll"], w))
        # about the foot, plus the slide that takes it from the seat to where it comes to lie
        lying = f["pivot"] - _rotate(f["to"], f["foot"])
        pos = f["pivot"] - _rotate(q, f["foot"]) + w * (f["at"] - lying)
        scene.model.eq_data[scene.eq[f"{f['part']}_rest"], 3:10] = np.concatenate([pos, q])
        if u >= 1.0:
            self._end_fall(scene)

    def _end_fall(self, scene) -> None:
        if self._falling is not None:
            scene.model.tree_sleep_policy[self._falling["tree"]] = self._falling["policy"]
            self._falling = None

    def _grasp_offsets(self, scene, data: mujoco.MjData) -> np.ndarray:
        """(P, 3) each part's grasp point in the part's own frame, m: from ``grasp_points`` and where the
        parts lie the first time it is asked (the action's start), so the grasp point moves with the part."""
        if self._grasp_local is None:
            self._grasp_local = np.array([
                _rotate(_conj(data.xquat[scene.body[p]]), self.grasp_points[k] - data.xpos[scene.body[p]])
                for k, p in enumerate(self.parts)])
        return self._grasp_local

    def grasp_point(self, scene, data: mujoco.MjData, part: str) -> np.ndarray:
        """(3,) m: where the hand is when it grasps ``part`` as the part lies now (in ``data``)."""
        b = scene.body[part]
        return data.xpos[b] + _rotate(data.xquat[b], self._grasp_offsets(scene, data)[self.parts.index(part)])

    def seat_error(self, scene, data: mujoco.MjData, part: str, seat: int) -> tuple[float, float]:
        """(m, rad): how far ``part``'s pose in ``data`` is from sitting in ``seat`` (position of its origin,
        angle of the rotation between the two orientations)."""
        holder = int(scene.model.eq_obj1id[scene.eq[f"{part}_seat"]])  # the seat's body
        rel = self.seat_relposes[seat]
        pos = data.xpos[holder] + _rotate(data.xquat[holder], rel[:3])
        quat = _mul(data.xquat[holder], rel[3:])
        b = scene.body[part]
        dot = min(1.0, abs(float(np.dot(quat, data.xquat[b]))))
        return float(np.linalg.norm(data.xpos[b] - pos)), 2.0 * math.acos(dot)

    def update(self, scene, data: mujoco.MjData, hand: np.ndarray) -> None:
        """Pick up or seat a part given the hand position (3,) m (call every few physics steps).

        A part is picked up when the hand is within ``grasp_radius`` of its grasp point where it lies now;
        a carried part is seated in the nearest free seat once its pose is within ``seat_tolerance`` and
        ``angle_tolerance`` of that seat's (the seat's weld then holds a part already in place)."""
        if self._falling is not None:
            self._fall_step(scene, data)
        while self.falls and float(data.time) >= self.falls[0][0] - 1e-9:
            _, part, position = self.falls.pop(0)
            self._start_fall(scene, data, part, position)
        if self.carried is None:
            falling = self._falling["part"] if self._falling is not None else None
            waiting = [p for p in self.parts if p not in self.placed and p != falling and p not in self.unseated]
            if not waiting:
                return
            d = [float(np.sum((self.grasp_point(scene, data, p) - hand) ** 2)) for p in waiting]
            k = int(np.argmin(d))
            if d[k] < self.grasp_radius ** 2:
                self.carried = waiting[k]
                scene.attach(data, self.carried, "human")  # held as it lies, then turned into the carry pose
                self._eq = scene.eq[f"{self.carried}_human"]
                self._from = scene.model.eq_data[self._eq, 3:10].copy()
                self._picked_at = float(data.time)
                self.events.append(("pick", self.carried, -1))
        else:
            if self._from is not None:
                u = min(1.0, (float(data.time) - self._picked_at) / self.turn_s)
                w = u * u * (3.0 - 2.0 * u)
                rel = (1.0 - w) * self._from + w * self.carry_relpose
                if np.dot(self._from[3:], self.carry_relpose[3:]) < 0:  # the shorter way round
                    rel[3:] = (1.0 - w) * -self._from[3:] + w * self.carry_relpose[3:]
                rel[3:] /= np.linalg.norm(rel[3:])
                scene.model.eq_data[self._eq, 3:10] = rel
                if u >= 1.0:
                    self._from = None
            free = self.free_seats()
            if not free:
                return
            errors = [self.seat_error(scene, data, self.carried, s) for s in free]
            s = int(np.argmin([e[0] for e in errors]))
            if errors[s][0] <= self.seat_tolerance and errors[s][1] <= self.angle_tolerance:
                self.seat(scene, data, self.carried, free[s])
                self.carried = None

    def seat(self, scene, data: mujoco.MjData, part: str, seat: int) -> None:
        scene.attach(data, part, "seat", relpose=self.seat_relposes[seat])
        self.placed[part] = seat
        self.events.append(("seat", part, seat))

    def finish(self, scene, data: mujoco.MjData) -> int:
        """The action is over: nothing is seated by force. A part still in the hand is let go where it is
        (held by the world there: chair parts touch only the robot's fingers), a falling part ends its
        fall; every part not in a seat is reported, an ``("unseated", part, -1)`` event each, and listed
        in :attr:`unseated`. Returns how many were left unseated."""
        self._end_fall(scene)
        if self.carried is not None:
            scene.attach(data, self.carried, "rest", relpose=scene.pose(data, self.carried))
            self.carried = None
        for part in self.parts:
            if part not in self.placed and part not in self.unseated:
                self.unseated.append(part)
                self.events.append(("unseated", part, -1))
        return len(self.unseated)


def _rotate(quat, vec) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(vec, dtype=float), np.asarray(quat, dtype=float))
    return out


def _mul(q1, q2) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(q1, dtype=float), np.asarray(q2, dtype=float))
    return out


def _conj(q) -> np.ndarray:
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def _axis_angle(axis, angle: float) -> np.ndarray:
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * np.asarray(axis, dtype=float)])


def _slerp(q0, q1, w: float) -> np.ndarray:
    """Unit quaternion (4,) a fraction ``w`` in [0, 1] of the shorter way from ``q0`` to ``q1``."""
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + w * (q1 - q0)
    else:
        theta = np.arccos(dot)
        q = (np.sin((1.0 - w) * theta) * q0 + np.sin(w * theta) * q1) / np.sin(theta)
    return q / np.linalg.norm(q)


def _lying_quat(direction) -> np.ndarray:
    """Orientation (4,) of a part lying flat with its long axis (local z) along the horizontal part of
    ``direction`` (3,) and its thin side (local y) up."""
    z = np.array([direction[0], direction[1], 0.0], dtype=float)
    z = z / np.linalg.norm(z) if np.linalg.norm(z) > 1e-9 else np.array([1.0, 0.0, 0.0])
    y = np.array([0.0, 0.0, 1.0])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([np.cross(y, z), y, z]).flatten())
    return quat


def _relpose(pos, quat=(1.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    return np.concatenate([np.asarray(pos, dtype=float), np.asarray(quat, dtype=float)])


def rail_placing_logic() -> PlacingLogic:
    """Rails: grasped near their +y end at the start, carried vertically by the top end, pushed into the
    four slots of the right side (the hand then about ``RAIL_LENGTH`` above the slot)."""
    grip = 0.02  # the hand holds a rail this far below its top end
    grasp = wc.RAIL_STARTS + np.array([0.0, wc.RAIL_LENGTH / 2 - 0.04, HAND_UP])
    seat_points = wc.RAIL_SLOTS + np.array([0.0, 0.0, wc.RAIL_LENGTH - grip + HAND_UP])
    seats = np.array([_relpose(s - wc.RIGHT_SIDE_ORIGIN + [0.0, 0.0, wc.RAIL_LENGTH / 2]) for s in wc.RAIL_SLOTS])
    carry = _relpose([0.0, 0.0, -(HAND_UP + wc.RAIL_LENGTH / 2 - grip)])
    foot = np.array([0.0, 0.0, -wc.RAIL_LENGTH / 2])  # a seated rail tips over about its foot
    return PlacingLogic(tuple(f"rail_{k}" for k in range(4)), grasp, seat_points, seats, carry, foot=foot)


def screw_placing_logic() -> PlacingLogic:
    """Screws: picked from the screw box, carried upright, pushed into the seated left side's holes."""
    grasp = wc.SCREW_STARTS + np.array([0.0, 0.0, HAND_UP])
    seat_points = wc.SCREW_HOLES + np.array([0.0, 0.0, HAND_UP])
    seats = np.array([_relpose(h - wc.LEFT_SIDE_SEAT) for h in wc.SCREW_HOLES])
    carry = _relpose([0.0, 0.0, -HAND_UP])
    return PlacingLogic(tuple(f"screw_{k}" for k in range(3)), grasp, seat_points, seats, carry)
