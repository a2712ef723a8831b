"""The Gymnasium spaces shared by ``PaceAssembly-v0`` and ``PaceTwin-v0`` (paper 2.4.2).

What the entries mean and how they are encoded is the domain's (:mod:`pace_twin.tasks.observation`);
here are only their spaces: ``Box`` of shape (12,), float32, and ``Discrete(2)``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from pace_twin.tasks.observation import ELAPSED_INDEX, MAX_ELAPSED_S, OBS_SIZE

__all__ = ["observation_space", "action_space"]


def observation_space() -> spaces.Box:
    """Box of shape (12,), float32: one-hots in [0, 1], elapsed in [0, 3600] s, phase in [0, 1]."""
    low = np.zeros(OBS_SIZE, dtype=np.float32)
    high = np.ones(OBS_SIZE, dtype=np.float32)
    high[ELAPSED_INDEX] = MAX_ELAPSED_S
    return spaces.Box(low=low, high=high, dtype=np.float32)


def action_space() -> spaces.Discrete:
    """Discrete(2): 0 continue the robot task, 1 assist (:class:`pace_twin.tasks.observation.Decision`)."""
    return spaces.Discrete(2)
