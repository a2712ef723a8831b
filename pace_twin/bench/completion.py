"""Completion-time prediction (the paper's Table 1 and Fig. 10).

One cell per (action, estimator): the estimator is prepared on the reference and training split, its
phases on the training trajectories fit the hybrid predictor's ``t*`` and ``tau*`` (and give Fig. 10's
error curves, as in the paper), and its phases on the test trajectories are turned into completion-time
predictions by the time-only, nominal, linear and hybrid predictors; MAE (s) per quartile of each test
trajectory.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pace_twin.bench._common import (
    QUARTILE_COLUMNS,
    fitted_predictors,
    limited,
    load_data,
    rounded,
    task_estimator_cells,
)
from pace_twin.bench.cells import Cell, CellRun
from pace_twin.bench.report import Report, Table, matplotlib_agg
from pace_twin.estimators.metrics import nanmean
from pace_twin.estimators.preparation import prepared

__all__ = ["plan", "run_cell", "aggregate"]

#: Fractions of a trajectory's duration at which Fig. 10's right-hand curves are sampled.
PERCENT_GRID = np.linspace(0.0, 1.0, 51)


def plan(config) -> list[Cell]:
    return task_estimator_cells(config, "completion")


def _errors_by_percent(phases, dt, t_bar, hybrid) -> dict[str, list[float]]:
    """Mean absolute error (s) of each predictor at the fractions PERCENT_GRID of each trajectory's duration."""
    from pace_twin.estimators import completion_predictions

    acc: dict[str, list[np.ndarray]] = {}
    for phase in phases:
        end = (len(phase) - 1) * dt
        idx = np.rint(PERCENT_GRID * (len(phase) - 1)).astype(int)
        for method, pred in completion_predictions(phase, dt, t_bar, hybrid).items():
            acc.setdefault(method, []).append(np.abs(pred[idx] - end))
    return {m: rounded(np.mean(v, axis=0), 4) for m, v in acc.items()}


def run_cell(cell: Cell, scratch: Path) -> dict:
    """Per test trajectory, :func:`pace_twin.estimators.completion_mae` of that one stream (what
    :func:`pace_twin.estimators.evaluate_completion` averages), so the raw results stay per trajectory."""
    from pace_twin.estimators import completion_mae, estimate_phases

    p = cell.params
    action = p["action"]
    ds = limited(load_data(p["data"]), action, p["test_limit"])
    dt = ds.reference(action).dt
    est = prepared(p["estimator"], ds, action)
    nominal, hybrid, train_phases = fitted_predictors(est, action, ds, p["estimator"])
    test = ds.split(action, "test")
    records = [{"action": action, "estimator": p["estimator"], "trajectory": traj.name, "subject": traj.subject,
                "trial": traj.trial, "duration": traj.duration,
                "mae": completion_mae([phase], dt, nominal, hybrid)}
               for traj, phase in zip(test, estimate_phases(est, [t.positions for t in test],
                                                            names=[t.name for t in test], label=p["estimator"]))]
    curves = hybrid.curves
    return {"action": action, "estimator": p["estimator"], "t_bar": nominal, "hybrid": hybrid.to_dict(),
            "records": records,
            "training_curves": {"t": rounded(curves["t"], 3), "nominal": rounded(curves["mae_nom_t"], 4),
                                "linear": rounded(curves["mae_lin_t"], 4), "percent": rounded(PERCENT_GRID, 3),
                                "by_percent": _errors_by_percent(train_phases, dt, nominal, hybrid)}}


def _table(config, results: list[dict]) -> Table:
    from pace_twin.estimators import METHODS

    rows = []
    for action in config.actions:
        recs = [r for r in results if r["action"] == action]
        time_only_done = False
        for est in config.estimators:
            res = next((r for r in recs if r["estimator"] == est), None)
            if res is None:
                continue
            for method in METHODS:
                if method == "time-only":
                    if time_only_done:
                        continue  # time-only ignores the phase: one row per task
                    time_only_done = True
                maes = [t["mae"][method] for t in res["records"] if method in t["mae"]]
                if maes:
                    rows.append([action, "-" if method == "time-only" else est, method,
                                 *[nanmean(m[q] for m in maes) for q in QUARTILE_COLUMNS]])
    table = Table("completion_mae", "Completion-time MAE (s) per quartile (test split; cf. the paper's Table 1)",
                  ["task", "estimator", "predictor", "Q1", "Q2", "Q3", "Q4", "overall"], rows, floatfmt=".3g")
    table.reading = _reading(rows, config.actions)
    return table


