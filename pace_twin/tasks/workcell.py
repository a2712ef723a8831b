"""Workcell geometry: the one source of truth for where things are.

The synthetic hand motions (``pace_twin.data``) reach for the rail slots, screw heads and key positions
defined here, and the MuJoCo scene (``pace_twin.twin``) places its tables, cubes, bins and chair parts from
the same numbers, so a replayed hand visibly does its work at the right spots.

Frame: the workcell frame, metres, z up, origin on the floor below the robot base. The robot stands on a
pedestal whose top is level with the tables; the sorting table is in front of it (+x), the warehouse table
to its left (+y), the assembly table to its right (-y), where the human works, facing +y.

Chair dimensions are the IKEA Ivar chair's (docs/workcell.md): W 0.39, D 0.50, H 0.88, seat height 0.45. The chair
is assembled lying on its right side (a choice of this project; docs/workcell.md puts every part but the right side
on the warehouse table, here the parts the human handles alone, rails and screws, wait on a tray at the
assembly table's far end, within the human's reach, and the robot fetches the left side and the keys from
the warehouse table): the right side lies flat on the assembly table, the four rails are
pushed vertically into its magnet seats, the left side is laid on top of them (co-transport), the screws go
into the left side's top face and are driven with an Allen key.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Box",
    "TABLE_HEIGHT",
    "ROBOT_BASE",
    "PEDESTAL",
    "SORTING_TABLE",
    "WAREHOUSE_TABLE",
    "ASSEMBLY_TABLE",
    "TABLES",
    "BUTTON",
    "HAND_UP",
    "CUBE_SIZE",
    "CUBE_COLOURS",
    "CUBE_RGBA",
    "CUBE_SPAWN_CENTRE",
    "CUBE_SPAWN_HALF_EXTENT",
    "BINS",
    "BIN_SIZE",
    "ChairDims",
    "CHAIR",
    "RIGHT_SIDE_ORIGIN",
    "LEFT_SIDE_START",
    "LEFT_SIDE_SEAT",
    "RAIL_LENGTH",
    "RAIL_SECTION",
    "RAIL_SLOTS",
    "RAIL_STARTS",
    "SCREW_HOLES",
    "SCREW_STARTS",
    "ALLEN_KEY_STARTS",
    "HANDOVER_POINT",
    "HUMAN_REST",
    "HUMAN_STANCE",
]


@dataclass(frozen=True)
class Box:
    """An axis-aligned box: ``centre`` (3,) and full ``size`` (3,) in metres."""

    name: str
    centre: tuple[float, float, float]
    size: tuple[float, float, float]

    @property
    def top(self) -> float:
        """Height of the top face (m)."""
        return self.centre[2] + self.size[2] / 2

    @property
    def half_size(self) -> np.ndarray:
        return np.asarray(self.size, dtype=float) / 2


TABLE_HEIGHT = 0.75

#: Panda base (link0 origin) on top of its pedestal, m.
ROBOT_BASE = np.array([0.0, 0.0, TABLE_HEIGHT])
PEDESTAL = Box("pedestal", (0.0, 0.0, TABLE_HEIGHT / 2), (0.28, 0.28, TABLE_HEIGHT))

SORTING_TABLE = Box("sorting_table", (0.55, 0.0, TABLE_HEIGHT / 2), (0.50, 0.90, TABLE_HEIGHT))
WAREHOUSE_TABLE = Box("warehouse_table", (-0.05, 0.62, TABLE_HEIGHT / 2), (0.80, 0.40, TABLE_HEIGHT))
ASSEMBLY_TABLE = Box("assembly_table", (-0.10, -0.85, TABLE_HEIGHT / 2), (1.30, 0.70, TABLE_HEIGHT))
TABLES = (SORTING_TABLE, WAREHOUSE_TABLE, ASSEMBLY_TABLE)

#: The explicit-assistance button, on the assembly table's near corner (centre of its cap).
BUTTON = np.array([0.46, -1.12, TABLE_HEIGHT + 0.02])
#: The tracked hand point (the wrist) sits this far above what the fingers hold, m (for a mean hand; the
#: synthetic data scale it by hand length, the twin's hand uses it as it is).
HAND_UP = 0.03

# --- cube sorting -----------------------------------------------------------------------------------

CUBE_SIZE = 0.04  # edge, m
CUBE_COLOURS = ("red", "green", "blue", "yellow")
CUBE_RGBA = {
    "red": (0.85, 0.15, 0.15, 1.0),
    "green": (0.15, 0.70, 0.25, 1.0),
    "blue": (0.15, 0.35, 0.85, 1.0),
    "yellow": (0.90, 0.80, 0.15, 1.0),
}
#: Cubes wait in a tray in the middle of the sorting table; spawn positions are drawn in this square.
CUBE_SPAWN_CENTRE = np.array([0.50, 0.0, TABLE_HEIGHT + CUBE_SIZE / 2])
CUBE_SPAWN_HALF_EXTENT = 0.08
#: One open bin per colour (centre of its floor), inside the robot's reach.
BINS = {
    "red": np.array([0.42, 0.30, TABLE_HEIGHT]),
    "green": np.array([0.66, 0.26, TABLE_HEIGHT]),
    "blue": np.array([0.42, -0.30, TABLE_HEIGHT]),
    "yellow": np.array([0.66, -0.26, TABLE_HEIGHT]),
}
BIN_SIZE = (0.14, 0.14, 0.06)  # outer size, m

# --- IKEA Ivar chair ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ChairDims:
    """IKEA Ivar chair (pine), metres."""

    width: float = 0.39
    depth: float = 0.50
    height: float = 0.88
    seat_height: float = 0.45
    leg_section: float = 0.035  # square legs
    bar_section: float = 0.025  # cross bars of a side frame


CHAIR = ChairDims()

#: The right side lies flat on the assembly table. Its frame: origin at the foot of its front leg,
#: legs along +x (length = chair height), front-to-back along +y (chair depth), thickness along +z.
RIGHT_SIDE_ORIGIN = np.array([-0.62, -1.05, TABLE_HEIGHT])
RAIL_LENGTH = CHAIR.width - 2 * CHAIR.leg_section  # between the two sides, m
RAIL_SECTION = (0.06, 0.02)  # cross-section of a rail, m

_side_top = TABLE_HEIGHT + CHAIR.leg_section
#: Magnet seats of the four rails on the lying right side (bottom centre of each vertical rail):
#: seat rail front and back at seat height, lower stretcher front and back.
RAIL_SLOTS = np.array(
    [
        [RIGHT_SIDE_ORIGIN[0] + CHAIR.seat_height, RIGHT_SIDE_ORIGIN[1] + 0.02, _side_top],
        [RIGHT_SIDE_ORIGIN[0] + CHAIR.seat_height, RIGHT_SIDE_ORIGIN[1] + CHAIR.depth - 0.02, _side_top],
        [RIGHT_SIDE_ORIGIN[0] + 0.15, RIGHT_SIDE_ORIGIN[1] + 0.02, _side_top],
        [RIGHT_SIDE_ORIGIN[0] + 0.15, RIGHT_SIDE_ORIGIN[1] + CHAIR.depth - 0.02, _side_top],
    ]
)

#: Rails wait on the assembly table's far end, clear of the lying right side (x up to 0.26), lying along
#: y, side by side (centre of each rail).
RAIL_STARTS = np.array(
    [[0.30 + 0.07 * k, -0.74, TABLE_HEIGHT + RAIL_SECTION[1] / 2] for k in range(4)]
)

#: The left side starts flat on the warehouse table (same local frame as the right side: origin at the
#: foot of its front leg, legs along +x, depth along +y).
LEFT_SIDE_START = np.array([-0.40, 0.47, TABLE_HEIGHT])
#: Where the left side snaps in: on top of the four rails, directly above the right side.
LEFT_SIDE_SEAT = np.array(
    [RIGHT_SIDE_ORIGIN[0], RIGHT_SIDE_ORIGIN[1], _side_top + RAIL_LENGTH]
)

_left_top = LEFT_SIDE_SEAT[2] + CHAIR.leg_section
#: Screw holes on the seated left side's top face (one per seat rail end and one lower stretcher).
SCREW_HOLES = np.array(
    [
        [RAIL_SLOTS[0, 0], RAIL_SLOTS[0, 1], _left_top],
        [RAIL_SLOTS[1, 0], RAIL_SLOTS[1, 1], _left_top],
        [RAIL_SLOTS[2, 0], RAIL_SLOTS[2, 1], _left_top],
    ]
)
#: Screws wait in a small box on the assembly table.
SCREW_STARTS = np.array([[0.34 + 0.03 * k, -1.02, TABLE_HEIGHT + 0.005] for k in range(3)])
#: The two Allen keys start on the warehouse table, in the robot's reach (the robot hands them over).
ALLEN_KEY_STARTS = np.array([[0.10, 0.52, TABLE_HEIGHT + 0.004], [0.18, 0.52, TABLE_HEIGHT + 0.004]])
#: Where the robot hands a key to the human (gripper centre), above the assembly table's near edge.
HANDOVER_POINT = np.array([0.05, -0.50, TABLE_HEIGHT + 0.30])

# --- the human ------------------------------------------------------------------------------------------

#: The human stands on the far side of the assembly table, facing +y.
HUMAN_STANCE = np.array([-0.20, -1.50, 0.0])
#: Right-hand rest position (hand hanging relaxed above the table's edge).
HUMAN_REST = np.array([-0.05, -1.28, TABLE_HEIGHT + 0.20])
