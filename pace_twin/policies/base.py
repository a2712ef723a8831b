"""The policy interface shared by the abstract POMDP and the physics twin."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Policy"]


@runtime_checkable
class Policy(Protocol):
    """Decides at each robot decision point: 0 continue the robot task, 1 assist.

    ``name`` is the registry name; ``env_kwargs`` the environment options the policy needs (estimator
    name, ``phase``), which evaluation passes to the environment it builds.
    """

    name: str
    env_kwargs: dict[str, Any]

    def reset(self, seed: int | None = None) -> None:
        """Forget the previous episode (called before each episode, after the environment's reset)."""

    def act(self, observation: np.ndarray, info: dict) -> int:
        """The decision for observation (12,) (see :mod:`pace_twin.tasks.observation`) and the step's ``info``."""
