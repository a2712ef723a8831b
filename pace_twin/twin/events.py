"""The record of one twin episode: its events, its actions, and the waits between events.

:class:`EpisodeLog` keeps ``events`` ((time s, what happened) in order), ``actions`` (one dict per finished
action: ``actor`` (robot, human, joint), ``action``, ``start``, ``end``, ``duration`` and what the action
adds, e.g. a sorting move's ``cube``, ``landed``, ``retries``), and the
:class:`~pace_twin.tasks.timeline.WaitLedger` into which the twin reports, as they happen in physics,
when the human reached a joint action, when the robot was prepared and when the joint action started.
"""

from __future__ import annotations

from pace_twin.tasks.chair_assembly import N_JOINT_ACTIONS
from pace_twin.tasks.timeline import WaitLedger

__all__ = ["EpisodeLog"]


class EpisodeLog:
    """Events, actions and waits of one episode (see the module docstring); ``lam`` weighs human idle time."""

    def __init__(self, lam: float):
        self.ledger = WaitLedger(N_JOINT_ACTIONS, lam)
        self.events: list[tuple[float, str]] = []
        self.actions: list[dict] = []

    def event(self, t: float, what: str) -> None:
        self.events.append((float(t), what))

    def action(self, actor: str, name: str, start: float, end: float, **extra) -> dict:
        record = {"actor": actor, "action": name, "start": start, "end": end, "duration": end - start, **extra}
        self.actions.append(record)
        return record

    def waits(self, t: float) -> dict[str, dict[str, float]]:
        return self.ledger.waits(t)

    def cost(self, t: float) -> float:
        waits = self.ledger.waits(t).values()
        return sum(w["robot_wait"] for w in waits) + self.ledger.lam * sum(w["human_wait"] for w in waits)
