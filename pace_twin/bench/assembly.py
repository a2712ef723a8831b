"""Collaborative assembly in the abstract POMDP (the paper's Tables 3 and 4).

One cell per (split, policy, chunk of seeds): :func:`pace_twin.policies.evaluate` on
``pace_twin/PaceAssembly-v0``, every policy on the same seeds (same seed, same world). Splits ``train``
(Table 3: the training trajectories) and ``test`` (Table 4: the test trajectories replayed). A plug-in
estimator gets a PACE variant: the shipped PACE policy (trained with OS-DTW-WP) fed the plug-in's phase,
not a policy retrained per plug-in (training one takes minutes; ``pace-twin train --estimator`` does it).
Aggregation (:func:`pace_twin.policies.aggregate`: mean, t or bootstrap 95 % interval; paired cost
differences on the shared seeds, :func:`pace_twin.policies.paired_costs`) runs in the parent over
all chunks, so the numbers do not depend on how the seeds were chunked or which executor ran them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pace_twin.bench._common import load_data
from pace_twin.bench.cells import Cell, CellRun
from pace_twin.bench.report import Report, Table, matplotlib_agg
from pace_twin.stats import METHODS_NOTE
from pace_twin.tasks.chair_assembly import JOINT_IDS

__all__ = ["plan", "run_cell", "aggregate", "policy_variants", "policy_key", "episode_table", "paired_table"]


#: The joint action ids (an alias of :data:`~pace_twin.tasks.chair_assembly.JOINT_IDS`, the one definition).
JOINTS = JOINT_IDS


def policy_variants(config) -> list[tuple[str, str, str | None]]:
    """``(label, policy name, estimator or None)``: the configured policies, then ``pace[<plug-in>]``."""
    out: list[tuple[str, str, str | None]] = [(p, p, None) for p in config.policies]
    out += [(f"pace[{spec}]", "pace", spec) for spec in config.plugins]
    return out


def policy_key(policy: str) -> dict:
    """``{"policy_key": fingerprint}`` for a policy given as a trained folder (its files decide its cells'
    numbers), else ``{}`` (so the ids of the named policies' cells are as before)."""
    from pace_twin.policies import policy_fingerprint

    key = policy_fingerprint(policy)
    return {"policy_key": key} if key else {}


def _chunks(n: int, size: int) -> list[tuple[int, int]]:
    return [(start, min(start + size, n)) for start in range(0, n, max(1, size))]


def plan(config) -> list[Cell]:
    return [Cell(config.name, "assembly", "pace_twin.bench.assembly:run_cell",
                 {"split": split, "label": label, "policy": policy, "estimator": est,
                  "estimator_key": config.estimator_keys.get(est, ""), "data": config.data,
                  "data_key": config.data_key} | policy_key(policy),
                 seeds, f"{split}-{label}")
            for split in config.assembly_splits for label, policy, est in policy_variants(config)
            for seeds in _chunks(config.assembly_seeds, config.assembly_chunk)]


def run_cell(cell: Cell, scratch: Path) -> dict:
    from pace_twin.policies import evaluate

    p = cell.params
    env_kwargs = {"dataset": load_data(p["data"])}
    if p["estimator"] is not None:
        env_kwargs["estimator"] = p["estimator"]
    ev = evaluate([p["policy"]], cell.seed_list, p["split"], env_kwargs=env_kwargs, progress=False)
    records = [{**r, "policy": p["label"]} for r in ev.records]
    return {"split": p["split"], "label": p["label"], "records": records}


def episode_table(name: str, title: str, summary: dict, order: list[str]) -> Table:
    """Waits per joint action and cost, mean over episodes, from :func:`pace_twin.policies.aggregate`."""
    rows = []
    for label in order:
        if label not in summary:
            continue
        e = summary[label]
        waits = [e[j][k]["mean"] for j in JOINT_IDS for k in ("human_wait", "robot_wait")]
        cost = e["cost"]
        half = (cost["ci95"][1] - cost["ci95"][0]) / 2 if e["n"] > 1 else float("nan")  # no interval from 1
        rows.append([label, *waits, cost["mean"], half, e["n"]])
    cols = ["policy", *[f"{j} {w} wait (s)" for j in JOINT_IDS for w in ("human", "robot")], "cost", "cost ±95%",
            "episodes"]
    return Table(name, title, cols, rows, floatfmt=".2f")


def paired_table(name: str, title: str, records: list[dict], order: list[str]) -> Table | None:
    """Each policy's cost minus PACE's, paired on the seeds both ran; None without PACE or a second policy."""
    from pace_twin.policies import paired_costs
    from pace_twin.policies.evaluation import REFERENCE

    paired = paired_costs(records, REFERENCE)
    rows = [[label, d["mean"], d["ci95"][0], d["ci95"][1], d["method"], d["n"]]
            for label in order if (d := paired.get(label)) is not None]
    if not rows:
        return None
    cols = ["policy", f"cost - {REFERENCE} (s)", "95% lo", "95% hi", "interval", "shared seeds"]
    clear = [r[0] for r in rows if r[2] > 0 or r[3] < 0]
    text = (f"Paired on shared seeds: the interval excludes 0 (a real difference from {REFERENCE}) for "
            + (", ".join(clear) if clear else "no policy") + ".")
    return Table(name, title, cols, rows, reading=text, floatfmt=".2f", headline=False)


def reading(rows: list[list]) -> str:
    """What a person should see in a waits/cost table: best policy without hindsight, and the paper's checks."""
    by = {r[0]: r for r in rows}
    if not rows:
        return "No results."
    fair = [r for r in rows if r[0] != "oracle"]
    best = min(fair or rows, key=lambda r: r[7])
    text = [f"lowest cost without hindsight: {best[0]} ({best[7]:.1f})"]
    if "oracle" in by:
        text.append(f"oracle (hindsight bound) {by['oracle'][7]:.1f}")
    if "explicit" in by:
        human = {r[0]: r[1] + r[3] + r[5] for r in rows}
        worst = max(human, key=human.__getitem__)
        text.append(f"most human waiting: {worst} ({human[worst]:.1f} s over A1-A3)")
    if "pace" in by and "no-phase" in by:
        robot_pace = by["pace"][2] + by["pace"][4] + by["pace"][6]
        robot_np = by["no-phase"][2] + by["no-phase"][4] + by["no-phase"][6]
        if robot_np > 0:
            text.append(f"PACE's robot wait is {robot_pace / robot_np:.2f}x that of PACE w/o phase")
        order = [k for k in ("oracle", "pace", "no-phase") if k in by]
        holds = all(by[a][7] <= by[b][7] for a, b in zip(order, order[1:]))
        text.append(f"the paper's ordering oracle <= PACE <= PACE w/o phase {'holds' if holds else 'does not hold'}"
                    f" here ({', '.join(f'{k} {by[k][7]:.1f}' for k in order)})")
    for r in rows:
        if r[0].startswith("pace[") and "pace" in by:
            text.append(f"{r[0]}: cost {r[7]:.1f} vs PACE's {by['pace'][7]:.1f}")
    return "; ".join(text) + "."


def _figure(plt, tables: list[tuple[str, Table]]):
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    width = 0.8 / max(len(tables), 1)
    labels = [r[0] for r in tables[0][1].rows]
    x = np.arange(len(labels))
    for k, (split, table) in enumerate(tables):
        rows = {r[0]: r for r in table.rows}
        cost = [rows[lab][7] if lab in rows else np.nan for lab in labels]
        err = [rows[lab][8] if lab in rows and np.isfinite(rows[lab][8]) else 0 for lab in labels]
        axes[0].bar(x + (k - (len(tables) - 1) / 2) * width, cost, width, yerr=err, capsize=3, label=split)
    axes[0].set_xticks(x, labels, rotation=20, fontsize=8)
    axes[0].set_ylabel("cost = robot wait + 3 human wait (s)")
    axes[0].legend(fontsize=8)
    axes[0].set_title("episode cost (mean, 95 % interval)")
    split, table = tables[-1]
    rows = {r[0]: r for r in table.rows}
    top = 0.0
    for j, joint in enumerate(JOINT_IDS):
        human = np.array([rows[lab][1 + 2 * j] if lab in rows else np.nan for lab in labels])
        robot = np.array([rows[lab][2 + 2 * j] if lab in rows else np.nan for lab in labels])
        axes[1].bar(x + (j - 1) * 0.27, human, 0.27, color=f"C{j}", label=f"{joint} human")
        axes[1].bar(x + (j - 1) * 0.27, robot, 0.27, bottom=human, color=f"C{j}", alpha=0.4, label=f"{joint} robot")
        top = max(top, float(np.nanmax(human + robot)) if np.any(np.isfinite(human + robot)) else 0.0)
    axes[1].set_xticks(x, labels, rotation=20, fontsize=8)
    axes[1].set_ylabel("wait (s)")
    axes[1].set_ylim(0, 1.35 * top if top > 0 else 1.0)  # room for the legend
    axes[1].set_title(f"waits per joint action ({split} split; robot stacked, lighter)")
    axes[1].legend(fontsize=6, ncol=3)
    fig.tight_layout()
    return fig


TITLES = {"train": "Table 3: assembly in the POMDP with the training trajectories",
          "test": "Table 4: assembly in the POMDP replaying the test trajectories"}


def aggregate(config, run: CellRun, report: Report) -> dict:
    from pace_twin.policies import aggregate as summarise

    cells = run.of_kind("assembly")
    report.section("Collaborative assembly, abstract POMDP (paper Tables 3-4)",
                   f"Policies on `pace_twin/PaceAssembly-v0`, {config.assembly_seeds} seeds each (the same seeds "
                   f"for every policy), lambda = 3. Waits in seconds per joint action (A1 co-transport after "
                   f"rail placing, A2 and A3 key handovers after screw placing and screwing), mean over "
                   f"episodes; cost = robot wait + 3 x human wait. "
                   + ("Plug-in variants `pace[...]` are the shipped PACE policy fed the plug-in's phase (not "
                      "retrained). " if config.plugins else "") + METHODS_NOTE)
    order = [label for label, _, _ in policy_variants(config)]
    out = {}
    tables = []
    for split in config.assembly_splits:
        records = [r for c in cells if c["result"]["split"] == split for r in c["result"]["records"]]
        if not records:
            continue
        records.sort(key=lambda r: (order.index(r["policy"]) if r["policy"] in order else len(order), r["seed"]))
        report.raw(f"assembly_{split}", records)
        summary = summarise(records)
        table = episode_table(f"assembly_{split}", TITLES.get(split, f"assembly, split {split}"), summary, order)
        table.reading = reading(table.rows)
        table.headline = split == config.assembly_splits[-1]
        report.table(table)
        paired = paired_table(f"assembly_{split}_paired", f"{TITLES.get(split, split).split(':')[0]}: cost "
                              f"differences, paired", records, order)
        if paired is not None:
            report.table(paired)
        tables.append((split, table))
        out[split] = summary
    if tables:
        report.figure("assembly_costs", _figure(matplotlib_agg(), tables),
                      "Episode cost per policy and split (left) and the waits behind it (right).")
    return out
