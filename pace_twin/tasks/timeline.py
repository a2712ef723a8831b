"""The collaboration's event timeline and its idle-time accounting (docs/methods.md section 3), pure Python.

Two pieces, usable on their own:

* :class:`WaitLedger` does the accounting from event times alone, so any simulator can use it (the
  abstract POMDP here, the physics twin by reporting events as they happen). Per joint action ``l`` it
  keeps the human's waiting interval ``[reached, joint start]`` and the robot's idle interval
  ``[prepared, joint start]`` (an interval is open until the joint action starts), and
  :meth:`WaitLedger.charge` returns the idle time inside any window ``[a, b]``: the reward of a POMDP
  transition is ``-(robot idle + lambda * human idle)`` over its window.
* :class:`Collaboration` drives the events from explicit durations (:class:`EpisodeDurations`): a
  deterministic function of the durations and the binary decisions, which is what the tests and the
  oracle use.

Time is in seconds from the moment the human starts its first action (``t = 0``); the robot is already
``robot_offset`` seconds into its first sorting move then, so its first decision comes at
``robot_task[0] - robot_offset``.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from pace_twin.tasks.chair_assembly import (
    HUMAN_ACTIONS,
    HUMAN_ONLY_ACTIONS,
    JOINT_HUMAN_INDEX,
    N_HUMAN_ACTIONS,
    N_JOINT_ACTIONS,
    joint_index,
)
from pace_twin.tasks.cube_sorting import N_ROBOT_TASK_ACTIONS
from pace_twin.tasks.durations import DurationModel
from pace_twin.tasks.records import Waits

__all__ = [
    "EpisodeDurations",
    "sample_episode_durations",
    "EpisodeDraw",
    "draw_episode",
    "WaitLedger",
    "Transition",
    "Collaboration",
    "JOINT_HUMAN_INDEX",
    "optimal_decisions",
]



@dataclass(frozen=True)
class EpisodeDurations:
    """Every duration of one episode, in seconds.

    Attributes:
        human: (N,) duration of each human action in task order; for a joint action, the duration of
            the joint action itself (human and robot together).
        prepare, homing: (L,) the robot's preparatory and homing action per joint action.
        robot_task: (K,) the k-th sorting move of the episode (k = 0 is the one running at t = 0); move k
            is robot-task action ``(first_robot_action + k) % M``.
        first_robot_action: index of the sorting move running when the human starts.
        robot_offset: how long that move has already run at t = 0, ``0 <= robot_offset < robot_task[0]``.
    """

    human: tuple[float, ...]
    prepare: tuple[float, ...]
    homing: tuple[float, ...]
    robot_task: tuple[float, ...]
    first_robot_action: int = 0
    robot_offset: float = 0.0

    def __post_init__(self) -> None:
        for name, n in (("human", N_HUMAN_ACTIONS), ("prepare", N_JOINT_ACTIONS), ("homing", N_JOINT_ACTIONS)):
            value = getattr(self, name)
            if len(value) != n:
                raise ValueError(f"EpisodeDurations.{name}: expected {n} durations, got {len(value)}")
        for name, value in (("human", self.human), ("prepare", self.prepare), ("homing", self.homing),
                            ("robot_task", self.robot_task)):
            if len(value) and not (math.isfinite(sum(value)) and min(value) > 0):
                raise ValueError(f"EpisodeDurations.{name}: expected finite durations > 0 s, got {value}")
        if len(self.robot_task) < 1:
            raise ValueError("EpisodeDurations.robot_task: expected at least one sorting move")
        if not 0 <= self.first_robot_action < N_ROBOT_TASK_ACTIONS:
            raise ValueError(f"EpisodeDurations.first_robot_action: expected 0..{N_ROBOT_TASK_ACTIONS - 1}, "
                             f"got {self.first_robot_action}")
        if not 0.0 <= self.robot_offset < self.robot_task[0]:
            raise ValueError(f"EpisodeDurations.robot_offset: expected 0 <= offset < robot_task[0] = "
                             f"{self.robot_task[0]}, got {self.robot_offset}")

    @property
    def first_decision(self) -> float:
        """Time of the robot's first decision (end of the running move), s."""
        return self.robot_task[0] - self.robot_offset

    def robot_action(self, k: int) -> int:
        """Robot-task action index of the k-th sorting move."""
        return (self.first_robot_action + k) % N_ROBOT_TASK_ACTIONS

    def human_only_before(self, l: int) -> float:
        """Total duration of the human-only actions between joint action ``l - 1`` (or the start) and ``l``."""
        start = 0 if l == 0 else JOINT_HUMAN_INDEX[l - 1] + 1
        return float(sum(self.human[start:JOINT_HUMAN_INDEX[l]]))

    def to_dict(self) -> dict[str, Any]:
        """Plain lists and numbers (JSON-ready); :meth:`from_dict` inverts it."""
        return {"human": list(self.human), "prepare": list(self.prepare), "homing": list(self.homing),
                "robot_task": list(self.robot_task), "first_robot_action": self.first_robot_action,
                "robot_offset": self.robot_offset}

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> "EpisodeDurations":
        fields: dict[str, Any] = {k: tuple(float(x) for x in v) if isinstance(v, list) else v for k, v in doc.items()}
        return cls(**fields)


