"""The policy's view of the collaboration (paper 2.4.2): the observation vector and the binary decision.

Observation, float32, shape (M + N + 2,) = (12,):

* ``[0:M]``   one-hot last robot-task action (M = 4 sorting moves),
* ``[M:M+N]`` one-hot current human action (N = 6, task order; a joint action means the human has
  finished its part and waits for the robot),
* ``[M+N]``   elapsed time of the current human action, s (for a joint action: how long the human has
  waited so far),
* ``[M+N+1]`` estimated phase of the current human action in [0, 1]: the estimator's output for a
  human-only action, 1 for a joint action (the human's part is done), 0 everywhere when the phase is
  not used (PACE w/o phase).

Decision (:class:`Decision`): 0 continue the robot task, 1 assist (prepare the next joint action). The
Gymnasium spaces of these live in :mod:`pace_twin.envs.spaces`.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

from pace_twin.tasks.chair_assembly import N_HUMAN_ACTIONS
from pace_twin.tasks.cube_sorting import N_ROBOT_TASK_ACTIONS

__all__ = [
    "Decision",
    "decision",
    "encode_observation",
    "OBS_SIZE",
    "ELAPSED_INDEX",
    "PHASE_INDEX",
    "MAX_ELAPSED_S",
    "CONTINUE",
    "ASSIST",
]


class Decision(IntEnum):
    """The robot's choice at a decision point."""

    CONTINUE = 0  #: one more sorting move
    ASSIST = 1  #: prepare the next joint action, do it with the human, home


CONTINUE, ASSIST = Decision.CONTINUE, Decision.ASSIST
ELAPSED_INDEX = N_ROBOT_TASK_ACTIONS + N_HUMAN_ACTIONS
PHASE_INDEX = ELAPSED_INDEX + 1
OBS_SIZE = PHASE_INDEX + 1
#: Upper bound of the elapsed-time entry, s (far beyond any action; values above are clipped).
MAX_ELAPSED_S = 3600.0


def encode_observation(last_robot_action: int, human_action: int, elapsed_s: float, phase: float,
                       use_phase: bool) -> np.ndarray:
    """The (12,) float32 observation; elapsed clipped to [0, 3600] s, phase to [0, 1]."""
    if not 0 <= last_robot_action < N_ROBOT_TASK_ACTIONS:
        raise ValueError(f"last_robot_action: expected 0..{N_ROBOT_TASK_ACTIONS - 1}, got {last_robot_action}")
    if not 0 <= human_action < N_HUMAN_ACTIONS:
        raise ValueError(f"human_action: expected 0..{N_HUMAN_ACTIONS - 1}, got {human_action}")
    if not (math.isfinite(elapsed_s) and math.isfinite(phase)):
        raise ValueError(f"elapsed_s, phase: expected finite numbers, got {elapsed_s}, {phase}")
    obs: np.ndarray = _ONE_HOTS[last_robot_action, human_action].copy()
    obs[ELAPSED_INDEX] = min(max(float(elapsed_s), 0.0), MAX_ELAPSED_S)
    obs[PHASE_INDEX] = min(max(float(phase), 0.0), 1.0) if use_phase else 0.0
    return obs


def _one_hots() -> np.ndarray:
    """(M, N, 12) float32: the observation's two one-hots for each (last robot action, human action), the
    elapsed and phase entries 0 (the observation copies its row: one array operation per decision)."""
    table = np.zeros((N_ROBOT_TASK_ACTIONS, N_HUMAN_ACTIONS, OBS_SIZE), dtype=np.float32)
    for k in range(N_ROBOT_TASK_ACTIONS):
        for j in range(N_HUMAN_ACTIONS):
            table[k, j, k] = table[k, j, N_ROBOT_TASK_ACTIONS + j] = 1.0
    table.setflags(write=False)
    return table


_ONE_HOTS = _one_hots()
#: The decisions by value, for the exact integer types an agent passes (NumPy's from a policy or a vector env).
_BY_VALUE = {0: CONTINUE, 1: ASSIST}
_INTEGER_TYPES = (int, np.int64, np.int32, Decision)


def decision(action: object) -> Decision:
    """``action`` (0 or 1: a Python or NumPy integer, an integral float, a one-element array) as a
    :class:`Decision`.

    Raises:
        ValueError: anything else, 0.5 or 2 included (no silent truncation to 0).
    """
    if type(action) in _INTEGER_TYPES and action in _BY_VALUE:  # the common case, without an array
        return _BY_VALUE[action]
    try:
        arr = np.asarray(action)
        value = arr.item() if arr.size == 1 and arr.dtype.kind in "biuf" else None
    except (TypeError, ValueError):
        value = None
    if value is None or value not in (0, 1):
        raise ValueError(f"action: expected 0 (continue) or 1 (assist), got {action!r}")
    return Decision(int(value))
