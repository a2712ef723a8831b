"""Gymnasium environments: the abstract PACE POMDP and the physics twin, same spaces.

Importing ``pace_twin`` (or this package) registers ``pace_twin/PaceAssembly-v0``
(:class:`PaceAssemblyEnv`) and ``pace_twin/PaceTwin-v0`` (the MuJoCo twin, :mod:`pace_twin.envs.twin_env`)
by entry-point strings (:mod:`pace_twin.envs.registration`), without importing either::

    import gymnasium as gym, pace_twin
    gym.register_envs(pace_twin)
    env = gym.make("pace_twin/PaceAssembly-v0", estimator="os-dtw-wp", split="train")
"""

from pace_twin.envs.registration import ASSEMBLY_ENV_ID, TWIN_ENV_ID, register_envs
from pace_twin.envs.spaces import action_space, observation_space
from pace_twin.tasks.observation import encode_observation

__all__ = ["PaceAssemblyEnv", "DMEnv", "observation_space", "action_space", "encode_observation",
           "ASSEMBLY_ENV_ID", "TWIN_ENV_ID"]

register_envs()


def __getattr__(name):  # imported lazily: PaceAssemblyEnv pulls in the estimators, DMEnv dm_env
    if name == "PaceAssemblyEnv":
        from pace_twin.envs.assembly import PaceAssemblyEnv

        return PaceAssemblyEnv
    if name == "DMEnv":
        from pace_twin.envs.dm import DMEnv

        return DMEnv
    raise AttributeError(name)
