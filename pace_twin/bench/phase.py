"""Phase estimation (the paper's Fig. 9 and Figs. 7/8): phase MSE per quartile, task and estimator.

One cell per (action, estimator): :func:`pace_twin.estimators.evaluate_phase` prepares the estimator on
the action's reference and training split, runs it online over every test trajectory and scores its
phase against the exact phase (the generator's, where the data has one) and against the offline Soft-DTW
alignment of the trajectory to the reference (the paper's ground truth), per quartile of each
trajectory. The first test trajectory's phase curves are kept for the alignment plots.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from pace_twin.bench._common import (
    QUARTILE_COLUMNS,
    limited,
    load_data,
    rounded,
    task_estimator_cells,
)
from pace_twin.bench.cells import Cell, CellRun
from pace_twin.bench.report import Report, Table, matplotlib_agg
from pace_twin.estimators.metrics import nanmean
from pace_twin.estimators.preparation import prepared

__all__ = ["plan", "run_cell", "aggregate", "TRUTHS"]

#: Ground truths the phase is scored against: the generator's exact phase and offline Soft-DTW.
TRUTHS = ("exact", "soft-dtw")


def plan(config) -> list[Cell]:
    return task_estimator_cells(config, "phase")


def run_cell(cell: Cell, scratch: Path) -> dict:
    from pace_twin.estimators import estimate_phases, evaluate_phase, phase_truth
    from pace_twin.estimators.parameters import truth_params

    p = cell.params
    action = p["action"]
    ds = limited(load_data(p["data"]), action, p["test_limit"])
    t0 = time.perf_counter()
    records = {truth: evaluate_phase(p["estimator"], ds, action, truth=truth) for truth in TRUTHS
               if truth != "exact" or all(t.phase is not None for t in ds.split(action, "test"))}
    wall = time.perf_counter() - t0
    # the first test trajectory's curves, for the alignment plot
    first = ds.split(action, "test")[0]
    reference = ds.reference(action)
    estimate = estimate_phases(prepared(p["estimator"], ds, action), [first.positions],
                               names=[first.name], label=p["estimator"])[0]
    example = {"name": first.name, "dt": first.dt, "estimate": rounded(estimate)}
    for truth in records:
        example[truth] = rounded(phase_truth(first, reference, truth,
                                             **(truth_params(action) if truth == "soft-dtw" else {})))
    return {"action": action, "estimator": p["estimator"], "records": records, "example": example,
            "wall_s": wall}


def _table(config, results: list[dict], truth: str) -> Table:
    rows = []
    for action in config.actions:
        for est in config.estimators:
            res = next((r for r in results if r["action"] == action and r["estimator"] == est), None)
            scores = res["records"].get(truth) if res else None
            if scores:
                rows.append([action, est, *[nanmean(s[q] for s in scores) for q in QUARTILE_COLUMNS], len(scores)])
    label = "the exact phase" if truth == "exact" else "offline Soft-DTW alignment"
    table = Table(f"phase_mse_{truth.replace('-', '_')}", f"Phase MSE per quartile against {label} (test split)",
                  ["task", "estimator", "Q1", "Q2", "Q3", "Q4", "overall", "trajectories"], rows)
    table.reading = _reading(rows, config.actions)
    return table


def _reading(rows: list[list], actions) -> str:
    parts = []
    for action in actions:
        sub = [r for r in rows if r[0] == action]
        if not sub:
            continue
        best = min(sub, key=lambda r: r[6])
        text = f"{action}: lowest overall MSE {best[6]:.3g} by {best[1]}"
        nominal = next((r for r in sub if r[1] == "nominal"), None)
        if nominal is not None and best[1] != "nominal" and best[6] > 0:
            text += f" ({nominal[6] / best[6]:.1f}x below the time-only baseline's {nominal[6]:.3g})"
        elif nominal is not None and best[1] == "nominal":
            text += " (no estimator beats the time-only baseline)"
        if nominal is not None:
            trend = "grows every quartile" if all(nominal[2 + q] <= nominal[3 + q] for q in range(3)) else \
                "does not grow monotonically over the quartiles"
            text += f"; the baseline's error {trend}"
        parts.append(text)
    return ". ".join(parts) + "." if parts else "No results."


def _bar_figure(plt, table: Table, config):
    actions = [a for a in config.actions if any(r[0] == a for r in table.rows)]
    fig, axes = plt.subplots(1, max(len(actions), 1), figsize=(4.2 * max(len(actions), 1), 3.4), squeeze=False)
    for ax, action in zip(axes[0], actions):
        sub = [r for r in table.rows if r[0] == action]
        width = 0.8 / max(len(sub), 1)
        for k, row in enumerate(sub):
            ax.bar(np.arange(4) + (k - (len(sub) - 1) / 2) * width, row[2:6], width, label=row[1])
        ax.set_xticks(np.arange(4), ["0-25%", "25-50%", "50-75%", "75-100%"])
        ax.set_title(action.replace("_", " "))
        ax.set_ylabel("phase MSE")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(table.title, fontsize=10)
    fig.tight_layout()
    return fig


def _alignment_figure(plt, config, results: list[dict]):
    ds = load_data(config.data)
    actions = [a for a in config.actions if any(r["action"] == a and r["example"] for r in results)]
    fig, axes = plt.subplots(len(actions), 2, figsize=(10, 2.8 * max(len(actions), 1)), squeeze=False)
    for row, action in zip(axes, actions):
        recs = [r for r in results if r["action"] == action and r["example"]]
        ex = recs[0]["example"]
        test = next(t for t in ds.split(action, "test") if t.name == ex["name"])
        ref = ds.reference(action)
        row[0].plot(ref.times, ref.positions[:, 2], color="0.5", label=f"reference ({ref.duration:.0f} s)")
        row[0].plot(test.times, test.positions[:, 2], color="C0", label=f"test {test.name} ({test.duration:.0f} s)")
        row[0].set_ylabel("hand height z (m)")
        row[0].set_title(f"{action.replace('_', ' ')}: signals")
        t = np.arange(len(ex["estimate"])) * ex["dt"]
        for truth, style in (("exact", "k-"), ("soft-dtw", "k--")):
            if ex.get(truth) is not None:
                row[1].plot(t, ex[truth], style, lw=2, label=f"truth: {truth}")
        for rec in recs:
            row[1].plot(t, rec["example"]["estimate"], lw=1, label=rec["estimator"])
        row[1].set_ylabel("phase")
        row[1].set_title(f"{action.replace('_', ' ')}: estimated vs true phase")
        row[0].legend(fontsize=7)
        row[1].legend(fontsize=6, ncol=2)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def aggregate(config, run: CellRun, report: Report) -> dict:
    results = [c["result"] for c in run.of_kind("phase")]
    report.section("Phase estimation (paper Fig. 9, Figs. 7-8)",
                   f"Each estimator is prepared on the reference and the training split (20 trajectories) of "
                   f"each task, then run online, one sample at a time, over the test split; MSE per quartile "
                   f"of each trajectory, averaged over trajectories. `nominal` is the time-only baseline "
                   f"min(1, t / t_bar). Estimators: {', '.join(config.estimators)}.")
    report.raw("phase", [rec for r in results for truth in TRUTHS for rec in r["records"].get(truth, [])])
    plt = matplotlib_agg()
    summary: dict[str, Any] = {}
    for truth in TRUTHS:
        table = _table(config, results, truth)
        if not table.rows:
            continue
        table.headline = not summary  # the first truth (exact, else Soft-DTW) goes to "In one minute"
        report.table(table)
        report.figure(f"phase_mse_{truth.replace('-', '_')}", _bar_figure(plt, table, config),
                      f"Phase MSE per quartile against {truth} truth (cf. the paper's Fig. 9).")
        summary[truth] = table.to_json()
    if any(r["example"] for r in results):
        report.figure("phase_alignment", _alignment_figure(plt, config, results),
                      "One test trajectory per task: hand height against the reference (left) and the estimated "
                      "phase of every estimator against the true phases over time (right), cf. Figs. 7-8.")
    return summary
