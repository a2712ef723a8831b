"""``dm_env`` interface to both environments, for the DeepMind stack (dm_env, Acme, ...).

    from pace_twin.envs.dm import DMEnv
    env = DMEnv("pace_twin/PaceAssembly-v0", seed=0, estimator="os-dtw-wp", split="test")
    timestep = env.reset()
    while not timestep.last():
        timestep = env.step(1)

:class:`DMEnv` wraps a Gymnasium environment (made from its id and keyword arguments, or given): the
specs come from its spaces (:func:`spec_from_space`: ``Box`` -> ``BoundedArray``, ``Discrete`` ->
``DiscreteArray``); rewards are float64 scalars and discounts 1 within an episode, 0 when it terminates
(the last joint action is done) and 1 when it is truncated (``max_episode_steps`` decisions), as dm_env
defines both. ``seed`` seeds the first reset; each later reset draws its episode from that generator,
so a seed gives the same sequence of episodes. The last step's Gymnasium ``info`` (waits, phases, ...)
is :attr:`DMEnv.info`.
"""

from __future__ import annotations

import dm_env
import gymnasium as gym
import numpy as np
from dm_env import specs

__all__ = ["DMEnv", "spec_from_space"]


def spec_from_space(space: gym.Space, name: str) -> specs.Array:
    """The dm_env spec of a Gymnasium ``Box`` (``BoundedArray``) or ``Discrete`` from 0 (``DiscreteArray``)."""
    if isinstance(space, gym.spaces.Discrete):
        if int(space.start) != 0:
            raise ValueError(f"{name}: a Discrete space must start at 0 for a DiscreteArray, got start {space.start}")
        return specs.DiscreteArray(int(space.n), dtype=np.int64, name=name)
    if isinstance(space, gym.spaces.Box):
        return specs.BoundedArray(space.shape, space.dtype, space.low, space.high, name=name)
    raise TypeError(f"{name}: no dm_env spec for a {type(space).__name__} space (expected Box or Discrete)")


class DMEnv(dm_env.Environment):
    """A Gymnasium environment as a ``dm_env.Environment``.

    Args:
        env: a Gymnasium id (``pace_twin/PaceAssembly-v0``, ``pace_twin/PaceTwin-v0``) or environment.
        seed: the seed of the first reset (None: unseeded).
        **kwargs: keyword arguments for ``gymnasium.make`` (with an id only).
    """

    def __init__(self, env: str | gym.Env, seed: int | None = None, **kwargs):
        if isinstance(env, str):
            env = gym.make(env, **kwargs)
        elif kwargs:
            raise ValueError(f"DMEnv: keyword arguments {sorted(kwargs)} need an environment id, not an environment")
        self.gym_env = env
        self._seed = seed
        self._observation_spec = spec_from_space(env.observation_space, "observation")
        self._action_spec = spec_from_space(env.action_space, "action")
        self._reset_next = True
        self.info: dict = {}

    def reset(self) -> dm_env.TimeStep:
        observation, self.info = self.gym_env.reset(seed=self._seed)
        self._seed = None  # later resets continue the first one's generator
        self._reset_next = False
        return dm_env.restart(observation)

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next:  # a fresh environment, or the episode ended: start a new one, ignore the action
            return self.reset()
        observation, reward, terminated, truncated, self.info = self.gym_env.step(int(action))
        reward = np.float64(reward)
        if terminated or truncated:
            self._reset_next = True
            return dm_env.termination(reward, observation) if terminated else dm_env.truncation(reward, observation)
        return dm_env.transition(reward, observation)

    def observation_spec(self) -> specs.BoundedArray:
        return self._observation_spec

    def action_spec(self) -> specs.DiscreteArray:
        return self._action_spec

    def close(self) -> None:
        self.gym_env.close()
