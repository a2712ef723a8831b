"""Observation and action spaces shared by ``PaceAssembly-v0`` and ``PaceTwin-v0`` (paper 2.4.2).

Observation, float32, shape (M + N + 2,) = (12,):

* ``[0:M]``   one-hot last robot-task action (M = 4 sorting moves),
* ``[M:M+N]`` one-hot current human action (N = 6, task order; a joint action means the human has
  finished its part and waits for the robot),
* ``[M+N]``   elapsed time of the current human action, s (for a joint action: how long the human has
  waited so far),
* ``[M+N+1]`` estimated phase of the current human action in [0, 1]: the estimator's output for a
  human-only action, 1 for a joint action (the human's part is done), 0 everywhere when the phase is
  not used (PACE w/o phase).

Action: ``Discrete(2)``: 0 continue the robot task, 1 assist (prepare the next joint action).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from pace_twin.tasks.chair_assembly import N_HUMAN_ACTIONS
from pace_twin.tasks.cube_sorting import N_ROBOT_TASK_ACTIONS

__all__ = [
    "observation_space",
    "action_space",
    "decision",
    "encode_observation",
    "OBS_SIZE",
    "ELAPSED_INDEX",
    "PHASE_INDEX",
    "MAX_ELAPSED_S",
    "CONTINUE",
    "ASSIST",
]

CONTINUE, ASSIST = 0, 1
ELAPSED_INDEX = N_ROBOT_TASK_ACTIONS + N_HUMAN_ACTIONS
PHASE_INDEX = ELAPSED_INDEX + 1
OBS_SIZE = PHASE_INDEX + 1
#: Upper bound of the elapsed-time entry, s (far beyond any action; values above are clipped).
MAX_ELAPSED_S = 3600.0


def observation_space() -> spaces.Box:
    """Box of shape (12,), float32: one-hots in [0, 1], elapsed in [0, 3600] s, phase in [0, 1]."""
    low = np.zeros(OBS_SIZE, dtype=np.float32)
    high = np.ones(OBS_SIZE, dtype=np.float32)
    high[ELAPSED_INDEX] = MAX_ELAPSED_S
    return spaces.Box(low=low, high=high, dtype=np.float32)


def action_space() -> spaces.Discrete:
    """Discrete(2): 0 continue the robot task, 1 assist."""
    return spaces.Discrete(2)


def encode_observation(last_robot_action: int, human_action: int, elapsed_s: float, phase: float,
                       use_phase: bool) -> np.ndarray:
    """The (12,) float32 observation; elapsed clipped to [0, 3600] s, phase to [0, 1]."""
    if not 0 <= last_robot_action < N_ROBOT_TASK_ACTIONS:
        raise ValueError(f"last_robot_action: expected 0..{N_ROBOT_TASK_ACTIONS - 1}, got {last_robot_action}")
    if not 0 <= human_action < N_HUMAN_ACTIONS:
        raise ValueError(f"human_action: expected 0..{N_HUMAN_ACTIONS - 1}, got {human_action}")
    if not (np.isfinite(elapsed_s) and np.isfinite(phase)):
        raise ValueError(f"elapsed_s, phase: expected finite numbers, got {elapsed_s}, {phase}")
    obs = np.zeros(OBS_SIZE, dtype=np.float32)
    obs[last_robot_action] = 1.0
    obs[N_ROBOT_TASK_ACTIONS + human_action] = 1.0
    obs[ELAPSED_INDEX] = min(max(float(elapsed_s), 0.0), MAX_ELAPSED_S)
    obs[PHASE_INDEX] = min(max(float(phase), 0.0), 1.0) if use_phase else 0.0
    return obs


def decision(action) -> int:
    """``action`` (0 or 1: a Python or NumPy integer, an integral float, a one-element array) as an int.

    Raises:
        ValueError: anything else, 0.5 or 2 included (no silent truncation to 0).
    """
    try:
        arr = np.asarray(action)
        value = arr.item() if arr.size == 1 and arr.dtype.kind in "biuf" else None
    except (TypeError, ValueError):
        value = None
    if value is None or value not in (0, 1):
        raise ValueError(f"action: expected 0 (continue) or 1 (assist), got {action!r}")
    return int(value)
