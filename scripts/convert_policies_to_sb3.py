"""Write ``vecnormalize.pkl`` beside each shipped policy's ``model.zip`` from its ``config.json``.

The shipped policies (``pace_twin/policies/trained/<name>/``) were trained before :func:`pace_twin.policies.ppo.train`
saved SB3's ``VecNormalize``; their observation statistics live in ``config.json``. This writes them the SB3
way (:func:`pace_twin.policies.ppo.vecnormalize_from_config`), so ``PPO.load`` + ``VecNormalize.load`` +
``evaluate_policy`` work on them, and checks that the file loads back to exactly the JSON statistics. It
changes neither ``model.zip`` nor ``config.json``, so no number of :mod:`pace_twin.policies` changes.

    python scripts/convert_policies_to_sb3.py [NAME ...]     # default: every shipped policy
"""

from __future__ import annotations

import json
import sys

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from pace_twin.policies import TRAINED_POLICIES
from pace_twin.policies.ppo import TRAINED_DIR, VECNORMALIZE_FILE, training_env, vecnormalize_from_config


def convert(name: str) -> None:
    folder = TRAINED_DIR / name
    config = json.loads((folder / "config.json").read_text())
    venv = DummyVecEnv([lambda: training_env(estimator=config["estimator"], phase=bool(config["phase"]))])
    target = folder / VECNORMALIZE_FILE
    vecnormalize_from_config(config, venv).save(target)
    back = VecNormalize.load(str(target), venv)
    assert np.array_equal(back.obs_rms.mean, config["obs_mean"]) and np.array_equal(back.obs_rms.var, config["obs_var"])
    assert (back.clip_obs, back.epsilon, back.training, back.norm_reward) == (config["clip_obs"], config["epsilon"],
                                                                            False, False)
    venv.close()
    print(f"{target}: observation statistics of {folder / 'config.json'} (count {back.obs_rms.count:.4f})")


if __name__ == "__main__":
    for name in sys.argv[1:] or list(TRAINED_POLICIES):
        convert(name)
