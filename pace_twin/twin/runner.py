"""One collaboration episode in physics: the Panda sorts cubes and assists, the mocap hand replays the human.

:class:`Twin` is the episode's state machine at the physics rate (2 ms). The robot runs planned skills
(:mod:`pace_twin.twin.skills`): a sorting move picks a cube from the tray and drops it into the bin of its
colour, starting and ending at the home pose, after which the policy decides (docs/methods.md section 3):
0 one more sorting move, 1 assist: the preparatory action (fetch the left side or a key from the warehouse
table), the joint action with the human as soon as both are ready (co-transport of the side into its seat,
or the key hand-over at ``HANDOVER_POINT``), then homing, which ends at a decision point too. The human
replays one demonstration per human-only action (:mod:`pace_twin.twin.hand`), waits at a joint action
until the robot is prepared, then follows the joint action's scripted motion. A demonstration's blunder
(a rail that falls after it was placed, ``meta["events"]``) happens in physics too: the rail leaves its
seat at the recorded time, lies at ``meta["fallen_position"]``, and the replayed hand picks it up there
and seats it again (the episode's ``events`` say when). The estimator reads the
hand's position from physics every 0.1 s. Waits are measured in physics time by
:class:`pace_twin.tasks.timeline.WaitLedger`.

Everything random is drawn at reset from ``numpy.random.default_rng(seed)``: the tray arrangement and
the order in which cubes are picked (a sorted cube returns to a free tray slot at the end of the next
move), the demonstration of each human-only action, and how far the robot is into its first move when
the human starts (``U(0, duration)``; the twin simulates that part before time 0). Skills are planned from
cached IK goals, so every duration is known when the episode starts: ``timeline`` is the episode as
:class:`~pace_twin.tasks.timeline.EpisodeDurations`, which the oracle uses, and the physics reproduces it
to the step.

:class:`TwinRunner` drives a :class:`Twin` with a policy: ``advance(seconds)`` steps physics and logic
together and asks the policy at every decision point.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import mujoco
import numpy as np

from pace_twin.estimators.preparation import prepared
from pace_twin.estimators.registry import DEFAULT_ESTIMATOR
from pace_twin.tasks import workcell as wc
from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, JOINT_ACTIONS, JOINT_HUMAN_INDEX, N_JOINT_ACTIONS, joint_index
from pace_twin.tasks.cube_sorting import ROBOT_TASK_ACTIONS
from pace_twin.tasks.observation import Decision, encode_observation
from pace_twin.tasks.timeline import EpisodeDurations, WaitLedger
from pace_twin.twin.hand import (
    HAND_UP,
    FollowPath,
    HoldPath,
    MinJerkPath,
    ReplayPath,
    rail_placing_logic,
    screw_placing_logic,
)
from pace_twin.twin.scene import CUBES_PER_COLOUR, TIMESTEP, TRAY_SLOTS, Scene, build_scene
from pace_twin.twin.skills import GRIP_OPEN_S, SkillExecutor, SkillLibrary
from pace_twin.twin.states import HumanState, RobotState

__all__ = ["Twin", "TwinRunner", "run_episode", "JOINT_SCRIPT", "DEFAULT_ESTIMATOR"]

_COLOUR_INDEX = {a.colour: a.index for a in ROBOT_TASK_ACTIONS}
#: Scripted joint actions, s: the hand's reach to the part, what follows the robot's part, the hand's
#: move on to the start of its next action.
JOINT_SCRIPT = {"reach_s": 2.0, "settle_s": 0.5, "after_s": 1.5, "key_reach_s": 1.6, "key_after_s": 1.3}
_STEPS_PER_SAMPLE = 50  # 0.1 s demonstrations at a 2 ms physics step


def _steps(seconds: float) -> int:
    return int(round(seconds / TIMESTEP))


@dataclass
class _Move:
    slot: int
    cube: str
    colour: str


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
        press_button: the human presses the assistance button when it reaches a joint action (the
            explicit-query baseline; the hand's motion only, decisions come from the policy).
    """

    def __init__(self, *, dataset=None, split: str = "test", estimator: str | None = None,
                 estimator_params: dict | None = None, phase: bool = True, lam: float = 3.0,
                 max_decisions: int = 100, demonstrations: dict | None = None, robot_xml=None,
                 press_button: bool = False):
        self.press_button = bool(press_button)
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
        self.ledger_lam = float(lam)
        self._override = dict(demonstrations or {})
        self.demos = {}
        for a in HUMAN_ACTIONS:
            if a.is_joint:
                continue
            if a.name in self._override:
                continue
            demos = dataset.split(a.name, split)
            if not demos:
                raise ValueError(f"split {split!r}: no demonstrations of action {a.name!r}")
            self.demos[a.name] = demos
        self.scene: Scene = build_scene(robot_xml=robot_xml)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.skills = SkillLibrary(self.scene.robot, robot_xml=robot_xml)
        self._sleep_policy = self.model.tree_sleep_policy.copy()  # a falling part changes its own for a while
        self._hand_body = self.scene.body["human_hand"]
        self._handle_site = self.model.site("left_side_handle").id
        self._key_sites = [self.model.site(f"allen_key_{k}_grasp").id for k in range(2)]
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
        """Start the episode of ``seed``: draw everything, plan, simulate until the human starts."""
        self.seed = int(seed)
        rng_tray, rng_demo, rng_offset = (np.random.default_rng(s)
                                          for s in np.random.SeedSequence(self.seed).spawn(3))
        m, d = self.model, self.data
        m.tree_sleep_policy[:] = self._sleep_policy
        self.scene.reset(d)
        robot = self.scene.robot
        robot.set_q(d, self.skills.goal("home"))
        robot.set_gripper(d, 0.06)
        d.qpos[m.jnt_qposadr[robot.finger_ids]] = 0.03
        # tray: 8 cubes in 9 slots, then the whole sequence of picks
        cubes = [name for name, _ in self.scene.cubes]
        colour = dict(self.scene.cubes)
        slots = rng_tray.permutation(len(TRAY_SLOTS))[:len(cubes)]
        self._slot_of = {c: int(s) for c, s in zip(cubes, slots)}
        for c, s in self._slot_of.items():
            self.scene.set_pose(d, c, TRAY_SLOTS[s])
        occupancy = {s: c for c, s in self._slot_of.items()}
        self._moves: list[_Move] = []
        self._returns: list[int] = []  # free slot the cube of move k - 1 returns to at the end of move k
        for k in range(self.max_decisions + 2):
            slot = int(rng_tray.choice(sorted(occupancy)))
            cube = occupancy.pop(slot)
            self._moves.append(_Move(slot, cube, colour[cube]))
            if k >= 1:
                free = [s for s in range(len(TRAY_SLOTS)) if s not in occupancy and s != slot]
                back = int(rng_tray.choice(free))
                occupancy[back] = self._moves[k - 1].cube
                self._returns.append(back)
            else:
                self._returns.append(-1)
        # human: one demonstration per human-only action
        self.trajectories = {}
        for a in HUMAN_ACTIONS:
            if a.is_joint:
                continue
            if a.name in self._override:
                self.trajectories[a.name] = self._override[a.name]
            else:
                demos = self.demos[a.name]
                self.trajectories[a.name] = demos[int(rng_demo.integers(len(demos)))]
        # plan every skill (IK goals cached), and the timeline the physics will reproduce
        self._sort_skills = [self.skills.sort(mv.slot, mv.colour, mv.cube) for mv in self._moves]
        self._prepare = [self.skills.prepare_side(), self.skills.prepare_key(0), self.skills.prepare_key(1)]
        js = JOINT_SCRIPT
        self._joint = [self.skills.co_transport(js["reach_s"], js["settle_s"], js["after_s"]),
                       self.skills.hand_over(0, js["key_reach_s"], js["key_after_s"]),
                       self.skills.hand_over(1, js["key_reach_s"], js["key_after_s"])]
        self._homing = [self.skills.home_from_side(), self.skills.home_from_handover(0),
                        self.skills.home_from_handover(1)]
        first_steps = self._sort_skills[0].steps
        offset_steps = int(rng_offset.integers(0, first_steps))
        human = []
        for a in HUMAN_ACTIONS:
            if a.is_joint:
                human.append(self._joint[joint_index(a.index)].duration)
            else:
                human.append(self.trajectories[a.name].duration)
        self.timeline = EpisodeDurations(
            human=tuple(human), prepare=tuple(s.duration for s in self._prepare),
            homing=tuple(s.duration for s in self._homing),
            robot_task=tuple(s.duration for s in self._sort_skills),
            first_robot_action=_COLOUR_INDEX[self._moves[0].colour], robot_offset=offset_steps * TIMESTEP)
        # the episode's bookkeeping
        self.ledger = WaitLedger(N_JOINT_ACTIONS, self.ledger_lam)
        self.actions: list[dict] = []
        self.events: list[tuple[float, str]] = []
        self.cubes_sorted = 0
        self.cubes_missed = 0
        self.joint_done = 0
        self.decision_count = 0
        self.last_decision: int | None = None
        self.done = False
        self._n = 0  # physics steps since reset
        self._origin = offset_steps  # the step at which the human starts (episode time 0)
        self._charged_until = 0.0
        self._cost = 0.0
        self._last_reward = 0.0
        self._decision_pending = False
        self._move_k = 0
        self._l = 0  # next joint action
        self._robot_state = RobotState.SORTING
        self._robot_action_start = 0
        self._last_robot_action = _COLOUR_INDEX[self._moves[0].colour]
        self._human_j = 0
        self._human_state = HumanState.PENDING  # before time 0
        self._human_start = 0
        self._hand_path = HoldPath(self.trajectories["rail_placing"].positions[0], 0.0, 0.0)
        self._placing = None
        self._phase = 0.0
        self._samples = 0
        d.mocap_pos[self.scene.hand_mocap] = self._hand_path.p
        mujoco.mj_forward(m, d)
        self._wall0 = _time.perf_counter()
        self.executor = SkillExecutor(self.scene)
        self.executor.start(self._sort_skills[0], d)
        self._advance(self._origin)
        self._start_human_action(0)

    # --- time ------------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Episode time, s since the human started (the robot was already into its first move)."""
        return (self._n - self._origin) * TIMESTEP

    def _t(self, n: int | None = None) -> float:
        return ((self._n if n is None else n) - self._origin) * TIMESTEP

    # --- human -----------------------------------------------------------------------------------------
    def _start_human_action(self, j: int) -> None:
        action = HUMAN_ACTIONS[j]
        self._human_j = j
        self._human_start = self._n
        if action.is_joint:
            l = joint_index(j)
            self._human_state = HumanState.WAITING
            self.ledger.human_reached(l, self._t())
            here = self.data.mocap_pos[self.scene.hand_mocap].copy()
            now = self._n * TIMESTEP
            if self.press_button:  # explicit query: the human presses the button, then waits
                press = wc.BUTTON + [0.0, 0.0, HAND_UP]
                self._wait_paths = [MinJerkPath(here, press, now, 1.0), HoldPath(press, now + 1.0, now + 1.3),
                                    MinJerkPath(press, here, now + 1.3, 1.0)]
                self.events.append((self._t(), "button pressed"))
            else:
                self._wait_paths = [HoldPath(here, now, now)]
            self.events.append((self._t(), f"human reached {action.joint.id}"))
            if self._robot_state == RobotState.PREPARED and self._l == l:
                self._start_joint(l)
            return
        self._human_state = HumanState.REPLAY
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
        demonstration's ``meta`` (its blunders): the drawn demonstration, replayed."""
        traj = self.trajectories[action]
        path = ReplayPath(traj.positions, traj.dt, self._n * TIMESTEP, TIMESTEP)
        return path, self._n + (len(traj.positions) - 1) * _STEPS_PER_SAMPLE, traj.meta

    def _next_start(self, j: int) -> np.ndarray:
        """Where the hand goes after a joint action: the start of human action ``j``'s demonstration."""
        return self.trajectories[HUMAN_ACTIONS[j].name].positions[0]

    def _end_human_action(self) -> None:
        j = self._human_j
        action = HUMAN_ACTIONS[j]
        start = self._t(self._human_start)
        self.actions.append({"actor": "human", "action": action.name, "start": start, "end": self.time,
                             "duration": self.time - start})
        if self._placing is not None:
            forced = self._placing.finish(self.scene, self.data)
            if forced:
                self.events.append((self.time, f"{forced} part(s) of {action.name} seated at the action's end"))
            self._placing = None
        if action.name == "screwing":  # the key is put down, flat on the assembly table, where the hand is
            key = "allen_key_0"
            if self.scene.holder(self.data, key) == "human":
                x, y, _ = self.data.xpos[self.scene.body[key]]
                self.scene.attach(self.data, key, "rest", relpose=[x, y, wc.ALLEN_KEY_STARTS[0][2], 1, 0, 0, 0])
        self._start_human_action(j + 1)

    # --- robot -----------------------------------------------------------------------------------------
    def _start_robot(self, state: RobotState, skill) -> None:
        self._robot_state = state
        self._robot_action_start = self._n
        self.executor.start(skill, self.data)

    def _log_robot(self, name: str) -> None:
        start = self._t(self._robot_action_start)
        self.actions.append({"actor": "robot", "action": name, "start": start, "end": self.time,
                             "duration": self.time - start})

    def _robot_skill_ended(self) -> None:
        state = self._robot_state
        if state == RobotState.SORTING:
            mv = self._moves[self._move_k]
            self._log_robot(f"sort_{mv.colour}")
            self.actions[-1]["cube"] = mv.cube
            self._check_sorted(mv)
            if self._move_k >= 1:  # the cube of the previous move returns to the tray
                prev = self._moves[self._move_k - 1]
                self.scene.set_pose(self.data, prev.cube, TRAY_SLOTS[self._returns[self._move_k]])
            self._last_robot_action = _COLOUR_INDEX[mv.colour]
            self._move_k += 1
            self._robot_state = RobotState.IDLE
            self._decision_pending = True
        elif state == RobotState.PREPARING:
            l = self._l
            self._log_robot(f"prepare_{JOINT_ACTIONS[l].id}")
            self.ledger.robot_prepared(l, self.time)
            self._robot_state = RobotState.PREPARED
            self.events.append((self.time, f"robot prepared {JOINT_ACTIONS[l].id}"))
            if self._human_state == HumanState.WAITING and joint_index(self._human_j) == l:
                self._start_joint(l)
        elif state == RobotState.JOINT:
            self._end_joint()
        elif state == RobotState.HOMING:
            self._log_robot(f"homing_{JOINT_ACTIONS[self._l - 1].id}")
            self._robot_state = RobotState.IDLE
            self._decision_pending = True

    def _check_sorted(self, mv: _Move) -> None:
        pos = self.data.xpos[self.scene.body[mv.cube]]
        centre = wc.BINS[mv.colour]
        half = np.asarray(wc.BIN_SIZE[:2]) / 2
        # inside the bin's walls, possibly on top of a cube sorted before
        inside = bool(np.all(np.abs(pos[:2] - centre[:2]) < half)
                      and centre[2] < pos[2] < centre[2] + wc.BIN_SIZE[2] + wc.CUBE_SIZE)
        self.actions[-1]["landed"] = inside
        if inside:
            self.cubes_sorted += 1
        else:
            self.cubes_missed += 1

    # --- joint actions ---------------------------------------------------------------------------------
    def _start_joint(self, l: int) -> None:
        t = self.time
        self.ledger.joint_started(l, t)
        self._joint_start = self._n
        skill = self._joint[l]
        self._start_robot(RobotState.JOINT, skill)
        self._human_state = HumanState.JOINT
        js = JOINT_SCRIPT
        now = self._n * TIMESTEP
        hand = self.data.mocap_pos[self.scene.hand_mocap].copy()
        next_j = JOINT_HUMAN_INDEX[l] + 1
        if next_j < len(HUMAN_ACTIONS):
            target_after = self._next_start(next_j)
        else:
            target_after = wc.HUMAN_REST
        if l == 0:
            handle = self.data.site_xpos[self._handle_site] + [0.0, 0.0, HAND_UP]
            reach, after = js["reach_s"], js["after_s"]
            follow_end = now + skill.duration - after
            self._joint_paths = [MinJerkPath(hand, handle, now, reach),
                                 FollowPath(self._handle_site, now + reach, follow_end)]
            self._after_path = (follow_end, after, target_after)
        else:
            key = self.data.site_xpos[self._key_sites[l - 1]] + [0.0, -0.03, HAND_UP]  # at the key, human side
            reach, after = js["key_reach_s"], js["key_after_s"]
            self._joint_paths = [MinJerkPath(hand, key, now, reach),
                                 HoldPath(key, now + reach, now + reach + GRIP_OPEN_S)]
            self._after_path = (now + reach + GRIP_OPEN_S, after, target_after)
        self._after = None
        self._joint_end = self._n + skill.steps
        self.events.append((t, f"joint action {JOINT_ACTIONS[l].id} starts"))

    def _joint_hand_position(self) -> np.ndarray:
        now = self._n * TIMESTEP
        for path in self._joint_paths:
            if now < path.end - 1e-9:
                return path.position(now, self.data)
        if self._after is None:  # on to the start of the next action, from wherever the hand is now
            start, duration, target = self._after_path
            self._after = MinJerkPath(self.data.mocap_pos[self.scene.hand_mocap], target, start, duration)
        return self._after.position(now)

    def _end_joint(self) -> None:
        l = self._l
        jid = JOINT_ACTIONS[l].id
        start = self._t(self._joint_start)
        self.actions.append({"actor": "joint", "action": HUMAN_ACTIONS[JOINT_HUMAN_INDEX[l]].name, "id": jid,
                             "start": start, "end": self.time, "duration": self.time - start})
        self.joint_done += 1
        self._l += 1
        if self._l >= N_JOINT_ACTIONS:
            self.done = True
            self._robot_state = RobotState.DONE
            self._human_state = HumanState.DONE
            self.events.append((self.time, "assembly done"))
            return
        self._start_robot(RobotState.HOMING, self._homing[l])
        self._start_human_action(JOINT_HUMAN_INDEX[l] + 1)

    # --- stepping --------------------------------------------------------------------------------------
    def _advance(self, n_steps: int) -> None:
        """Step physics and logic ``n_steps`` times, stopping early at a decision point or the end."""
        m, d, scene = self.model, self.data, self.scene
        mocap = scene.hand_mocap
        executor = self.executor
        for _ in range(n_steps):
            if self._decision_pending or self.done:
                return
            n = self._n
            if self._human_state == HumanState.REPLAY:
                hand = self._hand_path.position(n * TIMESTEP)
                d.mocap_pos[mocap] = hand
                if (n - self._human_start) % _STEPS_PER_SAMPLE == 0:
                    self._sample_hand()
                if n >= self._replay_end:  # the last sample: the action is over, the next starts now
                    self._end_human_action()
                elif self._placing is not None and n % 5 == 0:  # every 10 ms
                    placing = self._placing
                    seen = len(placing.events)
                    placing.update(scene, d, hand)
                    if placing.fallen and len(placing.events) > seen:
                        self._log_blunder(placing.events[seen:])
            if self._human_state == RobotState.JOINT:
                d.mocap_pos[mocap] = self._joint_hand_position()
            elif self._human_state == HumanState.WAITING and len(self._wait_paths) > 1:
                now = n * TIMESTEP
                if now <= self._wait_paths[-1].end:
                    path = next(p for p in self._wait_paths if now <= p.end)
                    d.mocap_pos[mocap] = path.position(now)
            ended = executor.step(d)
            mujoco.mj_step(m, d)
            self._n = n + 1
            if ended:
                self._robot_skill_ended()

    def _log_blunder(self, events) -> None:
        """Episode events for a part that fell: its fall, its pick-up where it lies, its seating again."""
        words = {"fall": "falls out of its seat", "pick": "picked up again", "seat": "seated again in slot"}
        for kind, part, seat in events:
            if part in self._placing.fallen:
                self.events.append((self.time, f"{part} {words[kind]}" + (f" {seat}" if kind == "seat" else "")))

    def _sample_hand(self) -> None:
        """The estimator's 10 Hz reading of the hand position from physics (the mocap body's position)."""
        self._samples += 1
        if self.use_phase:
            sample = self.data.mocap_pos[self.scene.hand_mocap]
            self._phase = float(self._estimators[HUMAN_ACTIONS[self._human_j].name].update(sample))

    def run_to_decision(self) -> bool:
        """Advance to the next decision point; False when the episode has ended instead."""
        while not (self._decision_pending or self.done):
            self._advance(10_000)
        return not self.done

    def advance(self, seconds: float) -> None:
        """Advance ``seconds`` of simulated time or to the next decision point, whichever comes first."""
        self._advance(max(0, _steps(seconds)))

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
        if action == Decision.CONTINUE:
            self._start_robot(RobotState.SORTING, self._sort_skills[self._move_k])
        else:
            self._start_robot(RobotState.PREPARING, self._prepare[self._l])
        self.events.append((self.time, f"decision {action}"))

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
        if self._human_state == RobotState.JOINT:
            return j, elapsed, self._t(self._joint_end)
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
        }

    @property
    def robot_state(self) -> str:
        """What the robot does, in words: its :class:`RobotState` and the joint action or colour."""
        s = self._robot_state
        if s in (RobotState.PREPARING, RobotState.PREPARED, RobotState.JOINT):
            return f"{s.value} {JOINT_ACTIONS[min(self._l, N_JOINT_ACTIONS - 1)].id}"
        if s == RobotState.HOMING:
            return f"homing {JOINT_ACTIONS[self._l - 1].id}"
        if s == RobotState.SORTING:
            return f"sorting {self._moves[self._move_k].colour}"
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


