"""A policy in the physics twin: resolve it, read what it needs, and hand that to the twin explicitly.

The twin (:mod:`pace_twin.twin`) knows nothing of policy names: :class:`~pace_twin.twin.TwinRunner` takes a
policy object and the estimator, the phase switch and the button press as arguments. This module is the
one place that derives them from a policy (its ``env_kwargs``, and the explicit query's button).
"""

from __future__ import annotations

from typing import Any

__all__ = ["resolve", "twin_options", "twin_runner", "run_twin_episode"]


def resolve(policy):
    """A policy object: ``policy`` itself, or :func:`pace_twin.policies.make` of a name."""
    if isinstance(policy, str):
        from pace_twin.policies import make

        return make(policy)
    return policy


def twin_options(policy, estimator: str | None = None, estimator_params: dict | None = None) -> dict[str, Any]:
    """The twin's keyword arguments for ``policy`` (an object): ``estimator``, ``estimator_params`` and
    ``phase`` from its ``env_kwargs`` unless given, ``press_button`` for the explicit query."""
    kwargs = dict(getattr(policy, "env_kwargs", {}) or {})
    return {"estimator": estimator or kwargs.get("estimator"),
            "estimator_params": estimator_params if estimator_params is not None else kwargs.get("estimator_params"),
            "phase": bool(kwargs.get("phase", True)),
            "press_button": getattr(policy, "name", None) == "explicit"}


def twin_runner(policy, seed: int, *, estimator: str | None = None, estimator_params: dict | None = None,
                **kwargs):
    """A :class:`~pace_twin.twin.TwinRunner` of ``policy`` (a name or an object) on ``seed``.

    ``estimator``, ``estimator_params`` override what the policy asks for; ``kwargs`` (``dataset``,
    ``split``, ``lam``, ``max_decisions``, ``demonstrations``, ``robot_xml``) go to the runner.
    """
    from pace_twin.twin.runner import TwinRunner

    policy = resolve(policy)
    return TwinRunner(policy, seed, **twin_options(policy, estimator, estimator_params), **kwargs)


def run_twin_episode(policy, seed: int, **kwargs) -> dict:
    """One seed headless, to the end: the summary dict (what ``pace-twin twin run`` writes)."""
    return twin_runner(policy, seed, **kwargs).run()
