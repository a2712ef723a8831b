"""One collaboration episode in physics: the Panda sorts cubes and assists, the mocap hand replays the human.

:class:`Twin` is the episode at the physics rate (2 ms). Every action ends on a condition measured in
``MjData`` and the waits are the times between those events (:class:`pace_twin.tasks.timeline.WaitLedger`
does the accounting, :class:`pace_twin.twin.events.EpisodeLog` keeps the record):

- the robot (:class:`pace_twin.twin.robot_side.RobotController`): a sorting move picks a cube from the tray
  by friction, checks it after lifting (re-planned retries), drops it into the bin of its colour and ends
  when the robot is home and the cube has come to rest (inside its bin: sorted; elsewhere: re-grasped or
  missed); a feeder refills the tray. At the end of each sorting and homing action the policy decides
  (docs/methods.md section 3): 0 one more sorting move, 1 assist: the preparatory action (fetch the left
  side or a key from wherever it lies on the warehouse table), the joint action with the human as soon as
  both are ready, then homing.
- the human replays one demonstration per human-only action (:mod:`pace_twin.twin.hand`: parts are
  picked up when the hand is at them and seated within tolerance, never by force); at the end of
  its part it presses the button (explicit query, ``press_button``), moves the hand to the joint action's
  hand-over point (the side's far end as the robot offers it, or the key at ``handover_point``) and
  *then* it waits: the human's wait starts when its part is done and its hand is there, the robot's when
  it is there with the part. Co-transport (A1): the hand follows the side's far end while the robot
  lowers it until it is seated within tolerance; key hand-over (A2, A3): the robot lets go once the key
  has been within grasp distance of the palm for a dwell time. A joint action ends when the robot has let
  go and the hand has moved on to the start of its next action (or its rest).
- A demonstration's blunder (a rail that falls after it was placed, ``meta["events"]``) happens in physics
  too (:class:`~pace_twin.twin.hand.PlacingLogic`).
- A chair part that is lost or unreachable ends the episode cleanly with its reason (``end_reason``);
  ``max_sim_time_s`` is a watchdog on the episode's simulated time, so nothing hangs.

The human: the demonstrations and their durations are the POMDP's draws on the same seed
(:func:`pace_twin.tasks.timeline.draw_episode` with ``PaceAssembly-v0``'s duration model of the split), each
demonstration time-warped to its drawn duration (``unstretched``: as recorded), so the twin and the POMDP
face the same human timings. The hand replays the demonstration's clean motion (the recording itself for
data without one) and carries a kinematic upper body (:class:`pace_twin.twin.body.HumanBody`, the arm
solved for the hand every step, collision capsules the robot can touch); the estimator reads the hand
through a simulated Xsens sensor (:class:`pace_twin.twin.sensor.HandSensor`, ``sensor="xsens"`` or
``"ideal"``). Every other physics step (250 Hz) a separation monitor (:class:`pace_twin.twin.safety.SeparationMonitor`,
speed and separation monitoring after ISO/TS 15066) measures the robot-human distance and sets the rate at
which the robot's skill advances (slowed, or a protective stop): time lost to safety is robot time.

Every other random draw comes from a generator spawned from the seed, one per purpose
(:func:`pace_twin.twin.faults.streams`): the tray and the pick order, the sensor's errors, the robot's head
start, the feeder's magazine, grasp slips, part misplacement; a fault switched on draws only from its own
stream. ``timeline`` is the episode's *nominal* plan as :class:`~pace_twin.tasks.timeline.EpisodeDurations`
(the drawn human durations, the robot's planned motions without retries), which the oracle plans on; the
physics decides what really happens.

:class:`pace_twin.policies.twin.TwinRunner` runs a policy in :class:`pace_twin.envs.twin_env.PaceTwinEnv`
(the one driver) and steps it in simulated time for the renderer, the suites and the command line.
"""

from __future__ import annotations

import mujoco
import numpy as np

from pace_twin.data.durations import default_durations
from pace_twin.data.sensor import XSENS_MVN, SensorModel
from pace_twin.estimators.preparation import prepared
from pace_twin.estimators.registry import DEFAULT_ESTIMATOR
from pace_twin.tasks import workcell as wc
from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, JOINT_ACTIONS, JOINT_HUMAN_INDEX, N_JOINT_ACTIONS, joint_index
from pace_twin.tasks.cube_sorting import ROBOT_TASK_ACTIONS
from pace_twin.tasks.observation import Decision, encode_observation
from pace_twin.tasks.records import ActionKind
from pace_twin.tasks.timeline import EpisodeDurations, draw_episode
from pace_twin.twin.body import HumanBody
from pace_twin.twin.events import EpisodeLog
from pace_twin.twin.faults import Faults, streams
from pace_twin.twin.hand import (
    HAND_UP,
    FollowPath,
    HoldPath,
    MinJerkPath,
    ReplayPath,
    rail_placing_logic,
    screw_placing_logic,
)
from pace_twin.twin.robot_side import HANDOVER_DWELL_S, PALM_GRASP_DISTANCE, ActionResult, Feeder, RobotController
from pace_twin.twin.safety import SeparationMonitor
from pace_twin.twin.scene import CHAIR_PARTS, CUBES_PER_COLOUR, TIMESTEP, Scene, build_scene
from pace_twin.twin.sensor import HandSensor
from pace_twin.twin.skills import GRIP_OPEN_S, SIDE_MEET_OFFSET, SkillLibrary
from pace_twin.twin.states import HumanState, JointStage, RobotState

