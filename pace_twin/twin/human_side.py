"""The human's side of a twin episode: the replayed demonstrations, the hand's paths, the body, the sensor
and the progress estimators; the counterpart of :mod:`pace_twin.twin.robot_side`.

:class:`HumanSide` draws the episode's demonstrations (the POMDP's draws on the seed,
:func:`pace_twin.tasks.timeline.draw_episode`, time-warped to the drawn durations unless ``unstretched``) and
moves the mocap hand, with the kinematic upper body around it (:class:`pace_twin.twin.body.HumanBody`), at
the physics rate:

- a human-only action replays its demonstration (:class:`~pace_twin.twin.hand.ReplayPath`); the rails and
  screws are seated by the hand in physics (:class:`~pace_twin.twin.hand.PlacingLogic`, a demonstration's
  blunders included); every 0.1 s the estimator reads the hand through the simulated sensor
  (:class:`pace_twin.twin.sensor.HandSensor`) and the action ends with its last sample;
- at a joint action the hand (after pressing the button, ``press_button``) reaches to where it meets the
  robot and waits there (:meth:`HumanSide.step` reports that it has reached); once the twin starts the
  joint action (:meth:`HumanSide.start_joint`), the hand follows the side's far end down (A1) or takes
  the key, pulls back and, once the robot is clear, moves on (A2, A3) (:class:`JointStage`).

The interface with :class:`pace_twin.twin.runner.Twin`: :meth:`HumanSide.reset` and :meth:`HumanSide.begin`
at the episode's reset, :meth:`HumanSide.start_action` at each human action, :meth:`HumanSide.step` every
physics step once the human has started, :meth:`HumanSide.start_joint` and the predicates the robot's
joint-action scripts wait on (:meth:`HumanSide.holds_key`, :attr:`HumanSide.stage`,
:meth:`HumanSide.robot_cleared`); ``state``, ``j`` (the current human action's index), ``start`` (the
physics step it started at), ``phase`` (the estimated phase) for the observation. The human records its own
actions and events into the episode's :class:`~pace_twin.twin.events.EpisodeLog`, at the episode time that
``clock`` gives for a physics step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, cast

import mujoco
import numpy as np

from pace_twin.data.durations import default_durations
from pace_twin.data.sensor import XSENS_MVN, SensorModel
from pace_twin.estimators.preparation import prepared
from pace_twin.tasks import workcell as wc
from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, JOINT_HUMAN_INDEX, joint_index
from pace_twin.tasks.records import ActionKind
from pace_twin.tasks.timeline import draw_episode
from pace_twin.twin.body import HumanBody
from pace_twin.twin.events import EpisodeLog
from pace_twin.twin.hand import (
    HAND_UP,
    FollowPath,
    HandPath,
    HoldPath,
    MinJerkPath,
    PlacingLogic,
    ReplayPath,
    rail_placing_logic,
    screw_placing_logic,
)
from pace_twin.twin.robot_side import PALM_GRASP_DISTANCE
from pace_twin.twin.scene import TIMESTEP, Scene
from pace_twin.twin.sensor import HandSensor
from pace_twin.twin.skills import SIDE_MEET_OFFSET
from pace_twin.twin.states import HumanState, JointStage

if TYPE_CHECKING:
    from pace_twin.twin.robot import RobotModel

__all__ = ["HumanSide", "HAND_SPEED", "SENSORS", "HANDOVER_WAIT_BACK"]

#: The hand's mean speed on a reach (minimum-jerk timing), m/s, and the shortest reach, s.
HAND_SPEED = 0.5
_MIN_REACH_S = 0.6
#: The hand sensor's error models by name (``sensor=``): Xsens MVN's published accuracy, or none.
SENSORS = {"xsens": XSENS_MVN, "ideal": SensorModel.ideal()}
#: At a key hand-over the hand waits this far back (towards the human, -y) from where it takes the key,
#: and reaches in once the robot holds the key there, m (a choice: clear of the separation monitor's
#: protective distance of the approaching arm; nearer, the robot stops short of the hand-over point).
HANDOVER_WAIT_BACK = 0.15
#: Half the length of an Allen key's long arm, m (the chair fragment's ``allen_key_*_long`` box): the
#: hand takes the key by its free end, this far from where the gripper holds it.
_KEY_HALF = 0.05
#: The fingertips take the key's end this far short of it, m: the hand's collision capsule (a closed hand)
#: then stays 5 cm clear of the gripper instead of reaching through it (a choice).
_TAKE_SHORT = 0.03
_STEPS_PER_SAMPLE = 50  # 0.1 s demonstrations at a 2 ms physics step
_CHECK = 5  # the human side's conditions are checked every 10 ms


def _steps(seconds: float) -> int:
    return int(round(seconds / TIMESTEP))


def _replayed(trajectory: Any) -> np.ndarray:
    """(m, 3) m: the positions the hand replays of ``trajectory``: its clean positions (the motion before the
    recording's sensor errors; the twin's sensor adds its own), or the recorded ones for data without them.
    Every path into a replay ends at its first point: the recorded first point is off it by the recording's
    sensor error (1-3 cm), a jump of 5-12 m/s in one physics step (measured, ``benchmarks/hand_jumps.py``)."""
    return trajectory.positions if trajectory.clean_positions is None else trajectory.clean_positions


def _reach(p0: Any, p1: Any, start: float, late: float = 0.0) -> list[HandPath]:
    """The hand's paths from ``p0`` to ``p1`` (3,) m starting at ``start`` s: ``late`` s still, then a
    minimum-jerk reach at ``HAND_SPEED`` on average."""
    p0 = np.asarray(p0, float)
    duration = max(_MIN_REACH_S, float(np.linalg.norm(np.asarray(p1, float) - p0)) / HAND_SPEED)
    paths: list[HandPath] = [HoldPath(p0, start, start + late)] if late > 0 else []
    return paths + [MinJerkPath(p0, p1, start + late, duration)]


class HumanSide:
    """The human of one twin (see the module docstring).

    Args:
        scene, data: the twin's scene and its ``MjData``.
        clock: the episode time (s) of a physics step.
        dataset, split: the demonstrations the human replays.
        demonstrations: per-action override of the replayed trajectories (``{action: Trajectory}``).
        estimator, estimator_params, use_phase: the progress estimator (None: none runs, ``use_phase``
            False).
        press_button: the human presses the assistance button at the end of its part (explicit query).
        hand_late: the ``hand_late`` fault: the hand sets off this late to a joint action, s.
        handover_point: (3,) m where the robot offers a key.
        sensor: the hand sensor's name (:data:`SENSORS`).
        unstretched: replay the drawn demonstrations at their recorded durations.
    """

    def __init__(self, scene: Scene, data: mujoco.MjData, clock: Callable[[int], float], *, dataset: Any,
                 split: str, demonstrations: dict[str, Any], estimator: str, estimator_params: dict[str, Any],
                 use_phase: bool, press_button: bool, hand_late: float, handover_point: np.ndarray, sensor: str,
                 unstretched: bool):
        self.scene, self.model, self.data = scene, scene.model, data
        self.clock = clock
        self.dataset, self.split = dataset, split
        self.use_phase = use_phase
        self.press_button = press_button
        self.hand_late = hand_late
        self.handover_point = handover_point
        self.unstretched = unstretched
        self._override = dict(demonstrations)
        self._n_demos = {}
        for a in HUMAN_ACTIONS:
            if a.is_joint:
                continue
            demos = dataset.split(a.name, split)
            if not demos and a.name not in self._override:
                raise ValueError(f"split {split!r}: no demonstrations of action {a.name!r}")
            self._n_demos[a.name] = max(1, len(demos))
        # the POMDP's duration model on this split: the human timings the twin samples (matched draws)
        self._durations = default_durations(dataset, split)
        m = self.model
        rng = np.random.default_rng(0)
        self.sensor = HandSensor(m, rng, SENSORS[sensor], latency_s=0.0) if sensor == "ideal" else \
            HandSensor(m, rng, SENSORS[sensor])
        self._bodies: list[HumanBody] = []  # this episode's, one per replayed demonstration
        self.body = self._body_for(None)
        self._handle_site = m.site("left_side_handle").id
        # where the hand meets the robot: the side's far end as the robot offers it, the key at the hand-over
        handle_local = m.site_pos[self._handle_site]
        self._side_meet = wc.LEFT_SIDE_SEAT + SIDE_MEET_OFFSET + handle_local + [0.0, 0.0, HAND_UP]
        self._key_bodies = [scene.body[f"allen_key_{k}"] for k in range(2)]
        self._estimators: dict[str, Any] = {}
        if use_phase:
            for a in HUMAN_ACTIONS:
                if not a.is_joint:
                    # a copy of the prepared estimator: its online state is this episode's own
                    self._estimators[a.name] = prepared(estimator, dataset, a.name, estimator_params)
        self.t_bar: dict[str, float] = {}  # the mean duration of each human-only action, s (the predictor's)
        for a in HUMAN_ACTIONS:
            if not a.is_joint:
                durations = [t.duration for t in dataset.split(a.name, "training")]
                durations.append(dataset.reference(a.name).duration)
                self.t_bar[a.name] = float(np.mean(durations))

    # --- the episode's start ---------------------------------------------------------------------------
    def reset(self, seed: int, n_draws: int, rng_sensor: np.random.Generator) -> None:
        """Draw the episode of ``seed`` (``n_draws`` draws of each human action): ``draw``, ``trajectories``."""
        self.sensor.reset(rng_sensor)
        # the POMDP's draws on this seed (demonstrations, durations), warped to its durations
        self.draw = draw_episode(seed, self._durations, self._n_demos, n_draws)
        drawn = {a: n for a, n in self.draw.demonstrations.items() if a not in self._override}
        self.trajectories = {**self.dataset.episode_trajectories(self.draw._replace(demonstrations=drawn), self.split,
                                                                 unstretched=self.unstretched),
                             **self._override}

    def begin(self, log: EpisodeLog) -> None:
        """Before time 0: the hand at the start of the first demonstration, the human pending; ``log`` the
        episode's record."""
        self.log = log
        self.j = 0
        self.state = HumanState.PENDING  # before time 0
        self.start = 0
        hold = HoldPath(_replayed(self.trajectories["rail_placing"])[0], 0.0, 0.0)
        self._hand_path: HandPath = hold
        self._paths: list[HandPath] = []
        self._press_at = -1
        self.stage = JointStage.DONE
        self.joint = 0
        self._robot_clear = False
        self._placing: PlacingLogic | None = None
        self.phase = 0.0
        self._samples = 0
        self._bodies = []
        self.body = self._body_for(self.trajectories["rail_placing"])
        self.move_hand(hold.p)

    @property
    def body_clamped(self) -> int:
        """Hand targets beyond the arm's reach this episode (:attr:`HumanBody.clamped`, all bodies)."""
        return sum(b.clamped for b in self._bodies)

    # --- the hand and the body -------------------------------------------------------------------------
    def hand(self) -> np.ndarray:
        """(3,) m: the mocap hand (the wrist) now."""
        return self.data.mocap_pos[self.scene.hand_mocap]

    def _body_for(self, trajectory: Any) -> HumanBody:
        """The body of the subject who recorded ``trajectory`` (None: the default body), bound to the model."""
        body = HumanBody() if trajectory is None else HumanBody.for_trajectory(trajectory)
        self._bodies.append(body)
        return body.bind(self.model)

    def move_hand(self, target: Any) -> None:
        """The hand to ``target`` (3,) m and the body around it (the arm solved for it; a target out of the
        arm's reach is clamped onto it, :attr:`HumanBody.clamped`)."""
        body = self.body
        body.apply(self.data, body.pose(target))

    # --- human actions ---------------------------------------------------------------------------------
    def start_action(self, j: int, n: int) -> None:
        """Start human action ``j`` at physics step ``n``: replay its demonstration, or reach to the joint action."""
        action = HUMAN_ACTIONS[j]
        self.j = j
        self.start = n
        if action.is_joint:
            l = self.joint = cast(int, joint_index(j))  # the joint action it goes to
            self.state = HumanState.REACHING
            here, now = self.hand().copy(), n * TIMESTEP
            paths: list[HandPath] = []
            if self.press_button:  # explicit query: the human presses the button, then reaches
                press = wc.BUTTON + [0.0, 0.0, HAND_UP]
                paths = [MinJerkPath(here, press, now, 1.0), HoldPath(press, now + 1.0, now + 1.3)]
                self._press_at = n + _steps(1.0)  # logged when the hand is on the button
                here, now = press, now + 1.3
            meet = self._side_meet if l == 0 else self._take_point(self._offered_key_end(), HANDOVER_WAIT_BACK)
            self._paths = paths + _reach(here, meet, now, self.hand_late)
            return
        self.state = HumanState.REPLAY
        if action.name in self.trajectories:
            self.body = self._body_for(self.trajectories[action.name])
        self._hand_path, self.replay_end, meta = self.motion(action.name, n)
        self._placing = {"rail_placing": rail_placing_logic, "screw_placing": screw_placing_logic}.get(
            action.name, lambda: None)()
        if self._placing is not None:  # a blunder of the demonstration: a part falls and is placed again
            self._placing.schedule_falls(meta, float(self.data.time))
        self.phase = 0.0
        self._samples = 0
        if self.use_phase:
            self._estimators[action.name].start()

    def motion(self, action: str, n: int) -> tuple[HandPath, int, dict[str, Any]]:
        """The hand's path for human-only ``action`` starting at physics step ``n``, the physics step it ends
        at, and the demonstration's ``meta`` (its blunders): the drawn demonstration, replayed: its clean
        positions (the motion before the recording's sensor errors; the sensor adds its own), or the
        recorded ones for data without them (recordings)."""
        traj = self.trajectories[action]
        path = ReplayPath(_replayed(traj), traj.dt, n * TIMESTEP, TIMESTEP)
        return path, n + (len(traj.positions) - 1) * _STEPS_PER_SAMPLE, traj.meta

    def next_start(self, j: int) -> np.ndarray:
        """Where the hand goes after a joint action: the first point of human action ``j``'s replayed path
        (:meth:`motion`), so that the replay starts where the hand is."""
        return _replayed(self.trajectories[HUMAN_ACTIONS[j].name])[0]

    def _end_action(self, n: int) -> None:
        j = self.j
        action = HUMAN_ACTIONS[j]
        t = self.clock(n)
        self.log.action(ActionKind.HUMAN, action.name, self.clock(self.start), t)
        if self._placing is not None:  # nothing is seated by force: a part not in its seat is reported
            self._placing.finish(self.scene, self.data)
            for part in self._placing.unseated:
                self.log.event(t, f"{part} not seated at the end of {action.name}")
            self._placing = None
        if action.name == "screwing":  # the key is put down, flat on the assembly table, where the hand is
            key = "allen_key_0"
            if self.scene.holder(self.data, key) == "human":
                x, y, _ = self.data.xpos[self.scene.body[key]]
                self.scene.attach(self.data, key, "rest", relpose=[x, y, wc.ALLEN_KEY_STARTS[0][2], 1, 0, 0, 0])
        self.start_action(j + 1, n)

    # --- joint actions ---------------------------------------------------------------------------------
    def start_joint(self, l: int, n: int) -> None:
        """Joint action ``l`` starts at physics step ``n``: the hand holds the side's far end and follows it
        down (A1), or reaches in to take the key by its free end, where the robot holds it (A2, A3)."""
        self.state = HumanState.JOINT
        self.stage = JointStage.WITH_ROBOT
        self._robot_clear = False
        now = n * TIMESTEP
        hand = self.hand().copy()
        if l == 0:  # it holds the far end where it took it: the grip's offset from the handle is kept
            self._paths = [FollowPath(self._handle_site, now, now, hand - self.data.site_xpos[self._handle_site])]
        else:
            self._paths = _reach(hand, self._take_point(self._key_end(l - 1)), now)

    def holds_key(self, k: int, data: mujoco.MjData) -> bool:
        """Whether key ``k``'s free end is within grasp distance of the fingertips (the robot's dwell counts)."""
        return bool(np.linalg.norm(self._key_end(k) - self._fingertips(data)) < PALM_GRASP_DISTANCE)

    def robot_cleared(self) -> None:
        """The robot has drawn back from the key hand-over: the hand may move on."""
        self._robot_clear = True

    def _offered_key_end(self) -> np.ndarray:
        """(3,) m: where the free end of a key offered at the hand-over point is (its long axis along y)."""
        return self.handover_point + [0.0, -_KEY_HALF, 0.0]

    def _key_end(self, k: int) -> np.ndarray:
        """(3,) m: the end of key ``k`` nearer the human (smaller y), as it is now."""
        b = self._key_bodies[k]
        axis = self.data.xmat[b].reshape(3, 3)[:, 0] * _KEY_HALF
        centre = self.data.xpos[b]
        return centre - axis if (centre - axis)[1] < (centre + axis)[1] else centre + axis

    def _take_point(self, end: Any, back: float = 0.0) -> np.ndarray:
        """The wrist (3,) m when the fingertips (``hand_length`` ahead of it, +y) take a key's free ``end``,
        ``_TAKE_SHORT`` short of it (the hand's capsule stays clear of the gripper); ``back`` m further."""
        return np.asarray(end, float) + [0.0, -self.body.body.hand_length - _TAKE_SHORT - back, HAND_UP]

    def _fingertips(self, data: mujoco.MjData) -> np.ndarray:
        """(3,) m: where the hand holds a key it takes: its fingertips, ``HAND_UP`` below the wrist's height."""
        return data.mocap_pos[self.scene.hand_mocap] + [0.0, self.body.body.hand_length, -HAND_UP]

    def _path_position(self, now: float) -> np.ndarray:
        for path in self._paths:
            if now < path.end - 1e-9:
                return path.position(now, self.data)
        return self._paths[-1].position(now, self.data)

    # --- stepping --------------------------------------------------------------------------------------
    def step(self, n: int) -> bool:
        """The hand for the coming physics step ``n``, and the human side's events; True when the hand has
        just reached where it meets the robot for the joint action (the twin's ledger and the robot act on it;
        the state is ``WAITING`` then)."""
        d = self.data
        state = self.state
        if state == HumanState.REPLAY:
            hand = self._hand_path.position(n * TIMESTEP)
            self.move_hand(hand)
            if (n - self.start) % _STEPS_PER_SAMPLE == 0:
                self.sample_hand(n)
            if n >= self.replay_end:  # the last sample: the action is over, the next starts now
                self._end_action(n)
            elif self._placing is not None and n % _CHECK == 0:  # every 10 ms
                placing = self._placing
                seen = len(placing.events)
                placing.update(self.scene, d, hand)
                if placing.fallen and len(placing.events) > seen:
                    self._log_blunder(placing.events[seen:], n)
        elif state in (HumanState.REACHING, HumanState.JOINT) and self._paths:
            now = n * TIMESTEP
            self.move_hand(self._path_position(now))
            if n == self._press_at:
                self.log.event(self.clock(n), "button pressed")
            if n % _CHECK == 0 and now >= self._paths[-1].end - 1e-9:
                if state == HumanState.REACHING:
                    self.state = HumanState.WAITING
                    return True
                self._joint_step(now)
        return False

    def _joint_step(self, now: float) -> None:
        """The hand's next stage in the joint action, its current path done (:class:`JointStage`)."""
        stage = self.stage
        l = self.joint
        if stage == JointStage.WITH_ROBOT and self._released(l):
            if l == 0:
                self._move_on(l, now)
            else:  # back with the key to where it waited, clear of the gripper
                back = self._take_point(self._key_end(l - 1), HANDOVER_WAIT_BACK - _TAKE_SHORT)
                self._paths = _reach(self.hand().copy(), back, now)
                self.stage = JointStage.PULLING_BACK
        elif stage == JointStage.PULLING_BACK:
            self.stage = JointStage.WAITING_CLEAR
        elif stage == JointStage.WAITING_CLEAR and self._robot_clear:
            self._move_on(l, now)
        elif stage == JointStage.MOVING_ON:
            self.stage = JointStage.DONE

    def _released(self, l: int) -> bool:
        """The robot has let go of joint action ``l``'s part (to the seat or to the hand) and opened."""
        part = "left_side" if l == 0 else f"allen_key_{l - 1}"
        return self.scene.holder(self.data, part) in ("seat", "human") and \
            cast("RobotModel", self.scene.robot).gripper_width(self.data) > 0.02

    def _move_on(self, l: int, now: float) -> None:
        """After the robot let go: the hand moves on to the start of its next action (or its rest)."""
        next_j = JOINT_HUMAN_INDEX[l] + 1
        target = self.next_start(next_j) if next_j < len(HUMAN_ACTIONS) else wc.HUMAN_REST
        self._paths = _reach(self.hand().copy(), target, now)
        self.stage = JointStage.MOVING_ON

    def _log_blunder(self, events: list[Any], n: int) -> None:
        """Episode events for a part that fell: its fall, its pick-up where it lies, its seating again."""
        assert self._placing is not None  # only while a placing action runs
        words = {"fall": "falls out of its seat", "pick": "picked up again", "seat": "seated again in slot"}
        for kind, part, seat in events:
            if part in self._placing.fallen and kind in words:
                self.log.event(self.clock(n), f"{part} {words[kind]}" + (f" {seat}" if kind == "seat" else ""))

    def sample_hand(self, n: int) -> None:
        """The estimator's 10 Hz reading of the hand at physics step ``n``: what the hand sensor delivers by
        now (:meth:`pace_twin.twin.sensor.HandSensor.reading`)."""
        self._samples += 1
        if self.use_phase:
            sample = self.sensor.reading(float(self.data.time))
            if sample is not None:
                self.phase = float(self._estimators[HUMAN_ACTIONS[self.j].name].update(sample))