def sample_episode_durations(model: DurationModel, rng: np.random.Generator, n_robot_moves: int) -> EpisodeDurations:
    """Draw one episode's durations (paper 2.4.3) in a fixed order from ``rng``.

    The first robot-task action is drawn with probability ``mu_i / sum_k mu_k``, its duration, the
    offset ``U(0, duration)``, then the human, joint, preparatory and homing durations, and last the
    ``n_robot_moves - 1`` further sorting moves (last, so that their count changes nothing else).
    Every duration is :meth:`DurationModel.sample`'s draw; those after the offset come from one vector
    ``rng.normal`` call, which gives the same numbers as one call each, in the same order.
    """
    plan = _draw_plan(model)
    first = min(bisect.bisect_right(plan.choice, rng.random()), len(plan.choice) - 1)
    first_duration = model.sample(model.robot_task[first], rng)
    offset = float(rng.uniform(0.0, first_duration))
    loc, scale = plan.rest(first, n_robot_moves)
    rest = np.maximum(_MIN_DURATION, rng.normal(loc, scale)).tolist()
    n_human = N_HUMAN_ACTIONS
    return EpisodeDurations(tuple(rest[:n_human]), tuple(rest[n_human:n_human + N_JOINT_ACTIONS]),
                            tuple(rest[n_human + N_JOINT_ACTIONS:_N_FIXED]), (first_duration, *rest[_N_FIXED:]),
                            first, min(offset, first_duration * (1 - 1e-12)))


#: The shortest duration a draw gives, s (:meth:`DurationModel.sample`'s ``minimum``).
_MIN_DURATION = 0.5
#: Durations drawn after the offset and before the further sorting moves: human (and joint), prepare, homing.
_N_FIXED = N_HUMAN_ACTIONS + 2 * N_JOINT_ACTIONS


class _DrawPlan:
    """A duration model's Gaussians in the order :func:`sample_episode_durations` draws them, as arrays.

    ``choice``: cumulative probabilities of the first robot-task action (as ``np.cumsum(mu / sum(mu))``);
    :meth:`rest` the means and standard deviations (s) of the draws after the offset, per first action
    and number of sorting moves.
    """

    def __init__(self, robot_task: tuple[tuple[float, ...], ...], fixed: tuple[tuple[float, ...], ...]):
        means = np.array([g[0] for g in robot_task], dtype=np.float64)
        self._means, self._stds = means, np.array([g[1] for g in robot_task], dtype=np.float64)
        self.choice = np.cumsum(means / means.sum()).tolist()
        self._fixed = np.array(fixed, dtype=np.float64).reshape(len(fixed), 2)
        self._rest: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def rest(self, first: int, n_robot_moves: int) -> tuple[np.ndarray, np.ndarray]:
        key = (first, n_robot_moves)
        arrays = self._rest.get(key)
        if arrays is None:
            k = (first + np.arange(1, max(1, n_robot_moves))) % len(self._means)
            k = k[: max(0, n_robot_moves - 1)]
            arrays = (np.concatenate([self._fixed[:, 0], self._means[k]]),
                      np.concatenate([self._fixed[:, 1], self._stds[k]]))
            for a in arrays:
                a.setflags(write=False)
            self._rest[key] = arrays
        return arrays


#: Per human action in task order, its joint action's index ``l`` (its duration is ``model.joint[l]``) or None
#: (a human-only action: ``model.human[name]``), with its name.
_HUMAN_DRAWS = tuple((joint_index(a.index), a.name) for a in HUMAN_ACTIONS)


def _draw_plan(model: DurationModel) -> _DrawPlan:
    """The model's :class:`_DrawPlan`, made once per distinct set of Gaussians (keyed by their values, so a
    model changed in place gets a new one)."""
    fixed = tuple(tuple(model.human[name] if l is None else model.joint[l]) for l, name in _HUMAN_DRAWS) + \
        tuple(map(tuple, model.prepare)) + tuple(map(tuple, model.homing))
    key = (tuple(map(tuple, model.robot_task)), fixed)
    plan = _DRAW_PLANS.get(key)
    if plan is None:
        if len(_DRAW_PLANS) >= 64:
            _DRAW_PLANS.clear()
        plan = _DRAW_PLANS[key] = _DrawPlan(*key)
    return plan


