"""Stable-Baselines3 conventions (issue 15, 2; issue 17, 9): the shipped policies load the SB3 way and
reproduce this package's evaluation; loading a policy from elsewhere warns that it unpickles code."""

from __future__ import annotations

import base64
import json
import shutil
import warnings
import zipfile

import numpy as np
import pytest

import pace_twin  # noqa: F401  (registers the environments)
from pace_twin.policies import TRAINED_POLICIES, evaluate, make
from pace_twin.policies.ppo import TRAINED_DIR, UntrustedPolicyWarning

SEEDS = range(30)


def _sb3_costs(folder, seeds, split="test"):
    """The SB3 user's lines: make_vec_env, VecNormalize.load, PPO.load, evaluate_policy (one episode per
    seed, the seed set the SB3 way), as costs (minus the mean reward)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecNormalize

    config = json.loads((folder / "config.json").read_text())
    venv = make_vec_env("pace_twin/PaceAssembly-v0", n_envs=1,
                        env_kwargs={"estimator": config["estimator"], "phase": config["phase"], "split": split})
    venv = VecNormalize.load(str(folder / "vecnormalize.pkl"), venv)
    venv.training, venv.norm_reward = False, False
    model = PPO.load(folder / "model.zip", device="cpu")
    costs = []
    for seed in seeds:
        venv.seed(seed)
        mean_reward, _ = evaluate_policy(model, venv, n_eval_episodes=1, deterministic=True)
        costs.append(-mean_reward)
    venv.close()
    return np.array(costs)


@pytest.mark.parametrize("name", list(TRAINED_POLICIES))
def test_sb3_load_and_evaluate_policy_reproduce_the_projects_evaluation(name):
    ours = evaluate([name], SEEDS, "test", progress=False)
    theirs = _sb3_costs(TRAINED_DIR / name, SEEDS)
    assert theirs.mean() == pytest.approx(ours.summary[name]["cost"]["mean"], rel=0.01)
    # the same episodes, the same decisions: per seed equal up to SB3's float32 rewards
    np.testing.assert_allclose(theirs, [r["cost"] for r in ours.records], rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("name", list(TRAINED_POLICIES))
def test_shipped_vecnormalize_holds_the_statistics_of_config_json(name):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from pace_twin.policies.ppo import training_env

    folder = TRAINED_DIR / name
    config = json.loads((folder / "config.json").read_text())
    venv = VecNormalize.load(str(folder / "vecnormalize.pkl"), DummyVecEnv([lambda: training_env(phase=False)]))
    assert venv.obs_rms.mean.tolist() == config["obs_mean"] and venv.obs_rms.var.tolist() == config["obs_var"]
    assert (venv.clip_obs, venv.epsilon) == (config["clip_obs"], config["epsilon"])
    # the policies as `train` saves them: its own VecNormalize, reward statistics included (loaders switch
    # `training` and `norm_reward` off); the earlier, converted files had no reward statistics
    assert venv.norm_reward and np.isfinite(venv.ret_rms.var).all() and venv.ret_rms.count > 1


def _evil_copy(tmp_path, marker):
    """The shipped ``pace`` folder, its model.zip carrying a pickled payload that creates ``marker``."""
    import cloudpickle

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    evil = tmp_path / "evil"
    shutil.copytree(TRAINED_DIR / "pace", evil)
    with zipfile.ZipFile(TRAINED_DIR / "pace" / "model.zip") as src:
        members = {n: src.read(n) for n in src.namelist()}
    data = json.loads(members["data"])
    data["clip_range"] = {":type:": "<class 'function'>",
                          ":serialized:": base64.b64encode(cloudpickle.dumps(Payload())).decode()}
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(evil / "model.zip", "w") as dst:
        for n, content in members.items():
            dst.writestr(n, content)
    return evil


def test_a_policy_from_elsewhere_warns_before_it_unpickles_code(tmp_path):
    marker = tmp_path / "payload-ran"
    evil = _evil_copy(tmp_path, marker)
    with warnings.catch_warnings():  # as an error, the warning stops the load before the payload runs
        warnings.simplefilter("error", UntrustedPolicyWarning)
        with pytest.raises(UntrustedPolicyWarning, match="unpickles code"):
            make("pace", path=evil)
    assert not marker.exists()
    with pytest.warns(UntrustedPolicyWarning, match=r"evil/model\.zip: loading an SB3 policy unpickles code"):
        try:
            make("pace", path=evil)
        except Exception:  # the payload replaced clip_range with a file object: SB3 may refuse it
            pass
    assert marker.exists()  # what the warning says: the zip's code ran
    with warnings.catch_warnings():
        warnings.simplefilter("error", UntrustedPolicyWarning)
        make("pace")  # the shipped policy loads without a warning
