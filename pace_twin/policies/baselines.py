"""Baselines without learning: the explicit query and the hindsight oracle (paper 3.5)."""

from __future__ import annotations

import numpy as np

from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, N_HUMAN_ACTIONS
from pace_twin.tasks.cube_sorting import N_ROBOT_TASK_ACTIONS
from pace_twin.tasks.observation import Decision
from pace_twin.tasks.timeline import EpisodeDurations, optimal_decisions

__all__ = ["ExplicitQuery", "Oracle"]

_JOINT = np.array([a.is_joint for a in HUMAN_ACTIONS])


class ExplicitQuery:
    """The human presses the button when its part is done; the robot assists at its next decision point.

    The press is visible in the observation: the current human action is a joint action exactly when the
    human has finished and waits, so the robot finishes its current move (or homing) and then prepares.
    Robot idle is zero by design.
    """

    name = "explicit"
    env_kwargs = {"phase": False}

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict) -> int:
        human = observation[N_ROBOT_TASK_ACTIONS:N_ROBOT_TASK_ACTIONS + N_HUMAN_ACTIONS]
        return Decision.ASSIST if bool(_JOINT[int(np.argmax(human))]) else Decision.CONTINUE


class Oracle:
    """Hindsight lower bound: the exactly optimal decision sequence for the episode's sampled timeline.

    Needs ``info["timeline"]`` (the :class:`~pace_twin.tasks.timeline.EpisodeDurations` as a dict) in the
    reset's info, and ``info["decision_count"]`` at every step.

    Args:
        lam: weight of human idle in the cost it minimises (the environment's ``lam``).
    """

    name = "oracle"
    env_kwargs = {"phase": False}

    def __init__(self, lam: float = 3.0):
        self.lam = float(lam)
        self.plan: list[int] = []
        self.planned_cost: float | None = None

    def reset(self, seed: int | None = None) -> None:
        self.plan, self.planned_cost = [], None

    def act(self, observation: np.ndarray, info: dict) -> int:
        if "timeline" in info:
            durations = EpisodeDurations.from_dict(info["timeline"])
            self.plan, self.planned_cost = optimal_decisions(durations, self.lam)
        k = int(info["decision_count"])
        if not self.plan:
            raise ValueError("oracle: info['timeline'] (the episode's sampled durations) missing at reset")
        return self.plan[k] if k < len(self.plan) else Decision.ASSIST
