"""Speed and separation monitoring (SSM) after ISO/TS 15066:2016, clause 5.5.4, measured from ``MjData``.

Every physics step :meth:`SeparationMonitor.update` measures the minimum distance ``d`` between the robot's
and the human's geometry and returns the speed ``rate`` in [0, 1] for the robot's skill executor::

    S_p = S_h + S_r + S_s + C + Z_d + Z_r          (protective separation distance)
    S_h = v_h * (T_r + T_s)   the person closes this while the robot reacts and stops
    S_r = v_r * T_r           the robot travels this before it starts braking
    S_s = v_r * T_s / 2       the robot's braking distance (constant deceleration over T_s)
    C, Z_d, Z_r               intrusion distance, human and robot position uncertainty

The form follows the TS as implemented by Marvel J.A. and Norcross R., "Implementing speed and separation
monitoring in collaborative robot workcells", *Robotics and Computer-Integrated Manufacturing* 44 (2017)
144-155 (NIST). ``v_r`` and ``v_h`` are speeds *towards each other*, along the line joining the closest
points.

``d_min = S_p(v_r = 0)`` is the separation at which even a robot at rest is only just safe. Between ``d_min``
and ``S_p`` the robot is time-scaled linearly, ``rate = (d - d_min) / (S_p - d_min)``: this is exactly the
ratio of the highest robot speed the TS allows at ``d`` to the robot's nominal speed, since ``S_p`` is
linear in ``v_r``. Below ``d_min`` the robot is *held* (``rate = 0``):

- the hold is a **protective stop** (``protective_stops``) only when it interrupts motion: the fastest of
  the robot's collision geoms moved at ``standstill_mps`` (10 mm/s) or more over the last monitor cycle,
  measured in ``MjData`` like a safety controller's standstill monitoring reads the encoders. A robot at
  rest (idle, at home, in a hold of its skill, or already slowed to a halt by the time-scaling) is held
  without a stop: it may not start while the person is inside ``d_min``, but nothing was interrupted;
- it ends once ``d >= d_latch + resume_margin_m``, ``d_latch`` the largest ``d_min`` of the hold over its
  last ``T_r`` (the reaction time, 25 monitor cycles; never less than the current ``d_min``). ``d_min``
  follows the measured human speed, which jitters from one cycle to the next (the closest pair of geoms
  changes); resuming at the current ``d_min + resume_margin_m`` let the robot resume and stop again every
  few milliseconds, each re-entry counting a new stop. A window, rather than the whole hold, keeps a
  single reading of an impossible speed (the replayed hand jumping between paths reads as metres per
  second) from holding the robot for good; a window of ``T_r + T_s`` held the robot three times as long
  as before, in the person's way (benchmarks/RESULTS.md).

``time_held_s`` is the time at rate 0, protective stops and holds at rest together; neither counts while
the driver does not apply the rate (``update(..., applied=False)``: the twin's joint actions). The rate
itself (when the robot is slowed or held) is unchanged by the accounting: ``d < d_min`` holds the robot
whether or not the hold counts as a stop.

Measured speeds (choices where the TS leaves them open):

- the robot's ``v_r``: the largest component towards the human of the velocities of its collision geoms
  (finite differences of ``geom_xpos`` over ``dt``), divided by the last ``rate`` so that it is the
  *nominal* speed of the skill, not the already slowed one (dividing keeps ``S_p`` a property of the plan;
  without it the slowed robot would shrink its own ``S_p`` and settle faster than the TS allows). Below a
  rate of ``NOMINAL_RATE_FLOOR`` the last nominal speed is kept.
- the human's ``v_h``: measured the same way from the human geoms (the twin knows the hand's motion
  exactly), by default. ``SeparationParams(human_speed_mps=1.6)`` uses instead the constant the TS falls
  back on when the person's speed is not monitored, 1.6 m/s from ISO 13855 (as reported by Marvel and
  Norcross; 2.0 m/s is ISO 13855's figure for an upper-limb reach).

Defaults of the times and distances (:class:`SeparationParams`):

- ``T_s`` = 0.315 s: Franka does not publish the Panda's stopping times or distances; this is the STOP 1
  time at full speed of another 6-axis cobot, 235 ms plus 80 ms brake engagement (Pilz PRBT operating
  manual). An assumption, not a Panda figure.
- ``T_r`` = 0.1 s: an assumption (no published Panda or typical cobot SSM reaction time was found); it
  covers a few 60 Hz tracking frames plus the 1 kHz control loop.
- ``C`` = 0: ISO 13855's intrusion distance ``C = 8 (d - 14) mm`` is for a sensing field with detection
  capability ``d``; here the distance is measured to the body's own geometry, so no body part reaches
  past a sensing boundary; the tracker's error is ``Z_d``.
- ``Z_d`` = 0.035 m: the mean arm-position error of inertial tracking against Vicon, about 35 mm
  (Filippeschi A. et al., *Sensors* 17(6):1257, 2017); no MVN hand-position error was published.
- ``Z_r`` = 0.001 m: the robot's position comes from its joint encoders through a known model; an
  assumption well above the Panda's repeatability of +-0.1 mm (Franka Emika Panda datasheet).

Distances: ``mujoco.mj_geomDistance`` on pairs of (robot, human) geoms. A bounding-sphere pre-check
(``geom_rbound``) orders the pairs by a lower bound on their distance; exact distances are computed in that
order until the lower bound exceeds the best distance so far, so an update typically calls
``mj_geomDistance`` on a few pairs. Exact distances are needed only up to ``S_p + resume_margin_m`` (beyond,
the robot runs at full speed): the cut-off is the larger of that and ``distmax_m``; beyond it the distance
is read as the bounding spheres' lower bound (conservative) and costs no ``mj_geomDistance`` at all.
``min_separation_m`` is capped at ``distmax_m``.

Contacts: ``robot_human_contacts`` counts the onsets of contact between a robot geom and a human geom in
``data.contact`` (a pair touching for many steps counts once). MuJoCo makes such contacts only for geoms
whose contact bits let them collide; the current mocap hand's geoms are visual only (no contacts).
"""

