"""Robot skills of the twin: move to, pick, place, hand over, co-transport, home.

:class:`SkillLibrary` has these primitives (``move_to``, ``pick``, ``place``, ``home`` give segments,
``hand_over`` and ``co_transport`` whole joint-action skills) and composes the robot's actions from them:
a sorting move (``sort`` = pick + place + home), the preparatory actions (``prepare_side``,
``prepare_key``) and the homing actions.

A skill is planned once, when it starts, as a list of :class:`Segment`: joint motions (mink IK to
Cartesian goals, whose solutions are cached per named goal, then a ruckig trajectory through the joint
waypoints, sampled once at the physics rate into a table of actuator commands) and gripper actions (the
arm holds still while the fingers open or close). Executing a skill is then a table look-up per physics
step, so a skill's duration is known when it starts and comes from the motion itself.

Grasping: closing the gripper on an object welds it to the hand as soon as both fingers touch it (the
weld keeps the grasp robust); the fingers then hold their width, resting on the object. Opening the gripper
releases the weld; a released cube falls, a chair part is handed to whoever takes it (the human hand, a
magnet seat).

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
from pace_twin.twin.scene import TIMESTEP, TRAY_SLOTS

__all__ = [
    "Segment",
    "Skill",
    "SkillLibrary",
    "SkillExecutor",
    "GRIP_CLOSE_S",
    "GRIP_OPEN_S",
    "CO_TRANSPORT_SCALING",
]

GRIP_CLOSE_S = 0.4  # closing the gripper on an object, s
GRIP_OPEN_S = 0.3  # opening it, s
CUBE_OPEN_WIDTH = 0.06  # between tray neighbours the fingers open to 60 mm, m
PART_OPEN_WIDTH = 0.08
ABOVE = 0.12  # approach height above a grasp, m
BIN_DROP_HEIGHT = 0.20  # TCP above a bin's floor when the cube is dropped, m
KEY_GRASP_UP = 0.0075  # TCP above the key's centre: the pads close on the key just above the table, m
#: The co-transport is slower than the robot's own motions: a human holds the other end.
CO_TRANSPORT_SCALING = 0.08
_YAWS = (0.0, np.pi / 2, np.pi, -np.pi / 2)
#: Where the robot waits with the side for the human: above the seat and a little towards the robot.
SIDE_MEET_OFFSET = np.array([0.0, 0.06, 0.08])


@dataclass
class Segment:
    """One piece of a skill, ``duration`` s long.

    Attributes:
        ctrl: (n, 7) arm actuator commands at the physics rate (a joint motion), or (1, 7) (hold still).
        gripper: gripper opening (m) commanded when the segment starts, or None to leave it.
        grasp: object body whose weld to the hand is made once both fingers touch it in this segment.
        release: object body released from the hand when the segment starts.
        handoff: (part, holder) the part is given to when the segment starts (``"seat"``, ``"human"``).
        label: what the segment does (for logs).
    """

    duration: float
    ctrl: np.ndarray
    gripper: float | None = None
    grasp: str | None = None
    release: str | None = None
    handoff: tuple[str, str] | None = None
    label: str = ""

    def __post_init__(self):
        self.steps = max(1, int(round(self.duration / TIMESTEP)))


@dataclass
class Skill:
    """A named, fully planned robot action: segments back to back; ``duration`` s in total."""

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
                 acceleration_scaling: float = DEFAULT_ACCELERATION_SCALING, robot_xml=None):
        self.robot = robot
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
        # the key may be offered at any yaw: the one needing the least wrist travel from key 0's pick
        self.goal("key0_grasp", wc.ALLEN_KEY_STARTS[0] + [0, 0, KEY_GRASP_UP])
        self.goal("key0_above", wc.ALLEN_KEY_STARTS[0] + [0, 0, ABOVE], near="key0_grasp")
        handover = self.goal("handover", wc.HANDOVER_POINT, yaw=_YAWS, near="key0_above")
        return {"above": above, "grasp": grasp, "handover": handover}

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
            cached = (q + self._feedforward * qd, n * TIMESTEP)
            self._tables[key] = cached
        ctrl, duration = cached
        return Segment(duration, ctrl, label="move " + " -> ".join(names))

    def _hold(self, name: str, duration: float, **kw) -> Segment:
        return Segment(float(duration), self._goals[name][None, :].copy(), **kw)

    # --- skills: the primitives ---------------------------------------------------------------------------
    def move_to(self, *goals: str, scaling: float | None = None, gripper: float | None = None) -> Segment:
        """A joint motion through the named goals (the first is where the arm is)."""
        seg = self._motion(tuple(goals), scaling)
        seg.gripper = gripper
        return seg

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

    def co_transport(self, reach_s: float, settle_s: float, after_s: float) -> Skill:
        """Joint action A1: wait ``reach_s`` for the hand, lower the side into its seat together (slowly),
        the seat's magnet takes it, let go, hold ``after_s`` while the hand moves on."""
        self.side_goals()
        return Skill("joint_A1", [
            self._hold("side_meet", reach_s, label="wait for the hand"),
            self.move_to("side_meet", "side_seat", scaling=CO_TRANSPORT_SCALING),
            self._hold("side_seat", settle_s, handoff=("left_side", "seat"), label="seat the side"),
            self._hold("side_seat", GRIP_OPEN_S, gripper=PART_OPEN_WIDTH, label="let go"),
            self._hold("side_seat", after_s, label="hold"),
        ], self._goals["side_seat"])

    def hand_over(self, k: int, reach_s: float, after_s: float) -> Skill:
        """Joint action A2/A3: hold key ``k`` at the hand-over point until the hand has it, then let go."""
        self.key_goals(k)
        return Skill(f"joint_A{k + 2}", [
            self._hold("handover", reach_s, label="wait for the hand"),
            self._hold("handover", GRIP_OPEN_S, gripper=PART_OPEN_WIDTH, handoff=(f"allen_key_{k}", "human"),
                       label="let go"),
            self._hold("handover", after_s, label="hold"),
        ], self._goals["handover"])

    # --- skills: the robot's actions -----------------------------------------------------------------------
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

    def home_from_side(self) -> Skill:
        """Homing after A1: retreat from the seated side, then home."""
        self.side_goals()
        return Skill("homing_A1", [self.home("side_seat", "side_retreat")], self._goals["home"])

    def home_from_handover(self, k: int) -> Skill:
        """Homing after A2/A3."""
        self.key_goals(k)
        return Skill(f"homing_A{k + 2}", [self.home("handover")], self._goals["home"])


