"""Units and axes: from the MVN stream's conventions to the project's frame, in one place.

The project's frame (:mod:`pace_twin.data.trajectory`) is right-handed, z up, positions in metres.
The stream's conventions per pose message type (Xsens MV0305P rev. N, table of message types, and
the disagreement noted below):

======  ===================  =================  ====================================================
type    axes                 default units      to the project's frame
======  ===================  =================  ====================================================
01      Y-up, right-handed   cm                 ``(x, y, z) = (z', x', y') * scale``
02      Z-up, right-handed   m                  ``(x, y, z) = (x', y', z') * scale``
03      Y-up, right-handed   cm                 ``(x, y, z) = (z', x', y') * scale``
======  ===================  =================  ====================================================

Units: revision N says every position is in centimetres, while the MVN user manual and Xsens' knowledge
base say metres for the quaternion and Euler streams, and Xsens' own streaming SDK sample divides types
01 and 03 by 100 and reads 02 as it is. The defaults above follow the SDK (what real senders emit);
``--position-units m|cm`` overrides them on both the sender and the receiver. The Y-up to Z-up map is the
cyclic permutation (it keeps the frame right-handed): the stream's z' (forward) becomes x, x' becomes y,
y' (up) becomes z.

The suit's frame is not the workcell's: :class:`WorkcellTransform` (``--to-workcell X,Y,Z,YAW``, metres
and degrees about z; default identity) places it. The sender applies the inverse of everything, so a
recording replayed and received comes back as it was (to float32 precision).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pace_twin.data.recording import UNITS

__all__ = ["DEFAULT_UNITS", "Y_UP_TYPES", "position_scale", "to_project", "from_project", "WorkcellTransform"]

#: Position units each pose message type uses unless overridden.
DEFAULT_UNITS = {1: "cm", 2: "m", 3: "cm"}
#: Message types whose positions are Y-up.
Y_UP_TYPES = frozenset({1, 3})
#: Accepted values of ``--position-units``.
STREAM_UNITS = ("m", "cm")


def position_scale(message_type: int, units: str | None = None) -> float:
    """Metres per stream unit for ``message_type``, with ``units`` (``m`` / ``cm``) overriding the default."""
    units = DEFAULT_UNITS[message_type] if units is None else units
    if units not in STREAM_UNITS:
        raise ValueError(f"--position-units: expected one of {', '.join(STREAM_UNITS)}, got {units!r}")
    return UNITS[units]


def to_project(positions: np.ndarray, message_type: int, units: str | None = None) -> np.ndarray:
    """Stream positions (k, 3) of ``message_type`` -> project frame (k, 3) float64 metres, z up."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if message_type in Y_UP_TYPES:
        p = p[:, [2, 0, 1]]
    return p * position_scale(message_type, units)


def from_project(positions: np.ndarray, message_type: int, units: str | None = None) -> np.ndarray:
    """The inverse of :func:`to_project`: project-frame metres (k, 3) -> the stream's units and axes."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3) / position_scale(message_type, units)
    if message_type in Y_UP_TYPES:
        p = p[:, [1, 2, 0]]
    return p


class WorkcellTransform(NamedTuple):
    """Suit frame -> workcell frame: rotate by ``yaw_deg`` about z, then translate by (x, y, z) m."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw_deg: float = 0.0

    @classmethod
    def parse(cls, text: str | None) -> "WorkcellTransform":
        """``"X,Y,Z,YAW"`` (metres, degrees) -> transform; None -> identity; ValueError naming the flag."""
        if text is None:
            return cls()
        try:
            values = [float(v) for v in str(text).split(",")]
        except ValueError:
            values = []
        if len(values) != 4 or not np.all(np.isfinite(values)):
            raise ValueError(f"--to-workcell {text!r}: expected X,Y,Z,YAW (metres and degrees), e.g. 0.5,0,0,90")
        return cls(*values)

    @property
    def is_identity(self) -> bool:
        return self == (0.0, 0.0, 0.0, 0.0)

    def _rotation(self) -> np.ndarray:
        c, s = np.cos(np.radians(self.yaw_deg)), np.sin(np.radians(self.yaw_deg))
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def apply(self, positions: np.ndarray) -> np.ndarray:
        """Suit-frame positions (k, 3) m -> workcell frame (k, 3) m."""
        p = np.asarray(positions, dtype=np.float64)
        if self.is_identity:
            return p
        return p @ self._rotation().T + np.array([self.x, self.y, self.z])

    def invert(self, positions: np.ndarray) -> np.ndarray:
        """Workcell-frame positions (k, 3) m -> suit frame."""
        p = np.asarray(positions, dtype=np.float64)
        if self.is_identity:
            return p
        return (p - np.array([self.x, self.y, self.z])) @ self._rotation()