from __future__ import annotations

import functools
from collections import deque
from dataclasses import asdict, dataclass
from typing import Callable, NamedTuple, Sequence

import mujoco
import numpy as np
from numba import njit

from pace_twin.twin.scene import ROBOT_PREFIX

__all__ = [
    "HUMAN_PREFIX",
    "ISO_13855_HUMAN_SPEED",
    "NOMINAL_RATE_FLOOR",
    "SeparationParams",
    "SeparationReading",
    "SeparationMonitor",
    "geoms_of_bodies",
]

#: Name prefix of the human's bodies in the scene (the mocap hand ``human_hand``, the body's links).
HUMAN_PREFIX = "human_"
#: m/s, the human approach speed the TS assumes when it is not measured (ISO 13855).
ISO_13855_HUMAN_SPEED = 1.6
#: Below this rate the robot's nominal speed is not re-estimated from the (nearly stopped) robot.
NOMINAL_RATE_FLOOR = 0.05


_jit = functools.partial(njit, cache=True, error_model="numpy")


@_jit
def _pair_bounds(xpos, pair_robot, pair_human, rbound_sum, out):
    """Lower bounds (pairs,) of the pairs' distances from their bounding spheres into ``out``; returns the
    pair order by bound, ascending."""
    for k in range(pair_robot.shape[0]):
        a, b = pair_robot[k], pair_human[k]
        dx = xpos[b, 0] - xpos[a, 0]
        dy = xpos[b, 1] - xpos[a, 1]
        dz = xpos[b, 2] - xpos[a, 2]
        out[k] = np.sqrt(dx * dx + dy * dy + dz * dz) - rbound_sum[k]
    return np.argsort(out)