__all__ = ["Twin", "JOINT_SCRIPT", "DEFAULT_ESTIMATOR", "HAND_SPEED", "MAX_SIM_TIME_S", "MAX_STOP_S", "SENSORS",
           "SAFETY_EVERY",
           "HANDOVER_WAIT_BACK",
           "nominal_joint_durations"]

_COLOUR_INDEX = {a.colour: a.index for a in ROBOT_TASK_ACTIONS}
#: Nominal hand motions of the joint actions, s: its move on to the start of its next action after the
#: co-transport and after a key hand-over (the nominal timeline's joint durations use them).
JOINT_SCRIPT = {"after_s": 1.5, "key_after_s": 1.3}
#: The hand's mean speed on a reach (minimum-jerk timing), m/s, and the shortest reach, s.
HAND_SPEED = 0.5
_MIN_REACH_S = 0.6
#: The hand sensor's error models by name (``sensor=``): Xsens MVN's published accuracy, or none.
SENSORS = {"xsens": XSENS_MVN, "ideal": SensorModel.ideal()}
#: The watchdog: an episode still running after this much simulated time ends (``end_reason``), s.
MAX_SIM_TIME_S = 1800.0
#: An episode whose robot has stood in a protective stop this long without a break ends (``end_reason``), s.
MAX_STOP_S = 120.0
#: The separation monitor runs every this many physics steps: a 250 Hz safety cycle, well inside the
#: 0.1 s reaction time its protective distance assumes (every step would cost a third of an episode).
SAFETY_EVERY = 2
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


def nominal_joint_durations(library: SkillLibrary) -> tuple[float, float, float]:
    """The joint actions' planned durations, s: A1 lowers the side, lets go and the hand moves on; A2 and
    A3 dwell, let go and the hand moves on (``JOINT_SCRIPT``); what the nominal timeline uses."""
    key = HANDOVER_DWELL_S + GRIP_OPEN_S + JOINT_SCRIPT["key_after_s"]
    return library.lower_side().duration + GRIP_OPEN_S + JOINT_SCRIPT["after_s"], key, key


def _reach(p0, p1, start: float, late: float = 0.0) -> list:
    """The hand's paths from ``p0`` to ``p1`` (3,) m starting at ``start`` s: ``late`` s still, then a
    minimum-jerk reach at ``HAND_SPEED`` on average."""
    p0 = np.asarray(p0, float)
    duration = max(_MIN_REACH_S, float(np.linalg.norm(np.asarray(p1, float) - p0)) / HAND_SPEED)
    paths = [HoldPath(p0, start, start + late)] if late > 0 else []
    return paths + [MinJerkPath(p0, p1, start + late, duration)]