_DRAW_PLANS: dict[tuple[tuple[tuple[float, ...], ...], ...], _DrawPlan] = {}


#: The index in :data:`HUMAN_ACTIONS` of each human-only action, by id.
HUMAN_ONLY_INDEX = {a.name: a.index for a in HUMAN_ACTIONS if not a.is_joint}


class EpisodeDraw(NamedTuple):
    """What one episode's seed decides about the world: the draws of ``PaceAssembly-v0.reset(seed=...)``.

    Attributes:
        episode_seed: the int drawn from the reset's generator that seeds everything else.
        demonstrations: ``{action: index}`` per human-only action, an index into the replay split's list
            (``Dataset.split(action, split)``).
        durations: the episode's :class:`EpisodeDurations`.
    """

    episode_seed: int
    demonstrations: dict[str, int]
    durations: EpisodeDurations

    def human_duration(self, action: str) -> float:
        """The sampled duration (s) of the human-only ``action``: what its demonstration is warped to."""
        if action not in HUMAN_ONLY_ACTIONS:
            raise ValueError(f"human_duration: action must be one of {', '.join(HUMAN_ONLY_ACTIONS)}, got {action!r}")
        return float(self.durations.human[HUMAN_ONLY_INDEX[action]])


def draw_episode(seed: int | np.random.Generator, model: DurationModel, n_demos: Mapping[str, int],
                 n_robot_moves: int) -> EpisodeDraw:
    """The episode of ``seed``: the same draws, in the same order, as ``PaceAssembly-v0.reset(seed=seed)``.

    Args:
        seed: an int >= 0, turned into a generator exactly as Gymnasium's ``Env.reset(seed=seed)`` does
            (``gymnasium.utils.seeding.np_random``); or that generator itself (the POMDP passes its
            ``self.np_random``, which also covers seedless resets).
        model: the duration model (the POMDP's default is ``pace_twin.data.durations.default_durations``
            of its split: pass the same to match it).
        n_demos: ``{action: number of demonstrations}`` in the replay split, per human-only action.
        n_robot_moves: how many sorting moves to draw (the POMDP draws ``max_decisions + 1``); drawn last,
            so their count changes no other draw.

    Order of the draws: ``episode_seed`` from the reset's generator; from ``default_rng(episode_seed)`` one
    demonstration index per human-only action (task order), then :func:`sample_episode_durations`.

    The physics twin on seed ``s`` calls ``draw_episode(s, model, n_demos, n_robot_moves)`` with the
    POMDP's model (``pace_twin.data.durations.default_durations(dataset, split)``) and ``n_demos`` of its
    replay split, then replays ``dataset.episode_trajectories(draw, split)``: for each human-only action
    demonstration ``draw.demonstrations[action]`` of the split time-warped (``Trajectory.warped``) to
    ``draw.human_duration(action)``, so the twin and the POMDP face the same human timings on the same
    seed; ``--unstretched`` (``episode_trajectories(..., unstretched=True)``) replays the demonstrations at
    their recorded durations (the durations are still drawn, so nothing else changes).
    """
    if isinstance(seed, np.random.Generator):
        np_random = seed
    else:
        from gymnasium.utils import seeding  # the generator Gymnasium's reset(seed=...) makes

        np_random, _ = seeding.np_random(seed)
    missing = [a for a in HUMAN_ONLY_ACTIONS if a not in n_demos]
    if missing:
        raise ValueError(f"draw_episode: n_demos lacks action(s) {', '.join(missing)}")
    for action in HUMAN_ONLY_ACTIONS:
        n = n_demos[action]
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"draw_episode: n_demos[{action!r}] must be an integer >= 1, got {n!r}")
    return _draw_episode(np_random, model, n_demos, n_robot_moves)


def _draw_episode(np_random: np.random.Generator, model: DurationModel, n_demos: Mapping[str, int],
                  n_robot_moves: int) -> EpisodeDraw:
    """:func:`draw_episode` from a generator and a checked ``n_demos`` (the POMDP checks it once, at
    construction, not at every reset)."""
    episode_seed = int(np_random.integers(0, 2**63 - 1))
    rng = np.random.default_rng(episode_seed)
    # a fixed number of draws first (the demonstrations), then the durations (their count last)
    demonstrations = {a: int(rng.integers(n_demos[a])) for a in HUMAN_ONLY_ACTIONS}
    return EpisodeDraw(episode_seed, demonstrations, sample_episode_durations(model, rng, n_robot_moves))


