"""The PACE loop on the live stream: observation, a decision at each robot decision point, messages.

The human side comes from the stream (:class:`pace_twin.live.pipeline.HumanProgress`: current action,
elapsed time, estimated phase, the end-of-action rule). The robot side is the robot's state: here a
robot whose sorting, preparatory, joint and homing durations are drawn from the duration model with the
seed (:func:`pace_twin.tasks.timeline.sample_episode_durations`, the abstract environment's draw, the
twin-fitted model), running on the stream's clock; a controller of a real robot replaces it by
reporting its own state. The semantics are the POMDP's (docs/methods.md section 3, :mod:`pace_twin.tasks.timeline`):
decisions at the end of each sorting move and of each homing action; on ``assist`` the robot prepares
the next joint action, which starts once both the robot is prepared and the human has finished its part,
lasts its drawn duration, and is followed by the robot's homing while the human starts its next action.
Waits and cost are accounted by :class:`~pace_twin.tasks.timeline.WaitLedger`.

Stream time ``t = 0`` of the collaboration is the first sample's time code: the human starts its first
action then, the robot being ``robot_offset`` s into a sorting move. A decision point that falls between
two estimator samples is decided on the observation of the later one (at most ``dt`` old); its message
carries both times. Messages: :mod:`pace_twin.live.messages`.
"""

from __future__ import annotations

import time

import numpy as np

from pace_twin.live.messages import SCHEMA_VERSION
from pace_twin.live.pipeline import DEFAULT_END_PHASE, ActionModel, HumanProgress
from pace_twin.live.receiver import StreamSample
from pace_twin.live.resampling import GridSample, TimeCodeResampler
from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, HUMAN_ONLY_ACTIONS, JOINT_HUMAN_INDEX, N_JOINT_ACTIONS
from pace_twin.tasks.observation import Decision, encode_observation
from pace_twin.tasks.timeline import WaitLedger, sample_episode_durations

__all__ = ["AssistLoop", "N_ROBOT_MOVES"]

#: Sorting moves drawn per episode (far more than a task needs; the loop stops at the last joint action).
N_ROBOT_MOVES = 400


def _joint_name(l: int | None) -> str | None:
    return None if l is None else f"A{l + 1}"