class Twin:
    """The physics episode (see the module docstring).

    Args:
        dataset: demonstrations (default: ``pace_twin.data.builtin_dataset()``).
        split: the split whose demonstrations the human replays.
        estimator: progress-estimator name (default ``"os-dtw-wp"``); ``phase=False`` runs none.
        estimator_params: keyword parameters overriding the estimator's tuned defaults.
        phase: whether the observation carries the estimated phase.
        lam: weight of human idle time in the cost.
        max_decisions: decisions after which an unfinished episode is truncated.
        demonstrations: optional per-action override of the replayed trajectories
            (``{action: Trajectory}``), e.g. short ones in tests.
        robot_xml: another Panda MJCF (Menagerie names) instead of ours.
        press_button: the human presses the assistance button when its part of an action is done (the
            explicit-query baseline; the hand's motion only, decisions come from the policy).
        faults: :class:`~pace_twin.twin.faults.Faults` or a mapping of its keys (None: none).
        handover_point: (3,) m where the robot offers a key (default ``workcell.HANDOVER_POINT``).
        max_sim_time_s: the watchdog on simulated time.
        unstretched: replay each drawn demonstration at its recorded duration instead of time-warping it to
            the duration the POMDP draws on the same seed (:func:`pace_twin.tasks.timeline.draw_episode`).
        sensor: the hand sensor the estimator reads (:class:`pace_twin.twin.sensor.HandSensor`): ``"xsens"``
            (Xsens MVN's errors and latency, the default) or ``"ideal"`` (the physical hand position).
        part_welds: the chair parts whose grasp by the robot engages a weld once the grasp holds (default:
            all); the others are carried by friction alone (the test that the weld moves no event uses it;
            the side needs its weld: friction alone lets it turn about 50 deg in the grip).
    """

    def __init__(self, *, dataset=None, split: str = "test", estimator: str | None = None,
                 estimator_params: dict | None = None, phase: bool = True, lam: float = 3.0,
                 max_decisions: int = 100, demonstrations: dict | None = None, robot_xml=None,
                 press_button: bool = False, faults=None, handover_point=None,
                 max_sim_time_s: float = MAX_SIM_TIME_S, part_welds=CHAIR_PARTS, unstretched: bool = False,
                 sensor: str = "xsens"):
        self.part_welds = tuple(part_welds)
        self.unstretched = bool(unstretched)
        if sensor not in SENSORS:
            raise ValueError(f"sensor: expected one of {', '.join(SENSORS)}, got {sensor!r}")
        self.sensor_name = sensor
        self.press_button = bool(press_button)
        self.faults = Faults.of(faults)
        if not (isinstance(max_sim_time_s, (int, float)) and max_sim_time_s > 0):
            raise ValueError(f"max_sim_time_s: expected a number of seconds > 0, got {max_sim_time_s!r}")
        self.max_sim_time_s = float(max_sim_time_s)
        if dataset is None:
            from pace_twin.data import builtin_dataset

            dataset = builtin_dataset()
        self.dataset = dataset
        self.split = split
        self.use_phase = bool(phase)
        self.estimator_name = estimator or DEFAULT_ESTIMATOR
        self.estimator_params = dict(estimator_params or {})
        if not (isinstance(max_decisions, int) and max_decisions >= 1):
            raise ValueError(f"max_decisions: expected an integer >= 1, got {max_decisions!r}")
        self.max_decisions = max_decisions
        self.lam = float(lam)
        self._override = dict(demonstrations or {})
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
        self.scene: Scene = build_scene(robot_xml=robot_xml)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.skills = SkillLibrary(self.scene.robot, robot_xml=robot_xml, handover_point=handover_point)
        self.feeder = Feeder(self.scene)
        self.monitor = SeparationMonitor(self.model)  # speed and separation monitoring (pace_twin.twin.safety)
        self.sensor = HandSensor(self.model, np.random.default_rng(0), SENSORS[sensor],
                                 **({"latency_s": 0.0} if sensor == "ideal" else {}))
        self._bodies: list[HumanBody] = []  # this episode's, one per replayed demonstration
        self.body = self._body_for(None)
        self._sleep_policy = self.model.tree_sleep_policy.copy()  # a falling part changes its own for a while
        self._rest_relpose = {p: self.model.eq_data[self.scene.eq[f"{p}_rest"], 3:10].copy()
                              for p in ("left_side", "allen_key_0", "allen_key_1")}
        m = self.model
        self._handle_site = m.site("left_side_handle").id
        self._key_sites = [m.site(f"allen_key_{k}_grasp").id for k in range(2)]
        # where the hand meets the robot: the side's far end as the robot offers it, the key at the hand-over
        handle_local = m.site_pos[self._handle_site]
        self._side_meet = wc.LEFT_SIDE_SEAT + SIDE_MEET_OFFSET + handle_local + [0.0, 0.0, HAND_UP]
        self._key_bodies = [self.scene.body[f"allen_key_{k}"] for k in range(2)]
        self._estimators = {}
        if self.use_phase:
            for a in HUMAN_ACTIONS:
                if not a.is_joint:
                    # a copy of the prepared estimator: its online state is this episode's own
                    self._estimators[a.name] = prepared(
                        self.estimator_name, dataset, a.name, self.estimator_params)
        self._t_bar = {}
        for a in HUMAN_ACTIONS:
            if not a.is_joint:
                durations = [t.duration for t in dataset.split(a.name, "training")]
                durations.append(dataset.reference(a.name).duration)
                self._t_bar[a.name] = float(np.mean(durations))
        self.seed = None

    # --- reset -------------------------------------------------------------------------------------------
    def reset(self, seed: int) -> None:
        """Start the episode of ``seed``: draw, place, plan the nominal timeline, simulate until the human starts."""
        self.seed = int(seed)
        rng = streams(self.seed)
        m, d = self.model, self.data
        m.tree_sleep_policy[:] = self._sleep_policy
        self.scene.reset(d)
        robot = self.scene.robot
        robot.set_q(d, self.skills.goal("home"))
        robot.set_gripper(d, 0.06)
        d.qpos[m.jnt_qposadr[robot.finger_ids]] = 0.03
        self.feeder.reset(d, rng["tray"], rng["feeder"])
        self.monitor.reset()
        self.sensor.reset(rng["sensor"])
        self._rate = 1.0
        self._stopped = 0  # physics steps the robot has stood in a protective stop without a break
        self._misplace(d, rng["part_offset"])
        moves = self.feeder.nominal_moves(rng["tray"], self.max_decisions + 2)
        self._nominal_slots = [slot for slot, _ in moves]
        # human: the POMDP's draws on this seed (demonstrations, durations), warped to its durations
        self.draw = draw_episode(self.seed, self._durations, self._n_demos, self.max_decisions + 1)
        drawn = {a: n for a, n in self.draw.demonstrations.items() if a not in self._override}
        self.trajectories = {**self.dataset.episode_trajectories(self.draw._replace(demonstrations=drawn), self.split,
                                                                 unstretched=self.unstretched),
                             **self._override}
        # the nominal timeline: the drawn human, the robot's planned motions
        sk = self.skills
        sorts = [sk.sort(slot, self.feeder.colour[cube], cube) for slot, cube in moves]
        joint = nominal_joint_durations(sk)
        human = [joint[joint_index(a.index)] if a.is_joint else self.trajectories[a.name].duration
                 for a in HUMAN_ACTIONS]
        offset_steps = int(rng["offset"].integers(0, sorts[0].steps))
        self.timeline = EpisodeDurations(
            human=tuple(human),
            prepare=(sk.prepare_side().duration, sk.prepare_key(0).duration, sk.prepare_key(1).duration),
            homing=(sk.home_from_side().duration, sk.home_from_handover(0).duration,
                    sk.home_from_handover(1).duration),
            robot_task=tuple(s.duration for s in sorts),
            first_robot_action=_COLOUR_INDEX[self.feeder.colour[moves[0][1]]], robot_offset=offset_steps * TIMESTEP)
        # the episode's bookkeeping
        self.log = EpisodeLog(self.lam)
        self.ledger = self.log.ledger
        self.robot = RobotController(self.scene, sk, self.feeder, rng["grasp_slip"], self.faults.grasp_slip,
                                     lambda what: self.log.event(self.time, what), self.part_welds)
        self.cubes_sorted = 0
        self.cubes_missed = 0
        self.joint_done = 0
        self.decision_count = 0
        self.last_decision: int | None = None
        self.done = False
        self.end_reason: str | None = None
        self._n = 0  # physics steps since reset
        self._origin = offset_steps  # the step at which the human starts (episode time 0)
        self._charged_until = 0.0
        self._cost = 0.0
        self._decision_pending = False
        self._move_k = 0
        self._l = 0  # next joint action
        self._robot_action_start = 0
        self._last_robot_action = self.timeline.first_robot_action
        self._human_j = 0
        self._human_state = HumanState.PENDING  # before time 0
        self._human_start = 0
        self._hand_path = HoldPath(self.trajectories["rail_placing"].positions[0], 0.0, 0.0)
        self._paths: list = []
        self._press_at = -1
        self._stage = JointStage.DONE
        self._robot_clear = False
        self._placing = None
        self._phase = 0.0
        self._samples = 0
        self._bodies = []
        self.body = self._body_for(self.trajectories["rail_placing"])
        self._move_hand(self._hand_path.p)
        mujoco.mj_forward(m, d)
        self._begin_robot(RobotState.SORTING, self.robot.sort(self._nominal_slots[0]))
        self._advance(self._origin)
        self._start_human_action(0)

    def _misplace(self, d: mujoco.MjData, rng: np.random.Generator) -> None:
        """The ``part_offset`` fault: the side and the keys lie off their places by a random horizontal offset."""
        for part, rel in self._rest_relpose.items():
            angle, length = rng.uniform(0.0, 2 * np.pi), rng.uniform(0.0, self.faults.part_offset)
            if self.faults.part_offset <= 0:
                continue
            pose = rel.copy()
            pose[:2] += length * np.array([np.cos(angle), np.sin(angle)])
            self.model.eq_data[self.scene.eq[f"{part}_rest"], 3:10] = pose
            self.scene.set_pose(d, part, pose[:3], pose[3:])

    # --- time ------------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Episode time, s since the human started (the robot was already into its first move)."""
        return (self._n - self._origin) * TIMESTEP

    @property
    def human_activity(self) -> HumanState:
        """What the human is doing (:class:`HumanState`)."""
        return self._human_state

    @property
    def robot_offset(self) -> float:
        """How long the robot's first move had run when the human started, s."""
        return self._origin * TIMESTEP

    def _t(self, n: int | None = None) -> float:
        return ((self._n if n is None else n) - self._origin) * TIMESTEP

    def _end(self, reason: str) -> None:
        self.done = True
        self.end_reason = reason
        self._decision_pending = False
        self.log.event(self.time, reason)

    # --- human -----------------------------------------------------------------------------------------
    def _hand(self) -> np.ndarray:
        return self.data.mocap_pos[self.scene.hand_mocap]

    def _body_for(self, trajectory) -> HumanBody:
        """The body of the subject who recorded ``trajectory`` (None: the default body), bound to the model."""
        body = HumanBody() if trajectory is None else HumanBody.for_trajectory(trajectory)
        self._bodies.append(body)
        return body.bind(self.model)

    def _move_hand(self, target) -> None:
        """The hand to ``target`` (3,) m and the body around it (the arm solved for it; a target out of the
        arm's reach is clamped onto it, :attr:`HumanBody.clamped`)."""
        body = self.body
        body.apply(self.data, body.pose(target))

    def _start_human_action(self, j: int) -> None:
        action = HUMAN_ACTIONS[j]
        self._human_j = j
        self._human_start = self._n
        if action.is_joint:
            l = joint_index(j)
            self._human_state = HumanState.REACHING
            here, now = self._hand().copy(), self._n * TIMESTEP
            paths = []
            if self.press_button:  # explicit query: the human presses the button, then reaches
                press = wc.BUTTON + [0.0, 0.0, HAND_UP]
                paths = [MinJerkPath(here, press, now, 1.0), HoldPath(press, now + 1.0, now + 1.3)]
                self._press_at = self._n + _steps(1.0)  # logged when the hand is on the button
                here, now = press, now + 1.3
            meet = self._side_meet if l == 0 else self._take_point(self._offered_key_end(), HANDOVER_WAIT_BACK)
            self._paths = paths + _reach(here, meet, now, self.faults.hand_late)
            return
        self._human_state = HumanState.REPLAY
        if action.name in self.trajectories:
            self.body = self._body_for(self.trajectories[action.name])
        self._hand_path, self._replay_end, meta = self._human_motion(action.name)
        self._placing = {"rail_placing": rail_placing_logic, "screw_placing": screw_placing_logic}.get(
            action.name, lambda: None)()
        if self._placing is not None:  # a blunder of the demonstration: a part falls and is placed again
            self._placing.schedule_falls(meta, float(self.data.time))
        self._phase = 0.0
        self._samples = 0
        if self.use_phase:
            self._estimators[action.name].start()

    def _human_motion(self, action: str):
        """The hand's path for human-only ``action`` starting now, the physics step it ends at, and the
        demonstration's ``meta`` (its blunders): the drawn demonstration, replayed: its clean positions
        (the motion before the recording's sensor errors; the sensor adds its own), or the recorded ones
        for data without them (recordings)."""
        traj = self.trajectories[action]
        positions = traj.positions if traj.clean_positions is None else traj.clean_positions
        path = ReplayPath(positions, traj.dt, self._n * TIMESTEP, TIMESTEP)
        return path, self._n + (len(traj.positions) - 1) * _STEPS_PER_SAMPLE, traj.meta

    def _next_start(self, j: int) -> np.ndarray:
        """Where the hand goes after a joint action: the start of human action ``j``'s demonstration."""
        return self.trajectories[HUMAN_ACTIONS[j].name].positions[0]

    def _end_human_action(self) -> None:
        j = self._human_j
        action = HUMAN_ACTIONS[j]
        start = self._t(self._human_start)
        self.log.action(ActionKind.HUMAN, action.name, start, self.time)
        if self._placing is not None:  # nothing is seated by force: a part not in its seat is reported
            self._placing.finish(self.scene, self.data)
            for part in self._placing.unseated:
                self.log.event(self.time, f"{part} not seated at the end of {action.name}")
            self._placing = None
        if action.name == "screwing":  # the key is put down, flat on the assembly table, where the hand is
            key = "allen_key_0"
            if self.scene.holder(self.data, key) == "human":
                x, y, _ = self.data.xpos[self.scene.body[key]]
                self.scene.attach(self.data, key, "rest", relpose=[x, y, wc.ALLEN_KEY_STARTS[0][2], 1, 0, 0, 0])
        self._start_human_action(j + 1)

    def _human_reached(self) -> None:
        l = joint_index(self._human_j)
        self._human_state = HumanState.WAITING
        self.ledger.human_reached(l, self.time)
        self.log.event(self.time, f"human reached {JOINT_ACTIONS[l].id}")
        if self.robot.state == RobotState.PREPARED and self._l == l:
            self._start_joint(l)

    def _offered_key_end(self) -> np.ndarray:
        """(3,) m: where the free end of a key offered at the hand-over point is (its long axis along y)."""
        return self.skills.handover_point + [0.0, -_KEY_HALF, 0.0]

    def _key_end(self, k: int) -> np.ndarray:
        """(3,) m: the end of key ``k`` nearer the human (smaller y), as it is now."""
        b = self._key_bodies[k]
        axis = self.data.xmat[b].reshape(3, 3)[:, 0] * _KEY_HALF
        centre = self.data.xpos[b]
        return centre - axis if (centre - axis)[1] < (centre + axis)[1] else centre + axis

    def _take_point(self, end, back: float = 0.0) -> np.ndarray:
        """The wrist (3,) m when the fingertips (``hand_length`` ahead of it, +y) take a key's free ``end``,
        ``_TAKE_SHORT`` short of it (the hand's capsule stays clear of the gripper); ``back`` m further."""
        return np.asarray(end, float) + [0.0, -self.body.body.hand_length - _TAKE_SHORT - back, HAND_UP]

    def _fingertips(self, data) -> np.ndarray:
        """(3,) m: where the hand holds a key it takes: its fingertips, ``HAND_UP`` below the wrist's height."""
        return data.mocap_pos[self.scene.hand_mocap] + [0.0, self.body.body.hand_length, -HAND_UP]

    def _path_position(self, now: float) -> np.ndarray:
        for path in self._paths:
            if now < path.end - 1e-9:
                return path.position(now, self.data)
        return self._paths[-1].position(now, self.data)

    def _human_step(self, n: int) -> None:
        """The hand for the coming physics step ``n``, and the human side's events."""
        d = self.data
        state = self._human_state
        if state == HumanState.REPLAY:
            hand = self._hand_path.position(n * TIMESTEP)
            self._move_hand(hand)
            if (n - self._human_start) % _STEPS_PER_SAMPLE == 0:
                self._sample_hand()
            if n >= self._replay_end:  # the last sample: the action is over, the next starts now
                self._end_human_action()
            elif self._placing is not None and n % _CHECK == 0:  # every 10 ms
                placing = self._placing
                seen = len(placing.events)
                placing.update(self.scene, d, hand)
                if placing.fallen and len(placing.events) > seen:
                    self._log_blunder(placing.events[seen:])
        elif state in (HumanState.REACHING, HumanState.JOINT) and self._paths:
            now = n * TIMESTEP
            self._move_hand(self._path_position(now))
            if n == self._press_at:
                self.log.event(self._t(n), "button pressed")
            if n % _CHECK == 0 and now >= self._paths[-1].end - 1e-9:
                if state == HumanState.REACHING:
                    self._human_reached()
                else:
                    self._joint_step(now)

    def _joint_step(self, now: float) -> None:
        """The hand's next stage in the joint action, its current path done (:class:`JointStage`)."""
        stage = self._stage
        if stage == JointStage.WITH_ROBOT and self._released():
            if self._l == 0:
                self._move_on(now)
            else:  # back with the key to where it waited, clear of the gripper
                back = self._take_point(self._key_end(self._l - 1), HANDOVER_WAIT_BACK - _TAKE_SHORT)
                self._paths = _reach(self._hand().copy(), back, now)
                self._stage = JointStage.PULLING_BACK
        elif stage == JointStage.PULLING_BACK:
            self._stage = JointStage.WAITING_CLEAR
        elif stage == JointStage.WAITING_CLEAR and self._robot_clear:
            self._move_on(now)
        elif stage == JointStage.MOVING_ON:
            self._stage = JointStage.DONE

    def _released(self) -> bool:
        """The robot has let go of the joint action's part (to the seat or to the hand) and opened."""
        l = self._l
        part = "left_side" if l == 0 else f"allen_key_{l - 1}"
        return self.scene.holder(self.data, part) in ("seat", "human") and \
            self.scene.robot.gripper_width(self.data) > 0.02

    def _move_on(self, now: float) -> None:
        """After the robot let go: the hand moves on to the start of its next action (or its rest)."""
        next_j = JOINT_HUMAN_INDEX[self._l] + 1
        target = self._next_start(next_j) if next_j < len(HUMAN_ACTIONS) else wc.HUMAN_REST
        self._paths = _reach(self._hand().copy(), target, now)
        self._stage = JointStage.MOVING_ON

    def _log_blunder(self, events) -> None:
        """Episode events for a part that fell: its fall, its pick-up where it lies, its seating again."""
        words = {"fall": "falls out of its seat", "pick": "picked up again", "seat": "seated again in slot"}
        for kind, part, seat in events:
            if part in self._placing.fallen and kind in words:
                self.log.event(self.time, f"{part} {words[kind]}" + (f" {seat}" if kind == "seat" else ""))

    def _sample_hand(self) -> None:
        """The estimator's 10 Hz reading of the hand: what the hand sensor delivers by now
        (:meth:`pace_twin.twin.sensor.HandSensor.reading`)."""
        self._samples += 1
        if self.use_phase:
            sample = self.sensor.reading(float(self.data.time))
            if sample is not None:
                self._phase = float(self._estimators[HUMAN_ACTIONS[self._human_j].name].update(sample))

    # --- robot -----------------------------------------------------------------------------------------
    def _begin_robot(self, state: RobotState, script) -> None:
        self._robot_action_start = self._n
        result = self.robot.begin(state, script, self.data)
        if result is not None:
            self._robot_action_ended(result)

    def _log_robot(self, kind: ActionKind, name: str, **extra) -> None:
        self.log.action(kind, name, self._t(self._robot_action_start), self.time, **extra)

    def _robot_action_ended(self, result: ActionResult) -> None:
        state = self.robot.state
        if state == RobotState.SORTING:
            colour = self.feeder.colour[result.cube] if result.cube else None
            if colour is not None:
                self._log_robot(ActionKind.SORT, f"sort_{colour}", cube=result.cube, landed=bool(result.landed),
                                retries=result.retries)
                self._last_robot_action = _COLOUR_INDEX[colour]
                if result.landed:
                    self.cubes_sorted += 1
                else:
                    self.cubes_missed += 1
            self._move_k += 1
            self.robot.state = RobotState.IDLE
            self._decision_pending = True
        elif state == RobotState.PREPARING:
            l = self._l
            self._log_robot(ActionKind.PREPARE, f"prepare_{JOINT_ACTIONS[l].id}", retries=result.retries)
            if not result.ok:
                self._end(result.reason)
                return
            self.ledger.robot_prepared(l, self.time)
            self.robot.state = RobotState.PREPARED
            self.log.event(self.time, f"robot prepared {JOINT_ACTIONS[l].id}")
            if self._human_state == HumanState.WAITING and joint_index(self._human_j) == l:
                self._start_joint(l)
        elif state == RobotState.JOINT:
            if not result.ok:
                self._end(result.reason)
                return
            self._end_joint()
        elif state == RobotState.HOMING:
            self._log_robot(ActionKind.HOMING, f"homing_{JOINT_ACTIONS[self._l - 1].id}")
            self.robot.state = RobotState.IDLE
            self._decision_pending = True

    # --- joint actions ---------------------------------------------------------------------------------
    def _start_joint(self, l: int) -> None:
        t = self.time
        self.ledger.joint_started(l, t)
        self._joint_start = self._n
        self._human_state = HumanState.JOINT
        self._stage = JointStage.WITH_ROBOT
        self._robot_clear = False
        now = self._n * TIMESTEP
        hand = self._hand().copy()
        if l == 0:  # the hand holds the side's far end and follows it down
            self._paths = [FollowPath(self._handle_site, now, now)]
            script = self.robot.co_transport(lambda d: self._stage == JointStage.DONE)
        else:  # the hand reaches in and takes the key by its free end, where the robot holds it
            k = l - 1
            self._paths = _reach(hand, self._take_point(self._key_end(k)), now)
            script = self.robot.hand_over(
                k, lambda d: np.linalg.norm(self._key_end(k) - self._fingertips(d)) < PALM_GRASP_DISTANCE,
                lambda d: self._stage == JointStage.WAITING_CLEAR, lambda d: self._stage == JointStage.DONE,
                lambda: setattr(self, "_robot_clear", True))
        self.log.event(t, f"joint action {JOINT_ACTIONS[l].id} starts")
        self._begin_robot(RobotState.JOINT, script)

    def _end_joint(self) -> None:
        l = self._l
        jid = JOINT_ACTIONS[l].id
        start = self._t(self._joint_start)
        self.log.action(ActionKind.JOINT, HUMAN_ACTIONS[JOINT_HUMAN_INDEX[l]].name, start, self.time, id=jid)
        self.joint_done += 1
        self._l += 1
        if self._l >= N_JOINT_ACTIONS:
            self.robot.state = RobotState.DONE
            self._human_state = HumanState.DONE
            self._end("assembly done")
            return
        self._start_human_action(JOINT_HUMAN_INDEX[l] + 1)
        self._begin_robot(RobotState.HOMING, self.robot.homing(l))

    # --- stepping --------------------------------------------------------------------------------------
    def _advance(self, n_steps: int) -> None:
        """Step physics and logic ``n_steps`` times, stopping early at a decision point or the end."""
        m, d = self.model, self.data
        robot = self.robot
        limit = self._origin + _steps(self.max_sim_time_s)
        stop_limit = _steps(MAX_STOP_S)
        unstable = d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        monitor, sensor = self.monitor, self.sensor
        for _ in range(n_steps):
            if self._decision_pending or self.done:
                return
            n = self._n
            if self._human_state != HumanState.PENDING:
                self._human_step(n)
            # in a joint action the robot works with the human on purpose (contact by design, power and force
            # limiting, not separation monitoring): the monitor measures but does not slow it
            result = robot.step(d, self._rate if robot.state != RobotState.JOINT else 1.0)
            mujoco.mj_step(m, d)
            self._n = n + 1
            if self._n % SAFETY_EVERY == 0:  # the speed the separation allows for the next steps
                self._rate = monitor.update(d, SAFETY_EVERY * TIMESTEP)
                self._stopped = self._stopped + SAFETY_EVERY if self._rate == 0.0 else 0
            sensor.sample(d, d.time)
            if result is not None:
                self._robot_action_ended(result)
            if unstable.number:  # MuJoCo has reset the state: nothing after this would mean anything
                self._end(f"physics unstable (MuJoCo reset the state) at {self.time:.3f} s")
            elif self._n >= limit and not self.done:
                self._end(f"watchdog: the episode ran {self.max_sim_time_s:g} s of simulated time")
            elif self._stopped >= stop_limit and not self.done:
                self._end(f"watchdog: the robot stood in a protective stop for {MAX_STOP_S:g} s")

    def run_until(self, t: float) -> bool:
        """Advance to episode time ``t`` s, or less: to the next decision point or the end (True then)."""
        while not (self._decision_pending or self.done):
            left = 10_000 if t == np.inf else _steps(t - self.time)
            if left <= 0:
                return False
            self._advance(min(left, 10_000))
        return True

    def run_to_decision(self) -> bool:
        """Advance to the next decision point; False when the episode has ended instead."""
        self.run_until(np.inf)
        return not self.done

    @property
    def decision_pending(self) -> bool:
        return self._decision_pending and not self.done

    def decide(self, action: int) -> None:
        """Apply decision ``action`` (0 continue sorting, 1 assist) at the pending decision point."""
        if not self._decision_pending:
            raise ValueError("Twin.decide: no decision is pending (call run_to_decision first)")
        if action not in (Decision.CONTINUE, Decision.ASSIST):
            raise ValueError(f"action: expected 0 (continue) or 1 (assist), got {action!r}")
        self._decision_pending = False
        self.decision_count += 1
        self.last_decision = int(action)
        self.log.event(self.time, f"decision {action}")
        if action == Decision.CONTINUE:
            k = min(self._move_k, len(self._nominal_slots) - 1)
            self._begin_robot(RobotState.SORTING, self.robot.sort(self._nominal_slots[k]))
        elif self._l == 0:
            self._begin_robot(RobotState.PREPARING, self.robot.prepare_side())
        else:
            self._begin_robot(RobotState.PREPARING, self.robot.prepare_key(self._l - 1))

    def charge(self) -> tuple[float, float, float]:
        """(robot idle, human idle, reward) since the last charge; the first also covers [0, first decision]."""
        robot, human = self.ledger.charge(self._charged_until, self.time)
        self._charged_until = self.time
        reward = -(robot + self.ledger.lam * human)
        self._cost -= reward
        return robot, human, reward

    @property
    def truncated(self) -> bool:
        return not self.done and self.decision_count >= self.max_decisions

    # --- observation -----------------------------------------------------------------------------------
    def human_state(self) -> tuple[int, float, float | None]:
        """(current human action index, elapsed time in it (s), its true end time or None)."""
        j = self._human_j
        elapsed = (self._n - self._human_start) * TIMESTEP
        start = self._t(self._human_start)
        if self._human_state == HumanState.REPLAY:
            return j, elapsed, start + self.trajectories[HUMAN_ACTIONS[j].name].duration
        if self.done:
            return j, elapsed, self.time
        return j, elapsed, None

    def phase_estimate(self) -> float:
        if HUMAN_ACTIONS[self._human_j].is_joint:
            return 1.0
        return self._phase if self.use_phase else 0.0

    def phase_true(self) -> float:
        j, elapsed, _ = self.human_state()
        action = HUMAN_ACTIONS[j]
        if action.is_joint:
            return 1.0
        traj = self.trajectories[action.name]
        if traj.phase is not None:
            i = min(len(traj.phase) - 1, int(elapsed / traj.dt + 1e-9))
            return float(traj.phase[i])
        return min(1.0, elapsed / traj.duration)

    def observation(self) -> np.ndarray:
        j, elapsed, _ = self.human_state()
        return encode_observation(self._last_robot_action, j, elapsed, self.phase_estimate(), self.use_phase)

    def info(self) -> dict:
        j, elapsed, end = self.human_state()
        return {
            "waits": self.ledger.waits(self.time),
            "time": self.time,
            "human_action": j,
            "human_action_end": end,
            "elapsed": elapsed,
            "phase": self.phase_estimate(),
            "phase_true": self.phase_true(),
            "decision_count": self.decision_count,
            "joint_action": min(self._l, N_JOINT_ACTIONS - 1),
            "cost": self._cost,
            "cubes_sorted": self.cubes_sorted,
            "robot_state": self.robot_state,
            "end_reason": self.end_reason,
        }

    @property
    def robot_state(self) -> str:
        """What the robot does, in words: its :class:`RobotState` and the joint action or colour."""
        s = self.robot.state
        if s in (RobotState.PREPARING, RobotState.PREPARED, RobotState.JOINT):
            return f"{s.value} {JOINT_ACTIONS[min(self._l, N_JOINT_ACTIONS - 1)].id}"
        if s == RobotState.HOMING:
            return f"homing {JOINT_ACTIONS[self._l - 1].id}"
        if s == RobotState.SORTING:
            return "sorting"
        return s.value

    def status(self, policy: str) -> dict:
        """The HUD's numbers: time, ``policy``, human action, phases, prediction, robot state, waits, cubes.

        ``phase_estimate`` (in [0, 1]) is None for a policy whose observation has no phase (its
        ``env_kwargs`` say ``phase=False``: explicit, oracle, no-phase): no estimator runs for it.
        ``predicted_completion_s`` is None then too, and during joint actions.
        """
        j, _, _ = self.human_state()
        return {
            "time": self.time,
            "policy": policy,
            "human_action": HUMAN_ACTIONS[j].name,
            "phase_estimate": self.phase_estimate() if self.use_phase else None,
            "phase_true": self.phase_true(),
            "predicted_completion_s": self.predicted_completion(),
            "robot_state": self.robot_state,
            "last_decision": self.last_decision,
            "waits": self.ledger.waits(self.time),
            "cubes_sorted": self.cubes_sorted,
        }

    def predicted_completion(self) -> float | None:
        """Predicted duration of the current human-only action (s), nominal predictor ``t + (1 - tau) t_bar``."""
        j, elapsed, _ = self.human_state()
        action = HUMAN_ACTIONS[j]
        if action.is_joint or not self.use_phase:
            return None
        return float(elapsed + (1.0 - self._phase) * self._t_bar[action.name])

    def ik_residuals(self) -> dict:
        res = self.skills.residuals
        pos = [v[0] for v in res.values()]
        ori = [v[1] for v in res.values()]
        return {"goals": len(res), "max_position_m": float(max(pos)), "mean_position_m": float(np.mean(pos)),
                "max_orientation_rad": float(max(ori)),
                "per_goal": {k: {"position_m": v[0], "orientation_rad": v[1]} for k, v in sorted(res.items())}}

    def summary(self) -> dict:
        """The episode's record (the ``pace-twin twin run`` JSON without the runner's policy and timing)."""
        import pace_twin

        grasps = self.robot.executor.grasps
        return {
            "split": self.split,
            "estimator": self.estimator_name if self.use_phase else None,
            "sim_time_s": self.time,
            "done": self.done,
            "truncated": self.truncated,
            "end_reason": self.end_reason or ("truncated: max_decisions reached" if self.truncated else None),
            "cubes_sorted": self.cubes_sorted,
            "cubes_missed": self.cubes_missed,
            "joint_actions_done": self.joint_done,
            "decisions": self.decision_count,
            "waits": self.ledger.waits(self.time),
            "cost": self.log.cost(self.time),
            "lam": self.ledger.lam,
            "actions": self.log.actions,
            "events": [{"time": t, "event": e} for t, e in self.log.events],
            "grasps": [{"time": t - self.robot_offset, "object": o, "held": ok} for t, o, ok in grasps],
            "retries": self.robot.retries,
            "safety": self.monitor.stats(),
            "sensor": self.sensor.describe(),
            "human_timings": "unstretched" if self.unstretched else "warped to the POMDP's draw",
            "body_clamped": sum(b.clamped for b in self._bodies),
            "feeder_drops": [{"time": t - self.robot_offset, "cube": c, "slot": s} for t, c, s in self.feeder.drops],
            "robot_durations": self.log.robot_durations(),
            "faults": self.faults.to_dict(),
            "handover_point": [float(v) for v in self.skills.handover_point],
            "timeline": self.timeline.to_dict(),
            "ik_residuals": self.ik_residuals(),
            "physics_step_s": TIMESTEP,
            "robot_offset_s": self.robot_offset,
            "pace_twin_version": pace_twin.__version__,
            "cubes_per_colour": CUBES_PER_COLOUR,
        }
