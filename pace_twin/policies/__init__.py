"""Assistance policies: explicit query, PACE w/o phase, PACE w/EU, PACE, and the hindsight oracle.

    from pace_twin.policies import make, evaluate
    policy = make("pace")                       # the shipped PPO policy (OS-DTW-WP phase)
    result = evaluate(["explicit", "pace", "oracle"], seeds=1000, split="test")
    result.summary["pace"]["cost"]              # {"mean": ..., "ci95": [lo, hi]}
"""

from __future__ import annotations

from pathlib import Path

from pace_twin.policies.base import Policy
from pace_twin.policies.baselines import ExplicitQuery, Oracle
from pace_twin.policies.evaluation import Evaluation, aggregate, evaluate, paired_costs, run_episode
from pace_twin.policies.twin import run_twin_episode, twin_runner

__all__ = ["Policy", "ExplicitQuery", "Oracle", "PPOPolicy", "make", "available", "evaluate", "aggregate",
           "paired_costs", "run_episode", "Evaluation", "train", "TRAINED_POLICIES", "is_policy_folder",
           "policy_fingerprint", "twin_runner", "run_twin_episode"]

#: The shipped PPO policies: name -> (estimator, uses the phase).
TRAINED_POLICIES = {"no-phase": ("os-dtw-wp", False), "pace-eu": ("os-dtw-eu", True), "pace": ("os-dtw-wp", True)}


def available() -> tuple[str, ...]:
    """Names :func:`make` accepts."""
    return ("explicit", *TRAINED_POLICIES, "oracle")


def make(name: str, **params) -> Policy:
    """Build a policy by name.

    ``explicit`` and ``oracle`` (``lam=``) need nothing else; ``no-phase``, ``pace-eu`` and ``pace`` load
    the shipped PPO policy from ``pace_twin/policies/trained/<name>/``, or the folder given as ``path=``.
    Any other ``name`` that is a trained policy folder (``model.zip`` and ``config.json``, as written by
    ``pace-twin train``, e.g. on a plug-in estimator's phase) loads that folder: it runs with the
    estimator recorded in its ``config.json``.
    """
    if name == "explicit":
        if params:
            raise ValueError(f"policy 'explicit': takes no parameters, got {sorted(params)}")
        return ExplicitQuery()
    if name == "oracle":
        return Oracle(**params)
    if name in TRAINED_POLICIES:
        from pace_twin.policies.ppo import TRAINED_DIR, PPOPolicy

        path = Path(params.pop("path", TRAINED_DIR / name))
        if params:
            raise ValueError(f"policy {name!r}: unknown parameters {sorted(params)}; expected 'path'")
        return PPOPolicy(path, name=name)
    if is_policy_folder(name):
        from pace_twin.policies.ppo import PPOPolicy

        if params:
            raise ValueError(f"policy {name!r}: a policy folder takes no parameters, got {sorted(params)}")
        return PPOPolicy(Path(name))
    raise ValueError(f"policy: unknown name {name!r}; expected one of {', '.join(available())} or a trained "
                     "policy folder (with model.zip and config.json)")


def policy_fingerprint(name) -> str:
    """16 hex digits of a policy folder's ``model.zip`` and ``config.json`` ("" for a named policy: the
    shipped ones are part of the benchmark's inputs fingerprint)."""
    if not is_policy_folder(name):
        return ""
    import hashlib

    h = hashlib.sha256()
    for f in ("model.zip", "config.json"):
        h.update((Path(str(name)) / f).read_bytes())
    return h.hexdigest()[:16]


def is_policy_folder(name) -> bool:
    """Whether ``name`` is a path to a trained policy folder (``model.zip`` and ``config.json``)."""
    path = Path(str(name))
    return path.is_dir() and (path / "model.zip").is_file() and (path / "config.json").is_file()


def __getattr__(name):  # the SB3-backed pieces load lazily
    if name in ("PPOPolicy", "train"):
        from pace_twin.policies import ppo

        return getattr(ppo, name)
    raise AttributeError(name)