class WaitLedger:
    """Idle-time accounting of one episode from event times (s since the human's start).

    Report, per joint action ``l``, when the human reached it (:meth:`human_reached`), when the robot was
    prepared (:meth:`robot_prepared`) and when the joint action started (:meth:`joint_started`). Human
    wait of ``l`` = start - reached; robot wait = start - prepared. Until the start is known the intervals
    are open and count up to the time asked about.
    """

    def __init__(self, n_joint: int = N_JOINT_ACTIONS, lam: float = 3.0):
        if not lam > 0:
            raise ValueError(f"lam: expected a weight > 0, got {lam}")
        self.lam = float(lam)
        self.names = tuple(f"A{l + 1}" for l in range(n_joint))
        self.reached: list[float | None] = [None] * n_joint
        self.prepared: list[float | None] = [None] * n_joint
        self.started: list[float | None] = [None] * n_joint

    def human_reached(self, l: int, t: float) -> None:
        self.reached[l] = float(t)

    def robot_prepared(self, l: int, t: float) -> None:
        self.prepared[l] = float(t)

    def joint_started(self, l: int, t: float) -> None:
        if self.reached[l] is None or self.prepared[l] is None:
            raise ValueError(f"joint action {l}: cannot start before the human reached it and the robot prepared")
        self.started[l] = float(t)

    def charge(self, a: float, b: float) -> tuple[float, float]:
        """(robot idle, human idle) in seconds inside the window ``[a, b]``."""
        # per joint action, the length of [a, b] ∩ [p, s] (robot) and [a, b] ∩ [h, s] (human): 0 while p (h) is
        # None (the interval has not begun), up to b while s is None (open); summed in joint-action order
        robot = human = 0.0
        for p, h, s in zip(self.prepared, self.reached, self.started):
            end = b if s is None else min(b, s)
            if p is not None:
                robot += max(0.0, end - max(a, p))
            if h is not None:
                human += max(0.0, end - max(a, h))
        return robot, human

    def cost(self, a: float, b: float) -> float:
        """``robot idle + lam * human idle`` inside ``[a, b]``."""
        robot, human = self.charge(a, b)
        return robot + self.lam * human

    def waits(self, t: float) -> Waits:
        """Running totals up to time ``t``: ``{"A1": {"human_wait": s, "robot_wait": s}, ...}``."""
        waits: Waits = {}
        for name, h, p, s in zip(self.names, self.reached, self.prepared, self.started):  # as charge(0, t), per l
            end = t if s is None else min(t, s)
            waits[name] = {"human_wait": 0.0 if h is None else max(0.0, end - max(0.0, h)),
                           "robot_wait": 0.0 if p is None else max(0.0, end - max(0.0, p))}
        return waits


class Transition(NamedTuple):
    """One decision's outcome: window ``[start, end]`` s, idle inside it, and whether the episode ended."""

    start: float
    end: float
    robot_idle: float
    human_idle: float
    reward: float
    terminated: bool