@dataclass
class SkillExecutor:
    """Runs one skill at a time at the physics rate: commands from the tables, gripper, grasp welds.

    Call :meth:`start` with a skill and the physics time, then :meth:`step` before every ``mj_step``;
    it returns True on the step the skill ends. ``log`` records (time, skill, segment label) of
    every segment start, ``grasps`` (time, object, fingers touching) of every grasp attempt.
    """

    scene: object
    skill: Skill | None = None
    t0: float = 0.0
    _seg: int = 0
    _k: int = 0
    _grasp_pending: str | None = None
    log: list[tuple[float, str, str]] = field(default_factory=list)
    grasps: list[tuple[float, str, bool]] = field(default_factory=list)

    def __post_init__(self):
        robot = self.scene.robot
        self._act = robot.actuator_ids
        self._finger_bodies = set(int(b) for b in self.scene.model.jnt_bodyid[robot.finger_ids])
        self._geom_body = self.scene.model.geom_bodyid

    @property
    def busy(self) -> bool:
        return self.skill is not None

    def start(self, skill: Skill, data: mujoco.MjData) -> None:
        self.skill, self.t0, self._seg, self._k = skill, float(data.time), 0, 0
        self._enter(data)

    def _enter(self, data: mujoco.MjData) -> None:
        seg = self.skill.segments[self._seg]
        self.log.append((float(data.time), self.skill.name, seg.label))
        robot = self.scene.robot
        if seg.handoff is not None:
            self.scene.attach(data, *seg.handoff)
        if seg.release is not None:
            if self.scene.holder(data, seg.release) == "robot":
                self.scene.release(data, seg.release)
        if seg.gripper is not None:
            robot.set_gripper(data, seg.gripper)
        self._grasp_pending = seg.grasp

    def _touching(self, data: mujoco.MjData, body: int) -> bool:
        n = data.ncon
        if n == 0:
            return False
        geoms = data.contact.geom[:n]
        b = self._geom_body[geoms]
        fingers = set()
        for b1, b2 in b:
            if b1 == body and b2 in self._finger_bodies:
                fingers.add(b2)
            elif b2 == body and b1 in self._finger_bodies:
                fingers.add(b1)
        return len(fingers) == 2

    def step(self, data: mujoco.MjData) -> bool:
        """Command the arm for the coming physics step; True when the skill has just ended."""
        if self.skill is None:
            return False
        seg = self.skill.segments[self._seg]
        row = self._k if self._k < len(seg.ctrl) else len(seg.ctrl) - 1
        data.ctrl[self._act] = seg.ctrl[row]
        if self._grasp_pending is not None:
            body = self.scene.body[self._grasp_pending]
            if self._touching(data, body):
                self.scene.attach(data, self._grasp_pending, "robot")
                # the fingers stay where they touched it (the weld holds it from now on)
                self.scene.robot.set_gripper(data, max(0.0, self.scene.robot.gripper_width(data) - 0.001))
                self.grasps.append((float(data.time), self._grasp_pending, True))
                self._grasp_pending = None
        self._k += 1
        if self._k >= seg.steps:
            if self._grasp_pending is not None:  # closed without both fingers on it: nothing held
                self.grasps.append((float(data.time), self._grasp_pending, False))
                self._grasp_pending = None
            self._seg += 1
            self._k = 0
            if self._seg >= len(self.skill.segments):
                self.skill = None
                return True
            self._enter(data)
        return False
