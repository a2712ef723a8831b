"""Assistance policies: explicit query, PACE w/o phase, PACE w/EU, PACE, and the hindsight oracle.

    from pace_twin.policies import make, evaluate
    policy = make("pace")                       # the shipped PPO policy (OS-DTW-WP phase)
    result = evaluate(["explicit", "pace", "oracle"], seeds=1000, split="test")
    result.summary["pace"]["cost"]              # {"mean": ..., "ci95": [lo, hi]}

Policies resolve through :mod:`pace_twin.policies.registry` (built-ins, :func:`register`, entry points of
the group ``pace_twin.policies``, trained policy folders, ``module:attr`` paths).
"""

from __future__ import annotations

from pace_twin.policies.base import Policy
from pace_twin.policies.baselines import ExplicitQuery, Oracle
from pace_twin.policies.evaluation import Evaluation, aggregate, evaluate, paired_costs, run_episode
from pace_twin.policies.registry import (
    ENTRY_POINT_GROUP,
    TRAINED_POLICIES,
    available,
    is_policy_folder,
    make,
    policy_fingerprint,
    register,
    resolve,
)
from pace_twin.policies.twin import run_twin_episode, twin_runner

__all__ = ["Policy", "ExplicitQuery", "Oracle", "PPOPolicy", "make", "available", "evaluate", "aggregate",
           "paired_costs", "run_episode", "Evaluation", "train", "TRAINED_POLICIES", "is_policy_folder",
           "policy_fingerprint", "register", "resolve", "ENTRY_POINT_GROUP", "twin_runner", "run_twin_episode"]


def __getattr__(name):  # the SB3-backed pieces load lazily
    if name in ("PPOPolicy", "train"):
        from pace_twin.policies import ppo

        return getattr(ppo, name)
    raise AttributeError(name)
