"""Typed records of the collaboration: what a step reports, what an action was, what an episode came to.

They are :class:`~typing.TypedDict` s, so each is a plain ``dict`` at run time (Gymnasium's ``info`` must be
one, and the records go to JSON as they are) while a type checker and the reader see every key:

* :class:`StepInfo`: the ``info`` of ``reset`` and ``step`` in both environments (the abstract
  ``PaceAssembly-v0`` and the physics ``PaceTwin-v0``) and of the twin at a decision point.
* :class:`JointWaits`: one joint action's running human and robot waits (s), the values of
  ``info["waits"]`` and of the summaries' ``waits``, keyed by joint action id (``"A1"`` ..).
* :class:`ActionRecord`: one action the twin carried out (a human action, a robot move or homing, a joint
  action), an entry of the twin summary's ``actions``, its :class:`ActionKind` in ``kind``;
  :class:`EventRecord`, :class:`GraspRecord` likewise.
* :class:`EpisodeRecord`: one policy's episode on one seed in evaluation (a row of ``episodes.csv``).
* :class:`TwinEpisodeSummary`: one episode in the twin (what ``pace-twin twin run --json`` writes).

Times are seconds from the moment the human starts its first action; waits and costs are seconds.
"""

# No ``from __future__ import annotations`` here: TypedDict reads NotRequired[...] from evaluated annotations
# (on Python 3.11 string annotations would make every key required).
from enum import StrEnum
from typing import Any, Literal, NotRequired, TypedDict

__all__ = ["JointWaits", "Waits", "StepInfo", "Actor", "ActionKind", "ActionRecord", "EventRecord", "GraspRecord",
           "EpisodeRecord", "TwinEpisodeSummary"]


class JointWaits(TypedDict):
    """One joint action's running waits (s): the human waiting for the robot, the robot idle, prepared."""

    human_wait: float
    robot_wait: float


#: Per joint action id (``"A1"``, ``"A2"``, ``"A3"``), its :class:`JointWaits`.
Waits = dict[str, JointWaits]


class StepInfo(TypedDict):
    """The ``info`` dict of a decision point (``reset`` and every ``step``).

    Always present: ``waits`` (running, per joint action id), ``time`` (s), ``human_action`` (index into
    :data:`~pace_twin.tasks.chair_assembly.HUMAN_ACTIONS`), ``human_action_end`` (true end of the current
    human action, s; None while the human waits at a joint action), ``elapsed`` (s into the current human
    action), ``phase`` (the estimate, in [0, 1]; 0 for a policy without phase), ``phase_true`` (elapsed /
    true duration), ``decision_count``, ``joint_action`` (index of the next joint action), ``cost`` (running
    total).

    After a step: ``robot_idle`` and ``human_idle`` (s idle in that transition). At reset: ``timeline`` (the
    episode's durations, :meth:`~pace_twin.tasks.timeline.EpisodeDurations.to_dict`), ``demonstrations``
    (which demonstration each human-only action replays) and ``episode_seed``. The physics twin adds
    ``cubes_sorted``, ``robot_state`` (what the robot does, in words) and ``end_reason`` (why the episode
    ended: ``"assembly done"``, a lost or unreachable part, a watchdog; None while it runs).
    """

    waits: Waits
    time: float
    human_action: int
    human_action_end: float | None
    elapsed: float
    phase: float
    phase_true: float
    decision_count: int
    joint_action: int
    cost: float
    robot_idle: NotRequired[float]
    human_idle: NotRequired[float]
    timeline: NotRequired[dict[str, Any]]
    demonstrations: NotRequired[dict[str, Any]]
    episode_seed: NotRequired[int]
    cubes_sorted: NotRequired[int]
    robot_state: NotRequired[str]
    end_reason: NotRequired[str | None]


#: Who carried out an action: the human alone, the robot alone (sorting moves, homing), or both.
Actor = Literal["human", "robot", "joint"]


