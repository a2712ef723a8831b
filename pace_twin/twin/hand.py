"""The human in the twin: a mocap hand replaying a demonstration, scripted joint-action motions, and the
parts the hand carries.

A :class:`HandPath` is the hand's position (3,) m as a function of time over ``[start, end]`` s:

- :class:`ReplayPath` replays a :class:`~pace_twin.data.Trajectory` (10 Hz samples) with a clamped cubic
  spline through the samples (zero velocity at both ends), evaluated at the physics rate: it passes
  through every sample exactly, so at sample times the hand is where the recording says;
- :class:`MinJerkPath` moves from one point to another with a minimum-jerk profile (scripted reaches);
- :class:`FollowPath` follows a point of the scene (e.g. the left side's handle while it is carried).

:class:`PlacingLogic` moves parts with the hand during the placing actions: a part resting at its start
is picked up when the hand comes within ``radius`` of its grasp point (a weld to the hand, whose pose
turns from how the part lay into the carry pose within ``turn_s``), and snaps
into the nearest free magnet seat (a weld to the seat) when the hand brings it within ``radius`` of that
seat's hand point; whatever is still unplaced when the action ends snaps into the free seats then (the
action is done: its parts are in place).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.interpolate import CubicSpline

from pace_twin.tasks import workcell as wc

__all__ = [
    "HandPath",
    "ReplayPath",
    "MinJerkPath",
    "FollowPath",
    "HoldPath",
    "PlacingLogic",
    "rail_placing_logic",
    "screw_placing_logic",
    "HAND_UP",
]

#: The tracked hand point sits this far above what the fingers hold (as in the synthetic data), m.
HAND_UP = 0.03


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
        return self.p0 + (self.p1 - self.p0) * (s * s * s * (10.0 + s * (-15.0 + 6.0 * s)))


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
        radius: pick-up / seating distance, m.
        turn_s: after a pick-up the part turns from how it lay into its carry pose in this time, s.
    """

    parts: tuple[str, ...]
    grasp_points: np.ndarray
    seat_points: np.ndarray
    seat_relposes: np.ndarray
    carry_relpose: np.ndarray
    radius: float = 0.08
    turn_s: float = 0.6
    carried: str | None = None
    placed: dict[str, int] = field(default_factory=dict)  # part -> seat index
    events: list[tuple[str, str, int]] = field(default_factory=list)  # (kind, part, seat or -1)

    def free_seats(self) -> list[int]:
        return [s for s in range(len(self.seat_points)) if s not in self.placed.values()]

    def update(self, scene, data: mujoco.MjData, hand: np.ndarray) -> None:
        """Pick up or seat a part given the hand position (3,) m (call every few physics steps)."""
        if self.carried is None:
            waiting = [k for k, p in enumerate(self.parts) if p not in self.placed]
            if not waiting:
                return
            diff = self.grasp_points[waiting] - hand
            d = (diff * diff).sum(axis=1)
            k = int(d.argmin())
            if d[k] < self.radius ** 2:
                self.carried = self.parts[waiting[k]]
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
            diff = self.seat_points[free] - hand
            d = (diff * diff).sum(axis=1)
            s = int(d.argmin())
            if d[s] < self.radius ** 2:
                self.seat(scene, data, self.carried, free[s])
                self.carried = None

    def seat(self, scene, data: mujoco.MjData, part: str, seat: int) -> None:
        scene.attach(data, part, "seat", relpose=self.seat_relposes[seat])
        self.placed[part] = seat
        self.events.append(("seat", part, seat))

    def finish(self, scene, data: mujoco.MjData) -> int:
        """Seat every part not yet in place (the action is over); returns how many had to be."""
        forced = 0
        for part in self.parts:
            if part not in self.placed:
                self.seat(scene, data, part, self.free_seats()[0])
                forced += 1
        self.carried = None
        return forced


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
    return PlacingLogic(tuple(f"rail_{k}" for k in range(4)), grasp, seat_points, seats, carry)


def screw_placing_logic() -> PlacingLogic:
    """Screws: picked from the screw box, carried upright, pushed into the seated left side's holes."""
    grasp = wc.SCREW_STARTS + np.array([0.0, 0.0, HAND_UP])
    seat_points = wc.SCREW_HOLES + np.array([0.0, 0.0, HAND_UP])
    seats = np.array([_relpose(h - wc.LEFT_SIDE_SEAT) for h in wc.SCREW_HOLES])
    carry = _relpose([0.0, 0.0, -HAND_UP])
    return PlacingLogic(tuple(f"screw_{k}" for k in range(3)), grasp, seat_points, seats, carry, radius=0.06)
