"""The leaderboard: one row per estimator, from the same cells for a built-in and a plug-in.

Columns:

- phase MSE against the exact phase (test split, mean over tasks of the per-trajectory overall MSE),
  from the ``phase`` part's cells (the leaderboard suite plans them);
- completion MAE (s) of the best phase-based predictor (nominal, linear or hybrid; named), from the
  ``completion`` part's cells;
- robustness score, read from the ``robustness_summary`` table (``robustness_score`` column) when a
  robustness part ran before in the same suite, else "n/a";
- PACE cost in the POMDP (``PaceAssembly-v0``, test split, ``leaderboard_seeds`` seeds, the same seeds for
  every row) and in the MuJoCo twin (``leaderboard_twin_seeds`` episodes), each with the estimator's own
  PACE policy: the shipped ``pace`` for ``os-dtw-wp`` and ``pace-eu`` for ``os-dtw-eu`` (trained on them),
  a policy retrained on the estimator's phase with ``--retrain-policies``, else the shipped ``pace``
  policy fed the estimator's phase (the ``policy`` column says which);
- per-step latency of ``update`` (median and 99th percentile, us, every sample of every test trajectory
  of every task, one call at a time, one process) and memory (peak traced allocation of ``prepare`` and
  one test stream, KiB, ``tracemalloc``).

Rank (documented, :func:`rank_rows`): each of phase MSE, completion MAE, POMDP cost and twin cost (and
the robustness score, lower better as the robustness part defines it, when present) ranks the estimators (equal values share their mean
rank); an estimator's score is the
mean of its ranks over the columns it has; ties go to the lower median latency.
"""

from __future__ import annotations

import math
import time
import tracemalloc
from pathlib import Path

import numpy as np

from pace_twin.bench._common import limited, load_data
from pace_twin.bench.cells import Cell, CellRun
from pace_twin.bench.report import Report, Table, matplotlib_agg
from pace_twin.estimators.metrics import nanmean
from pace_twin.estimators.preparation import prepared

__all__ = ["plan", "run_cell", "aggregate", "own_policy", "rank_rows"]

#: The shipped PACE policies and the estimator each was trained on.
SHIPPED_OWN = {"os-dtw-wp": "pace", "os-dtw-eu": "pace-eu"}


def own_policy(config, spec: str) -> tuple[str, str]:
    """``(policy, note)``: the PACE policy the leaderboard scores ``spec`` with, and how it relates."""
    if spec in config.own_policies:
        return config.own_policies[spec], f"own (retrained, {config.retrain_timesteps} steps)"
    if spec in SHIPPED_OWN:
        return SHIPPED_OWN[spec], f"own (shipped `{SHIPPED_OWN[spec]}`)"
    return "pace", "shipped `pace` (trained on os-dtw-wp)"


def plan(config) -> list[Cell]:
    from pace_twin.bench.assembly import _chunks, policy_key

    cells = []
    for est in config.estimators:
        key = config.estimator_keys.get(est, "")
        policy, _ = own_policy(config, est)
        common = {"estimator": est, "estimator_key": key, "data": config.data, "data_key": config.data_key}
        cells.append(Cell(config.name, "leaderboard-latency", "pace_twin.bench.leaderboard:run_cell",
                          {**common, "actions": list(config.actions), "test_limit": config.test_limit}, None, est))
        for seeds in _chunks(config.leaderboard_seeds, config.assembly_chunk):
            cells.append(Cell(config.name, "leaderboard-pomdp", "pace_twin.bench.assembly:run_cell",
                              {**common, "split": "test", "label": est, "policy": policy, **policy_key(policy)},
                              seeds, est))
        for seed in range(config.leaderboard_twin_seeds):
            cells.append(Cell(config.name, "leaderboard-twin", "pace_twin.bench.twin:run_cell",
                              {**common, "label": est, "policy": policy, "max_time_s": None,
                               **policy_key(policy)}, (seed, seed + 1), est))
    return cells