@_jit
def _approach_speeds(xpos, robot, human, prev_robot, prev_human, fromto, use_points, g_robot, g_human):
    """Largest displacements (m) towards each other since the previous positions (n, 3) of the robot's and
    the human's geoms, along the unit vector from the robot's closest point to the human's (from the
    closest points ``fromto`` (6,) when ``use_points``, else from the pair's centres), and the largest
    displacement (m, in any direction) of a robot geom; stores the current positions into the previous
    ones."""
    u = np.empty(3)
    for c in range(3):
        u[c] = fromto[3 + c] - fromto[c] if use_points else xpos[g_human, c] - xpos[g_robot, c]
    n = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    if n < 1e-9 and use_points:  # touching: the segment is degenerate
        for c in range(3):
            u[c] = xpos[g_human, c] - xpos[g_robot, c]
        n = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    if n > 1e-12:
        u /= n
    else:
        u[:] = 0.0
    towards = np.empty(2)
    moved = 0.0
    for group, geoms, previous, sign in ((0, robot, prev_robot, 1.0), (1, human, prev_human, -1.0)):
        best = -np.inf
        for i in range(geoms.shape[0]):
            g = geoms[i]
            step = 0.0
            length = 0.0
            for c in range(3):
                delta = xpos[g, c] - previous[i, c]
                step += delta * u[c]
                length += delta * delta
                previous[i, c] = xpos[g, c]
            best = max(best, sign * step)
            if group == 0:
                moved = max(moved, np.sqrt(length))
        towards[group] = best
    return towards[0], towards[1], moved


@dataclass(frozen=True)
class SeparationParams:
    """The terms of the protective separation distance (see the module docstring for the sources).

    Attributes:
        reaction_time_s: T_r, from detection until the robot starts braking.
        stopping_time_s: T_s, the robot's braking time.
        intrusion_m: C.
        human_uncertainty_m: Z_d.
        robot_uncertainty_m: Z_r.
        human_speed_mps: None measures the human's speed from the simulation; a number is used instead
            (``ISO_13855_HUMAN_SPEED`` for the TS's default assumption).
        resume_margin_m: a held robot resumes at ``d >= d_latch + resume_margin_m``, ``d_latch`` the largest
            ``d_min`` of the hold's last ``T_r`` (see :meth:`SeparationMonitor.update`).
        standstill_mps: below this speed (m/s) of its fastest collision geom the robot is at rest: a hold
            that starts then interrupts no motion and is no protective stop.
        distmax_m: exact distances are computed at least up to this (more when ``S_p`` is larger); the
            reported minimum separation is capped at it.
    """

    reaction_time_s: float = 0.1
    stopping_time_s: float = 0.315
    intrusion_m: float = 0.0
    human_uncertainty_m: float = 0.035
    robot_uncertainty_m: float = 0.001
    human_speed_mps: float | None = None
    resume_margin_m: float = 0.05
    distmax_m: float = 0.5
    standstill_mps: float = 0.01

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if value is None and name == "human_speed_mps":
                continue
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ValueError(f"SeparationParams: field {name!r} must be a finite number >= 0, got {value!r}")
        if self.distmax_m <= 0:
            raise ValueError(f"SeparationParams: field 'distmax_m' must be > 0, got {self.distmax_m!r}")

    @property
    def latch_s(self) -> float:
        """s, how long a hold remembers a ``d_min``: ``T_r``, the time the monitor's reaction allows."""
        return self.reaction_time_s

    def protective_distance(self, robot_speed: float, human_speed: float) -> float:
        """S_p (m) for speeds towards each other ``robot_speed``, ``human_speed`` (m/s)."""
        t_r, t_s = self.reaction_time_s, self.stopping_time_s
        s_h = human_speed * (t_r + t_s)
        s_r = robot_speed * t_r
        s_s = robot_speed * t_s / 2.0
        return s_h + s_r + s_s + self.intrusion_m + self.human_uncertainty_m + self.robot_uncertainty_m


