"""PACE policies: PPO (Stable-Baselines3) trained in ``PaceAssembly-v0``, saved and loaded from a folder.

A trained policy folder holds ``model.zip`` (the SB3 PPO model), ``vecnormalize.pkl`` (the SB3
``VecNormalize`` of training: its observation statistics, for ``VecNormalize.load``), ``config.json``
(environment options, hyper-parameters, seed, command, versions, wall time, and the same observation
statistics as JSON) and ``learning_curve.csv`` / ``.png``. :func:`train` writes one; :class:`PPOPolicy`
loads one (normalising with the JSON statistics, so it unpickles nothing but ``model.zip``).

An SB3 user reproduces this package's evaluation with SB3 alone::

    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecNormalize
    import pace_twin  # registers the environments

    venv = make_vec_env("pace_twin/PaceAssembly-v0", env_kwargs={"estimator": "os-dtw-wp", "split": "test"})
    venv = VecNormalize.load(f"{folder}/vecnormalize.pkl", venv)
    venv.training, venv.norm_reward = False, False
    model = PPO.load(f"{folder}/model.zip", device="cpu")
    mean_reward, _ = evaluate_policy(model, venv, n_eval_episodes=1000)   # cost = -mean_reward

Both ``model.zip`` and ``vecnormalize.pkl`` are pickles: loading one runs whatever code it carries, so
load them only from a source you trust (:class:`PPOPolicy` warns, :class:`UntrustedPolicyWarning`, for a
folder outside the shipped ones).
"""

from __future__ import annotations

import json
import math
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from pace_twin.files import atomic_write_text, output_folder, staged_folder
from pace_twin.provenance import library_versions

__all__ = ["PPOPolicy", "UntrustedPolicyWarning", "train", "training_env", "vecnormalize_from_config", "TRAINED_DIR",
           "DEFAULT_HYPERPARAMS", "VECNORMALIZE_FILE"]

#: Where the shipped policies live: ``trained/<name>/``.
TRAINED_DIR = Path(__file__).with_name("trained")
#: The SB3 ``VecNormalize`` beside ``model.zip`` (``VecNormalize.load``).
VECNORMALIZE_FILE = "vecnormalize.pkl"


class UntrustedPolicyWarning(UserWarning):
    """A policy is loaded from outside the shipped ones: SB3's ``model.zip`` unpickles code when loaded."""

DEFAULT_HYPERPARAMS = {
    "n_envs": 8,
    "n_steps": 128,
    "batch_size": 256,
    "n_epochs": 5,
    "learning_rate": 3e-4,
    "gamma": 0.995,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.01,
    "net_arch": [64, 64],
}


def _resolved_estimators(estimator: str, params: dict | None) -> dict:
    """Per action, the estimator's repr with the parameters it ran with (tuned defaults + overrides)."""
    from pace_twin.estimators import make
    from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS

    return {a: repr(make(estimator, action=a, **(params or {}))) for a in HUMAN_ONLY_ACTIONS}


class PPOPolicy:
    """A trained PPO policy (deterministic: the most likely action).

    Args:
        path: folder with ``model.zip`` and ``config.json`` (as written by :func:`train`).
        name: the policy's name (default: the folder's name).
    """

    def __init__(self, path: str | Path, name: str | None = None):
        import torch
        from stable_baselines3 import PPO

        path = Path(path)
        for f in ("model.zip", "config.json"):
            if not (path / f).exists():
                raise FileNotFoundError(f"{path / f}: a trained policy folder needs model.zip and config.json")
        try:
            self.config = json.loads((path / "config.json").read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path / 'config.json'}: not valid JSON ({exc})") from None
        for key in ("estimator", "phase", "obs_mean", "obs_var", "clip_obs", "epsilon"):
            if key not in self.config:
                raise ValueError(f"{path / 'config.json'}: missing field {key!r}")
        torch.set_num_threads(1)
        if not path.resolve().is_relative_to(TRAINED_DIR.resolve()):
            warnings.warn(
                f"{path / 'model.zip'}: loading an SB3 policy unpickles code stored in the file, which runs with "
                "your permissions; load policy folders only from a source you trust", UntrustedPolicyWarning,
                stacklevel=2)
        self.model = PPO.load(path / "model.zip", device="cpu")
        self.path = path
        self.name = name or path.name
        self.env_kwargs = {"estimator": self.config["estimator"], "phase": bool(self.config["phase"])}
        if self.config.get("estimator_params"):
            self.env_kwargs["estimator_params"] = dict(self.config["estimator_params"])
        self._mean = np.asarray(self.config["obs_mean"], dtype=np.float32)
        self._scale = 1.0 / np.sqrt(np.asarray(self.config["obs_var"], dtype=np.float64) + self.config["epsilon"])
        self._scale = self._scale.astype(np.float32)
        self._clip = float(self.config["clip_obs"])

    def reset(self, seed: int | None = None) -> None:
        pass

    def normalise(self, observation: np.ndarray) -> np.ndarray:
        """The observation as the network saw it in training (VecNormalize statistics, clipped)."""
        return np.clip((np.asarray(observation, dtype=np.float32) - self._mean) * self._scale, -self._clip, self._clip)

    def act(self, observation: np.ndarray, info: dict) -> int:
        action, _ = self.model.predict(self.normalise(observation), deterministic=True)
        return int(action)