class TwinRunner:
    """One episode of ``policy`` in the twin on ``seed``, stepped in simulated time.

    Args:
        policy: a policy object (``name``, ``reset(seed)``, ``act(obs, info)``); names are resolved by the
            caller (:func:`pace_twin.policies.twin.twin_runner` does it and reads the options below from
            the policy).
        seed: the episode's seed.
        dataset, split: the demonstrations the human replays (default: built-in, ``test``).
        estimator, estimator_params: the progress estimator (default ``"os-dtw-wp"``) and its parameters.
        phase: whether the observation carries the estimated phase (False: no estimator runs).
        press_button: the human presses the assistance button at each joint action (explicit query).
        lam: weight of human idle time in the cost.
        max_decisions: decisions after which the episode is cut off.
        demonstrations: ``{action: Trajectory}`` replayed instead of drawn ones.

    Attributes: ``model``, ``data`` (MjModel, MjData), ``time`` (s since the human started),
    ``done``, ``camera_names``. ``twin_factory`` builds the :class:`Twin` (a subclass may drive the human
    otherwise, as :mod:`pace_twin.live.twin` does from a live stream).
    """

    twin_factory = Twin

    def __init__(self, policy, seed: int, *, dataset=None, split: str = "test", estimator: str | None = None,
                 estimator_params: dict | None = None, phase: bool = True, press_button: bool = False,
                 lam: float = 3.0, max_decisions: int = 100, demonstrations: dict | None = None, robot_xml=None):
        if isinstance(policy, str):
            raise TypeError(f"policy: expected a policy object, got the name {policy!r} (resolve it with "
                            "pace_twin.policies.twin.twin_runner or pace_twin.policies.make)")
        self.policy = policy
        self.twin = self.twin_factory(dataset=dataset, split=split, estimator=estimator,
                                      estimator_params=estimator_params, phase=phase, lam=lam,
                                      max_decisions=max_decisions, demonstrations=demonstrations,
                                      robot_xml=robot_xml, press_button=press_button)
        self.seed = int(seed)
        self._wall = 0.0
        t0 = _time.perf_counter()
        self.twin.reset(self.seed)
        self.policy.reset(seed=self.seed)
        self._first = True
        self._wall += _time.perf_counter() - t0

    @property
    def model(self) -> mujoco.MjModel:
        return self.twin.model

    @property
    def data(self) -> mujoco.MjData:
        return self.twin.data

    @property
    def time(self) -> float:
        return self.twin.time

    @property
    def done(self) -> bool:
        return self.twin.done or self.twin.truncated

    @property
    def camera_names(self) -> tuple[str, ...]:
        return self.twin.scene.camera_names

    def _decide(self) -> None:
        twin = self.twin
        twin.charge()
        info = twin.info()
        if self._first:
            info["timeline"] = twin.timeline.to_dict()
            self._first = False
        twin.decide(int(self.policy.act(twin.observation(), info)))

    def advance(self, seconds: float) -> None:
        """Step physics and all logic by ``seconds`` of simulated time (less if the episode ends)."""
        t0 = _time.perf_counter()
        twin = self.twin
        target = twin._n + _steps(seconds)
        while twin._n < target and not self.done:
            if twin.decision_pending:
                self._decide()
                continue
            twin._advance(target - twin._n)
        if twin.decision_pending and not self.done:
            self._decide()
        if twin.done:
            twin.charge()
        self._wall += _time.perf_counter() - t0

    def run(self) -> dict:
        """Run to the end of the episode; returns :meth:`summary`."""
        while not self.done:
            self.advance(60.0)
        return self.summary()

    def status(self) -> dict:
        """The HUD's numbers (:meth:`Twin.status`) with the policy's name."""
        return self.twin.status(getattr(self.policy, "name", type(self.policy).__name__))

    def summary(self) -> dict:
        """The ``pace-twin twin run`` JSON: times, cubes, joint actions, waits, cost, actions, IK residuals."""
        twin = self.twin
        robot_wait = sum(w["robot_wait"] for w in twin.ledger.waits(twin.time).values())
        human_wait = sum(w["human_wait"] for w in twin.ledger.waits(twin.time).values())
        import pace_twin

        return {
            "policy": getattr(self.policy, "name", type(self.policy).__name__),
            "seed": self.seed,
            "split": twin.split,
            "estimator": twin.estimator_name if twin.use_phase else None,
            "sim_time_s": twin.time,
            "wall_time_s": self._wall,
            "real_time_factor": (twin.time + twin._origin * TIMESTEP) / self._wall if self._wall > 0 else None,
            "done": twin.done,
            "truncated": twin.truncated,
            "cubes_sorted": twin.cubes_sorted,
            "cubes_missed": twin.cubes_missed,
            "joint_actions_done": twin.joint_done,
            "decisions": twin.decision_count,
            "waits": twin.ledger.waits(twin.time),
            "cost": robot_wait + twin.ledger.lam * human_wait,
            "lam": twin.ledger.lam,
            "actions": twin.actions,
            "events": [{"time": t, "event": e} for t, e in twin.events],
            "grasps": [{"time": t - twin._origin * TIMESTEP, "object": o, "held": ok} for t, o, ok in twin.executor.grasps],
            "timeline": twin.timeline.to_dict(),
            "ik_residuals": twin.ik_residuals(),
            "physics_step_s": TIMESTEP,
            "robot_offset_s": twin._origin * TIMESTEP,
            "pace_twin_version": pace_twin.__version__,
            "cubes_per_colour": CUBES_PER_COLOUR,
        }


def run_episode(policy, seed: int, **kwargs) -> dict:
    """One seed of ``policy`` (an object) headless, to the end: the summary dict (``kwargs`` as for
    :class:`TwinRunner`); :func:`pace_twin.policies.twin.run_twin_episode` takes names too."""
    return TwinRunner(policy, seed, **kwargs).run()