class Collaboration:
    """The POMDP's dynamics driven by explicit durations (docs/methods.md section 3, worked timeline).

    The state between decisions: time ``t`` of the current decision, the next joint action ``l``, the
    number ``k`` of sorting moves started so far, and the time ``reach`` at which the human reaches joint
    action ``l`` (known from the durations). :meth:`decide` applies 0 (one more sorting move) or 1
    (prepare, joint action, homing) and returns the :class:`Transition`. Idle before the first decision
    (a human reaching a joint action during the initial move) is charged to the first transition, so an
    episode's return is exactly ``-(total robot wait + lam * total human wait)``.
    """

    def __init__(self, durations: EpisodeDurations, lam: float = 3.0, max_decisions: int | None = None):
        self.durations = durations
        self.ledger = WaitLedger(N_JOINT_ACTIONS, lam)
        self.max_decisions = max_decisions
        self.t = durations.first_decision
        self.k = 1
        self.l = 0
        self.decision_count = 0
        self.done = False
        self.last_robot_action = durations.first_robot_action
        self._segment_start = 0.0  # when the human started the actions leading to joint action l
        self._charged_until = 0.0
        self._joint_end = 0.0
        self.reach = self._segment_start + durations.human_only_before(0)
        self.ledger.human_reached(0, self.reach)

    @property
    def lam(self) -> float:
        return self.ledger.lam

    @property
    def truncated(self) -> bool:
        return (not self.done and self.max_decisions is not None
                and self.decision_count >= self.max_decisions)

    def human_state(self, t: float | None = None) -> tuple[int, float, float | None]:
        """(current human action index, elapsed time in it (s), its true end time or None) at time ``t``.

        Between joint actions the human runs the human-only actions back to back from the end of the
        previous joint action; once it reaches joint action ``l`` it waits there (end unknown: None).
        """
        t = self.t if t is None else t
        if self.done:
            j = JOINT_HUMAN_INDEX[-1]
            return j, 0.0, self._joint_end
        start = self._segment_start
        first = 0 if self.l == 0 else JOINT_HUMAN_INDEX[self.l - 1] + 1
        for j in range(first, JOINT_HUMAN_INDEX[self.l]):
            end = start + self.durations.human[j]
            if t < end:
                return j, t - start, end
            start = end
        return JOINT_HUMAN_INDEX[self.l], t - start, None

    def decide(self, action: int) -> Transition:
        """Apply decision ``action`` (0 continue, 1 assist) at the current decision point."""
        if self.done:
            raise ValueError("Collaboration.decide: the episode is over (the last joint action is done)")
        if action not in (0, 1):
            raise ValueError(f"action: expected 0 (continue) or 1 (assist), got {action!r}")
        d = self.durations
        start = self.t
        terminated = False
        if action == 0:
            if self.k >= len(d.robot_task):
                raise ValueError(f"EpisodeDurations.robot_task: only {len(d.robot_task)} sorting moves sampled; "
                                 "sample more (n_robot_moves) or cap the episode (max_decisions)")
            end = start + d.robot_task[self.k]
            self.last_robot_action = d.robot_action(self.k)
            self.k += 1
        else:
            l = self.l
            prepared = start + d.prepare[l]
            joint_start = max(prepared, self.reach)
            self.ledger.robot_prepared(l, prepared)
            self.ledger.joint_started(l, joint_start)
            joint_end = joint_start + d.human[JOINT_HUMAN_INDEX[l]]
            self._joint_end = joint_end
            if l == N_JOINT_ACTIONS - 1:
                end = joint_end
                terminated = True
                self.done = True
            else:
                end = joint_end + d.homing[l]
                self.l = l + 1
                self._segment_start = joint_end
                self.reach = joint_end + d.human_only_before(self.l)
                self.ledger.human_reached(self.l, self.reach)
        # charge the window since the last charge (the first transition also carries [0, first decision])
        robot_idle, human_idle = self.ledger.charge(self._charged_until, end)
        self._charged_until = end
        self.t = end
        self.decision_count += 1
        reward = -(robot_idle + self.lam * human_idle)
        return Transition(start, end, robot_idle, human_idle, reward, terminated)

    def waits(self) -> Waits:
        """Running totals per joint action up to the current time."""
        return self.ledger.waits(self.t)


def optimal_decisions(durations: EpisodeDurations, lam: float = 3.0) -> tuple[list[int], float]:
    """The hindsight-optimal decision sequence of an episode and its cost (the oracle's lower bound).

    Every decision sequence is "``n_l`` more sorting moves, then assist joint action ``l``" for l = 1..L,
    with cost ``sum_l (start_l - prepared_l) + lam * (start_l - reached_l)``. Branch and bound over
    ``n_l``: the partial cost is a lower bound of the total (costs are >= 0), and once the robot's
    decision time passes the human's arrival each further move adds at least ``lam`` times its duration,
    so the search stops exactly. Returns (decisions as 0/1 in order, cost); ties go to fewer moves.
    """
    d = durations
    best_cost = math.inf
    best_plan: list[int] = []
    plan: list[int] = []

    def search(l: int, t: float, k: int, reach: float, cost: float) -> None:
        nonlocal best_cost, best_plan
        n = 0
        while True:
            prepared = t + d.prepare[l]
            start = max(prepared, reach)
            here = cost + (start - prepared) + lam * (start - reach)
            if t >= reach and here >= best_cost:
                return  # from here on every option of joint action l costs more than the best so far
            if here < best_cost:
                joint_end = start + d.human[JOINT_HUMAN_INDEX[l]]
                plan.extend([0] * n + [1])
                if l == N_JOINT_ACTIONS - 1:
                    best_cost, best_plan = here, list(plan)
                else:
                    search(l + 1, joint_end + d.homing[l], k, joint_end + d.human_only_before(l + 1), here)
                del plan[len(plan) - n - 1:]
            if k >= len(d.robot_task):
                return
            t += d.robot_task[k]
            k += 1
            n += 1

    search(0, d.first_decision, 1, d.human_only_before(0), 0.0)
    return best_plan, best_cost