def run_cell(cell: Cell, scratch: Path) -> dict:
    """Per-step latency (every update timed alone) and the traced memory peak of one estimator."""
    p = cell.params
    dataset = load_data(p["data"])
    latencies = []
    lengths = {}
    for action in p["actions"]:
        ds = limited(dataset, action, p["test_limit"])
        est = prepared(p["estimator"], ds, action)
        lengths[action] = len(ds.reference(action).positions)
        for traj in ds.split(action, "test"):
            est.start()
            for x in traj.positions:
                t0 = time.perf_counter_ns()
                est.update(x)
                latencies.append(time.perf_counter_ns() - t0)
    action = p["actions"][0]
    ds = limited(dataset, action, 1)
    tracemalloc.start()
    try:
        est = prepared(p["estimator"], ds, action, cache=False)  # preparing's own memory, as a user pays it
        est.start()
        for x in ds.split(action, "test")[0].positions:
            est.update(x)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    lat = np.asarray(latencies, dtype=np.float64) / 1e3
    return {"estimator": p["estimator"], "latency_us": {"median": float(np.median(lat)),
                                                        "p99": float(np.percentile(lat, 99)), "n": int(lat.size)},
            "memory_kib": peak / 1024, "memory_action": action, "reference_lengths": lengths}


def _phase_mse(run: CellRun, est: str) -> float:
    per_action = [nanmean(r["overall"] for r in c["result"]["records"].get("exact", []))
                  for c in run.of_kind("phase") if c["result"]["estimator"] == est]
    per_action = [v for v in per_action if math.isfinite(v)]
    return float(np.mean(per_action)) if per_action else float("nan")


def _completion_mae(run: CellRun, est: str) -> tuple[float, str]:
    by_method: dict[str, list[float]] = {}
    for c in run.of_kind("completion"):
        if c["result"]["estimator"] != est:
            continue
        for method in ("nominal", "linear", "hybrid"):
            vals = [t["mae"][method]["overall"] for t in c["result"]["records"] if method in t["mae"]]
            if vals:
                by_method.setdefault(method, []).append(nanmean(vals))
    if not by_method:
        return float("nan"), "-"
    means = {m: float(np.mean(v)) for m, v in by_method.items()}
    best = min(means, key=means.__getitem__)
    return means[best], best


def _robustness(report: Report) -> dict[str, float]:
    """``{estimator: robustness_score}`` from this run's ``robustness_summary`` table, or {}."""
    import json

    path = report.out / "tables" / "robustness_summary.json"
    if not path.is_file():
        return {}
    table = json.loads(path.read_text())
    cols = table.get("columns", [])
    if "robustness_score" not in cols or "estimator" not in cols:
        return {}
    i, j = cols.index("estimator"), cols.index("robustness_score")
    return {row[i]: float(row[j]) for row in table["rows"] if row[j] is not None}


def rank_rows(rows: list[dict]) -> list[dict]:
    """``rows`` sorted by the documented rank (module docstring), each given ``rank`` (1 = best)."""
    from scipy.stats import rankdata

    columns = [("phase_mse", 1), ("completion_mae", 1), ("pomdp_cost", 1), ("twin_cost", 1), ("robustness", 1)]
    for r in rows:
        r["_ranks"] = []
    for key, sign in columns:
        have = [r for r in rows if isinstance(r.get(key), float) and math.isfinite(r[key])]
        for r, rank in zip(have, rankdata([sign * r[key] for r in have], method="average")):
            r["_ranks"].append(float(rank))  # equal values share their mean rank
    for r in rows:
        r["score"] = float(np.mean(r["_ranks"])) if r["_ranks"] else float("inf")
        del r["_ranks"]
    out = sorted(rows, key=lambda r: (r["score"], r["latency_median_us"]))
    for k, r in enumerate(out):
        r["rank"] = k + 1
    return out


