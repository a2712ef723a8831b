"""The robot's own task: sorting coloured cubes into the bin of their colour, forever.

M = 4 robot-task actions ``a^R_1..a^R_4``: "sort a red / green / blue / yellow cube" (pick it from the
tray, drop it into its bin; the twin recycles sorted cubes to the tray). Each move lasts about 8 s
(docs/workcell.md); the far bins take a little longer. The twin measures these (``pace-twin twin
fit-durations``).
"""

from __future__ import annotations

from dataclasses import dataclass

from pace_twin.tasks.workcell import CUBE_COLOURS

__all__ = ["RobotTaskAction", "ROBOT_TASK_ACTIONS", "N_ROBOT_TASK_ACTIONS"]


@dataclass(frozen=True)
class RobotTaskAction:
    index: int
    name: str
    colour: str
    duration: tuple[float, float]  # (mean, std) s


_MEANS = {"red": 7.8, "green": 8.2, "blue": 7.8, "yellow": 8.2}

ROBOT_TASK_ACTIONS = tuple(
    RobotTaskAction(k, f"sort_{colour}", colour, (_MEANS[colour], 0.4)) for k, colour in enumerate(CUBE_COLOURS)
)
N_ROBOT_TASK_ACTIONS = len(ROBOT_TASK_ACTIONS)
