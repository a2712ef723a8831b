"""The robot's side of a twin episode: what the Panda does, checked in physics, with retries; the feeder.

:class:`RobotController` runs one robot action at a time as a script (a generator of planned
:class:`~pace_twin.twin.skills.Skill` pieces): each piece is planned when it starts, from where the arm
and the object are, and runs at the physics rate in the :class:`~pace_twin.twin.skills.SkillExecutor`;
between pieces the script checks what happened in ``MjData``:

- a pick is checked after lifting (the object moved with the gripper: a cube within ``HELD_RADIUS`` of
  the TCP and ``LIFTED`` above the table, a chair part held and risen); a failed grasp is re-planned to
  where the object lies now and retried, at most ``MAX_GRASP_ATTEMPTS`` attempts, each costing its real
  time; an object that cannot be grasped, lies off the table or out of reach is *lost* / *unreachable*;
- a sorting move ends when the robot is home and its cube has come to rest (speed below ``AT_REST``)
  inside its bin's walls; a cube that missed its bin and lies flat on the sorting table is picked up again
  where it lies (the same attempt budget), otherwise it is counted missed;
- the co-transport of A1 lowers the side until its pose is within ``SEAT_TOLERANCE`` (m, rad) of its
  seat: only then does the seat's magnet (weld) take it and the gripper open;
- a key hand-over opens once the key's free end has stayed within ``PALM_GRASP_DISTANCE`` of the palm for
  ``HANDOVER_DWELL_S`` (measured by the twin); the weld to the hand engages then (the hand is at the key).

A script returns an :class:`ActionResult`; a lost or unreachable chair part ends the episode with its
reason (the twin reports it), a lost cube only counts as missed. Every wait on a condition has a time-out,
so nothing hangs.

:class:`Feeder`: the tray's cubes come from a magazine: when the robot has taken a cube (its lift check
passed) the feeder drops the next cube into the free tray slot that the gripper is not over
(``FEEDER_DROP`` above it; it falls and settles by itself). A sorted cube (at rest in its bin, the event
that ends its move) goes back into the magazine, as an operator emptying the bins would: that move out of
a bin, and the magazine's release above the chute, are the relocations left; nothing measured depends on
them (the cube is out of every robot path then, and the drop into the tray is physical).
"""

from __future__ import annotations

from collections import deque
from typing import NamedTuple

import mujoco
import numpy as np

from pace_twin.tasks import workcell as wc
from pace_twin.twin.motion import UnreachableGoalError
from pace_twin.twin.scene import CHAIR_PARTS, FEEDER_DROP, MAGAZINE, TRAY_CUBES, TRAY_SLOTS
from pace_twin.twin.skills import (
    CUBE_OPEN_WIDTH,
    GRIP_OPEN_S,
    PART_OPEN_WIDTH,
    Skill,
    SkillExecutor,
)
from pace_twin.twin.states import RobotState

__all__ = ["ActionResult", "RobotController", "Feeder", "MAX_GRASP_ATTEMPTS", "SEAT_TOLERANCE",
           "PALM_GRASP_DISTANCE", "HANDOVER_DWELL_S"]

MAX_GRASP_ATTEMPTS = 3
HELD_RADIUS = 0.03  # a held cube's centre is this close to the TCP, m
LIFTED = 0.05  # a lifted object is this much higher than where it lay, m
AT_REST = 0.02  # an object at rest moves slower than this, m/s
SEAT_TOLERANCE = (0.005, np.radians(2.0))  # the side is seated within (m, rad) of its seat pose
PALM_GRASP_DISTANCE = 0.05  # the human has the key when it is this close to the palm (tracked point), m
HANDOVER_DWELL_S = 0.2
WAIT_LIMIT_S = 30.0  # the longest any wait on a condition may take before it counts as failed, s
_SORTING_AREA = (np.array([wc.SORTING_TABLE.centre[0] - 0.23, -0.43]),
                 np.array([wc.SORTING_TABLE.centre[0] + 0.23, 0.43]))