class AssistLoop:
    """``live assist``: stream samples in, JSON-ready messages out (see the module docstring).

    Args:
        policy: a policy name (:func:`pace_twin.policies.make`) or object (``act``, ``env_kwargs``).
        estimator: overrides the estimator the policy was trained with.
        dataset: demonstrations (default: built-in).
        seed: seeds the robot's durations.
        lam: weight of human idle time in the cost.
        end_phase: the end-of-action rule's threshold.
    """

    def __init__(self, policy="pace", *, estimator: str | None = None, dataset=None, seed: int = 0,
                 lam: float = 3.0, end_phase: float = DEFAULT_END_PHASE, duration_model=None):
        from pace_twin.policies import make as make_policy
        from pace_twin.tasks.durations import DurationModel

        if isinstance(policy, str):
            if policy == "oracle":
                raise ValueError("--policy oracle: needs the episode's future durations, which a live "
                                 "stream does not have; expected explicit, no-phase, pace-eu or pace")
            policy = make_policy(policy)
        self.policy = policy
        self.policy.reset(seed)
        kwargs = dict(getattr(policy, "env_kwargs", {}))
        self.use_phase = bool(kwargs.get("phase", True))
        name = estimator or kwargs.get("estimator", "os-dtw-wp")
        if dataset is None:
            from pace_twin.data import builtin_dataset

            dataset = builtin_dataset()
        models = {a: ActionModel(name, a, dataset, kwargs.get("estimator_params")) for a in HUMAN_ONLY_ACTIONS}
        self.estimator = name
        self.seed = int(seed)
        self.human = HumanProgress(models, [a.index for a in HUMAN_ACTIONS], end_phase)
        self.resampler = TimeCodeResampler(float(dataset.dt))
        model = duration_model or DurationModel.load()
        self.durations = sample_episode_durations(model, np.random.default_rng(seed), N_ROBOT_MOVES)
        self.ledger = WaitLedger(N_JOINT_ACTIONS, lam)
        self.t0: float | None = None
        # robot: state and the stream time (from t0) its current activity ends
        self.robot_state = "sorting"
        self.robot_until = self.durations.first_decision
        self.k = 1  # sorting moves started
        self.l = 0  # next joint action
        self.last_robot_action = self.durations.first_robot_action
        self.decisions = 0
        self.complete = False
        self._reach_reported = False
        self._last = None

    # -- the loop ---------------------------------------------------------------------------------------
    def push(self, sample: StreamSample) -> list[dict]:
        """Consume one stream sample; return the messages it causes (decisions, events), in order."""
        out: list[dict] = []
        for g in self.resampler.push(sample):
            if self.complete:
                break
            if self.t0 is None:
                self.t0 = g.t
            out.extend(self._step(g))
        return out

    def _step(self, g: GridSample) -> list[dict]:
        out: list[dict] = []
        now = g.t - self.t0
        human = self.human
        if not human.done:
            human.step(g._replace(t=now))
        self._last = g
        if human.reached_at is not None and not self._reach_reported:
            self._reach_reported = True
            self.ledger.human_reached(self.l, human.reached_at)
            out.append(self._event(human.reached_at, "human_reached", self.l))
        # robot events due by now, in time order
        while not self.complete and self.robot_until is not None and self.robot_until <= now + 1e-9:
            out.extend(self._robot_event(self.robot_until, g))
        if self.robot_state == "prepared" and self._reach_reported:
            out.extend(self._start_joint(max(self.ledger.prepared[self.l], self.ledger.reached[self.l])))
        return out

    def _robot_event(self, t: float, g: GridSample) -> list[dict]:
        d = self.durations
        if self.robot_state in ("sorting", "homing"):
            if self.robot_state == "homing":
                msgs = [self._event(t, "homing_ended", self.l - 1)]
            else:
                msgs = []
            return msgs + self._decide(t, g)
        if self.robot_state == "preparing":
            self.robot_state, self.robot_until = "prepared", None
            self.ledger.robot_prepared(self.l, t)
            msgs = [self._event(t, "robot_prepared", self.l)]
            if self._reach_reported:
                msgs += self._start_joint(max(t, self.ledger.reached[self.l]))
            return msgs
        if self.robot_state == "joint":
            l = self.l
            msgs = [self._event(t, "joint_ended", l)]
            self.human.next_action(t)
            self.l += 1
            self._reach_reported = False
            if self.l == N_JOINT_ACTIONS:
                self.complete, self.robot_until = True, None
                return msgs
            self.robot_state, self.robot_until = "homing", t + d.homing[l]
            return msgs
        raise AssertionError(self.robot_state)

    def _start_joint(self, t: float) -> list[dict]:
        l = self.l
        self.ledger.joint_started(l, t)
        self.robot_state = "joint"
        self.robot_until = t + self.durations.human[JOINT_HUMAN_INDEX[l]]
        return [self._event(t, "joint_started", l)]

    def _decide(self, t: float, g: GridSample) -> list[dict]:
        human = self.human
        elapsed = max(0.0, (g.t - self.t0) - (human.started_at or 0.0))
        phase = 1.0 if human.is_joint else human.phase
        obs = encode_observation(self.last_robot_action, human.human_action, elapsed, phase, self.use_phase)
        action = int(self.policy.act(obs, {"decision_count": self.decisions}))
        state = self.robot_state
        msg = {"schema_version": SCHEMA_VERSION, "type": "decision", "t": round(g.t, 6),
               "decision_time": round(self.t0 + t, 6), "sample_counter": int(g.sample_counter),
               "decision_index": self.decisions, "decision": "assist" if action == Decision.ASSIST else "continue",
               "action": action, "joint_action": _joint_name(self.l) if action == Decision.ASSIST else None,
               "policy": str(getattr(self.policy, "name", type(self.policy).__name__)),
               "observation": {"last_robot_action": int(self.last_robot_action),
                               "human_action": HUMAN_ACTIONS[human.human_action].name,
                               "human_action_index": int(human.human_action),
                               "elapsed_s": round(elapsed, 4), "phase": round(float(obs[-1]), 6)},
               "robot_state": state, "latency_ms": 0.0}
        self.decisions += 1
        d = self.durations
        if action == Decision.ASSIST:
            self.robot_state, self.robot_until = "preparing", t + d.prepare[self.l]
        else:
            if self.k >= len(d.robot_task):
                raise ValueError(f"live assist: more than {len(d.robot_task)} sorting moves; the human "
                                 "has not reached the end of the task")
            self.robot_state, self.robot_until = "sorting", t + d.robot_task[self.k]
            self.last_robot_action = d.robot_action(self.k)
            self.k += 1
        msg["latency_ms"] = round(max(0.0, (time.perf_counter_ns() - g.received_ns) / 1e6), 4)
        return [msg]

    def _event(self, t: float, event: str, l: int | None) -> dict:
        return {"schema_version": SCHEMA_VERSION, "type": "event", "t": round(self.t0 + t, 6), "event": event,
                "joint_action": _joint_name(l)}

    def summary(self, counters: dict | None = None) -> dict:
        """The last message: waits per joint action up to now, cost, decisions, receiver counters."""
        now = 0.0 if self._last is None else self._last.t - self.t0
        waits = {k: {kk: round(vv, 4) for kk, vv in v.items()} for k, v in self.ledger.waits(now).items()}
        cost = sum(w["robot_wait"] + self.ledger.lam * w["human_wait"] for w in waits.values())
        return {"schema_version": SCHEMA_VERSION, "type": "summary",
                "t": round(0.0 if self._last is None else self._last.t, 6), "complete": self.complete,
                "decisions": self.decisions, "waits": waits, "cost": round(cost, 4), "lam": self.ledger.lam,
                "policy": str(getattr(self.policy, "name", type(self.policy).__name__)), "seed": self.seed,
                "counters": dict(counters or {})}
