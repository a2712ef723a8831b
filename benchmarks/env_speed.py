"""PaceAssembly-v0 speed: environment steps per second, and PPO training time against a no-op env.

    .venv/bin/python benchmarks/env_speed.py [--steps 20000] [--ppo-steps 20480]

1. Wall time of the same PPO run (the training defaults of ``pace_twin.policies.ppo``) on a no-op
   environment with the same spaces (7-decision episodes, about what trained policies take) and on PaceAssembly-v0 (default estimator
   OS-DTW-WP), side by side in one process: first with the phase-stream cache cold (as a fresh
   ``pace-twin train`` starts), then again warm, then without phase; the environment is built as
   ``pace-twin train`` builds it (``pace_twin.policies.ppo.training_env``). Target: ratio <= 1.25.
2. Steps/s of ``PaceAssembly-v0`` driven by a random policy, resets included: a first pass (phase
   streams computed on first use), a second pass over the same seeds (cached), and without phase.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import gymnasium as gym
import numpy as np


class NoOpEnv(gym.Env):
    """Same spaces as PaceAssembly-v0, constant observation, zero reward, fixed-length episodes."""

    def __init__(self, length: int = 12):
        from pace_twin.envs.spaces import action_space, observation_space

        self.observation_space = observation_space()
        self.action_space = action_space()
        self.length = length
        self._t = 0
        self._obs = np.zeros(self.observation_space.shape, dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self._obs.copy(), {}

    def step(self, action):
        self._t += 1
        return self._obs.copy(), 0.0, self._t >= self.length, False, {}


def env_steps_per_s(env, steps: int, seed: int) -> tuple[float, float]:
    """(steps/s, mean decisions per episode) of a random policy, resets included."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    episodes, n = 0, 0
    t0 = time.perf_counter()
    while n < steps:
        _, _, term, trunc, _ = env.step(int(rng.integers(2)))
        n += 1
        if term or trunc:
            episodes += 1
            env.reset()
    return n / (time.perf_counter() - t0), n / max(1, episodes)


def ppo_wall_time(make_env, timesteps: int, seed: int = 0) -> float:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    from pace_twin.policies.ppo import DEFAULT_HYPERPARAMS as hp

    torch.set_num_threads(1)
    venv = VecNormalize(VecMonitor(DummyVecEnv([make_env] * hp["n_envs"])), gamma=hp["gamma"])
    model = PPO("MlpPolicy", venv, n_steps=hp["n_steps"], batch_size=hp["batch_size"], n_epochs=hp["n_epochs"],
                learning_rate=hp["learning_rate"], gamma=hp["gamma"], gae_lambda=hp["gae_lambda"],
                ent_coef=hp["ent_coef"], policy_kwargs={"net_arch": hp["net_arch"]}, seed=seed, device="cpu")
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--ppo-steps", type=int, default=51_200)
    args = parser.parse_args()

    import pace_twin.envs  # noqa: F401
    from pace_twin.policies.ppo import training_env

    def assembly(**kw):
        return lambda: gym.make("pace_twin/PaceAssembly-v0", disable_env_checker=True, **kw)

    # PPO first, in a fresh process: the phase-stream cache starts cold, as in `pace-twin train`
    t_noop = ppo_wall_time(lambda: NoOpEnv(7), args.ppo_steps)
    t_cold = ppo_wall_time(training_env, args.ppo_steps)
    t_warm = ppo_wall_time(training_env, args.ppo_steps)
    t_no_phase = ppo_wall_time(lambda: training_env(phase=False), args.ppo_steps)
    t0 = time.perf_counter()
    env = assembly(split="test")()  # another split: its streams are not cached yet
    build = time.perf_counter() - t0
    cold, length = env_steps_per_s(env, args.steps, seed=1)
    warm, _ = env_steps_per_s(env, args.steps, seed=1)
    np_rate, _ = env_steps_per_s(assembly(phase=False)(), args.steps, seed=1)
    result = {
        "machine": f"{platform.node()} ({platform.processor() or platform.machine()}), 2 cores shared",
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "env_build_s": round(build, 2),
        "env_steps_per_s_first_pass": round(cold),
        "env_steps_per_s_warm": round(warm),
        "env_steps_per_s_no_phase": round(np_rate),
        "random_policy_decisions_per_episode": round(length, 2),
        "ppo_timesteps": args.ppo_steps,
        "ppo_wall_s_noop": round(t_noop, 2),
        "ppo_wall_s_pace_assembly_cold_cache": round(t_cold, 2),
        "ppo_wall_s_pace_assembly_warm_cache": round(t_warm, 2),
        "ppo_wall_s_pace_assembly_no_phase": round(t_no_phase, 2),
        "ratio_cold": round(t_cold / t_noop, 3),
        "ratio_warm": round(t_warm / t_noop, 3),
        "ratio_no_phase": round(t_no_phase / t_noop, 3),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