class ActionResult(NamedTuple):
    """What a robot action came to: ``ok``; ``reason`` (why not, in words); ``ends_episode`` (a chair part
    lost or unreachable); ``cube`` and ``landed`` for a sorting move; ``retries`` spent."""

    ok: bool
    reason: str = ""
    ends_episode: bool = False
    cube: str | None = None
    landed: bool | None = None
    retries: int = 0


def _yaw(quat) -> float:
    w, x, y, z = quat
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


class Feeder:
    """The tray's cubes and the magazine that refills it (see the module docstring).

    ``occupancy`` maps a tray slot to the cube the feeder put there; ``queue`` is the magazine's order.
    """

    def __init__(self, scene):
        self.scene = scene
        self.colour = dict(scene.cubes)
        self.cubes = [c for c, _ in scene.cubes]

    def reset(self, data: mujoco.MjData, rng_tray: np.random.Generator, rng_feeder: np.random.Generator) -> None:
        slots = rng_tray.permutation(len(TRAY_SLOTS))[:TRAY_CUBES]
        self.occupancy = {int(s): c for c, s in zip(self.cubes[:TRAY_CUBES], slots)}
        for s, c in self.occupancy.items():
            self.scene.set_pose(data, c, TRAY_SLOTS[s])
        magazine = self.cubes[TRAY_CUBES:]
        self.queue = deque(magazine[i] for i in rng_feeder.permutation(len(magazine)))
        self._last_taken = -1
        self.drops: list[tuple[float, str, int]] = []

    def nominal_moves(self, rng_tray: np.random.Generator, n: int) -> list[tuple[int, str]]:
        """The plan: (slot, cube) of ``n`` sorting moves, drawn from ``rng_tray`` as if every cube were
        sorted and fed back without a hitch (what the nominal timeline and the first choice of each move
        follow); the state is left as it was."""
        occupancy, queue = dict(self.occupancy), deque(self.queue)
        moves = []
        for _ in range(n):
            slot = int(rng_tray.choice(sorted(occupancy)))
            cube = occupancy.pop(slot)
            moves.append((slot, cube))
            free = [s for s in range(len(TRAY_SLOTS)) if s not in occupancy and s != slot]
            if queue and free:
                occupancy[free[0]] = queue.popleft()
            queue.append(cube)
        return moves

    def in_place(self, data: mujoco.MjData, slot: int) -> str | None:
        """The cube lying in tray ``slot`` at rest, or None."""
        cube = self.occupancy.get(slot)
        if cube is None:
            return None
        a, v = self.scene.qadr[cube], self.scene.dadr[cube]
        off = data.qpos[a:a + 3] - TRAY_SLOTS[slot]
        if abs(off[0]) < 0.015 and abs(off[1]) < 0.015 and abs(off[2]) < 0.01 and \
                np.linalg.norm(data.qvel[v:v + 3]) < AT_REST:
            return cube
        return None

    def choose(self, data: mujoco.MjData, slot: int) -> int | None:
        """``slot`` if its cube is in place, else the first slot whose cube is; None: the tray is empty."""
        if self.in_place(data, slot) is not None:
            return slot
        return next((s for s in sorted(self.occupancy) if self.in_place(data, s) is not None), None)

    def taken(self, data: mujoco.MjData, slot: int) -> str | None:
        """The robot has lifted the cube of ``slot``: drop the next cube into a free slot; returns it."""
        self.occupancy.pop(slot, None)
        self._last_taken = slot
        return self._drop(data)

    def returned(self, data: mujoco.MjData, cube: str) -> str | None:
        """``cube`` lies sorted in its bin: the bin is emptied into the magazine (its first free place) and
        the cube joins the queue (and drops into the tray at once if a slot is free)."""
        taken = {tuple(np.round(data.qpos[self.scene.qadr[c]:self.scene.qadr[c] + 2], 3)) for c in self.queue}
        place = next((p for p in MAGAZINE if tuple(np.round(p[:2], 3)) not in taken), MAGAZINE[-1])
        self.scene.set_pose(data, cube, place)
        self.queue.append(cube)
        if len(self.occupancy) < TRAY_CUBES:
            return self._drop(data)
        return None

    def _drop(self, data: mujoco.MjData) -> str | None:
        free = [s for s in range(len(TRAY_SLOTS)) if s not in self.occupancy and s != self._last_taken]
        if not self.queue or not free:
            return None
        cube, slot = self.queue.popleft(), free[0]
        self.scene.set_pose(data, cube, TRAY_SLOTS[slot] + [0.0, 0.0, FEEDER_DROP])
        self.occupancy[slot] = cube
        self.drops.append((float(data.time), cube, slot))
        return cube


