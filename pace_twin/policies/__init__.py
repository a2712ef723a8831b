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

__all__ = ["Policy", "ExplicitQuery", "Oracle", "PPOPolicy", "make", "available", "evaluate", "aggregate", "paired_costs",
           "run_episode", "Evaluation", "train", "TRAINED_POLICIES"]

#: The shipped PPO policies: name -> (estimator, uses the phase).
TRAINED_POLICIES = {"no-phase": ("os-dtw-wp", False), "pace-eu": ("os-dtw-eu", True), "pace": ("os-dtw-wp", True)}


def available() -> tuple[str, ...]:
    """Names :func:`make` accepts."""
    return ("explicit", *TRAINED_POLICIES, "oracle")


def make(name: str, **params) -> Policy:
    """Build a policy by name.

    ``explicit`` and ``oracle`` (``lam=``) need nothing else; ``no-phase``, ``pace-eu`` and ``pace`` load
    the shipped PPO policy from ``pace_twin/policies/trained/<name>/``, or the folder given as ``path=``.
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
    raise ValueError(f"policy: unknown name {name!r}; expected one of {', '.join(available())}")


def __getattr__(name):  # the SB3-backed pieces load lazily
    if name in ("PPOPolicy", "train"):
        from pace_twin.policies import ppo

        return getattr(ppo, name)
    raise AttributeError(name)
