"""The policies in the MuJoCo digital twin: waits, cost and the robot's measured action durations.

One cell per (policy, seed): :class:`pace_twin.twin.TwinRunner` runs the episode in physics (the Panda's
sorting moves, preparations and homing take the time their planned motions take; the hand replays a
test demonstration) and its :meth:`summary` gives waits, cost and every action's start and end. Plug-in
estimators get a ``pace[...]`` variant fed their phase, as in the assembly part.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pace_twin.bench._common import load_data
from pace_twin.bench.assembly import JOINTS, episode_table, paired_table, policy_key, policy_variants, reading
from pace_twin.bench.cells import Cell, CellRun
from pace_twin.bench.report import Report, Table, matplotlib_agg
from pace_twin.bench.timeline import timeline_figure
from pace_twin.stats import METHODS_NOTE

__all__ = ["plan", "run_cell", "aggregate"]

#: Simulated seconds advanced per call when an episode is cut at ``twin_max_time_s``.
STEP_S = 5.0
#: The seed whose episode each policy's timeline figure shows, and its phase sampling period (s).
TIMELINE_SEED = 0
TRACE_S = 0.2


def plan(config) -> list[Cell]:
    return [Cell(config.name, "twin", "pace_twin.bench.twin:run_cell",
                 {"label": label, "policy": policy, "estimator": est,
                  "estimator_key": config.estimator_keys.get(est, ""), "max_time_s": config.twin_max_time_s,
                  "data": config.data, "data_key": config.data_key} | policy_key(policy),
                 (seed, seed + 1), label)
            for label, policy, est in policy_variants(config) for seed in range(config.twin_seeds)]


def _robot_durations(actions: list[dict]) -> dict[str, list[float]]:
    """Durations (s) of the robot's completed actions from a twin summary's ``actions``, by kind:
    ``sort`` (every cube-sorting move), ``prepare A1``, ``joint A1``, ``homing A1``, ..."""
    out: dict[str, list[float]] = {}
    for a in actions:
        name = str(a.get("action", ""))
        if a.get("actor") == "robot":
            kind = "sort" if name.startswith("sort_") else name.replace("_", " ", 1)
        elif a.get("actor") == "joint":
            kind = f"joint {a.get('id')}"
        else:
            continue
        out.setdefault(kind, []).append(float(a["duration"]))
    return out


def run_cell(cell: Cell, scratch: Path) -> dict:
    from pace_twin.policies.twin import twin_runner

    p = cell.params
    seed = cell.seed_list[0]
    kwargs = {"dataset": load_data(p["data"])} if p["data"] else {}
    if p["estimator"] is not None:
        kwargs["estimator"] = p["estimator"]
    runner = twin_runner(p["policy"], seed, split="test", **kwargs)
    trace = seed == TIMELINE_SEED
    end = math.inf if p["max_time_s"] is None else p["max_time_s"]
    step = TRACE_S if trace else (60.0 if p["max_time_s"] is None else STEP_S)
    phases: dict[str, list] = {"time": [], "action": [], "estimate": [], "true": []}
    while not runner.done and runner.time < end:  # chunking changes nothing: decisions fall on physics steps
        runner.advance(min(step, end - runner.time))
        if trace:
            status = runner.status()
            phases["time"].append(round(float(status["time"]), 3))
            phases["action"].append(status["human_action"])
            est = status["phase_estimate"]
            phases["estimate"].append(None if est is None else round(float(est), 4))
            phases["true"].append(round(float(status["phase_true"]), 4))
    s = runner.summary()
    record = {"policy": p["label"], "seed": seed, "cost": float(s["cost"]),
              "truncated": bool(s["truncated"] or not s["done"]), "sim_time_s": float(s["sim_time_s"]),
              "wall_time_s": float(s["wall_time_s"]), "cubes_sorted": int(s["cubes_sorted"]),
              "joint_actions_done": int(s["joint_actions_done"]), "decisions": int(s["decisions"]),
              "robot_durations": _robot_durations(s["actions"])}
    for j in JOINTS:
        record[j] = {k: float(s["waits"][j][k]) for k in ("human_wait", "robot_wait")}
    out = {"label": p["label"], "records": [record]}
    if trace:
        out["timeline"] = {"policy": p["label"], "seed": seed, "phases": phases, "actions": s["actions"],
                           "events": s["events"], "waits": s["waits"], "cost": float(s["cost"])}
    return out


def _durations_table(records: list[dict]) -> Table:
    from pace_twin.tasks import DurationModel

    pooled: dict[str, list[float]] = {}
    for r in records:
        for kind, values in r["robot_durations"].items():
            pooled.setdefault(kind, []).extend(values)
    expected = _task_means(DurationModel.from_task())
    order = list(expected)
    rows = [[kind, round(float(np.mean(v)), 6), round(float(np.std(v, ddof=1)), 6) if len(v) > 1 else float("nan"),
             len(v), expected.get(kind, float("nan"))]
            for kind, v in sorted(pooled.items(), key=lambda kv: (order.index(kv[0]) if kv[0] in order
                                                                  else len(order), kv[0]))]
    table = Table("twin_robot_durations", "Robot action durations measured in the twin (all episodes)",
                  ["robot action", "mean (s)", "std (s)", "count", "task model mean (s)"], rows, floatfmt=".3g")
    table.headline = False
    far = [r for r in rows if math.isfinite(r[4]) and abs(r[1] - r[4]) > 0.25 * r[4]]
    table.reading = ("Every measured mean is within 25 % of the task model's." if not far else
                     "Differing by more than 25 % from the task model: " +
                     ", ".join(f"{r[0]} ({r[1]:.1f} s vs {r[4]:.1f} s)" for r in far) + ".") if rows else \
        "No robot action completed."
    return table


def _task_means(task) -> dict[str, float]:
    """The duration model's means (s) under the kinds of :func:`_robot_durations`."""
    from pace_twin.tasks import JOINT_ACTIONS

    out = {"sort": float(np.mean([g[0] for g in task.robot_task]))}
    for j, joint in enumerate(JOINT_ACTIONS):
        for kind in ("prepare", "joint", "homing"):
            out[f"{kind} {joint.id}"] = float(getattr(task, kind)[j][0])
    return out


