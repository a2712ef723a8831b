"""dm_env interface (issue 15, 3): both environments pass dm_env's own conformance mixin."""

from __future__ import annotations

import unittest

import dm_env
import numpy as np
import pytest
from dm_env import specs, test_utils

import pace_twin  # noqa: F401  (registers the environments)
from pace_twin.envs import ASSEMBLY_ENV_ID, TWIN_ENV_ID
from pace_twin.envs.dm import DMEnv, spec_from_space
from pace_twin.envs.spaces import action_space, observation_space

ASSISTS = [1] * 8  # three assists end an episode: the sequence crosses LAST -> FIRST twice


@pytest.fixture(scope="class")
def short_demonstrations(request, short):
    request.cls.demonstrations = short


class AssemblyConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return DMEnv(ASSEMBLY_ENV_ID, seed=0)

    def make_action_sequence(self):
        yield from ASSISTS


@pytest.mark.usefixtures("short_demonstrations")
class TwinConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return DMEnv(TWIN_ENV_ID, seed=0, phase=False, demonstrations=self.demonstrations)

    def make_action_sequence(self):
        yield from ASSISTS


def test_specs_come_from_the_spaces():
    env = DMEnv(ASSEMBLY_ENV_ID)
    obs = env.observation_spec()
    assert isinstance(obs, specs.BoundedArray) and obs.shape == observation_space().shape
    assert obs.dtype == np.float32 and np.array_equal(obs.maximum, observation_space().high)
    assert env.action_spec() == specs.DiscreteArray(2, dtype=np.int64, name="action")
    assert spec_from_space(action_space(), "a").num_values == 2
    import gymnasium as gym

    with pytest.raises(ValueError, match="start at 0"):
        spec_from_space(gym.spaces.Discrete(2, start=1), "a")
    with pytest.raises(TypeError, match="MultiBinary"):
        spec_from_space(gym.spaces.MultiBinary(3), "a")


def test_the_same_episode_as_gymnasium_with_dm_env_step_types():
    """An episode through dm_env: same observations and rewards as through Gymnasium on the same seed;
    a terminated episode ends with discount 0, a truncated one with discount 1."""
    import gymnasium as gym

    genv = gym.make(ASSEMBLY_ENV_ID)
    obs, _ = genv.reset(seed=5)
    env = DMEnv(ASSEMBLY_ENV_ID, seed=5)
    ts = env.reset()
    assert ts.first() and np.array_equal(ts.observation, obs)
    actions = [0, 1, 0, 0, 1, 1, 0, 1]
    k = 0
    while not ts.last():
        obs, reward, terminated, _, info = genv.step(actions[k % len(actions)])
        ts = env.step(actions[k % len(actions)])
        k += 1
        assert np.array_equal(ts.observation, obs) and ts.reward == pytest.approx(reward)
        assert ts.discount == (0.0 if terminated else 1.0)
    assert env.info["cost"] == pytest.approx(info["cost"])
    short = DMEnv(ASSEMBLY_ENV_ID, seed=5, max_decisions=2, max_episode_steps=2)
    short.reset()
    short.step(0)
    ts = short.step(0)
    assert ts.last() and ts.step_type is dm_env.StepType.LAST and ts.discount == 1.0
