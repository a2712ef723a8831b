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
- the human (:class:`pace_twin.twin.human_side.HumanSide`) replays one demonstration per human-only action
  (:mod:`pace_twin.twin.hand`: parts are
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

from typing import TYPE_CHECKING, cast

import mujoco
import numpy as np

from pace_twin.estimators.registry import DEFAULT_ESTIMATOR
from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, JOINT_ACTIONS, JOINT_HUMAN_INDEX, N_JOINT_ACTIONS, joint_index
from pace_twin.tasks.cube_sorting import ROBOT_TASK_ACTIONS
from pace_twin.tasks.observation import Decision, encode_observation
from pace_twin.tasks.records import ActionKind
from pace_twin.tasks.timeline import EpisodeDurations
from pace_twin.twin.events import EpisodeLog
from pace_twin.twin.faults import Faults, streams
from pace_twin.twin.human_side import SENSORS, HumanSide
from pace_twin.twin.robot_side import HANDOVER_DWELL_S, ActionResult, Feeder, RobotController
from pace_twin.twin.safety import SeparationMonitor
from pace_twin.twin.scene import CHAIR_PARTS, CUBES_PER_COLOUR, TIMESTEP, Scene, build_scene
from pace_twin.twin.skills import GRIP_OPEN_S, SkillLibrary
from pace_twin.twin.states import HumanState, JointStage, RobotState

if TYPE_CHECKING:
    from pace_twin.twin.robot import RobotModel

__all__ = ["Twin", "JOINT_SCRIPT", "DEFAULT_ESTIMATOR", "MAX_SIM_TIME_S", "MAX_STOP_S", "SAFETY_EVERY",
           "nominal_joint_durations"]

_COLOUR_INDEX = {a.colour: a.index for a in ROBOT_TASK_ACTIONS}
#: Nominal hand motions of the joint actions, s: its move on to the start of its next action after the
#: co-transport and after a key hand-over (the nominal timeline's joint durations use them).
JOINT_SCRIPT = {"after_s": 1.5, "key_after_s": 1.3}
#: The watchdog: an episode still running after this much simulated time ends (``end_reason``), s.
MAX_SIM_TIME_S = 1800.0
#: An episode whose robot has stood in a protective stop this long without a break ends (``end_reason``), s.
MAX_STOP_S = 120.0
#: The separation monitor runs every this many physics steps: a 250 Hz safety cycle, well inside the
#: 0.1 s reaction time its protective distance assumes (every step would cost a third of an episode).
SAFETY_EVERY = 2


def _steps(seconds: float) -> int:
    return int(round(seconds / TIMESTEP))


def nominal_joint_durations(library: SkillLibrary) -> tuple[float, float, float]:
    """The joint actions' planned durations, s: A1 lowers the side, lets go and the hand moves on; A2 and
    A3 dwell, let go and the hand moves on (``JOINT_SCRIPT``); what the nominal timeline uses."""
    key = HANDOVER_DWELL_S + GRIP_OPEN_S + JOINT_SCRIPT["key_after_s"]
    return library.lower_side().duration + GRIP_OPEN_S + JOINT_SCRIPT["after_s"], key, key


class Twin:
    """The physics episode (see the module docstring).

    It composes the robot side (``robot``, :class:`~pace_twin.twin.robot_side.RobotController`, rebuilt at
    each reset), the human side (``human``, :class:`~pace_twin.twin.human_side.HumanSide`), the episode's
    record (``log``, :class:`~pace_twin.twin.events.EpisodeLog`) and its wait accounting (``ledger``); it
    steps physics, applies decisions and starts and ends the joint actions, where the two sides meet.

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
        self.scene: Scene = build_scene(robot_xml=robot_xml)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.skills = SkillLibrary(self.scene.robot, robot_xml=robot_xml, handover_point=handover_point)
        self.feeder = Feeder(self.scene)
        self.monitor = SeparationMonitor(self.model)  # speed and separation monitoring (pace_twin.twin.safety)
        self.human = self._human_side(
            scene=self.scene, data=self.data, clock=self._t, dataset=dataset, split=split,
            demonstrations=dict(demonstrations or {}), estimator=self.estimator_name,
            estimator_params=self.estimator_params, use_phase=self.use_phase, press_button=bool(press_button),
            hand_late=self.faults.hand_late, handover_point=self.skills.handover_point, sensor=sensor,
            unstretched=self.unstretched)
        self._sleep_policy = self.model.tree_sleep_policy.copy()  # a falling part changes its own for a while
        self._rest_relpose = {p: self.model.eq_data[self.scene.eq[f"{p}_rest"], 3:10].copy()
                              for p in ("left_side", "allen_key_0", "allen_key_1")}
        self.seed: int | None = None

    def _human_side(self, **kwargs) -> HumanSide:
        """The episode's human (:class:`~pace_twin.twin.human_side.HumanSide`); a subclass may drive it otherwise."""
        return HumanSide(**kwargs)

    # --- reset -------------------------------------------------------------------------------------------
    def reset(self, seed: int) -> None:
        """Start the episode of ``seed``: draw, place, plan the nominal timeline, simulate until the human starts."""
        self.seed = int(seed)
        rng = streams(self.seed)
        m, d = self.model, self.data
        m.tree_sleep_policy[:] = self._sleep_policy
        self.scene.reset(d)
        robot = cast("RobotModel", self.scene.robot)  # the twin's scene has the Panda
        robot.set_q(d, self.skills.goal("home"))
        robot.set_gripper(d, 0.06)
        d.qpos[m.jnt_qposadr[robot.finger_ids]] = 0.03
        self.feeder.reset(d, rng["tray"], rng["feeder"])
        self.monitor.reset()
        self._rate = 1.0
        self._stopped = 0  # physics steps the robot has stood in a protective stop without a break
        self._misplace(d, rng["part_offset"])
        moves = self.feeder.nominal_moves(rng["tray"], self.max_decisions + 2)
        self._nominal_slots = [slot for slot, _ in moves]
        self.human.reset(self.seed, self.max_decisions + 1, rng["sensor"])  # the POMDP's draws on this seed
        # the nominal timeline: the drawn human, the robot's planned motions
        sk = self.skills
        sorts = [sk.sort(slot, self.feeder.colour[cube], cube) for slot, cube in moves]
        joint = nominal_joint_durations(sk)
        human = [joint[cast(int, joint_index(a.index))] if a.is_joint else self.trajectories[a.name].duration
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
        self._joint_start = 0
        self.human.begin(self.log)
        mujoco.mj_forward(m, d)
        self._begin_robot(RobotState.SORTING, self.robot.sort(self._nominal_slots[0]))
        self._advance(self._origin)
        self.human.start_action(0, self._n)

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
        return self.human.state

    @property
    def trajectories(self) -> dict:
        """The demonstrations the human replays this episode, per human-only action."""
        return self.human.trajectories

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

    def _human_reached(self) -> None:
        """The hand has reached where it meets the robot: the human waits, or the joint action starts."""
        l = self.human.joint
        self.ledger.human_reached(l, self.time)
        self.log.event(self.time, f"human reached {JOINT_ACTIONS[l].id}")
        if self.robot.state == RobotState.PREPARED and self._l == l:
            self._start_joint(l)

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
            if self.human.state == HumanState.WAITING and joint_index(self.human.j) == l:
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
        human = self.human
        human.start_joint(l, self._n)
        if l == 0:  # the hand holds the side's far end and follows it down
            script = self.robot.co_transport(lambda d: human.stage == JointStage.DONE)
        else:  # the hand reaches in and takes the key by its free end, where the robot holds it
            k = l - 1
            script = self.robot.hand_over(
                k, lambda d: human.holds_key(k, d),
                lambda d: human.stage == JointStage.WAITING_CLEAR, lambda d: human.stage == JointStage.DONE,
                human.robot_cleared)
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
            self.human.state = HumanState.DONE
            self._end("assembly done")
            return
        self.human.start_action(JOINT_HUMAN_INDEX[l] + 1, self._n)
        self._begin_robot(RobotState.HOMING, self.robot.homing(l))

    # --- stepping --------------------------------------------------------------------------------------
    def _advance(self, n_steps: int) -> None:
        """Step physics and logic ``n_steps`` times, stopping early at a decision point or the end."""
        m, d = self.model, self.data
        robot = self.robot
        limit = self._origin + _steps(self.max_sim_time_s)
        stop_limit = _steps(MAX_STOP_S)
        unstable = d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        monitor, human = self.monitor, self.human
        sensor = human.sensor
        for _ in range(n_steps):
            if self._decision_pending or self.done:
                return
            n = self._n
            if human.state != HumanState.PENDING and human.step(n):
                self._human_reached()
            # in a joint action the robot works with the human on purpose (contact by design, power and force
            # limiting, not separation monitoring): the monitor measures but does not slow it
            result = robot.step(d, self._rate if robot.state != RobotState.JOINT else 1.0)
            mujoco.mj_step(m, d)
            self._n = n + 1
            if self._n % SAFETY_EVERY == 0:  # the speed the separation allows for the next steps
                self._rate = monitor.update(d, SAFETY_EVERY * TIMESTEP, applied=robot.state != RobotState.JOINT)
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
        j = self.human.j
        elapsed = (self._n - self.human.start) * TIMESTEP
        start = self._t(self.human.start)
        if self.human.state == HumanState.REPLAY:
            return j, elapsed, start + self.trajectories[HUMAN_ACTIONS[j].name].duration
        if self.done:
            return j, elapsed, self.time
        return j, elapsed, None

    def phase_estimate(self) -> float:
        if HUMAN_ACTIONS[self.human.j].is_joint:
            return 1.0
        return self.human.phase if self.use_phase else 0.0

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
        return float(elapsed + (1.0 - self.human.phase) * self.human.t_bar[action.name])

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
            "sensor": self.human.sensor.describe(),
            "human_timings": "unstretched" if self.unstretched else "warped to the POMDP's draw",
            "body_clamped": self.human.body_clamped,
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
