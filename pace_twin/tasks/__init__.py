"""The domain model every layer may import.

The chair assembly (human) and cube sorting (robot) actions, the duration model, the workcell geometry, the
collaboration timeline with its wait accounting (:mod:`~pace_twin.tasks.timeline`) and the policy's
observation and decision (:mod:`~pace_twin.tasks.observation`), and the typed records of a step, an action and
an episode (:mod:`~pace_twin.tasks.records`).
"""

from pace_twin.tasks import workcell
from pace_twin.tasks.chair_assembly import (
    HUMAN_ACTIONS,
    HUMAN_ONLY_ACTIONS,
    JOINT_ACTIONS,
    N_HUMAN_ACTIONS,
    N_JOINT_ACTIONS,
    HumanAction,
    JointAction,
    check_action,
    joint_index,
)
from pace_twin.tasks.cube_sorting import N_ROBOT_TASK_ACTIONS, ROBOT_TASK_ACTIONS, RobotTaskAction
from pace_twin.tasks.durations import DurationModel
from pace_twin.tasks.observation import Decision, decision, encode_observation
from pace_twin.tasks.records import (
    ActionKind,
    ActionRecord,
    EpisodeRecord,
    EventRecord,
    GraspRecord,
    JointWaits,
    StepInfo,
    TwinEpisodeSummary,
    Waits,
)
from pace_twin.tasks.timeline import (
    JOINT_HUMAN_INDEX,
    Collaboration,
    EpisodeDraw,
    EpisodeDurations,
    Transition,
    WaitLedger,
    draw_episode,
    optimal_decisions,
    sample_episode_durations,
)

__all__ = [
    "workcell",
    "HUMAN_ACTIONS",
    "HUMAN_ONLY_ACTIONS",
    "JOINT_ACTIONS",
    "N_HUMAN_ACTIONS",
    "N_JOINT_ACTIONS",
    "HumanAction",
    "JointAction",
    "check_action",
    "joint_index",
    "N_ROBOT_TASK_ACTIONS",
    "ROBOT_TASK_ACTIONS",
    "RobotTaskAction",
    "DurationModel",
    "Decision",
    "decision",
    "encode_observation",
    "StepInfo",
    "JointWaits",
    "Waits",
    "ActionKind",
    "ActionRecord",
    "EventRecord",
    "GraspRecord",
    "EpisodeRecord",
    "TwinEpisodeSummary",
    "JOINT_HUMAN_INDEX",
    "Collaboration",
    "EpisodeDraw",
    "EpisodeDurations",
    "Transition",
    "WaitLedger",
    "draw_episode",
    "optimal_decisions",
    "sample_episode_durations",
]