class SeparationReading(NamedTuple):
    """One update's numbers (m, m/s): ``robot_speed_mps`` is the robot's nominal speed towards the human,
    ``robot_motion_mps`` the measured speed of its fastest geom in any direction; ``stopped``: the robot is
    held (rate 0, a protective stop or a hold at rest); ``resume_m``: the separation a held robot resumes
    at (``d_latch + resume_margin_m``; NaN when not held)."""

    distance_m: float
    protective_m: float
    minimum_m: float
    robot_speed_mps: float
    human_speed_mps: float
    rate: float
    stopped: bool
    robot_motion_mps: float = 0.0
    resume_m: float = float("nan")


def geoms_of_bodies(model: mujoco.MjModel, prefix: str, *, collision_only: bool = False) -> np.ndarray:
    """Ids of the geoms of every body whose name starts with ``prefix`` (only those with contact bits set if
    ``collision_only``)."""
    ids = []
    for g in range(model.ngeom):
        if not model.body(model.geom_bodyid[g]).name.startswith(prefix):
            continue
        if collision_only and not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        ids.append(g)
    return np.array(ids, dtype=int)


def default_robot_geoms(model: mujoco.MjModel) -> np.ndarray:
    """The Panda's collision geoms: bodies named ``ROBOT_PREFIX*`` (the robot's visual meshes are left out:
    its collision capsules and boxes enclose them, and mesh distances cost more)."""
    return geoms_of_bodies(model, ROBOT_PREFIX, collision_only=True)


def default_human_geoms(model: mujoco.MjModel) -> np.ndarray:
    """The geoms of the bodies named ``HUMAN_PREFIX*`` that have contact bits set (the human body's
    collision capsules); when none has (a scene with only the visual mocap hand), all their geoms: a
    distance to the hand's visual shape is still the distance to the hand."""
    colliding = geoms_of_bodies(model, HUMAN_PREFIX, collision_only=True)
    return colliding if colliding.size else geoms_of_bodies(model, HUMAN_PREFIX)


GeomSelection = Sequence[int] | Callable[[mujoco.MjModel], Sequence[int]] | None


def _select(model: mujoco.MjModel, selection: GeomSelection, default, what: str) -> np.ndarray:
    if selection is None:
        selection = default
    ids = np.asarray(selection(model) if callable(selection) else selection, dtype=int).ravel()
    if ids.size == 0:
        raise ValueError(f"SeparationMonitor: no {what} geoms selected (the model has {model.ngeom} geoms)")
    if ids.min() < 0 or ids.max() >= model.ngeom:
        raise ValueError(f"SeparationMonitor: {what} geom ids must be in [0, {model.ngeom}), got {ids.tolist()}")
    return ids


