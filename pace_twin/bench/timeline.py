"""The timeline of one twin episode as a figure: who did what when, who waited, what the policy decided,
and how the estimated phase of the human's action followed the true one.

Input: the ``timeline`` record of a twin cell (:mod:`pace_twin.bench.twin`): ``actions`` (``actor``
human / robot / joint, ``action``, ``start``, ``end`` in s of simulated time, ``kind``
(:class:`~pace_twin.tasks.records.ActionKind`)), ``events`` (``time``,
``event``: ``decision 0|1``, ``human reached A1``, ``robot prepared A1``, ``joint action A1 starts``, ...)
and ``phases`` (``time``, ``action``, ``estimate`` in [0, 1] or None, ``true`` in [0, 1]).
"""

from __future__ import annotations

import re

from pace_twin.tasks.cube_sorting import ROBOT_TASK_ACTIONS
from pace_twin.tasks.records import ActionKind

__all__ = ["timeline_figure", "wait_intervals"]

ROWS = ("human", "joint", "robot")
_REACHED = re.compile(r"human reached (A\d+)$")
_PREPARED = re.compile(r"robot prepared (A\d+)$")
_STARTS = re.compile(r"joint action (A\d+) starts$")
_COLOUR = {a.name: a.colour for a in ROBOT_TASK_ACTIONS}  # a sorting move's name: its cube's colour


def _label(action: dict) -> str:
    """A bar's label: a joint action's id, a sorting move's colour, otherwise the action's name."""
    kind = ActionKind(action["kind"])
    if kind == ActionKind.JOINT:
        return str(action.get("id"))
    return _COLOUR[action["action"]] if kind == ActionKind.SORT else str(action["action"])


def wait_intervals(events: list[dict]) -> list[tuple[str, str, float, float]]:
    """``(who, joint id, from, to)``: the human waits from reaching joint action A_l to its start, the
    robot from being prepared for it to its start (empty intervals left out)."""
    reached, prepared, out = {}, {}, []
    for e in events:
        text, t = e["event"], float(e["time"])
        if m := _REACHED.match(text):
            reached[m.group(1)] = t
        elif m := _PREPARED.match(text):
            prepared[m.group(1)] = t
        elif m := _STARTS.match(text):
            jid = m.group(1)
            for who, since in (("human", reached.get(jid)), ("robot", prepared.get(jid))):
                if since is not None and t > since:
                    out.append((who, jid, since, t))
    return out


def timeline_figure(plt, timeline: dict):
    """Two panels over simulated time: action bars with waits and decisions (top), phases (bottom)."""
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(11, 4.8), sharex=True, gridspec_kw={"height_ratios": [1.3, 1]})
    colours = {"human": "C0", "joint": "C2", "robot": "C1"}
    end = max([float(a["end"]) for a in timeline["actions"]] + [0.0])
    for a in timeline["actions"]:
        row = ROWS.index(a["actor"]) if a["actor"] in ROWS else None
        if row is None:
            continue
        start = max(0.0, float(a["start"]))  # the robot's first move began before the human's clock
        ax.broken_barh([(start, float(a["end"]) - start)], (row - 0.35, 0.7), facecolors=colours[a["actor"]],
                       edgecolors="white", linewidth=0.5, alpha=0.85)
        label = _label(a)
        if float(a["end"]) - start > 0.06 * end:
            ax.text(start + (float(a["end"]) - start) / 2, row, label, ha="center", va="center", fontsize=6)
    for who, jid, t0, t1 in wait_intervals(timeline["events"]):
        row = ROWS.index(who)
        ax.broken_barh([(t0, t1 - t0)], (row - 0.45, 0.9), facecolors="none", edgecolors="red", hatch="///",
                       linewidth=0.8)
    decisions = [(float(e["time"]), e["event"].split()[-1]) for e in timeline["events"]
                 if e["event"].startswith("decision ")]
    for t, choice in decisions:
        ax.axvline(t, color="k", linewidth=0.5, alpha=0.35)
        ax.text(t, len(ROWS) - 0.45, "A" if choice == "1" else "C", ha="center", va="bottom", fontsize=6)
    ax.set_yticks(range(len(ROWS)), ROWS)
    ax.set_ylim(-0.6, len(ROWS) - 0.1)
    ax.set_title(f"{timeline['policy']}, seed {timeline['seed']}: cost {timeline['cost']:.1f}; "
                 f"{len(decisions)} decisions (C continue sorting, A assist); hatched red: waiting", fontsize=9)
    ph = timeline["phases"]
    bx.plot(ph["time"], ph["true"], color="k", linewidth=1.0, label="true phase")
    if any(v is not None for v in ph["estimate"]):
        est = [float("nan") if v is None else v for v in ph["estimate"]]
        bx.plot(ph["time"], est, color="C3", linewidth=1.0, label="estimated phase")
    else:
        bx.text(0.5, 0.5, "this policy runs no phase estimator", transform=bx.transAxes, ha="center", fontsize=8)
    for t, _ in decisions:
        bx.axvline(t, color="k", linewidth=0.5, alpha=0.2)
    bx.set_ylim(-0.05, 1.05)
    bx.set_ylabel("phase")
    bx.set_xlabel("simulated time (s)")
    bx.legend(fontsize=7, loc="lower right")
    ax.set_xlim(0, end * 1.01 if end > 0 else 1.0)
    fig.tight_layout()
    return fig
