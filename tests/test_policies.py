"""Policies: the registry, the oracle's lower bound, the explicit query, evaluation, the commands, PPO."""

import json

import numpy as np
import pytest

from pace_twin.cli import main
from pace_twin.policies import Policy, available, evaluate, make, run_episode
from pace_twin.policies.ppo import TRAINED_DIR, duration_model_provenance


class RandomPolicy:
    env_kwargs = {"phase": False}

    def __init__(self, p=0.5):
        self.name = f"random-{p}"
        self.p = p
        self.rng = None

    def reset(self, seed=None):
        self.rng = np.random.default_rng(seed)

    def act(self, observation, info):
        return int(self.rng.random() < self.p)


SEEDS = range(40)


@pytest.fixture(scope="module")
def results():
    policies = ["explicit", "no-phase", "pace-eu", "pace", "oracle", RandomPolicy(0.3), RandomPolicy(0.6)]
    return evaluate(policies, SEEDS, "train", progress=False)


def test_make_builds_every_named_policy():
    for name in available():
        policy = make(name)
        assert isinstance(policy, Policy) and policy.name == name
    assert available() == ("explicit", "no-phase", "pace-eu", "pace", "oracle")
    for name in ("no-phase", "pace-eu", "pace"):
        config = json.loads((TRAINED_DIR / name / "config.json").read_text())
        assert config["command"].startswith("pace-twin train") and "seed" in config
        # trained on the packaged duration model as it is now: refitting it means retraining them
        assert config["duration_model"] == duration_model_provenance()
    assert make("pace").env_kwargs == {"estimator": "os-dtw-wp", "phase": True}
    assert make("pace-eu").env_kwargs == {"estimator": "os-dtw-eu", "phase": True}
    assert make("no-phase").env_kwargs["phase"] is False
    with pytest.raises(ValueError, match="unknown name 'nope'"):
        make("nope")
    with pytest.raises(FileNotFoundError, match="model.zip"):
        make("pace", path="/nonexistent/policy")


def test_oracle_cost_is_at_most_every_other_policys_on_the_same_seeds(results):
    by = {}
    for r in results.records:
        by.setdefault(r["policy"], {})[r["seed"]] = r["cost"]
    assert set(by) == {"explicit", "no-phase", "pace-eu", "pace", "oracle", "random-0.3", "random-0.6"}
    for name, costs in by.items():
        for seed in SEEDS:
            assert by["oracle"][seed] <= costs[seed] + 1e-9, (name, seed)
    assert np.mean(list(by["oracle"].values())) < np.mean(list(by["explicit"].values()))


def test_explicit_query_never_keeps_the_robot_waiting(results):
    for r in results.records:
        if r["policy"] == "explicit":
            assert all(r[j]["robot_wait"] == 0.0 for j in ("A1", "A2", "A3"))
            assert r["A1"]["human_wait"] > 0 and not r["truncated"]


def test_evaluation_is_deterministic_per_seed_and_shaped_like_the_tables(results, tmp_path):
    again = evaluate(["explicit", "oracle"], [3, 17], "train", progress=False)
    first = {(r["policy"], r["seed"]): r for r in results.records}
    for r in again.records:
        assert r == first[(r["policy"], r["seed"])]
    s = results.summary["pace"]
    assert set(s) >= {"cost", "A1", "A2", "A3", "n"} and s["n"] == len(SEEDS)
    assert s["cost"]["ci95"][0] <= s["cost"]["mean"] <= s["cost"]["ci95"][1]
    assert set(s["A2"]) == {"human_wait", "robot_wait"}
    results.save(tmp_path)
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["oracle"]["A3"]["robot_wait"]["mean"] == pytest.approx(results.summary["oracle"]["A3"]["robot_wait"]["mean"])
    meta = doc["meta"]
    assert meta["split"] == "train" and meta["n_seeds"] == len(SEEDS)
    assert {"pace-twin", "gymnasium", "stable-baselines3"} <= set(meta["versions"])
    assert set(meta["durations"]["human"]) == {"rail_placing", "screw_placing", "screwing"}
    assert meta["policies"]["pace"]["config"]["seed"] == json.loads((TRAINED_DIR / "pace" / "config.json").read_text())["seed"]
    assert "| pace |" in (tmp_path / "results.md").read_text()
    assert len((tmp_path / "episodes.csv").read_text().splitlines()) == 1 + len(results.records)


def test_eval_command_writes_the_tables(tmp_path, capsys):
    assert main(["eval", "--policies", "explicit,oracle", "--seeds", "5", "--split", "test", "--out",
                 str(tmp_path), "--no-progress"]) == 0
    doc = json.loads((tmp_path / "results.json").read_text())
    assert set(doc) == {"explicit", "oracle", "meta"} and doc["explicit"]["n"] == 5
    assert "explicit" in capsys.readouterr().out
    assert main(["eval", "--policies", "explicit,bogus", "--seeds", "2", "--out", str(tmp_path)]) == 2


@pytest.mark.slow
def test_a_short_ppo_run_beats_a_random_policy(tmp_path):
    from pace_twin.policies import PPOPolicy

    assert main(["train", "--no-phase", "--timesteps", "20480", "--seed", "0", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["command"] == f"pace-twin train --estimator os-dtw-wp --no-phase --timesteps 20480 --seed 0 --split train --out {tmp_path}"
    assert (tmp_path / "model.zip").exists() and (tmp_path / "learning_curve.png").exists()
    assert len((tmp_path / "learning_curve.csv").read_text().splitlines()) > 10
    assert config["timesteps"] >= 20_480 and config["phase"] is False
    assert config["duration_model"] == duration_model_provenance() and config["duration_model"]["file"] == "packaged"
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from pace_twin.policies.ppo import UntrustedPolicyWarning

    env = gym.make("pace_twin/PaceAssembly-v0", phase=False, split="train", disable_env_checker=True)
    saved = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"), DummyVecEnv([lambda: env]))
    assert saved.obs_rms.mean.tolist() == config["obs_mean"] and saved.obs_rms.var.tolist() == config["obs_var"]
    # what pace_twin.policies.ppo.vecnormalize_from_config assumes of the shipped policies' statistics
    assert saved.obs_rms.count == pytest.approx(1e-4 + config["hyperparams"]["n_envs"] + config["timesteps"])
    with pytest.warns(UntrustedPolicyWarning, match="unpickles code"):
        trained = PPOPolicy(tmp_path, name="short")
    seeds = range(500, 560)
    ppo = np.mean([run_episode(env, trained, s)["cost"] for s in seeds])
    rnd = np.mean([run_episode(env, RandomPolicy(0.5), s)["cost"] for s in seeds])
    assert ppo < rnd
