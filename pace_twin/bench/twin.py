"""The policies in the MuJoCo digital twin: waits, cost, safety, robot action durations, and the POMDP beside it.

Cells (all cached, spread over the executor's workers or a Ray cluster):

- ``twin``: one per (policy, chunk of ``twin_chunk`` seeds): :func:`pace_twin.policies.twin.twin_runner`
  runs each seed's episode in physics to its end and :meth:`summary` gives one record (see
  :mod:`pace_twin.bench.twin_tables`). With ``twin_faults`` set and a twin whose driver takes a
  ``faults`` option (feature-detected by :func:`driver_options`, never assumed), a second set of cells runs
  ``twin_fault_seeds`` seeds per policy with those faults.
- ``twin-pomdp``: the same policies on the same seeds in ``PaceAssembly-v0`` (test split), with the human
  durations the POMDP drew, for the twin-vs-POMDP table.

Plug-in estimators get a ``pace[...]`` variant fed their phase, as in the assembly part. Keys of the twin's
summary that older drivers lack (``safety``, ``sensor``, ``end_reason``) are read where present: absent ones
show as n/a, never as zeros. An episode *ended early* when it did not complete the three joint actions; its
reason is the driver's ``end_reason`` where it gives one, else what the summary shows (truncated at the
decision limit, cut at ``twin_max_time_s``).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

from pace_twin.bench._common import load_data
from pace_twin.bench.assembly import JOINTS, _chunks, policy_key, policy_variants
from pace_twin.bench.cells import Cell, CellRun
from pace_twin.bench.report import Report, matplotlib_agg
from pace_twin.bench.timeline import timeline_figure
from pace_twin.bench.twin_tables import (
    REFERENCE,
    durations_table,
    ended_early_table,
    faults_effect_table,
    paired_table,
    safety_table,
    twin_vs_pomdp_table,
    waits_table,
)
from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, N_JOINT_ACTIONS

__all__ = ["plan", "run_cell", "run_pomdp_cell", "aggregate", "driver_options", "fault_seeds", "robot_durations"]

#: Simulated seconds advanced per call when an episode is cut at ``twin_max_time_s``.
STEP_S = 5.0
#: The seed whose episode each policy's timeline figure shows, and its phase sampling period (s).
TIMELINE_SEED = 0
TRACE_S = 0.2
#: Label suffix of the faults-on episodes in the tables that list both.
FAULTS_SUFFIX = " +faults"


@functools.lru_cache(maxsize=1)
def driver_options() -> frozenset[str]:
    """The keyword options the twin's episode driver accepts (the ``TwinRunner`` that
    :func:`pace_twin.policies.twin.twin_runner` builds, and ``PaceTwin-v0`` behind it when the runner passes
    keywords on), read from their signatures: how this part knows whether the twin takes ``faults``."""
    import importlib
    import inspect

    runner = next(cls for module in ("pace_twin.policies.twin", "pace_twin.twin.runner")
                  if (cls := getattr(importlib.import_module(module), "TwinRunner", None)) is not None)
    params = inspect.signature(runner).parameters
    names = {n for n, p in params.items() if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)}
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        from pace_twin.envs.twin_env import PaceTwinEnv

        names |= set(inspect.signature(PaceTwinEnv).parameters)
    return frozenset(names)


def fault_seeds(config) -> int:
    """Faults-on episodes per policy this suite runs: 0 without ``twin_faults`` or without a twin that takes
    a ``faults`` option."""
    n = config.twin_seeds if config.twin_fault_seeds is None else config.twin_fault_seeds
    return int(n) if config.twin_faults and n and "faults" in driver_options() else 0


def plan(config) -> list[Cell]:
    cells = []
    for label, policy, est in policy_variants(config):
        common = {"label": label, "policy": policy, "estimator": est,
                  "estimator_key": config.estimator_keys.get(est, ""), "data": config.data,
                  "data_key": config.data_key} | policy_key(policy)
        for seeds in _chunks(config.twin_seeds, config.twin_chunk):
            cells.append(Cell(config.name, "twin", "pace_twin.bench.twin:run_cell",
                              {**common, "max_time_s": config.twin_max_time_s}, seeds, label))
        n_faults = fault_seeds(config)
        for seeds in _chunks(n_faults, config.twin_chunk) if n_faults else ():
            cells.append(Cell(config.name, "twin", "pace_twin.bench.twin:run_cell",
                              {**common, "max_time_s": config.twin_max_time_s, "faults": dict(config.twin_faults)},
                              seeds, f"{label}-faults"))
        for seeds in _chunks(max(config.twin_seeds, n_faults), config.assembly_chunk):
            cells.append(Cell(config.name, "twin-pomdp", "pace_twin.bench.twin:run_pomdp_cell", common, seeds,
                              label))
    return cells


def robot_durations(actions: list[dict]) -> dict[str, list[float]]:
    """Durations (s) of the robot's completed actions from a twin summary's ``actions``, by kind
    (:func:`pace_twin.twin.events.robot_kind`: ``sort`` for every cube-sorting move, ``prepare A1``,
    ``joint A1``, ``homing A1``, ...)."""
    from pace_twin.twin.events import robot_kind

    out: dict[str, list[float]] = {}
    for a in actions:
        kind = robot_kind(a)
        if kind is not None:
            out.setdefault(kind, []).append(float(a["duration"]))
    return out


def _human_durations(actions: list[dict]) -> dict[str, float]:
    out: dict[str, float] = {}
    for a in actions:
        if a.get("actor") == "human":
            out[str(a["action"])] = out.get(str(a["action"]), 0.0) + float(a["duration"])
    return out


def _end_reason(s: dict, end: float) -> str | None:
    """None for an episode that completed the assembly, else why it ended early."""
    if int(s["joint_actions_done"]) >= N_JOINT_ACTIONS:
        return None
    for key in ("end_reason", "reason"):  # the driver's own words, where it gives them
        if s.get(key):
            return str(s[key])
    if s["truncated"]:
        return "truncated at the decision limit"
    if math.isfinite(end) and float(s["sim_time_s"]) >= end - 1e-9:
        return f"cut at {end:g} s of simulated time"
    return "not completed"


def _episode(p: dict, seed: int, trace: bool) -> tuple[dict, dict | None]:
    from pace_twin.policies.twin import twin_runner

    kwargs = {"dataset": load_data(p["data"])} if p["data"] else {}
    if p["estimator"] is not None:
        kwargs["estimator"] = p["estimator"]
    if p.get("faults"):
        kwargs["faults"] = dict(p["faults"])
    runner = twin_runner(p["policy"], seed, split="test", **kwargs)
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
    reason = _end_reason(s, end)
    record = {"policy": p["label"], "seed": seed, "cost": float(s["cost"]),
              "truncated": bool(s["truncated"] or reason is not None), "end_reason": reason,
              "faults": p.get("faults") or None, "sim_time_s": float(s["sim_time_s"]),
              "wall_time_s": float(s["wall_time_s"]), "cubes_sorted": int(s["cubes_sorted"]),
              "joint_actions_done": int(s["joint_actions_done"]), "decisions": int(s["decisions"]),
              "robot_durations": robot_durations(s["actions"]), "human_durations": _human_durations(s["actions"]),
              "safety": s.get("safety"), "sensor": s.get("sensor"), "pace_twin_version": s.get("pace_twin_version")}
    for j in JOINTS:
        record[j] = {k: float(s["waits"][j][k]) for k in ("human_wait", "robot_wait")}
    timeline = None
    if trace:
        timeline = {"policy": p["label"], "seed": seed, "phases": phases, "actions": s["actions"],
                    "events": s["events"], "waits": s["waits"], "cost": float(s["cost"])}
    return record, timeline


def run_cell(cell: Cell, scratch: Path) -> dict:
    """Every seed of ``cell`` in the twin: ``{"label", "records"}`` (and ``"timeline"`` for the traced seed)."""
    p = cell.params
    out: dict = {"label": p["label"], "records": []}
    for seed in cell.seed_list:
        record, timeline = _episode(p, seed, trace=seed == TIMELINE_SEED and not p.get("faults"))
        out["records"].append(record)
        if timeline is not None:
            out["timeline"] = timeline
    return out


def run_pomdp_cell(cell: Cell, scratch: Path) -> dict:
    """The cell's policy on its seeds in ``PaceAssembly-v0`` (test split), as the assembly part runs it, with
    the human durations each reset drew (``human_durations``)."""
    import gymnasium as gym

    import pace_twin.envs  # noqa: F401  (registers the environments)
    from pace_twin.policies import make
    from pace_twin.policies.evaluation import run_episode

    p = cell.params
    policy = make(p["policy"])
    kwargs = {**policy.env_kwargs, "dataset": load_data(p["data"]), "split": "test"}
    if p["estimator"] is not None:
        kwargs["estimator"] = p["estimator"]
    env = gym.make("pace_twin/PaceAssembly-v0", disable_env_checker=True, **kwargs)
    records = []
    try:
        for seed in cell.seed_list:
            record = run_episode(env, policy, seed)
            human = env.unwrapped.episode.human
            record.update(policy=p["label"], human_durations={a.name: float(human[j]) for j, a
                                                              in enumerate(HUMAN_ACTIONS) if not a.is_joint})
            records.append(record)
    finally:
        env.close()
    return {"label": p["label"], "records": records}


def _sort(records: list[dict], order: list[str]) -> list[dict]:
    return sorted(records, key=lambda r: (order.index(r["policy"]) if r["policy"] in order else len(order),
                                          bool(r.get("faults")), r["seed"]))


def _faults_note(config) -> str:
    if fault_seeds(config):
        opts = ", ".join(f"{k}={v:g}" if isinstance(v, (int, float)) else f"{k}={v}"
                         for k, v in sorted(config.twin_faults.items()))
        return f"Faults on: {opts}, {fault_seeds(config)} episode(s) per policy."
    if not config.twin_faults or (config.twin_fault_seeds == 0):
        return "Faults on: not run in this suite (no `twin_faults` or `twin_fault_seeds` = 0)."
    return ("Faults on: not run: this twin's episode driver takes no `faults` option (feature-detected), so "
            "there is no faults-on comparison.")


def _section_text(config, records: list[dict]) -> str:
    sensors = {repr(r["sensor"]) for r in records if r.get("sensor") is not None}
    sensor = next((r["sensor"] for r in records if r.get("sensor") is not None), None)
    text = (f"`pace_twin.policies.twin.twin_runner`: each policy decides inside physics on {config.twin_seeds} "
            f"seed(s) of the test split (cells of {config.twin_chunk} seed(s)); waits, cost and the robot's "
            f"action durations are what the twin's episode summary reports. ")
    if config.twin_max_time_s:
        text += f"Episodes are stopped at {config.twin_max_time_s:g} s of simulated time (ended early). "
    if sensor is None:
        text += "The estimator reads the hand's position from physics (this twin reports no sensor model). "
    elif len(sensors) > 1:
        text += f"The estimator's sensor: {len(sensors)} different settings (see raw/twin.json). "
    else:
        text += "The estimator's sensor: " + (", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                                                        for k, v in sorted(sensor.items()))
                                              if isinstance(sensor, dict) else str(sensor)) + ". "
    return text + _faults_note(config) + (" Intervals: Student t at 95 %, paired over shared seeds where "
                                          "policies, or the twin and the POMDP, are compared.")


def aggregate(config, run: CellRun, report: Report) -> dict:
    from pace_twin.policies import aggregate as summarise

    cells = run.of_kind("twin")
    order = [label for label, _, _ in policy_variants(config)]
    records = _sort([r for c in cells for r in c["result"]["records"]], order)
    report.section("The policies in the MuJoCo twin", _section_text(config, records))
    if not records:
        return {}
    off = [r for r in records if not r.get("faults")]
    on = [r for r in records if r.get("faults")]
    pomdp = _sort([r for c in run.of_kind("twin-pomdp") for r in c["result"]["records"]], order)
    report.raw("twin", records)
    if pomdp:
        report.raw("twin_pomdp", pomdp)
    speed = sum(r["sim_time_s"] for r in records) / max(sum(r["wall_time_s"] for r in records), 1e-9)
    paired = versus = None
    if off:
        table = waits_table("twin_waits", "Waits (A1-A3 summed) and cost in the twin, faults off (test split; "
                            "mean, t 95 % half-width)", off, order)
        table.reading += f" Physics ran {speed:.1f}x faster than real time on average (all twin episodes)."
        report.table(table)
        paired = paired_table("twin_paired", f"Twin: each policy minus {REFERENCE} on the same seeds, faults off",
                              off, order)
        if paired is not None:
            report.table(paired)
    if on:
        options = _faults_note(config).removeprefix("Faults on: ").rstrip(".")
        report.table(waits_table("twin_waits_faults", f"Waits and cost in the twin, faults on ({options})", on,
                                 order))
        effect = faults_effect_table(off, on, order, options)
        if effect is not None:
            report.table(effect)
    both = off + [dict(r, policy=r["policy"] + FAULTS_SUFFIX) for r in on]
    both_order = order + [lab + FAULTS_SUFFIX for lab in order]
    report.table(safety_table(both, both_order))
    report.table(durations_table(both, both_order))
    report.table(ended_early_table(both, both_order))
    if pomdp:
        versus = twin_vs_pomdp_table(records, pomdp, order, tolerance_s=float(load_data(config.data).dt),
                                     faults_note=_faults_note(config))
        if versus is not None:
            report.table(versus)
    if paired is not None or versus is not None:
        report.figure("twin_differences", _differences_figure(matplotlib_agg(), paired, versus),
                      f"Cost differences with paired t 95 % intervals: each policy minus {REFERENCE} in the twin "
                      "(left), the twin minus the POMDP on the same seeds (right; faults off and on).")
    timelines = {c["result"]["label"]: c["result"]["timeline"] for c in cells if "timeline" in c["result"]}
    for label in [lab for lab in order if lab in timelines]:
        t = timelines[label]
        report.figure(f"timeline_{_slug(label)}", timeline_figure(matplotlib_agg(), t),
                      f"Episode timeline of {label}, seed {t['seed']}: human, robot and joint actions (bars), "
                      f"waits (hatched), decisions (ticks: C continue sorting, A assist), estimated and true "
                      f"phase of the human's action.")
    return {"twin": summarise(off)} if off else {}


def _differences_figure(plt, paired, versus):
    """Forest plots of the cost differences (columns 7-9 of ``twin_paired``, 8-10 of ``twin_vs_pomdp``)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.4))
    panels = [(axes[0], [(r[0], "off", r[7], r[8], r[9]) for r in paired.rows] if paired else [],
               f"twin: cost minus {REFERENCE} (s)"),
              (axes[1], [(r[0], r[1], r[8], r[9], r[10]) for r in versus.rows] if versus else [],
               "cost, twin minus POMDP (s)")]
    for ax, rows, label in panels:
        for k, (policy, faults, mean, lo, hi) in enumerate(rows):
            err = [[mean - lo], [hi - mean]] if lo is not None and math.isfinite(lo) else None
            ax.errorbar(mean, k, xerr=err, fmt="o", color="C3" if faults == "on" else "C0", capsize=3)
        ax.axvline(0.0, color="grey", linewidth=0.8)
        ax.set_yticks(range(len(rows)), [f"{p} (faults)" if f == "on" else p for p, f, *_ in rows], fontsize=8)
        ax.invert_yaxis()
        ax.set_xlabel(label)
    fig.tight_layout()
    return fig


def _slug(label: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in label)
