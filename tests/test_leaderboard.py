"""``pace-twin bench leaderboard``: one row per estimator, a plug-in's from the same cells; the rank;
the robustness column read from a ``robustness_summary`` table."""

import json
import math

import pytest

from pace_twin.bench import LocalExecutor, run_suite, suite_config
from pace_twin.bench.leaderboard import _robustness, rank_rows
from pace_twin.bench.report import Report, Table

PLUGIN = "test_bench_suites:NearestSampleEstimator"


@pytest.mark.slow
def test_leaderboard_scores_builtins_and_a_plugin_in_one_table(tmp_path):
    config = suite_config("leaderboard", estimators=[PLUGIN], base_estimators=("nominal", "os-dtw-wp"),
                          actions=("rail_placing",), test_limit=1, leaderboard_seeds=2, assembly_chunk=2,
                          leaderboard_twin_seeds=1)
    with LocalExecutor(2) as ex:
        result = run_suite(config, tmp_path, executor=ex, progress=False)
    assert not result.failures
    table = json.loads((tmp_path / "tables" / "leaderboard.json").read_text())
    cols = table["columns"]
    rows = {r[cols.index("estimator")]: dict(zip(cols, r)) for r in table["rows"]}
    assert set(rows) == {"nominal", "os-dtw-wp", PLUGIN}
    assert sorted(r["rank"] for r in rows.values()) == [1, 2, 3]
    for r in rows.values():
        assert r["phase MSE (exact)"] > 0 and r["completion MAE (s)"] > 0 and r["robustness"] == "n/a"
        assert r["PACE cost POMDP"] > 0 and r["PACE cost twin"] > 0
        assert 0 < r["latency median (us)"] <= r["latency p99 (us)"] and r["memory (KiB)"] > 0
    assert rows["os-dtw-wp"]["policy"].startswith("own") and "shipped" in rows[PLUGIN]["policy"]
    assert (tmp_path / "figures" / "leaderboard_tradeoff.png").is_file()


def test_rank_is_the_mean_of_column_ranks_ties_to_latency():
    rows = [{"estimator": "a", "phase_mse": 1.0, "completion_mae": 1.0, "pomdp_cost": 3.0, "twin_cost": 3.0,
             "robustness": "n/a", "latency_median_us": 50.0},
            {"estimator": "b", "phase_mse": 2.0, "completion_mae": 2.0, "pomdp_cost": 1.0, "twin_cost": 1.0,
             "robustness": "n/a", "latency_median_us": 10.0},
            {"estimator": "c", "phase_mse": 3.0, "completion_mae": 3.0, "pomdp_cost": 2.0, "twin_cost": 2.0,
             "robustness": "n/a", "latency_median_us": 1.0}]
    ranked = rank_rows(rows)
    # a: ranks 1, 1, 3, 3 -> 2; b: 2, 2, 1, 1 -> 1.5; c: 3, 3, 2, 2 -> 2.5
    assert [r["estimator"] for r in ranked] == ["b", "a", "c"] and ranked[0]["score"] == pytest.approx(1.5)
    tie = rank_rows([{**rows[0], "estimator": "slow"}, {**rows[0], "estimator": "fast", "latency_median_us": 1.0}])
    assert [r["estimator"] for r in tie] == ["fast", "slow"]


def test_robustness_comes_from_the_robustness_summary_table(tmp_path):
    report = Report(tmp_path, "t")
    assert _robustness(report) == {}
    report.table(Table("robustness_summary", "r", ["estimator", "robustness_score"], [["a", 0.8], ["b", 0.5]]))
    assert _robustness(report) == {"a": 0.8, "b": 0.5}
    rows = [{"estimator": e, "phase_mse": 1.0, "completion_mae": 1.0, "pomdp_cost": 1.0, "twin_cost": math.nan,
             "robustness": s, "latency_median_us": 1.0} for e, s in (("a", 0.8), ("b", 0.5))]
    # the robustness part's score is an error ratio to the time-only baseline: lower ranks better
    assert [r["estimator"] for r in rank_rows(rows)] == ["b", "a"]


def test_retrain_policies_trains_one_per_estimator_and_the_leaderboard_uses_it(tmp_path):
    from pace_twin.bench import leaderboard
    from pace_twin.bench.suites import _checked, check_estimators, retrain_policies
    from pace_twin.policies import is_policy_folder

    config = suite_config("leaderboard", base_estimators=("nominal", "os-dtw-wp"), retrain_policies=True,
                          retrain_timesteps=128, leaderboard_seeds=2, assembly_chunk=2, leaderboard_twin_seeds=1)
    config = _checked(config, check_estimators(config.estimators))
    own = retrain_policies(config, tmp_path, progress=False)
    assert set(own) == {"nominal"} and is_policy_folder(own["nominal"])  # os-dtw-wp has the shipped `pace`
    assert json.loads((tmp_path / "policies" / own["nominal"].split("/")[-1] / "config.json").read_text())[
        "estimator"] == "nominal"
    assert retrain_policies(config, tmp_path, progress=False) == own  # reused, not retrained
    config = config.replace(own_policies=own)
    policies = {c.params["estimator"]: c.params["policy"] for c in leaderboard.plan(config)
                if c.kind == "leaderboard-pomdp"}
    assert policies == {"nominal": own["nominal"], "os-dtw-wp": "pace"}
    assert leaderboard.own_policy(config, "nominal")[1] == "own (retrained, 128 steps)"

