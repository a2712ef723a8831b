"""The record of one twin episode: its events, its actions, and the waits between events.

:class:`EpisodeLog` keeps ``events`` ((time s, what happened) in order), ``actions`` (one dict per finished
action: ``actor`` (robot, human, joint), ``action``, ``start``, ``end``, ``duration``, what the action
adds, e.g. a sorting move's ``cube``, ``landed``, ``retries``, and its ``kind``
(:class:`~pace_twin.tasks.records.ActionKind`)), and the
:class:`~pace_twin.tasks.timeline.WaitLedger` into which the twin reports, as they happen in physics,
when the human reached a joint action, when the robot was prepared and when the joint action started.
"""

from __future__ import annotations

import numpy as np

from pace_twin.tasks.chair_assembly import N_JOINT_ACTIONS
from pace_twin.tasks.records import ActionKind
from pace_twin.tasks.timeline import WaitLedger

__all__ = ["EpisodeLog", "robot_kind", "robot_duration_spread"]


class EpisodeLog:
    """Events, actions and waits of one episode (see the module docstring); ``lam`` weighs human idle time."""

    def __init__(self, lam: float):
        self.ledger = WaitLedger(N_JOINT_ACTIONS, lam)
        self.events: list[tuple[float, str]] = []
        self.actions: list[dict] = []

    def event(self, t: float, what: str) -> None:
        self.events.append((float(t), what))

    def action(self, kind: ActionKind, name: str, start: float, end: float, **extra) -> dict:
        """Record the finished action ``name`` of ``kind`` from ``start`` to ``end`` (s); ``extra``: what it adds."""
        record = {"actor": kind.actor, "action": name, "start": start, "end": end, "duration": end - start,
                  **extra, "kind": kind.value}
        self.actions.append(record)
        return record

    def waits(self, t: float) -> dict:
        return self.ledger.waits(t)

    def cost(self, t: float) -> float:
        waits = self.ledger.waits(t).values()
        return sum(w["robot_wait"] for w in waits) + self.ledger.lam * sum(w["human_wait"] for w in waits)

    def robot_durations(self) -> dict[str, dict[str, float]]:
        """The spread of the robot's action durations: :func:`robot_duration_spread` of ``actions``."""
        return robot_duration_spread(self.actions)


def robot_kind(action: dict) -> str | None:
    """The group of a robot action record by its ``kind``: ``sort`` (every sorting move), ``prepare A1``,
    ``joint A1``, ``homing A1``, ... (a preparatory action's or homing's joint action id ends its name,
    ``prepare_A1``); None for the human's."""
    kind = ActionKind(action["kind"])
    if kind == ActionKind.SORT:
        return "sort"
    if kind == ActionKind.JOINT:
        return f"joint {action.get('id')}"
    if kind in (ActionKind.PREPARE, ActionKind.HOMING):
        return f"{kind} {str(action['action']).removeprefix(f'{kind}_')}"
    return None


def robot_duration_spread(actions: list[dict]) -> dict[str, dict[str, float]]:
    """Per robot action kind (:func:`robot_kind`): ``n``, ``mean_s``, ``std_s`` (sample), ``min_s``, ``max_s``."""
    by: dict[str, list[float]] = {}
    for a in actions:
        kind = robot_kind(a)
        if kind is not None:
            by.setdefault(kind, []).append(float(a["duration"]))
    return {k: {"n": len(v), "mean_s": float(np.mean(v)), "std_s": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0,
                "min_s": float(min(v)), "max_s": float(max(v))} for k, v in sorted(by.items())}
