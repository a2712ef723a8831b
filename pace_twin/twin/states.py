"""The states of the twin's robot and human (:class:`pace_twin.twin.runner.Twin`), as enums.

The values are the words the episode's ``info["robot_state"]`` and the HUD show.
"""

from __future__ import annotations

from enum import Enum

__all__ = ["RobotState", "HumanState", "JointStage"]


class RobotState(Enum):
    """What the Panda is doing."""

    SORTING = "sorting"  #: a sorting move (pick a cube, drop it into its bin, back home)
    IDLE = "idle"  #: at home, waiting for the policy's decision
    PREPARING = "preparing"  #: the preparatory action of the next joint action
    PREPARED = "prepared"  #: prepared, waiting for the human to reach the joint action
    JOINT = "joint"  #: the joint action with the human
    HOMING = "homing"  #: back home after a joint action
    DONE = "done"  #: the last joint action is over


class HumanState(Enum):
    """What the (replayed) human is doing."""

    PENDING = "pending"  #: before episode time 0
    REPLAY = "replay"  #: a human-only action, replaying a demonstration
    REACHING = "reaching"  #: its part done, the hand on the way to the joint action's hand-over point
    WAITING = "waiting"  #: the hand at the hand-over point, waiting for the robot
    JOINT = "joint"  #: the joint action with the robot
    DONE = "done"  #: the assembly is done


class JointStage(Enum):
    """Where the human's hand is in a joint action (:class:`HumanState` ``JOINT``)."""

    WITH_ROBOT = "with the robot"  #: following the side down, or taking the key, until the robot lets go
    PULLING_BACK = "pulling back"  #: the key in hand, back to where it waited, clear of the gripper
    WAITING_CLEAR = "waiting for the arm"  #: until the robot has withdrawn from the hand-over point
    MOVING_ON = "moving on"  #: to the start of its next action (or its rest)
    DONE = "done"  #: there: the joint action ends