def _reading(rows, actions) -> str:
    parts = []
    for action in actions:
        sub = [r for r in rows if r[0] == action]
        if not sub:
            continue
        best = min(sub, key=lambda r: r[7])
        text = f"{action}: lowest overall MAE {best[7]:.3g} s by {best[2]}" + \
            (f" with {best[1]}" if best[1] != "-" else "")
        base = next((r for r in sub if r[2] == "time-only"), None)
        if base is not None and best is not base:
            text += f" (time-only: {base[7]:.3g} s)"
        pairs = [(est, {r[2]: r[7] for r in sub if r[1] == est}) for est in dict.fromkeys(r[1] for r in sub)]
        better = [est for est, m in pairs if "hybrid" in m and "nominal" in m and m["hybrid"] < m["nominal"]]
        worse_lin = [est for est, m in pairs if "linear" in m and "nominal" in m and m["linear"] > m["nominal"]]
        text += f"; the hybrid improves on nominal for {len(better)} of {len(pairs) - (base is not None)} " \
                f"estimators{' (' + ', '.join(better) + ')' if better else ''}, and linear alone is worse than " \
                f"nominal for {len(worse_lin)}"
        parts.append(text)
    return ". ".join(parts) + "." if parts else "No results."


def _hybrid_table(config, results) -> Table:
    rows = [[r["action"], r["estimator"], r["t_bar"], r["hybrid"]["t_star"], r["hybrid"]["tau_star"]]
            for action in config.actions for est in config.estimators
            for r in results if r["action"] == action and r["estimator"] == est]
    table = Table("completion_hybrid", "Fitted hybrid switch points (training split)",
                  ["task", "estimator", "t_bar (s)", "t* (s)", "tau*"], rows, floatfmt=".3g")
    table.headline = False
    late = [r for r in rows if r[3] >= r[2]]
    table.reading = (f"{len(late)} of {len(rows)} fits put t* at or past the nominal duration t_bar (the hybrid "
                     f"then stays nominal for most of an action); {len(rows) - len(late)} switch earlier.")
    return table


def _curves_figure(plt, config, results):
    actions = [a for a in config.actions if any(r["action"] == a for r in results)]
    fig, axes = plt.subplots(len(actions), 2, figsize=(10, 2.8 * max(len(actions), 1)), squeeze=False)
    for row, action in zip(axes, actions):
        for k, est in enumerate(config.estimators):
            res = next((r for r in results if r["action"] == action and r["estimator"] == est), None)
            if res is None:
                continue
            c = res["training_curves"]
            row[0].plot(c["t"], c["nominal"], color=f"C{k}", lw=1, label=f"nominal ({est})")
            row[0].plot(c["t"], c["linear"], color=f"C{k}", lw=1, ls="--", label=f"linear ({est})")
            pct = 100 * np.asarray(c["percent"])
            row[1].plot(pct, c["by_percent"]["hybrid"], color=f"C{k}", lw=1, label=f"hybrid ({est})")
            if k == 0:
                row[1].plot(pct, c["by_percent"]["time-only"], color="k", lw=1.5, label="time-only")
        row[0].set_ylim(0, None if not row[0].lines else min(60.0, row[0].get_ylim()[1]))
        row[0].set_title(f"{action.replace('_', ' ')}: MAE over time (training)")
        row[0].set_ylabel("MAE (s)")
        row[1].set_title(f"{action.replace('_', ' ')}: MAE over % of duration (training)")
        row[0].legend(fontsize=6, ncol=2)
        row[1].legend(fontsize=6, ncol=2)
    axes[-1][0].set_xlabel("time (s)")
    axes[-1][1].set_xlabel("% of trajectory duration")
    fig.tight_layout()
    return fig


def aggregate(config, run: CellRun, report: Report) -> dict:
    results = [c["result"] for c in run.of_kind("completion")]
    report.section("Completion time (paper Table 1, Fig. 10)",
                   "Predicted completion time of each test trajectory at every step, from the estimator's phase: "
                   "time-only max(t_bar, t), nominal t + (1 - tau) t_bar, linear t / tau, and the hybrid that "
                   "switches from nominal to linear once t > t* and tau > tau* (both fitted on the training "
                   "split). MAE in seconds per quartile of each trajectory, averaged over trajectories.")
    if not results:
        return {}
    report.raw("completion", [{k: r[k] for k in ("action", "estimator", "t_bar", "hybrid", "records")}
                              for r in results])
    table = _table(config, results)
    report.table(table)
    report.table(_hybrid_table(config, results))
    report.figure("completion_curves", _curves_figure(matplotlib_agg(), config, results),
                  "Absolute completion-time error on the training trajectories over time (nominal solid, linear "
                  "dashed) and over the fraction of each trajectory's duration (hybrid and time-only), cf. Fig. 10.")
    return {"completion_mae": table.to_json()}