def _curve_callback():
    """SB3 callback recording, per rollout, the mean raw cost of the episodes that ended in it."""
    from stable_baselines3.common.callbacks import BaseCallback

    class LearningCurve(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rows: list[tuple[int, float, int]] = []
            self._costs: list[float] = []

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self._costs.append(-float(info["episode"]["r"]))
            return True

        def _on_rollout_end(self) -> None:
            if self._costs:
                self.rows.append((int(self.num_timesteps), float(np.mean(self._costs)), len(self._costs)))
            self._costs = []

    return LearningCurve()


def _write_curve(out: Path, rows: list[tuple[int, float, int]], title: str) -> None:
    lines = ["timesteps,mean_episode_cost,episodes"] + [f"{t},{c:.4f},{n}" for t, c, n in rows]
    atomic_write_text(out / "learning_curve.csv", "\n".join(lines) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    if rows:
        t = np.array([r[0] for r in rows])
        c = np.array([r[1] for r in rows])
        ax.plot(t, c, lw=0.8, alpha=0.5, label="per rollout")
        k = max(1, len(c) // 20)
        if len(c) >= k:
            smooth = np.convolve(c, np.ones(k) / k, mode="valid")
            ax.plot(t[k - 1:], smooth, lw=1.8, label=f"moving mean ({k})")
    ax.set_xlabel("timesteps (decisions)")
    ax.set_ylabel("episode cost (robot idle + λ human idle), s")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    tmp = out / ".learning_curve.tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(out / "learning_curve.png")


def vecnormalize_from_config(config: dict, venv):
    """The evaluation-mode SB3 ``VecNormalize`` around ``venv`` with the observation statistics of ``config``.

    ``config`` is a trained policy's ``config.json``: ``obs_mean``, ``obs_var`` (12,), ``clip_obs``,
    ``epsilon``, ``timesteps`` and ``hyperparams`` (``gamma``, ``n_envs``). The sample count is what
    training's ``VecNormalize`` counted (SB3's initial 1e-4, the first reset's ``n_envs`` observations, one
    per timestep); it only matters if training continues. Rewards are not normalised: their statistics
    were not kept.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    hp = config["hyperparams"]
    out: Any = VecNormalize(venv, training=False, norm_obs=True, norm_reward=False, clip_obs=float(config["clip_obs"]),
                       gamma=float(hp["gamma"]), epsilon=float(config["epsilon"]))
    out.obs_rms.mean = np.asarray(config["obs_mean"], dtype=np.float64)
    out.obs_rms.var = np.asarray(config["obs_var"], dtype=np.float64)
    out.obs_rms.count = 1e-4 + int(hp["n_envs"]) + int(config["timesteps"])
    return out


def training_env(**env_kwargs):
    """``PaceAssembly-v0`` as PPO sees it: same observations, rewards and episodes, empty ``info``.

    Learning needs no ``info``, and SB3's DummyVecEnv deep-copies every step's ``info``, which costs
    more than the step itself: the environment is made with ``info=False`` (it builds none). It is made
    directly rather than by ``gym.make``, whose wrappers would repeat what it does itself (it refuses a
    step before ``reset`` and truncates after ``max_decisions``, the registered ``max_episode_steps``),
    which keeps training close to the cost of a no-op environment.
    """
    from pace_twin.envs.assembly import PaceAssemblyEnv

    return PaceAssemblyEnv(info=False, **env_kwargs)


def duration_model_provenance() -> dict:
    """The robot duration model the training environments sampled from (``DurationModel.load()``'s file):
    ``file`` (``packaged``, an absolute path, or ``task definitions``), its ``source`` and the first 16 hex
    digits of its SHA-256, so a policy trained on an older model can be told from one trained on today's."""
    import hashlib

    from pace_twin.tasks.durations import DEFAULT_DURATION_FILE, DurationModel, duration_model_path

    path = duration_model_path()
    if path is None:
        return {"file": "task definitions", "source": DurationModel.from_task().source}
    return {"file": "packaged" if path.resolve() == DEFAULT_DURATION_FILE.resolve() else str(path.resolve()),
            "source": DurationModel.load(path).source, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()[:16]}


def train(out: str | Path, *, estimator: str = "os-dtw-wp", phase: bool = True, timesteps: int = 200_000,
          seed: int = 0, split: str = "train", lam: float = 3.0, estimator_params: dict | None = None,
          progress: bool = True, command: str | None = None, dataset=None, **hyperparams) -> dict:
    """Train PPO (MlpPolicy, CPU, one torch thread) in ``PaceAssembly-v0`` and save it to ``out``.

    Observations and rewards are normalised with VecNormalize during training; it is saved as
    ``vecnormalize.pkl`` (for ``VecNormalize.load``) and its observation statistics in ``config.json`` too,
    which :class:`PPOPolicy` reads. ``dataset`` (a :class:`pace_twin.data.Dataset`; default the built-in
    one) holds the demonstrations the environments replay; ``config.json`` then records its ``meta``
    under ``dataset``. ``hyperparams`` override :data:`DEFAULT_HYPERPARAMS`. Returns the config written.

    The policy folder's files are staged and moved into ``out`` together once training is done: a failed
    or interrupted training leaves ``out`` as it was (no folder, if it made one).
    """
    unknown = set(hyperparams) - set(DEFAULT_HYPERPARAMS)
    if unknown:
        raise ValueError(f"train: unknown hyper-parameters {sorted(unknown)}; expected some of {sorted(DEFAULT_HYPERPARAMS)}")
    if not (isinstance(timesteps, int) and timesteps > 0):
        raise ValueError(f"timesteps: expected an integer > 0, got {timesteps!r}")
    hp = {**DEFAULT_HYPERPARAMS, **hyperparams}
    with output_folder(out) as out:
        return _train(out, estimator, phase, timesteps, seed, split, lam, estimator_params, progress, command,
                      dataset, hp)


def _train(out: Path, estimator, phase, timesteps, seed, split, lam, estimator_params, progress, command,
           dataset, hp) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

    torch.set_num_threads(1)
    env_kwargs = {"estimator": estimator, "phase": bool(phase), "split": split, "lam": float(lam)}
    if estimator_params:
        env_kwargs["estimator_params"] = dict(estimator_params)
    made_kwargs = {**env_kwargs, **({"dataset": dataset} if dataset is not None else {})}

    venv: Any = VecNormalize(VecMonitor(DummyVecEnv([lambda: training_env(**made_kwargs)] * int(hp["n_envs"]))),
                        norm_obs=True, norm_reward=True, gamma=float(hp["gamma"]))
    model = PPO("MlpPolicy", venv, n_steps=int(hp["n_steps"]), batch_size=int(hp["batch_size"]),
                n_epochs=int(hp["n_epochs"]), learning_rate=float(hp["learning_rate"]), gamma=float(hp["gamma"]),
                gae_lambda=float(hp["gae_lambda"]), clip_range=float(hp["clip_range"]),
                ent_coef=float(hp["ent_coef"]), policy_kwargs={"net_arch": list(hp["net_arch"])},
                seed=int(seed), device="cpu", verbose=0)
    curve = _curve_callback()
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=curve, progress_bar=progress)
    wall = time.perf_counter() - t0
    config = {
        **env_kwargs,
        "estimator_params": dict(estimator_params or {}),
        "estimator_resolved": _resolved_estimators(estimator, estimator_params) if phase else None,
        "timesteps": int(model.num_timesteps),
        "seed": int(seed),
        "hyperparams": hp,
        "obs_mean": venv.obs_rms.mean.tolist(),
        "obs_var": venv.obs_rms.var.tolist(),
        "clip_obs": float(venv.clip_obs),
        "epsilon": float(venv.epsilon),
        "wall_time_s": round(wall, 1),
        "command": command or " ".join(sys.argv),
        "versions": library_versions(("pace-twin", "gymnasium", "numpy", "stable-baselines3", "torch")),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "final_mean_episode_cost": (float(np.mean([r[1] for r in curve.rows[-10:]])) if curve.rows else math.nan),
        "duration_model": duration_model_provenance(),
        **({"dataset": dataset.meta} if dataset is not None else {}),
    }
    title = f"PPO, estimator {estimator if phase else '(no phase)'}, seed {seed}"
    with staged_folder(out, last=("config.json",)) as stage:  # config.json claims the others: it moves last
        model.save(stage / "model.zip")
        venv.save(stage / VECNORMALIZE_FILE)
        atomic_write_text(stage / "config.json", json.dumps(config, indent=2, default=str) + "\n")
        _write_curve(stage, curve.rows, title)
    venv.close()
    return config
