"""The human task: assembling the IKEA Ivar chair (paper Section 3.2), N = 6 human actions, L = 3 joint.

Human-only action ids (``rail_placing``, ``screw_placing``, ``screwing``) are used everywhere: files,
commands, tables. Joint actions need the robot: it first runs a preparatory action (fetch the part or the
key), then the joint action with the human, then a homing action back to its own task.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "HumanAction",
    "JointAction",
    "HUMAN_ACTIONS",
    "HUMAN_ONLY_ACTIONS",
    "JOINT_ACTIONS",
    "N_HUMAN_ACTIONS",
    "N_JOINT_ACTIONS",
    "JOINT_IDS",
    "JOINT_HUMAN_INDEX",
    "joint_index",
    "check_action",
]


@dataclass(frozen=True)
class JointAction:
    """A joint action ``a^J_l`` with its robot-side preparatory and homing actions.

    Durations are Gaussian (mean, std) in seconds. Preparation means are the paper's (docs/workcell.md: 11, 8,
    9 s); joint and homing durations are this project's estimates until the twin measures them
    (``pace-twin twin fit-durations``).
    """

    id: str  # "A1", "A2", "A3": the paper's column names
    name: str
    description: str
    prepare: tuple[float, float]
    joint: tuple[float, float]
    homing: tuple[float, float]


@dataclass(frozen=True)
class HumanAction:
    """One of the human's N actions, in order; ``joint`` is set for the L joint actions."""

    index: int
    name: str
    description: str
    duration: tuple[float, float] | None  # (mean, std) s for human-only actions (docs/workcell.md)
    joint: JointAction | None = None

    @property
    def is_joint(self) -> bool:
        return self.joint is not None


JOINT_ACTIONS = (
    JointAction("A1", "co_transport", "co-transport of the chair's left side",
                prepare=(11.0, 1.0), joint=(10.0, 1.0), homing=(5.0, 0.5)),
    JointAction("A2", "key_handover_1", "hand over the first Allen key",
                prepare=(8.0, 0.8), joint=(3.0, 0.4), homing=(4.0, 0.4)),
    JointAction("A3", "key_handover_2", "hand over the second Allen key",
                prepare=(9.0, 0.9), joint=(3.0, 0.4), homing=(4.0, 0.4)),
)

HUMAN_ACTIONS = (
    HumanAction(0, "rail_placing", "place the four rails into the right side", (22.0, 2.5)),
    HumanAction(1, JOINT_ACTIONS[0].name, JOINT_ACTIONS[0].description, None, JOINT_ACTIONS[0]),
    HumanAction(2, "screw_placing", "adjust the chair side, then place the three screws", (18.0, 2.0)),
    HumanAction(3, JOINT_ACTIONS[1].name, JOINT_ACTIONS[1].description, None, JOINT_ACTIONS[1]),
    HumanAction(4, "screwing", "drive two screws with the Allen key", (40.0, 4.5)),
    HumanAction(5, JOINT_ACTIONS[2].name, JOINT_ACTIONS[2].description, None, JOINT_ACTIONS[2]),
)

#: The human-only actions, in task order: the ids of the demonstration data.
HUMAN_ONLY_ACTIONS = tuple(a.name for a in HUMAN_ACTIONS if not a.is_joint)
N_HUMAN_ACTIONS = len(HUMAN_ACTIONS)
N_JOINT_ACTIONS = len(JOINT_ACTIONS)
#: The joint actions' ids ("A1", "A2", "A3"), in task order.
JOINT_IDS = tuple(j.id for j in JOINT_ACTIONS)
#: The index in :data:`HUMAN_ACTIONS` of each joint action, in task order.
JOINT_HUMAN_INDEX = tuple(a.index for a in HUMAN_ACTIONS if a.is_joint)


def joint_index(human_index: int) -> int | None:
    """``l`` such that ``alpha(l) == human_index``, or None for a human-only action."""
    action = HUMAN_ACTIONS[human_index]
    return None if action.joint is None else JOINT_ACTIONS.index(action.joint)


def check_action(name: str, *, where: str = "action") -> str:
    """Return ``name`` if it is a human-only action id, else raise a ValueError naming the choices."""
    if name not in HUMAN_ONLY_ACTIONS:
        raise ValueError(f"{where}: unknown action {name!r}; expected one of {', '.join(HUMAN_ONLY_ACTIONS)}")
    return name


# The paper's structural constraints: the last human action is joint, no two consecutive are joint.
assert HUMAN_ACTIONS[-1].is_joint
assert not any(a.is_joint and b.is_joint for a, b in zip(HUMAN_ACTIONS, HUMAN_ACTIONS[1:]))
