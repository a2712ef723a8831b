"""The Gymnasium ids of the two environments, registered by entry-point strings (nothing heavy imported).

``import pace_twin`` (or ``pace_twin.envs``) calls :func:`register_envs`, so ``gym.make`` and
``gym.register_envs(pace_twin)`` work without importing the environments, the estimators or MuJoCo:
Gymnasium imports ``entry_point`` only when an environment is made.

One environment step is one robot decision (at the end of each sorting move and of each homing action),
so the step period is the decision period: a sorting move, nominally :data:`DECISION_PERIOD_S` seconds
(the mean of the task's sorting-move durations). ``render_fps`` is its inverse, as Gymnasium's MuJoCo
environments declare ``1 / dt`` of their control step: one frame per step plays at about real speed.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from pace_twin.tasks.cube_sorting import ROBOT_TASK_ACTIONS

__all__ = ["ASSEMBLY_ENV_ID", "TWIN_ENV_ID", "MAX_DECISIONS", "DECISION_PERIOD_S", "RENDER_FPS", "register_envs"]

ASSEMBLY_ENV_ID = "pace_twin/PaceAssembly-v0"
TWIN_ENV_ID = "pace_twin/PaceTwin-v0"

#: Decisions after which an unfinished episode is truncated (the environments' ``max_decisions`` default
#: and the specs' ``max_episode_steps``).
MAX_DECISIONS = 100

#: Nominal time between two decisions, s: the mean duration of a sorting move (the task's definitions).
DECISION_PERIOD_S = float(sum(a.duration[0] for a in ROBOT_TASK_ACTIONS) / len(ROBOT_TASK_ACTIONS))

#: Frames per second of one frame per step: the inverse of the decision period.
RENDER_FPS = 1.0 / DECISION_PERIOD_S


def register_envs() -> None:
    """Register ``pace_twin/PaceAssembly-v0`` and ``pace_twin/PaceTwin-v0`` once (idempotent)."""
    for env_id, entry_point in ((ASSEMBLY_ENV_ID, "pace_twin.envs.assembly:PaceAssemblyEnv"),
                                (TWIN_ENV_ID, "pace_twin.envs.twin_env:PaceTwinEnv")):
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, max_episode_steps=MAX_DECISIONS)