class SeparationMonitor:
    """Speed and separation monitoring of a robot and a human in one MuJoCo model.

    Args:
        model: the compiled model.
        robot_geoms: geom ids, or a function of the model returning them; None: the Panda's collision geoms
            (bodies named ``panda/*``).
        human_geoms: likewise; None: the colliding geoms of bodies named ``human_*`` (all their geoms if none
            collides).
        params: the SSM terms (default :class:`SeparationParams`).

    Call :meth:`update` once per physics step after ``mj_step`` (the geoms' positions must be current);
    :meth:`reset` at the start of an episode.
    """

    def __init__(self, model: mujoco.MjModel, robot_geoms: GeomSelection = None, human_geoms: GeomSelection = None,
                 params: SeparationParams | None = None):
        self.model = model
        self.params = params or SeparationParams()
        self.robot_geoms = _select(model, robot_geoms, default_robot_geoms, "robot")
        self.human_geoms = _select(model, human_geoms, default_human_geoms, "human")
        if np.intersect1d(self.robot_geoms, self.human_geoms).size:
            raise ValueError("SeparationMonitor: a geom cannot be both robot and human")
        n_h = len(self.human_geoms)
        #: every (robot, human) pair, robot-major: pair k is (robot_geoms[k // n_h], human_geoms[k % n_h])
        self._pair_robot = np.repeat(self.robot_geoms, n_h)
        self._pair_human = np.tile(self.human_geoms, len(self.robot_geoms))
        self._rbound_sum = model.geom_rbound[self._pair_robot] + model.geom_rbound[self._pair_human]
        self._lower = np.zeros(len(self._pair_robot))
        # MuJoCo makes a contact only within the pair's margin: beyond it, data.contact need not be read
        self._contact_reach = float(model.geom_margin[self.robot_geoms].max() + model.geom_margin[self.human_geoms].max())
        self._is_robot = np.zeros(model.ngeom, dtype=bool)
        self._is_robot[self.robot_geoms] = True
        self._is_human = np.zeros(model.ngeom, dtype=bool)
        self._is_human[self.human_geoms] = True
        self._fromto = np.zeros(6)  # closest points of the best pair (robot point, human point)
        self._query = np.zeros(6)
        self._exact = False
        self.reset()

    def reset(self) -> None:
        """Forget the previous positions, the stop state and the statistics."""
        self._previous: tuple[np.ndarray, np.ndarray] | None = None  # the groups' geom positions (n, 3)
        self._rate = 1.0
        self._protective = 0.0
        self._nominal_speed = 0.0
        self._stopped = False  # held at rate 0 (a protective stop, or a hold of a robot at rest)
        self._clock = 0.0  # s of monitored time since reset
        self._latch: deque[tuple[float, float]] = deque()  # the hold's (time, d_min), d_min decreasing
        self._touching: set[tuple[int, int]] = set()
        self._min = float(self.params.distmax_m)
        self._below = 0.0
        self._held = 0.0
        self._stops = 0
        self._contacts = 0
        self.last: SeparationReading | None = None

    # --- measurements ----------------------------------------------------------------------------------

    def distance(self, data: mujoco.MjData, cutoff: float | None = None) -> tuple[float, int, int]:
        """(d, robot geom, human geom): the minimum signed distance (m; negative when penetrating) between
        the two groups and the closest pair. Exact below ``cutoff`` (default ``distmax_m``); when no pair
        is within it, d is the smallest bounding-sphere bound (a lower bound of the true distance, >=
        ``cutoff``) and the pair is the one with that bound."""
        xpos = data.geom_xpos
        lower = self._lower
        order = _pair_bounds(xpos, self._pair_robot, self._pair_human, self._rbound_sum, lower)
        best = float(self.params.distmax_m if cutoff is None else cutoff)
        first = int(order[0])
        pair = (-1, -1)
        if lower[first] < best:
            for k in order.tolist():
                if lower[k] >= best:
                    break
                g1, g2 = int(self._pair_robot[k]), int(self._pair_human[k])
                d = mujoco.mj_geomDistance(self.model, data, g1, g2, best, self._query)
                if d < best:
                    best, pair = float(d), (g1, g2)
                    self._fromto[:] = self._query
        self._exact = pair[0] >= 0
        if not self._exact:  # nothing within the cut-off
            return float(lower[first]), int(self._pair_robot[first]), int(self._pair_human[first])
        return best, pair[0], pair[1]

    def _count_contacts(self, data: mujoco.MjData) -> None:
        touching = set()
        if data.ncon:
            geoms = data.contact.geom[:data.ncon]
            a, b = geoms[:, 0], geoms[:, 1]
            hit = (self._is_robot[a] & self._is_human[b]) | (self._is_human[a] & self._is_robot[b])
            touching = {(int(min(x, y)), int(max(x, y))) for x, y in geoms[hit]}
        self._contacts += len(touching - self._touching)
        self._touching = touching

    # --- the monitor -----------------------------------------------------------------------------------

    def update(self, data: mujoco.MjData, dt: float, *, applied: bool = True) -> float:
        """Measure, update the statistics over the last ``dt`` s and return the robot's speed rate in [0, 1]
        (1 clear, linear between ``S_p`` and ``d_min``, 0 while the robot is held). ``applied``: whether the
        driver applies the rate to the robot over the coming steps (the twin does not in a joint action,
        where the robot works with the person on purpose); when False the hold is tracked all the same (the
        same rates), but a hold is neither counted as a stop nor as time held.

        The hold: when ``d < d_min`` the robot is held at rate 0. The hold is a *protective stop* (counted in
        ``protective_stops``) only if it interrupts motion: the robot's fastest collision geom moved at
        ``standstill_mps`` or more over the last ``dt``; a robot at rest (idle, in a hold of its skill, or
        already slowed to a halt by the time-scaling) is held without a stop. The hold ends at
        ``d >= d_latch + resume_margin_m``, ``d_latch`` the largest ``d_min`` of the hold's last ``T_r``
        (at least the current ``d_min``), so that a fluctuating measured human speed does not end and
        restart it."""
        p = self.params
        cutoff = max(p.distmax_m, self._protective + p.resume_margin_m)
        d, g_robot, g_human = self.distance(data, cutoff)
        if d <= self._contact_reach or self._touching:
            self._count_contacts(data)
        v_robot = v_human = motion = 0.0
        if self._previous is None:
            self._previous = (data.geom_xpos[self.robot_geoms], data.geom_xpos[self.human_geoms])
        elif dt > 0:
            towards_robot, towards_human, moved = _approach_speeds(
                data.geom_xpos, self.robot_geoms, self.human_geoms, self._previous[0], self._previous[1],
                self._fromto, self._exact and d > 1e-6, g_robot, g_human)
            v_robot, v_human, motion = max(0.0, towards_robot / dt), max(0.0, towards_human / dt), moved / dt
        if p.human_speed_mps is not None:
            v_human = float(p.human_speed_mps)
        if self._rate >= NOMINAL_RATE_FLOOR and not self._stopped:
            self._nominal_speed = v_robot / self._rate
        minimum = p.protective_distance(0.0, v_human)
        protective = p.protective_distance(self._nominal_speed, v_human)
        self._clock += dt
        if not self._stopped and d < minimum:
            self._stopped = True
            if applied and motion >= p.standstill_mps:  # it interrupts motion; a robot at rest is held
                self._stops += 1
        resume = float("nan")
        if self._stopped:
            resume = self._latched(minimum) + p.resume_margin_m
            self._stopped = d < resume
            if not self._stopped:
                self._latch.clear()
        if self._stopped:
            rate = 0.0
            self._held += dt if applied else 0.0
        elif protective > minimum:
            rate = min(1.0, max(0.0, (d - minimum) / (protective - minimum)))
        else:
            rate = 1.0
        if d < protective:
            self._below += dt
        self._min = min(self._min, d)  # starts at distmax_m: the figure is capped there
        self._rate, self._protective = rate, protective
        self.last = SeparationReading(d, protective, minimum, self._nominal_speed, v_human, rate, self._stopped,
                                      motion, resume if self._stopped else float("nan"))
        return rate

    def _latched(self, minimum: float) -> float:
        """d_latch (m): the largest ``d_min`` of the hold over its last ``latch_s``, ``minimum`` (now) included."""
        latch, now = self._latch, self._clock
        while latch and latch[-1][1] <= minimum:
            latch.pop()
        latch.append((now, minimum))
        while latch[0][0] < now - self.params.latch_s - 1e-12:
            latch.popleft()
        return latch[0][1]

    def stats(self) -> dict:
        """The episode's safety figures since :meth:`reset` (the ``safety`` key of the twin's JSON summary):
        ``min_separation_m`` (capped at ``distmax_m``), ``time_below_protective_s``, ``protective_stops``
        (holds that interrupted motion), ``time_held_s`` (time at rate 0, protective stops and holds at rest
        together), ``robot_human_contacts``."""
        return {
            "min_separation_m": float(self._min),
            "time_below_protective_s": float(self._below),
            "protective_stops": int(self._stops),
            "time_held_s": float(self._held),
            "robot_human_contacts": int(self._contacts),
        }