class ActionKind(StrEnum):
    """What kind of action a record is (its ``kind``, the value in words): a human-only action, one of the
    robot's sorting moves, its preparatory action or homing for a joint action, or a joint action."""

    HUMAN = "human"
    SORT = "sort"
    PREPARE = "prepare"
    HOMING = "homing"
    JOINT = "joint"

    @property
    def actor(self) -> Actor:
        """Who carries out an action of this kind: the human, the robot or both (``"joint"``)."""
        return "human" if self == ActionKind.HUMAN else "joint" if self == ActionKind.JOINT else "robot"


class ActionRecord(TypedDict):
    """One action carried out: who, which (the action's name), its ``start`` and ``end`` (s), ``duration``
    and ``kind`` (an :class:`ActionKind`'s value).

    A joint action adds its ``id`` (``"A1"`` ..); a robot sorting move its ``cube`` and whether it
    ``landed`` in its bin; a robot action of the physics twin the grasp ``retries`` it took.
    """

    actor: Actor
    action: str
    start: float
    end: float
    duration: float
    id: NotRequired[str]
    cube: NotRequired[str]
    landed: NotRequired[bool]
    retries: NotRequired[int]
    kind: str


class EventRecord(TypedDict):
    """A timeline event (``time`` s, what happened in words)."""

    time: float
    event: str


class GraspRecord(TypedDict):
    """A grasp the robot attempted: ``time`` (s), the ``object``, whether it was ``held``."""

    time: float
    object: str
    held: bool


#: One policy's episode on one seed, as :func:`pace_twin.policies.evaluate` records it: the policy's name,
#: the seed, its cost, decisions, the episode's end time (s), whether it was truncated, and per joint action
#: id its waits.
EpisodeRecord = TypedDict("EpisodeRecord", {
    "policy": str,
    "seed": int,
    "cost": float,
    "decisions": int,
    "time": float,
    "truncated": bool,
    "A1": JointWaits,
    "A2": JointWaits,
    "A3": JointWaits,
})


class TwinEpisodeSummary(TypedDict):
    """One episode of a policy in the physics twin, to its end (``pace-twin twin run --json``).

    ``sim_time_s`` is the human's time at the end (s), ``wall_time_s`` what it took, ``real_time_factor``
    simulated over wall time (None before any wall time passed); ``waits`` and ``cost`` as in
    :class:`StepInfo`; ``actions``, ``events`` and ``grasps`` in time order; ``ik_residuals`` the inverse
    kinematics' residuals per goal; ``robot_offset_s`` how far the robot was into its first move when the
    human started. ``end_reason`` why the episode ended (None: cut off by ``max_decisions``, then
    ``"truncated: ..."``); ``retries`` the robot's grasp retries; ``feeder_drops`` (time, cube, slot) of
    every cube the feeder dropped into the tray; ``robot_durations`` the spread (n, mean, std, min, max,
    s) of the robot's action durations per kind; ``faults`` the injected faults; ``handover_point`` (m);
    ``safety`` the separation monitor's figures (``min_separation_m``, ``time_below_protective_s``,
    ``protective_stops``, ``robot_human_contacts``); ``sensor`` the hand sensor's error model;
    ``human_timings`` warped or unstretched; ``body_clamped`` hand targets beyond the arm's reach.
    """

    policy: str
    seed: int
    split: str
    estimator: str | None
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float | None
    done: bool
    truncated: bool
    cubes_sorted: int
    cubes_missed: int
    joint_actions_done: int
    decisions: int
    waits: Waits
    cost: float
    lam: float
    actions: list[ActionRecord]
    events: list[EventRecord]
    grasps: list[GraspRecord]
    timeline: dict[str, Any]
    ik_residuals: dict[str, Any]
    physics_step_s: float
    robot_offset_s: float
    pace_twin_version: str
    cubes_per_colour: int
    end_reason: str | None
    retries: int
    feeder_drops: list[dict[str, Any]]
    robot_durations: dict[str, dict[str, float]]
    faults: dict[str, float]
    handover_point: list[float]
    safety: dict[str, float]
    sensor: dict[str, Any]
    human_timings: str
    body_clamped: int