class RobotController:
    """The Panda's actions in the episode (see the module docstring).

    Args:
        scene: the :class:`~pace_twin.twin.scene.Scene`. library: the :class:`SkillLibrary`.
        feeder: the tray's :class:`Feeder`.
        rng_slip: the generator of the ``grasp_slip`` draws; ``grasp_slip``: its probability.
        log: ``log(text)`` records an episode event at the current time.
        part_welds: the chair parts welded to the hand once their grasp holds (the others: friction alone).
    """

    def __init__(self, scene, library, feeder: Feeder, rng_slip: np.random.Generator, grasp_slip: float, log,
                 part_welds=CHAIR_PARTS):
        self.scene = scene
        self.library = library
        self.feeder = feeder
        self.rng_slip = rng_slip
        self.grasp_slip = float(grasp_slip)
        self.log = log
        self.executor = SkillExecutor(scene, weld_parts=frozenset(part_welds))
        self.state = RobotState.SORTING
        self.retries = 0
        self._script = None
        self._at = "home"
        self._data = None
        self._seat = (wc.LEFT_SIDE_SEAT.copy(), np.array([1.0, 0.0, 0.0, 0.0]))
        self.side_grasp_local = library.side_grasp_local

    # --- running a script ------------------------------------------------------------------------------
    def begin(self, state: RobotState, script, data: mujoco.MjData) -> ActionResult | None:
        """Start the action ``script`` (a generator from one of the methods below) in ``state``."""
        self.state = state
        self._data = data
        self._script = script
        return self._next(data)

    def step(self, data: mujoco.MjData, rate: float = 1.0) -> ActionResult | None:
        """Command the coming physics step; the action's result on the step it ends, else None."""
        if self.executor.step(data, rate):
            return self._next(data)
        return None

    def _next(self, data) -> ActionResult | None:
        script = self._script
        assert script is not None, "RobotController: no action running"
        try:
            skill = next(script)
        except StopIteration as stop:
            self._script = None
            return stop.value
        self.executor.start(skill, data)
        return None

    @property
    def busy(self) -> bool:
        return self._script is not None

    # --- what the robot measures ---------------------------------------------------------------------
    def tcp(self, data) -> np.ndarray:
        return self.scene.robot.tcp_pose(data)[0]

    def _speed(self, data, obj: str) -> float:
        v = self.scene.dadr[obj]
        return float(np.linalg.norm(data.qvel[v:v + 3]))

    def _position(self, data, obj: str) -> np.ndarray:
        a = self.scene.qadr[obj]
        return data.qpos[a:a + 3].copy()

    def _cube_held(self, data, cube: str, lay_z: float) -> bool:
        p = self._position(data, cube)
        return bool(np.linalg.norm(p - self.tcp(data)) < HELD_RADIUS and p[2] > lay_z + LIFTED)

    def _part_held(self, data, part: str, lay_z: float) -> bool:
        return bool(self._position(data, part)[2] > lay_z + LIFTED)

    def in_bin(self, data, cube: str, colour: str) -> bool:
        pos = self._position(data, cube)
        centre = wc.BINS[colour]
        half = np.asarray(wc.BIN_SIZE[:2]) / 2
        return bool(np.all(np.abs(pos[:2] - centre[:2]) < half)
                    and centre[2] < pos[2] < centre[2] + wc.BIN_SIZE[2] + wc.CUBE_SIZE)

    def side_seated(self, data) -> bool:
        """The side's pose within ``SEAT_TOLERANCE`` of its seat (position and angle)."""
        a = self.scene.qadr["left_side"]
        pos, quat = data.qpos[a:a + 3], data.qpos[a + 3:a + 7]
        angle = 2.0 * np.arccos(min(1.0, abs(float(np.dot(quat, self._seat[1])))))
        return bool(np.linalg.norm(pos - self._seat[0]) < SEAT_TOLERANCE[0] and angle < SEAT_TOLERANCE[1])

    def _goals_at(self, name: str, position, yaw, near: str) -> tuple[str, str] | None:
        """Pick goals for an object lying at ``position``: (above, at) names, or None (out of reach)."""
        try:
            return self.library.pick_goals(name, position, yaw, near=near)
        except UnreachableGoalError:
            return None

    # --- picking ---------------------------------------------------------------------------------------
    def _pick(self, obj: str, above: str, at: str, open_width: float, held, relocate):
        """Pick ``obj`` (goals ``above``, ``at``) and lift it, checking, re-planning, retrying.

        ``held(data)`` is the lift check; ``relocate(data)`` the goals for where the object lies after a
        failed attempt (None: out of reach or off the table). Returns (ok, why not)."""
        for attempt in range(MAX_GRASP_ATTEMPTS):
            self.executor.slip = bool(self.rng_slip.random() < self.grasp_slip)
            yield Skill(f"pick {obj}", self.library.pick(self._at, above, at, obj, open_width), self.library.goal(at))
            yield Skill(f"lift {obj}", [self.library.move_to(at, above)], self.library.goal(above))
            self._at = above
            slipped = self.executor.slip
            self.executor.end_slip()
            if held(self._data):
                return True, ""
            self.log(f"grasp of {obj} failed (attempt {attempt + 1}{', slipped' if slipped else ''})")
            self.library.robot.set_gripper(self._data, open_width)
            if attempt + 1 < MAX_GRASP_ATTEMPTS:
                goals = relocate(self._data)
                if goals is None:
                    return False, f"{obj} out of reach after a failed grasp"
                self.retries += 1
                above, at = goals
        return False, f"{obj} not grasped in {MAX_GRASP_ATTEMPTS} attempts"

    def _cube_goals(self, cube: str):
        def relocate(data):
            a = self.scene.qadr[cube]
            pos, quat = data.qpos[a:a + 3].copy(), data.qpos[a + 3:a + 7]
            up = np.zeros(3)
            mujoco.mju_rotVecQuat(up, np.array([0.0, 0.0, 1.0]), quat)
            lo, hi = _SORTING_AREA
            flat = max(abs(up[0]), abs(up[1]), abs(up[2])) > np.cos(np.radians(10))
            on_table = abs(pos[2] - (wc.TABLE_HEIGHT + wc.CUBE_SIZE / 2)) < 0.01
            if not (flat and on_table and np.all(pos[:2] > lo) and np.all(pos[:2] < hi)):
                return None
            yaw = _yaw(quat) % (np.pi / 2)
            name = f"cube@{pos[0]:.3f},{pos[1]:.3f},{yaw:.2f}"
            return self._goals_at(name, pos, tuple(yaw + k * np.pi / 2 for k in range(-2, 2)), "slot4")
        return relocate

    # --- the robot's actions ---------------------------------------------------------------------------
    def sort(self, slot: int):
        """A sorting move from tray ``slot`` (or, if its cube is not in place, the first slot whose is)."""
        data = self._data
        chosen = self.feeder.choose(data, slot)
        if chosen is None:
            self.log("the tray is empty")
            yield Skill("wait", [self.library.hold("home", 1.0)], self.library.goal("home"))
            return ActionResult(False, "the tray is empty")
        cube = self.feeder.occupancy[chosen]
        colour = self.feeder.colour[cube]
        self.library.slot_goals(chosen)
        above, at = f"slot{chosen}_above", f"slot{chosen}"
        self.library.bin_goal(colour)
        lay_z = self._position(data, cube)[2]
        relocate = self._cube_goals(cube)
        retries0 = self.retries
        ok, why = yield from self._pick(cube, above, at, CUBE_OPEN_WIDTH, lambda d: self._cube_held(d, cube, lay_z),
                                        relocate)
        if ok:
            dropped = self.feeder.taken(data, chosen)
            if dropped:
                self.log(f"feeder drops {dropped} into slot {self.feeder.drops[-1][2]}")
        for attempt in range(MAX_GRASP_ATTEMPTS):
            if not ok:
                break
            drop = f"bin_{colour}"
            yield Skill(f"sort_{colour}", [self.library.move_to(self._at, drop),
                                           self.library.hold(drop, GRIP_OPEN_S, gripper=CUBE_OPEN_WIDTH,
                                                             release=cube, label=f"drop {cube}"),
                                           self.library.home(drop),
                                           self.library.hold("home", WAIT_LIMIT_S, label=f"{cube} settles",
                                                             until=lambda d: self._speed(d, cube) < AT_REST)],
                        self.library.goal("home"))
            self._at = "home"
            if self.in_bin(data, cube, colour):
                self.log(f"{cube} at rest in the {colour} bin")
                back = self.feeder.returned(data, cube)
                if back:
                    self.log(f"feeder drops {back} into slot {self.feeder.drops[-1][2]}")
                return ActionResult(True, cube=cube, landed=True, retries=self.retries - retries0)
            goals = relocate(data)
            if goals is None or attempt + 1 == MAX_GRASP_ATTEMPTS:
                break
            self.log(f"{cube} missed the {colour} bin: picked up again where it lies")
            self.retries += 1
            lay_z = self._position(data, cube)[2]
            above, at = goals
            ok, why = yield from self._pick(cube, above, at, CUBE_OPEN_WIDTH,
                                            lambda d: self._cube_held(d, cube, lay_z), relocate)
        if self._at != "home":
            yield Skill("home", [self.library.home(self._at)], self.library.goal("home"))
            self._at = "home"
        self.log(f"{cube} lost" + (f": {why}" if why else ""))
        return ActionResult(False, why or f"{cube} missed its bin", cube=cube, landed=False,
                            retries=self.retries - retries0)

    def prepare_side(self):
        """Preparation of A1: fetch the left side from where it lies, bring it above its seat."""
        data = self._data
        a = self.scene.qadr["left_side"]
        pos = data.qpos[a:a + 3].copy()
        nominal = np.allclose(pos, wc.LEFT_SIDE_START, atol=5e-4)
        self.library.side_goals()
        if nominal:
            goals = ("side_above", "side_grasp")
        else:
            grasp = pos + self.side_grasp_local
            goals = self._goals_at(f"side@{grasp[0]:.3f},{grasp[1]:.3f}", grasp, np.pi / 2, "side_grasp")
        result = yield from self._fetch("left_side", goals, pos[2], "side_meet")
        return result

    def prepare_key(self, k: int):
        """Preparation of A2/A3: fetch Allen key ``k`` from where it lies to the hand-over point."""
        data = self._data
        key = f"allen_key_{k}"
        pos = self._position(data, key)
        self.library.key_goals(k)
        goals: tuple[str, str] | None
        if np.allclose(pos, wc.ALLEN_KEY_STARTS[k], atol=5e-4):
            goals = (f"key{k}_above", f"key{k}_grasp")
        else:
            grasp = pos + [0.0, 0.0, 0.0075]
            goals = self._goals_at(f"key{k}@{grasp[0]:.3f},{grasp[1]:.3f}", grasp, 0.0, f"key{k}_grasp")
        result = yield from self._fetch(key, goals, pos[2], "handover")
        return result

    def _fetch(self, part: str, goals, lay_z: float, to: str):
        if goals is None:
            return ActionResult(False, f"{part} unreachable at {np.round(self._position(self._data, part), 3).tolist()}",
                                ends_episode=True)
        retries0 = self.retries
        above, at = goals
        ok, why = yield from self._pick(part, above, at, PART_OPEN_WIDTH, lambda d: self._part_held(d, part, lay_z),
                                        lambda d: goals)
        if not ok:
            yield Skill("home", [self.library.home(self._at)], self.library.goal("home"))
            self._at = "home"
            return ActionResult(False, f"{part} lost: {why}", ends_episode=True, retries=self.retries - retries0)
        yield Skill(f"carry {part}", [self.library.move_to(self._at, to)], self.library.goal(to))
        self._at = to
        return ActionResult(True, retries=self.retries - retries0)

    def co_transport(self, human_done):
        """Joint action A1: lower the side (held with the human) until it is seated within tolerance, let
        the seat take it, open, hold until the human's hand has moved on (``human_done(data)``)."""
        yield Skill("joint_A1", [self.library.lower_side()], self.library.goal("side_seat"))
        if not self.side_seated(self._data):
            yield Skill("joint_A1", [self.library.hold("side_seat", 2.0, until=self.side_seated,
                                                       label="align the side")], self.library.goal("side_seat"))
        self._at = "side_seat"
        if not self.side_seated(self._data):
            return ActionResult(False, "left_side not seated within tolerance", ends_episode=True)
        yield Skill("joint_A1", [
            self.library.hold("side_seat", GRIP_OPEN_S, gripper=PART_OPEN_WIDTH, handoff=("left_side", "seat"),
                              label="the seat takes the side; let go"),
            self.library.hold("side_seat", WAIT_LIMIT_S, until=human_done, label="the hand moves on")],
            self.library.goal("side_seat"))
        return ActionResult(True)

    def hand_over(self, k: int, in_hand, hand_clear, human_done, on_clear):
        """Joint action A2/A3: hold key ``k`` until the hand has held it (``in_hand(data)``: the key within
        grasp distance of the hand) for ``HANDOVER_DWELL_S``, then let go to the hand; once the hand has
        pulled back with it (``hand_clear(data)``) withdraw (``on_clear()`` then), and hold until the hand
        has moved on (``human_done(data)``)."""
        key = f"allen_key_{k}"
        since = [None]

        def taken(data):
            if not in_hand(data):
                since[0] = None
                return False
            if since[0] is None:
                since[0] = float(data.time)
            return float(data.time) - since[0] >= HANDOVER_DWELL_S - 1e-9

        timeouts = len(self.executor.timeouts)
        yield Skill(f"joint_A{k + 2}", [self.library.hold("handover", WAIT_LIMIT_S, until=taken,
                                                          label="wait for the hand at the key")],
                    self.library.goal("handover"))
        if len(self.executor.timeouts) > timeouts:
            return ActionResult(False, f"the hand never took {key}", ends_episode=True)
        yield Skill(f"joint_A{k + 2}", [
            self.library.hold("handover", GRIP_OPEN_S, gripper=PART_OPEN_WIDTH, handoff=(key, "human"),
                              label="let go"),
            self.library.hold("handover", WAIT_LIMIT_S, until=hand_clear, label="the hand pulls back"),
            self.library.move_to("handover", "handover_retreat")], self.library.goal("handover_retreat"))
        self._at = "handover_retreat"
        on_clear()
        yield Skill(f"joint_A{k + 2}", [self.library.hold("handover_retreat", WAIT_LIMIT_S, until=human_done,
                                                          label="the hand moves on")],
                    self.library.goal("handover_retreat"))
        return ActionResult(True)

    def homing(self, l: int):
        """Homing after joint action ``l``."""
        skill = self.library.home_from_side() if l == 0 else self.library.home_from_handover(l - 1)
        yield skill
        self._at = "home"
        return ActionResult(True)
