"""Task definitions: the chair assembly (human), cube sorting (robot), durations, workcell geometry."""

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
]