def aggregate(config, run: CellRun, report: Report) -> dict:
    from pace_twin.policies import aggregate as summarise

    latency = {c["result"]["estimator"]: c["result"] for c in run.of_kind("leaderboard-latency")}
    pomdp = summarise([r for c in run.of_kind("leaderboard-pomdp") for r in c["result"]["records"]]) \
        if run.of_kind("leaderboard-pomdp") else {}
    twin = summarise([r for c in run.of_kind("leaderboard-twin") for r in c["result"]["records"]]) \
        if run.of_kind("leaderboard-twin") else {}
    robust = _robustness(report)
    rows = []
    for est in config.estimators:
        if est not in latency:
            continue
        mae, method = _completion_mae(run, est)
        rows.append({"estimator": est, "phase_mse": _phase_mse(run, est), "completion_mae": mae,
                     "completion_method": method,
                     "robustness": robust.get(est, "n/a"),
                     "pomdp_cost": float(pomdp[est]["cost"]["mean"]) if est in pomdp else float("nan"),
                     "pomdp_n": pomdp[est]["n"] if est in pomdp else 0,
                     "twin_cost": float(twin[est]["cost"]["mean"]) if est in twin else float("nan"),
                     "twin_n": twin[est]["n"] if est in twin else 0,
                     "policy": own_policy(config, est)[1],
                     "latency_median_us": latency[est]["latency_us"]["median"],
                     "latency_p99_us": latency[est]["latency_us"]["p99"], "memory_kib": latency[est]["memory_kib"]})
    report.section("Leaderboard",
                   "One row per estimator (built-ins and plug-ins alike, from the same cells). Phase MSE: exact "
                   "truth, test split, mean over tasks. Completion MAE: the best phase-based predictor (named). "
                   f"PACE cost: the estimator's own policy (column `policy`) on {config.leaderboard_seeds} test "
                   f"seeds of the POMDP and {config.leaderboard_twin_seeds} twin episode(s); cost = robot wait + "
                   "3 x human wait (s). Latency: one `update` call, every sample of every test trajectory. "
                   "Memory: traced peak of prepare + one stream. Rank: mean of the per-column ranks of phase "
                   "MSE, completion MAE, POMDP cost, twin cost (and robustness when present); ties to the lower "
                   "median latency.")
    if not rows:
        return {}
    rows = rank_rows(rows)
    table = Table("leaderboard", "Leaderboard (sorted by rank)",
                  ["rank", "estimator", "phase MSE (exact)", "completion MAE (s)", "predictor", "robustness",
                   "PACE cost POMDP", "PACE cost twin", "policy", "latency median (us)", "latency p99 (us)",
                   "memory (KiB)"],
                  [[r["rank"], r["estimator"], r["phase_mse"], r["completion_mae"], r["completion_method"],
                    r["robustness"], r["pomdp_cost"], r["twin_cost"], r["policy"], r["latency_median_us"],
                    r["latency_p99_us"], r["memory_kib"]] for r in rows], floatfmt=".4g")
    top = rows[0]
    fastest = min(rows, key=lambda r: r["latency_median_us"])
    table.reading = (f"rank 1: {top['estimator']} (phase MSE {top['phase_mse']:.3g}, POMDP cost "
                     f"{top['pomdp_cost']:.1f}, {top['latency_median_us']:.0f} us per update); fastest: "
                     f"{fastest['estimator']} ({fastest['latency_median_us']:.1f} us); slowest p99: "
                     f"{max(rows, key=lambda r: r['latency_p99_us'])['latency_p99_us']:.0f} us.")
    report.table(table)
    report.raw("leaderboard", [{k: None if isinstance(v, float) and not math.isfinite(v) else v
                                for k, v in r.items()} for r in rows])
    plt = matplotlib_agg()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for r in rows:
        if math.isfinite(r["phase_mse"]):
            ax.scatter(r["latency_median_us"], r["phase_mse"], s=30)
            ax.annotate(r["estimator"], (r["latency_median_us"], r["phase_mse"]), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("median latency per update (us, log)")
    ax.set_ylabel("phase MSE, exact truth (log)")
    ax.set_title("Error against latency")
    fig.tight_layout()
    report.figure("leaderboard_tradeoff", fig, "Phase MSE against per-step latency, one point per estimator.")
    return {"leaderboard": table.to_json()}
