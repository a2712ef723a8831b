"""Fault injection for the twin's studies and tests: grasps that slip, misplaced parts, a late hand.

:class:`Faults` holds the three keys (all off by default):

- ``grasp_slip``: probability in [0, 1] that a robot grasp slips (the gripper closes with a weak grip
  that friction cannot hold the object with, no weld engages, the object stays behind when the arm lifts;
  the lift check notices and the robot re-plans and retries, :mod:`pace_twin.twin.robot_side`);
- ``part_offset``: metres of random misplacement of the left side and the Allen keys on the warehouse
  table (a horizontal offset of uniformly drawn direction and a length drawn uniformly in
  ``[0, part_offset]``); the robot plans its pick to where the part lies, or reports it unreachable;
- ``hand_late``: seconds the human's hand arrives late at each joint action's hand-over point (it waits
  that long before reaching).

The same keys are the env kwarg ``faults={...}`` of ``PaceTwin-v0`` and ``pace-twin twin run --faults
KEY=VALUE[,KEY=VALUE]`` (:func:`parse_faults`). Draws come from the episode's seed only, one generator
per purpose (:data:`STREAMS`), so enabling one fault changes no other draw.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["Faults", "parse_faults", "STREAMS", "streams"]

#: The purposes of the episode's random streams, in the order they are spawned from its seed.
STREAMS = ("tray", "sensor", "offset", "feeder", "grasp_slip", "part_offset")

_EXPECT = {
    "grasp_slip": "a probability in [0, 1]",
    "part_offset": "a distance in metres in [0, 0.5]",
    "hand_late": "a delay in seconds in [0, 60]",
}
_RANGE = {"grasp_slip": (0.0, 1.0), "part_offset": (0.0, 0.5), "hand_late": (0.0, 60.0)}


@dataclass(frozen=True)
class Faults:
    """The faults of an episode (see the module docstring); all 0: none."""

    grasp_slip: float = 0.0
    part_offset: float = 0.0
    hand_late: float = 0.0

    def __post_init__(self):
        for key, (lo, hi) in _RANGE.items():
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(value) or not lo <= value <= hi:
                raise ValueError(f"faults: {key} must be {_EXPECT[key]}, got {value!r}")
            object.__setattr__(self, key, float(value))

    @classmethod
    def of(cls, faults) -> Faults:
        """``faults`` as :class:`Faults`: None (none), a Faults, or a mapping of the keys."""
        if faults is None:
            return cls()
        if isinstance(faults, Faults):
            return faults
        if not hasattr(faults, "items"):
            raise ValueError(f"faults: expected a mapping of {', '.join(_EXPECT)}, got {faults!r}")
        unknown = [k for k in faults if k not in _EXPECT]
        if unknown:
            raise ValueError(f"faults: unknown key {unknown[0]!r}: expected one of {', '.join(_EXPECT)}")
        return cls(**dict(faults))

    @property
    def any(self) -> bool:
        return any(v > 0 for v in asdict(self).values())

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def parse_faults(text: str) -> Faults:
    """``"grasp_slip=0.3,part_offset=0.02"`` as :class:`Faults` (the ``--faults`` option).

    Raises:
        ValueError: one line naming the key and what it expects.
    """
    values: dict[str, float] = {}
    for item in (s.strip() for s in str(text).split(",")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep:
            raise ValueError(f"--faults: expected KEY=VALUE[,KEY=VALUE] with KEY in {', '.join(_EXPECT)}, "
                             f"got {item!r}")
        if key not in _EXPECT:
            raise ValueError(f"--faults: unknown key {key!r}: expected one of {', '.join(_EXPECT)}")
        try:
            values[key] = float(value)
        except ValueError:
            raise ValueError(f"--faults: {key} must be {_EXPECT[key]}, got {value.strip()!r}") from None
    try:
        return Faults(**values)
    except ValueError as exc:
        raise ValueError(f"--{exc}") from None


def streams(seed: int) -> dict[str, np.random.Generator]:
    """One generator per purpose of :data:`STREAMS`, spawned from ``seed``."""
    children = np.random.SeedSequence(int(seed)).spawn(len(STREAMS))
    return {name: np.random.default_rng(child) for name, child in zip(STREAMS, children)}
