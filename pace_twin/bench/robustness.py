"""Robustness: where each estimator breaks, along the perturbation axes of :mod:`pace_twin.data.perturbations`.

One cell per (axis, estimator): per task the estimator is prepared on the unperturbed reference and
training split, the hybrid predictor is fitted on its training phases (as in the completion part), and
the test split, perturbed at each level of the axis, is run online; each trajectory's phase MSE against
its exact phase (carried through the perturbation; as in the phase part, expressed as the fraction of the
reference's samples at that progress, ``phase_truth(..., "exact")``) and its completion-time MAE (hybrid predictor, and
the time-only baseline) are recorded.

Summary (table ``robustness_summary``): for each estimator, axis and task the area under the degradation
curve (the metric over the axis's levels, placed evenly on [0, 1], trapezoid rule) divided by the same
area of the time-only baseline (phase: the ``nominal`` estimator; completion: the ``time-only``
predictor); averaged over the tasks per axis. ``robustness_score`` is the mean of the phase ratios over
the axes: lower is better, 1 is as good as ignoring the hand altogether, above 1 is worse.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pace_twin.bench._common import fitted_predictors, limited, load_data
from pace_twin.bench.cells import Cell, CellRun
from pace_twin.bench.report import Report, Table, matplotlib_agg
from pace_twin.data.perturbations import AXES
from pace_twin.estimators.preparation import prepared

__all__ = ["plan", "run_cell", "aggregate", "levels_of", "BASELINE_ESTIMATOR"]

#: The time-only phase baseline the areas are divided by.
BASELINE_ESTIMATOR = "nominal"
#: Seed of the perturbations' random draws (directions, pause places, ...).
PERTURBATION_SEED = 0


def levels_of(axis: str, size: str) -> tuple[float, ...]:
    """The levels of ``axis`` a suite runs: all of them (``"full"``) or none and the most severe (``"quick"``)."""
    levels = AXES[axis].levels
    if size == "full":
        return levels
    if size == "quick":
        return (levels[0], levels[-1])
    raise ValueError(f"robustness levels: expected 'full' or 'quick', got {size!r}")


def plan(config) -> list[Cell]:
    return [Cell(config.name, "robustness", "pace_twin.bench.robustness:run_cell",
                 {"axis": axis, "levels": list(levels_of(axis, config.robustness_levels)), "estimator": est,
                  "actions": list(config.actions), "test_limit": config.test_limit, "data": config.data,
                  "data_key": config.data_key, "seed": PERTURBATION_SEED, "truth": "exact"},
                 None, f"{axis}-{est}")
            for axis in AXES for est in config.estimators]


def _generator(dataset):
    """``(seed, GeneratorConfig)`` of synthetic data, else None."""
    from pace_twin.data import GeneratorConfig

    gen = dict(dataset.meta).get("generator")
    if not gen or "config" not in gen:
        return None
    return int(gen["seed"]), GeneratorConfig.from_dict(dict(gen["config"]))


def run_cell(cell: Cell, scratch: Path) -> dict:
    from pace_twin.data.perturbations import perturb
    from pace_twin.estimators import completion_mae, estimate_phases, phase_mse, phase_truth

    p = cell.params
    axis, est_name = p["axis"], p["estimator"]
    dataset = load_data(p["data"])
    generator = _generator(dataset)
    out = {"axis": axis, "estimator": est_name, "levels": p["levels"], "records": [], "skipped": None}
    if AXES[axis].regenerates and generator is None:
        out["skipped"] = "needs synthetic data (it regenerates the trajectories)"
        return out
    for action in p["actions"]:
        ds = limited(dataset, action, p["test_limit"])
        test = ds.split(action, "test")
        if any(t.phase is None for t in test):
            out["skipped"] = "needs the exact phase (synthetic data)"
            return out
        reference = ds.reference(action)
        est = prepared(est_name, ds, action)
        nominal, hybrid, _ = fitted_predictors(est, action, ds, est_name)
        for level in p["levels"]:
            perturbed = [perturb(t, axis, level, seed=p["seed"], generator=generator) for t in test]
            phases = estimate_phases(est, [t.positions for t in perturbed], names=[t.name for t in perturbed],
                                     label=est_name)
            for traj, phase in zip(perturbed, phases):
                mae = completion_mae([phase], traj.dt, nominal, hybrid)
                out["records"].append({"action": action, "level": level, "trajectory": traj.name,
                                       "duration": traj.duration,
                                       "phase_mse": phase_mse(phase, phase_truth(traj, reference, "exact"))["overall"],
                                       "completion_mae": {m: v["overall"] for m, v in mae.items()}})
    return out


def _curves(results: list[dict]) -> dict:
    """{(axis, action, estimator): (levels, phase MSE per level, hybrid MAE per level, time-only MAE per level)}."""
    curves = {}
    for r in results:
        by: dict[tuple[str, Any], list[Any]] = {}
        for rec in r["records"]:
            by.setdefault((rec["action"], rec["level"]), []).append(rec)
        for action in dict.fromkeys(a for a, _ in by):
            levels = [lv for lv in r["levels"] if (action, lv) in by]
            recs = [by[(action, lv)] for lv in levels]
            curves[(r["axis"], action, r["estimator"])] = (
                levels,
                [float(np.mean([x["phase_mse"] for x in rs])) for rs in recs],
                [float(np.mean([x["completion_mae"]["hybrid"] for x in rs])) for rs in recs],
                [float(np.mean([x["completion_mae"]["time-only"] for x in rs])) for rs in recs])
    return curves


def _area(values) -> float:
    """Area under a degradation curve, its levels placed evenly on [0, 1] (a single level: its value)."""
    values = np.asarray(values, dtype=float)
    if len(values) == 1:
        return float(values[0])
    return float(np.sum(values[1:] + values[:-1]) / (2 * (len(values) - 1)))


def _level_tables(config, curves) -> list[Table]:
    """Per (axis, task, estimator) the metric at each level: phase MSE, then completion MAE (hybrid)."""
    n = max(len(c[0]) for c in curves.values())
    tables = []
    for metric, name, title in ((1, "robustness", "Phase MSE per perturbation level (test split, exact phase as "
                                 "truth; the levels of each axis are listed above)"),
                                (2, "robustness_completion", "Completion-time MAE (s, hybrid predictor) per "
                                 "perturbation level (test split)")):
        rows = []
        for axis in AXES:
            for action in config.actions:
                for est in config.estimators:
                    c = curves.get((axis, action, est))
                    if c is not None:
                        rows.append([axis, action, est, *c[metric], *[float("nan")] * (n - len(c[0]))])
        table = Table(name, title, ["axis", "task", "estimator", *[f"level {k}" for k in range(n)]], rows,
                      floatfmt=".4g" if metric == 1 else ".3g")
        table.headline = False
        tables.append(table)
    return tables


def summary_table(config, curves) -> Table:
    """``robustness_summary``: per estimator, the relative area per axis and ``robustness_score``."""
    axes = [a for a in AXES if any(k[0] == a for k in curves)]
    rows = []
    for est in config.estimators:
        phase_ratios, completion_ratios = [], []
        for axis in axes:
            per_task_phase, per_task_completion = [], []
            for action in config.actions:
                c, base = curves.get((axis, action, est)), curves.get((axis, action, BASELINE_ESTIMATOR))
                if c is None or base is None:
                    continue
                per_task_phase.append(_area(c[1]) / _area(base[1]))
                per_task_completion.append(_area(c[2]) / _area(c[3]))
            phase_ratios.append(float(np.mean(per_task_phase)) if per_task_phase else float("nan"))
            completion_ratios.append(float(np.mean(per_task_completion)) if per_task_completion else float("nan"))
        if not np.isfinite(phase_ratios).any():
            continue
        rows.append([est, float(np.nanmean(phase_ratios)), float(np.nanmean(completion_ratios)), *phase_ratios])
    table = Table("robustness_summary", "Robustness: area under each degradation curve relative to the time-only "
                  "baseline (phase MSE per axis; lower is better, 1 = no better than ignoring the hand)",
                  ["estimator", "robustness_score", "completion_score", *axes], rows, floatfmt=".3g")
    table.reading = _reading(rows, axes)
    return table


def _reading(rows, axes) -> str:
    if not rows:
        return "No results."
    scored = [r for r in rows if r[0] != BASELINE_ESTIMATOR]
    if not scored:
        return "Only the baseline was scored."
    best = min(scored, key=lambda r: r[1])
    text = [f"most robust overall: {best[0]} (score {best[1]:.3g}; 1 = time-only baseline)"]
    for k, axis in enumerate(axes):
        worst = max(scored, key=lambda r: r[3 + k])
        winner = min(scored, key=lambda r: r[3 + k])
        text.append(f"{axis}: best {winner[0]} ({winner[3 + k]:.3g}), worst {worst[0]} ({worst[3 + k]:.3g})")
    beaten = [axis for k, axis in enumerate(axes) if all(r[3 + k] >= 1 for r in scored)]
    if beaten:
        text.append(f"no estimator beats the baseline over the range of: {', '.join(beaten)}")
    return "; ".join(text) + "."


def _axis_figure(plt, config, curves, axis: str):
    actions = [a for a in config.actions if any(k[0] == axis and k[1] == a for k in curves)]
    fig, axes = plt.subplots(2, max(len(actions), 1), figsize=(4.2 * max(len(actions), 1), 5.6), squeeze=False)
    spec = AXES[axis]
    for col, action in enumerate(actions):
        for k, est in enumerate(config.estimators):
            c = curves.get((axis, action, est))
            if c is None:
                continue
            style = {"color": "k", "lw": 2} if est == BASELINE_ESTIMATOR else {"color": f"C{k}", "lw": 1.2}
            axes[0][col].plot(c[0], c[1], marker="o", ms=3, label=est, **style)
            axes[1][col].plot(c[0], c[2], marker="o", ms=3, label=f"{est} (hybrid)", **style)
            if k == 0:
                axes[1][col].plot(c[0], c[3], color="0.5", ls="--", lw=1.5, label="time-only")
        axes[0][col].set_title(action.replace("_", " "))
        axes[0][col].set_yscale("log")
        axes[0][col].set_ylabel("phase MSE")
        axes[1][col].set_ylabel("completion MAE (s)")
        axes[1][col].set_xlabel(f"{axis} ({spec.unit})")
    axes[0][0].legend(fontsize=6)
    axes[1][0].legend(fontsize=6)
    fig.suptitle(f"{axis}: {spec.description}", fontsize=10)
    fig.tight_layout()
    return fig


def aggregate(config, run: CellRun, report: Report) -> dict:
    results = [c["result"] for c in run.of_kind("robustness")]
    report.section(
        "Robustness: where each estimator breaks",
        "The test split perturbed along each axis (`pace_twin.data.perturbations`) at levels from none to severe; "
        "every estimator prepared on the unperturbed reference and training split, scored against the exact phase "
        "(carried through the perturbation). `robustness_summary`: per axis, the area under the phase-MSE curve "
        "over the levels (placed evenly on [0, 1]) divided by that of the time-only baseline `nominal`, averaged "
        "over the tasks; `robustness_score` = the mean of these ratios over the axes (lower is better, 1 = as good "
        "as ignoring the hand); `completion_score` = the same for the hybrid predictor's completion MAE against the "
        "time-only predictor's. Axes and levels: "
        + "; ".join(f"{a} ({s.unit}) {', '.join(f'{v:g}' for v in levels_of(a, config.robustness_levels))}"
                    for a, s in AXES.items()) + ".")
    skipped = sorted({f"{r['axis']}: {r['skipped']}" for r in results if r["skipped"]})
    if skipped:
        report.text("Skipped: " + "; ".join(skipped) + ".")
    report.raw("robustness", [{**rec, "axis": r["axis"], "estimator": r["estimator"]}
                              for r in results for rec in r["records"]])
    curves = _curves(results)
    if not curves:
        return {}
    summary = summary_table(config, curves)
    report.table(summary)
    levels = _level_tables(config, curves)
    for table in levels:
        report.table(table)
    plt = matplotlib_agg()
    for axis in AXES:
        if any(k[0] == axis for k in curves):
            report.figure(f"robustness_{axis}", _axis_figure(plt, config, curves, axis),
                          f"{axis}: phase MSE (top, log scale) and completion-time MAE (bottom) per level, one curve "
                          f"per estimator; black: the time-only baseline (phase), grey dashed: the time-only predictor.")
    return {"robustness_summary": summary.to_json(), **{t.name: t.to_json() for t in levels}}