def aggregate(config, run: CellRun, report: Report) -> dict:
    from pace_twin.policies import aggregate as summarise

    cells = run.of_kind("twin")
    report.section("The policies in the MuJoCo twin",
                   f"`pace_twin.twin.TwinRunner`: each policy decides inside physics on {config.twin_seeds} "
                   f"seed(s) of the test split; the robot's durations come from its planned motions."
                   + (f" Episodes stopped at {config.twin_max_time_s:g} s of simulated time are marked "
                      "truncated." if config.twin_max_time_s else "") + " " + METHODS_NOTE)
    order = [label for label, _, _ in policy_variants(config)]
    records = [r for c in cells for r in c["result"]["records"]]
    if not records:
        return {}
    records.sort(key=lambda r: (order.index(r["policy"]) if r["policy"] in order else len(order), r["seed"]))
    report.raw("twin", records)
    summary = summarise(records)
    table = episode_table("twin_waits", "Waits and cost in the twin (test split)", summary, order)
    truncated = sum(r["truncated"] for r in records)
    speed = sum(r["sim_time_s"] for r in records) / max(sum(r["wall_time_s"] for r in records), 1e-9)
    table.reading = reading(table.rows) + f" {truncated} of {len(records)} episodes truncated; physics ran " \
                                          f"{speed:.1f}x faster than real time on average."
    report.table(table)
    paired = paired_table("twin_paired", "Twin: cost differences, paired", records, order)
    if paired is not None:
        report.table(paired)
    report.table(_durations_table(records))
    timelines = {c["result"]["label"]: c["result"]["timeline"] for c in cells if "timeline" in c["result"]}
    for label in [lab for lab in order if lab in timelines]:
        t = timelines[label]
        report.figure(f"timeline_{_slug(label)}", timeline_figure(matplotlib_agg(), t),
                      f"Episode timeline of {label}, seed {t['seed']}: human, robot and joint actions (bars), "
                      f"waits (hatched), decisions (ticks: C continue sorting, A assist), estimated and true "
                      f"phase of the human's action.")
    return {"twin": summary}


def _slug(label: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in label)
