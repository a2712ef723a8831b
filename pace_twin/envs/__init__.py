"""Gymnasium environments: the abstract PACE POMDP and the physics twin, same spaces.

Importing this package registers ``pace_twin/PaceAssembly-v0`` (:class:`PaceAssemblyEnv`) and
``pace_twin/PaceTwin-v0`` (the MuJoCo twin, :mod:`pace_twin.envs.twin_env`)::

    import gymnasium as gym, pace_twin.envs
    env = gym.make("pace_twin/PaceAssembly-v0", estimator="os-dtw-wp", split="train")
"""

from gymnasium.envs.registration import register, registry

from pace_twin.envs.spaces import action_space, encode_observation, observation_space

__all__ = ["PaceAssemblyEnv", "observation_space", "action_space", "encode_observation",
           "ASSEMBLY_ENV_ID", "TWIN_ENV_ID"]

ASSEMBLY_ENV_ID = "pace_twin/PaceAssembly-v0"
TWIN_ENV_ID = "pace_twin/PaceTwin-v0"

if ASSEMBLY_ENV_ID not in registry:
    register(id=ASSEMBLY_ENV_ID, entry_point="pace_twin.envs.assembly:PaceAssemblyEnv")
if TWIN_ENV_ID not in registry:
    register(id=TWIN_ENV_ID, entry_point="pace_twin.envs.twin_env:PaceTwinEnv")


def __getattr__(name):  # PaceAssemblyEnv imported lazily (it pulls in the estimators)
    if name == "PaceAssemblyEnv":
        from pace_twin.envs.assembly import PaceAssemblyEnv

        return PaceAssemblyEnv
    raise AttributeError(name)
