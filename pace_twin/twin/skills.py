"""Robot skills of the twin: move to, pick, place, hand over, co-transport, home.

:class:`SkillLibrary` has these primitives (``move_to``, ``pick``, ``place``, ``home`` give segments,
``hold`` and ``lower_side`` pieces of the joint actions) and the planned, nominal robot actions built from
them: a sorting move (``sort`` = pick + place + home), the preparatory actions (``prepare_side``,
``prepare_key``) and the homing actions. What the robot actually does, with checks and retries, is
composed from the same primitives by :mod:`pace_twin.twin.robot_side`.

A skill is planned once, when it starts, as a list of :class:`Segment`: joint motions (mink IK to
Cartesian goals, whose solutions are cached per named goal, then a ruckig trajectory through the joint
waypoints, sampled once at the physics rate into a table of actuator commands) and gripper actions (the
arm holds still while the fingers open or close, or until a condition measured in ``MjData`` holds).
Executing a skill is a table look-up per physics step; ``SkillExecutor.step(data, rate)`` advances the
table by ``rate`` rows per step (interpolating the commands, the velocity feed-forward scaled by
``rate``), so that a safety monitor can slow the arm down or stop it (rate 0): the time spent slowed is
part of the skill's time. A segment that waits for a condition (``until``) or closes on an object
(``grasp``) ends when the physics says so, not after a fixed time: a skill's duration comes from the
motion and from what happens in the scene.

Grasping: a closing segment ends as soon as both finger pads touch the object and the fingers have
stopped (``grasp_holds``), at the latest after ``GRIP_CLOSE_S``. A cube is then held by contact and
friction alone; a chair part (whose geoms touch only the fingers) is welded to the hand at that moment,
when the physical grasp already holds, and only then leaves its rest weld. With ``executor.slip`` set (the
``grasp_slip`` fault) the gripper closes with a weak grip (``SLIP_GRIP_FORCE`` instead of its 70 N, as a
faulty finger drive would) that friction cannot hold the object with, and no weld engages: the object
slides out or stays behind when the arm lifts, which the robot's lift check notices. Opening the gripper releases the weld; a
released cube falls, a chair part is handed to whoever takes it (the human hand, a magnet seat).

Goals of the workcell (``SkillLibrary``): the tray slots and bins of the sorting task, the left side's
grasp on the warehouse table, above its seat and at its seat, the Allen keys, the hand-over point; every
goal's IK residual is kept in ``SkillLibrary.residuals`` (m, rad).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from pace_twin.tasks import workcell as wc
from pace_twin.twin.motion import (
    DEFAULT_ACCELERATION_SCALING,
    DEFAULT_VELOCITY_SCALING,
    InverseKinematics,
    JointTrajectory,
    plan,
    top_down_rotation,
)
from pace_twin.twin.robot import HOME_Q
from pace_twin.twin.scene import CHAIR_PARTS, TIMESTEP, TRAY_SLOTS

__all__ = [
    "Segment",
    "Skill",
    "SkillLibrary",
    "SkillExecutor",
    "GRIP_CLOSE_S",
    "GRIP_OPEN_S",
    "CO_TRANSPORT_SCALING",
    "CHECK_EVERY",
]

#: Conditions (``until``, grasps) are checked every this many physics steps (4 ms), and on a segment's
#: first step.
CHECK_EVERY = 2
#: The gripper's force during a slipping grasp (the ``grasp_slip`` fault), N: friction (1.5 at the pads) then
#: holds less than a cube's weight.
SLIP_GRIP_FORCE = 0.1
#: The fingers have stopped closing once both move slower than this, m/s.
_FINGER_STOPPED = 0.01

GRIP_CLOSE_S = 0.4  # closing the gripper on an object, at most, s
GRIP_OPEN_S = 0.3  # opening it, s
CUBE_OPEN_WIDTH = 0.06  # between tray neighbours the fingers open to 60 mm, m
PART_OPEN_WIDTH = 0.08
ABOVE = 0.12  # approach height above a grasp, m
BIN_DROP_HEIGHT = 0.20  # TCP above a bin's floor when the cube is dropped, m
KEY_GRASP_UP = 0.0075  # TCP above the key's centre: the pads close on the key just above the table, m
#: The co-transport is slower than the robot's own motions: a human holds the other end.
CO_TRANSPORT_SCALING = 0.08
#: The key is offered with its long axis towards the human (-y), so that its free end sticks out of the
#: gripper towards the hand: a quarter turn either way from how it was picked.
_KEY_TOWARDS_HUMAN = (-np.pi / 2, np.pi / 2)
#: Where the gripper withdraws to after a key hand-over: up and towards the robot, m.
HANDOVER_RETREAT = np.array([0.0, 0.15, 0.10])
#: Where the robot waits with the side for the human: above the seat and a little towards the robot.
SIDE_MEET_OFFSET = np.array([0.0, 0.06, 0.08])


@dataclass
class Segment:
    """One piece of a skill, ``duration`` s long.

    Attributes:
        ctrl: (n, 7) arm actuator commands at the physics rate (a joint motion), or (1, 7) (hold still).
        feedforward: (n, 7) the velocity feed-forward part of ``ctrl`` (scaled by the executor's rate), or
            None for a hold.
        gripper: gripper opening (m) commanded when the segment starts, or None to leave it.
        grasp: object body the fingers close on: the segment ends once the grasp holds (both pads on
            it, fingers stopped); ``duration`` is then the most it may take.
        release: object body released from the hand when the segment starts.
        handoff: (part, holder) the part is given to when the segment starts (``"seat"``, ``"human"``).
        until: a condition on ``MjData`` ending the segment (checked every ``CHECK_EVERY`` steps);
            ``duration`` is then the most it may take (the executor records a time-out).
        label: what the segment does (for logs).
    """

    duration: float
    ctrl: np.ndarray
    gripper: float | None = None
    grasp: str | None = None
    release: str | None = None
    handoff: tuple[str, str] | None = None
    label: str = ""
    until: object = None
    feedforward: np.ndarray | None = None

    def __post_init__(self):
        self.steps = max(1, int(round(self.duration / TIMESTEP)))


@dataclass
class Skill:
    """A named, planned piece of a robot action: segments back to back; ``duration`` s in total when no
    condition ends a segment early (the planned, nominal time)."""

    name: str
    segments: list[Segment]
    q_end: np.ndarray

    @property
    def duration(self) -> float:
        return float(sum(s.steps for s in self.segments) * TIMESTEP)

    @property
    def steps(self) -> int:
        return sum(s.steps for s in self.segments)


class SkillLibrary:
    """Plans the robot's skills in the workcell: IK per named goal (cached), ruckig timing, command tables.

    Args:
        robot: the bound :class:`pace_twin.twin.robot.RobotModel` of the scene (for the actuator gains).
        velocity_scaling, acceleration_scaling: the planner's factors (defaults: ``pace_twin.twin.motion``).
        robot_xml: the Panda MJCF the IK uses (None: the project's).
    """

    def __init__(self, robot, *, velocity_scaling: float = DEFAULT_VELOCITY_SCALING,
                 acceleration_scaling: float = DEFAULT_ACCELERATION_SCALING, robot_xml=None,
                 handover_point=None):
        self.robot = robot
        self.handover_point = np.array(wc.HANDOVER_POINT if handover_point is None else handover_point, float)
        if self.handover_point.shape != (3,) or not np.isfinite(self.handover_point).all():
            raise ValueError(f"handover_point: expected 3 finite coordinates (m), got {handover_point!r}")
        self.velocity_scaling = float(velocity_scaling)
        self.acceleration_scaling = float(acceleration_scaling)
        self.ik = InverseKinematics(robot_xml, min_clearance=0.002)
        m = robot.model
        kp = m.actuator_gainprm[robot.actuator_ids, 0]
        kv = -m.actuator_biasprm[robot.actuator_ids, 2]
        self._feedforward = kv / kp  # ctrl = q + kv/kp qd makes the position actuator a PD on both errors
        #: where the robot grips the left side, in the side's frame: the chair fragment's site (m)
        self.side_grasp_local = m.site("left_side_grasp").pos.copy()
        self._goals: dict[str, np.ndarray] = {"home": HOME_Q.copy()}
        self.residuals: dict[str, tuple[float, float]] = {"home": (0.0, 0.0)}
        self._tables: dict[tuple, tuple[np.ndarray, float]] = {}

    # --- goals -------------------------------------------------------------------------------------------
    def goal(self, name: str, position=None, yaw: float | tuple = 0.0, near: str = "home") -> np.ndarray:
        """Joint goal (7,) for the TCP at ``position`` (3,) m pointing down with ``yaw`` (rad), cached by name.

        The IK starts from goal ``near`` (solved first), so that neighbouring goals get neighbouring
        configurations. ``yaw`` may be a tuple of acceptable yaws (a symmetric object): the solution
        closest to ``near`` in joint space (largest joint travel) is kept.
        """
        q = self._goals.get(name)
        if q is None:
            if position is None:
                raise ValueError(f"goal {name!r}: unknown goal and no position given")
            q_near = self._goals[near]
            best = None
            for y in (yaw if isinstance(yaw, tuple) else (yaw,)):
                result = self.ik.solve(np.asarray(position, float), top_down_rotation(y), q_init=q_near)
                travel = float(np.max(np.abs(result.q - q_near)))
                if best is None or travel < best[0] - 1e-6:
                    best = (travel, result)
            result = best[1]
            q = result.q
            self._goals[name] = q
            self.residuals[name] = (float(result.position_error), float(result.orientation_error))
        return q

    def slot_goals(self, slot: int) -> tuple[np.ndarray, np.ndarray]:
        p = TRAY_SLOTS[slot]
        at = self.goal(f"slot{slot}", p)
        return self.goal(f"slot{slot}_above", p + [0, 0, ABOVE], near=f"slot{slot}"), at

    def bin_goal(self, colour: str) -> np.ndarray:
        return self.goal(f"bin_{colour}", wc.BINS[colour] + [0, 0, BIN_DROP_HEIGHT])

    def side_goals(self) -> dict[str, np.ndarray]:
        start = wc.LEFT_SIDE_START + self.side_grasp_local
        seat = wc.LEFT_SIDE_SEAT + self.side_grasp_local
        yaw = np.pi / 2  # the fingers close across the seat bar (along x)
        grasp = self.goal("side_grasp", start, yaw)
        at_seat = self.goal("side_seat", seat, yaw)
        return {"above": self.goal("side_above", start + [0, 0, ABOVE], yaw, near="side_grasp"),
                "grasp": grasp,
                "meet": self.goal("side_meet", seat + SIDE_MEET_OFFSET, yaw, near="side_seat"),
                "seat": at_seat,
                "retreat": self.goal("side_retreat", seat + SIDE_MEET_OFFSET + [0, 0.04, 0.02], yaw,
                                     near="side_meet")}

    def key_goals(self, k: int) -> dict[str, np.ndarray]:
        p = wc.ALLEN_KEY_STARTS[k]
        grasp = self.goal(f"key{k}_grasp", p + [0, 0, KEY_GRASP_UP])
        above = self.goal(f"key{k}_above", p + [0, 0, ABOVE], near=f"key{k}_grasp")
        # the quarter turn needing the least wrist travel from key 0's pick
        self.goal("key0_grasp", wc.ALLEN_KEY_STARTS[0] + [0, 0, KEY_GRASP_UP])
        self.goal("key0_above", wc.ALLEN_KEY_STARTS[0] + [0, 0, ABOVE], near="key0_grasp")
        handover = self.goal("handover", self.handover_point, yaw=_KEY_TOWARDS_HUMAN, near="key0_above")
        # after the hand-over the gripper withdraws up and away from the hand before the hand moves on
        retreat = self.goal("handover_retreat", self.handover_point + HANDOVER_RETREAT, yaw=_KEY_TOWARDS_HUMAN,
                            near="handover")
        return {"above": above, "grasp": grasp, "handover": handover, "retreat": retreat}

    # --- segments ----------------------------------------------------------------------------------------
    def _motion(self, names: tuple[str, ...], scaling: float | None = None) -> Segment:
        """A fresh segment (its command table cached per path and scaling)."""
        key = names + ((scaling,) if scaling else ())
        cached = self._tables.get(key)
        if cached is None:
            wp = np.array([self._goals[n] for n in names])
            vs = scaling or self.velocity_scaling
            acs = scaling or self.acceleration_scaling
            traj: JointTrajectory = plan(wp, velocity_scaling=vs, acceleration_scaling=acs)
            n = max(1, int(round(traj.duration / TIMESTEP)))
            times = np.arange(1, n + 1) * TIMESTEP  # the command for the step ending at that time
            q, qd, _ = traj.sample_grid(times)
            ff = self._feedforward * qd
            cached = (q + ff, ff, n * TIMESTEP)
            self._tables[key] = cached
        ctrl, ff, duration = cached
        return Segment(duration, ctrl, feedforward=ff, label="move " + " -> ".join(names))

    def _hold(self, name: str, duration: float, **kw) -> Segment:
        return Segment(float(duration), self._goals[name][None, :].copy(), **kw)

    def hold(self, name: str, duration: float, **kw) -> Segment:
        """Hold still at goal ``name`` for ``duration`` s (with ``until``: at most that long)."""
        return self._hold(name, duration, **kw)

    # --- skills: the primitives ---------------------------------------------------------------------------
    def move_to(self, *goals: str, scaling: float | None = None, gripper: float | None = None) -> Segment:
        """A joint motion through the named goals (the first is where the arm is)."""
        seg = self._motion(tuple(goals), scaling)
        seg.gripper = gripper
        return seg

    def pick_goals(self, name: str, position, yaw: float | tuple = 0.0, near: str = "home") -> tuple[str, str]:
        """Goals ``name`` (TCP at ``position`` (3,) m, pointing down at ``yaw``) and ``name_above`` (``ABOVE``
        higher): the names of the approach and grasp goals, for a pick of an object lying there."""
        self.goal(name, position, yaw, near=near)
        self.goal(f"{name}_above", np.asarray(position, float) + [0, 0, ABOVE], yaw, near=name)
        return f"{name}_above", name

    def pick(self, start: str, above: str, at: str, obj: str, open_width: float) -> list[Segment]:
        """From ``start``, open, approach from ``above``, descend to ``at`` and close on ``obj``."""
        return [self.move_to(start, above, at, gripper=open_width),
                self._hold(at, GRIP_CLOSE_S, gripper=0.0, grasp=obj, label=f"grasp {obj}")]

    def place(self, at: str, above: str, drop: str, obj: str, open_width: float) -> list[Segment]:
        """Lift from ``at`` through ``above``, carry to ``drop`` and let ``obj`` go there."""
        return [self.move_to(at, above, drop),
                self._hold(drop, GRIP_OPEN_S, gripper=open_width, release=obj, label=f"drop {obj}")]

    def home(self, *via: str) -> Segment:
        """Back to the home pose, through ``via`` (the first is where the arm is)."""
        return self.move_to(*via, "home")

    # --- skills: the robot's actions, as planned (the nominal timeline) ------------------------------------
    def sort(self, slot: int, colour: str, cube: str) -> Skill:
        """Sorting move: pick ``cube`` from tray ``slot``, drop it into the bin of ``colour``, home."""
        self.slot_goals(slot)
        self.bin_goal(colour)
        above, at, drop = f"slot{slot}_above", f"slot{slot}", f"bin_{colour}"
        return Skill(f"sort_{colour}", [
            *self.pick("home", above, at, cube, CUBE_OPEN_WIDTH),
            *self.place(at, above, drop, cube, CUBE_OPEN_WIDTH),
            self.home(drop),
        ], self._goals["home"])

    def prepare_side(self) -> Skill:
        """Preparation of A1: fetch the left side from the warehouse table, wait with it above its seat."""
        self.side_goals()
        return Skill("prepare_A1", [
            *self.pick("home", "side_above", "side_grasp", "left_side", PART_OPEN_WIDTH),
            self.move_to("side_grasp", "side_above", "side_meet"),
        ], self._goals["side_meet"])

    def prepare_key(self, k: int) -> Skill:
        """Preparation of A2/A3: fetch Allen key ``k`` from the warehouse table to the hand-over point."""
        self.key_goals(k)
        above, at = f"key{k}_above", f"key{k}_grasp"
        return Skill(f"prepare_A{k + 2}", [
            *self.pick("home", above, at, f"allen_key_{k}", PART_OPEN_WIDTH),
            self.move_to(at, above, "handover"),
        ], self._goals["handover"])

    def lower_side(self) -> Segment:
        """The co-transport of A1: the side, held with the human, lowered from above its seat into it (slowly)."""
        self.side_goals()
        return self.move_to("side_meet", "side_seat", scaling=CO_TRANSPORT_SCALING)

    def home_from_side(self) -> Skill:
        """Homing after A1: retreat from the seated side, then home."""
        self.side_goals()
        return Skill("homing_A1", [self.home("side_seat", "side_retreat")], self._goals["home"])

    def home_from_handover(self, k: int) -> Skill:
        """Homing after A2/A3."""
        self.key_goals(k)
        return Skill(f"homing_A{k + 2}", [self.home("handover_retreat")], self._goals["home"])


@dataclass
class SkillExecutor:
    """Runs one skill at a time at the physics rate: commands from the tables, gripper, grasps, conditions.

    Call :meth:`start` with a skill, then :meth:`step` before every ``mj_step``; it returns True on the
    step the skill ends. ``log`` records (time, skill, segment label) of every segment start, ``grasps``
    (time, object, held) of every grasp attempt (held: both pads on the object and the fingers stopped),
    ``timeouts`` (time, skill, segment label) of every ``until`` segment whose condition never held.
    ``slip``: the next grasps slip (a weak grip, no weld): the ``grasp_slip`` fault. ``weld_parts``: the
    chair parts welded to the hand once the grasp holds (default: all); the others are carried by friction
    alone (what shows that the weld changes no event).
    """

    scene: object
    skill: Skill | None = None
    t0: float = 0.0
    slip: bool = False
    weld_parts: frozenset = frozenset(CHAIR_PARTS)
    _seg: int = 0
    _k: float = 0.0
    _n: int = 0
    _grasp_pending: str | None = None
    log: list[tuple[float, str, str]] = field(default_factory=list)
    grasps: list[tuple[float, str, bool]] = field(default_factory=list)
    timeouts: list[tuple[float, str, str]] = field(default_factory=list)

    def __post_init__(self):
        robot = self.scene.robot
        m = self.scene.model
        self._act = robot.actuator_ids
        self._finger_bodies = np.array(sorted(int(b) for b in m.jnt_bodyid[robot.finger_ids]))
        self._finger_dofs = m.jnt_dofadr[robot.finger_ids]
        self._geom_body = m.geom_bodyid
        self._grip_force = m.actuator_forcerange[robot.gripper_id].copy()
        self._cubes = {name for name, _ in self.scene.cubes}

    @property
    def busy(self) -> bool:
        return self.skill is not None

    def start(self, skill: Skill, data: mujoco.MjData) -> None:
        self.skill, self.t0, self._seg, self._k = skill, float(data.time), 0, 0.0
        self._enter(data)

    def _enter(self, data: mujoco.MjData) -> None:
        seg = self.skill.segments[self._seg]
        self._n = 0
        self.log.append((float(data.time), self.skill.name, seg.label))
        robot = self.scene.robot
        if seg.handoff is not None:
            self.scene.attach(data, *seg.handoff)
        if seg.release is not None:
            if seg.release not in self._cubes and self.scene.holder(data, seg.release) == "robot":
                self.scene.release(data, seg.release)
        if seg.gripper is not None:
            robot.set_gripper(data, seg.gripper)
        self._grasp_pending = seg.grasp
        # a slipping grasp: a weak grip while the fingers close on the object and lift it
        if self.slip and seg.grasp:
            self.scene.model.actuator_forcerange[robot.gripper_id] = [-SLIP_GRIP_FORCE, SLIP_GRIP_FORCE]

    def end_slip(self) -> None:
        """The slipping grasp is over: the gripper's force as compiled."""
        self.slip = False
        self.scene.model.actuator_forcerange[self.scene.robot.gripper_id] = self._grip_force

    def touching(self, data: mujoco.MjData, body: int) -> bool:
        """Both fingers touch ``body`` (from ``data.contact``)."""
        n = data.ncon
        if n == 0:
            return False
        b = self._geom_body[data.contact.geom[:n]]
        hit = ((b[:, 0] == body)[:, None] & (b[:, 1:2] == self._finger_bodies)) | \
              ((b[:, 1] == body)[:, None] & (b[:, 0:1] == self._finger_bodies))
        return bool(hit.any(axis=0).all())

    def grasp_holds(self, data: mujoco.MjData, body: int) -> bool:
        """Both pads on ``body`` and the fingers stopped closing: the grasp holds."""
        return bool(np.all(np.abs(data.qvel[self._finger_dofs]) < _FINGER_STOPPED)) and self.touching(data, body)

    def _grasped(self, data: mujoco.MjData) -> None:
        obj = self._grasp_pending
        self._grasp_pending = None
        self.grasps.append((float(data.time), obj, True))
        if obj in self._cubes or self.slip:
            return  # friction holds a cube (a slipping grasp holds nothing)
        if obj not in self.weld_parts:  # the part leaves its rest; the pads hold it by friction alone
            self.scene.release(data, obj)
            return
        # a chair part touches only the fingers: the weld carries it, engaged now that the grasp holds
        self.scene.attach(data, obj, "robot")
        self.scene.robot.set_gripper(data, max(0.0, self.scene.robot.gripper_width(data) - 0.001))

    def step(self, data: mujoco.MjData, rate: float = 1.0) -> bool:
        """Command the arm for the coming physics step, advancing the skill by ``rate`` in [0, 1] table rows
        (1: as planned, 0: stopped); True when the skill has just ended. ``rate`` scales motions only: a
        hold (the arm still, the gripper opening or closing, a wait on a condition) runs at its own pace."""
        if self.skill is None:
            return False
        seg = self.skill.segments[self._seg]
        n = len(seg.ctrl)
        k = self._k
        i = int(k)
        if i >= n - 1:
            cmd = seg.ctrl[n - 1]
        else:
            f = k - i
            cmd = seg.ctrl[i] if f == 0.0 else seg.ctrl[i] * (1.0 - f) + seg.ctrl[i + 1] * f
        if seg.feedforward is not None and rate != 1.0:
            cmd = cmd - (1.0 - rate) * seg.feedforward[min(i, n - 1)]
        data.ctrl[self._act] = cmd
        check = self._n % CHECK_EVERY == 0
        self._n += 1
        ended = False
        if check and self._grasp_pending is not None and self._n > 1:
            if self.grasp_holds(data, self.scene.body[self._grasp_pending]):
                self._grasped(data)
                ended = True
        if check and seg.until is not None and seg.until(data):
            ended = True
        self._k = k + (rate if seg.feedforward is not None else 1.0)  # holding still is not slowed
        if self._k >= seg.steps and not ended:
            if self._grasp_pending is not None:  # closed without both pads on it: nothing held
                self.grasps.append((float(data.time), self._grasp_pending, False))
                self._grasp_pending = None
            elif seg.until is not None:
                self.timeouts.append((float(data.time), self.skill.name, seg.label))
            ended = True
        if ended:
            self._seg += 1
            self._k = 0.0
            if self._seg >= len(self.skill.segments):
                self.skill = None
                return True
            self._enter(data)
        return False
