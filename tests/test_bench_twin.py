"""The twin part's statistics on synthetic episode records (no physics), its plan, and one lean end-to-end run."""

import json

import numpy as np
import pytest
from scipy import stats

from pace_twin.bench import twin as twin_part
from pace_twin.bench.twin_tables import (
    NA,
    durations_table,
    ended_early_table,
    faults_effect_table,
    human_timings_matched,
    measure,
    paired_table,
    safety_table,
    twin_vs_pomdp_table,
    waits_table,
)
from pace_twin.stats import paired_difference

ORDER = ["explicit", "no-phase", "pace"]


def record(policy, seed, human, robot, *, faults=None, safety=None, reason=None, durations=None, timings=None):
    """A twin (or POMDP) record whose A1 carries all of ``human`` and ``robot`` (s); cost = robot + 3 human."""
    waits = {"A1": {"human_wait": human, "robot_wait": robot}, "A2": {"human_wait": 0.0, "robot_wait": 0.0},
             "A3": {"human_wait": 0.0, "robot_wait": 0.0}}
    return {"policy": policy, "seed": seed, "cost": robot + 3 * human, **waits, "truncated": reason is not None,
            "end_reason": reason, "faults": faults, "safety": safety,
            "robot_durations": durations or {"sort": [8.0, 8.5], "prepare A1": [9.7]},
            "human_durations": timings or {"rail_placing": 20.0}}


def synthetic(n=12, seed=0):
    """``pace`` is no-phase's world shifted by a known amount per seed (paired), ``explicit`` much dearer."""
    rng = np.random.default_rng(seed)
    base = rng.exponential(2.0, n)
    robot = rng.uniform(5, 15, n)
    shift = rng.normal(-1.0, 0.3, n)
    out = []
    for s in range(n):
        out.append(record("no-phase", s, base[s], robot[s]))
        out.append(record("pace", s, base[s], robot[s] + shift[s]))
        out.append(record("explicit", s, base[s] + 10, 0.0))
    return out, shift


def test_measures_sum_the_waits_over_the_joint_actions():
    r = record("pace", 0, 1.0, 2.0)
    r["A2"]["human_wait"] = 0.5
    assert measure(r, "human_wait") == 1.5 and measure(r, "robot_wait") == 2.0 and measure(r, "cost") == 5.0


def test_waits_table_gives_the_t_interval_of_each_measure():
    records, _ = synthetic()
    t = waits_table("w", "waits", records, ORDER)
    assert [r[0] for r in t.rows] == ORDER and t.columns[-1] == "episodes"
    row = t.rows[2]
    cost = np.array([r["cost"] for r in records if r["policy"] == "pace"])
    half = stats.t.ppf(0.975, len(cost) - 1) * cost.std(ddof=1) / np.sqrt(len(cost))
    assert row[5] == pytest.approx(cost.mean()) and row[6] == pytest.approx(half)
    assert row[7] == 0 and row[8] == 12
    assert "lowest mean cost without hindsight: pace" in t.reading


def test_paired_table_is_the_paired_t_interval_against_pace_without_phase():
    records, shift = synthetic()
    t = paired_table("p", "paired", records, ORDER)
    rows = {r[0]: r for r in t.rows}
    assert set(rows) == {"explicit", "pace"}  # the reference is not compared with itself
    diff = shift  # pace's robot wait minus no-phase's, seed by seed; human waits equal
    half = stats.t.ppf(0.975, len(diff) - 1) * diff.std(ddof=1) / np.sqrt(len(diff))
    _, h, h_lo, h_hi, r, r_lo, r_hi, c, c_lo, c_hi, n = rows["pace"]
    assert h == h_lo == h_hi == 0.0 and n == 12
    assert r == pytest.approx(diff.mean()) and r_hi - r == pytest.approx(half)
    assert c == pytest.approx(diff.mean()) and c_hi < 0  # cost = robot + 3 human: the same shift
    # far narrower than the unpaired intervals: pairing removes the between-seed spread
    unpaired = waits_table("w", "w", records, ORDER).rows
    assert (c_hi - c_lo) / 2 < 0.2 * unpaired[1][6]
    assert "cheaper: pace" in t.reading and "PACE < PACE w/o phase holds" in t.reading
    assert paired_table("p", "p", [r for r in records if r["policy"] != "no-phase"], ORDER) is None


def test_paired_t_is_t_even_where_the_automatic_choice_would_bootstrap():
    rng = np.random.default_rng(1)
    a = {s: float(v) for s, v in enumerate(np.where(rng.random(60) < 0.8, 0.0, rng.exponential(5.0, 60)))}
    b = {s: 0.0 for s in a}
    assert paired_difference(a, b).method == "bootstrap-bca"
    iv = paired_difference(a, b, method="t")
    x = np.array(list(a.values()))
    assert iv.method == "t" and iv.half_width == pytest.approx(stats.sem(x) * stats.t.ppf(0.975, 59))
    with pytest.raises(ValueError, match="method"):
        paired_difference(a, b, method="normal")


def test_safety_figures_are_na_where_the_twin_reports_none_and_counted_where_it_does():
    absent = [record("pace", s, 0.0, 1.0) for s in range(3)]
    t = safety_table(absent, ORDER)
    assert t.rows[0][1:-1] == [NA] * 9 and t.rows[0][-1] == 0 and "no safety figures" in t.reading
    json.dumps(t.to_json(), allow_nan=False)
    figures = [{"min_separation_m": 0.30, "time_below_protective_s": 1.0, "protective_stops": 0,
                "robot_human_contacts": 0},
               {"min_separation_m": 0.10, "time_below_protective_s": 3.0, "protective_stops": 2,
                "robot_human_contacts": 1}]
    present = [record("pace", s, 0.0, 1.0, safety=f) for s, f in enumerate(figures)]
    row = safety_table(present, ORDER).rows[0]
    assert row[1] == pytest.approx(0.2) and row[3] == pytest.approx(0.1)
    assert row[4] == pytest.approx(2.0) and row[6] == pytest.approx(1.0)
    assert row[8] == 1 and row[9] == 1 and row[10] == 2
    assert "pace (1 in 1 episodes)" in safety_table(present, ORDER).reading


def test_durations_are_per_policy_and_kind_and_a_fixed_duration_is_called_out():
    records = [record("pace", 0, 0, 0, durations={"sort": [7.0, 9.0], "prepare A1": [9.67]}),
               record("pace", 1, 0, 0, durations={"sort": [8.0], "prepare A1": [9.67]}),
               record("no-phase", 0, 0, 0, durations={"sort": [8.0], "regrasp": [2.5]})]
    t = durations_table(records, ORDER)
    rows = {(r[0], r[1]): r for r in t.rows}
    assert rows[("pace", "sort")][2:5] == [8.0, 1.0, 3]
    assert rows[("pace", "prepare A1")][3] == 0.0 and rows[("pace", "prepare A1")][4] == 2
    assert np.isnan(rows[("no-phase", "regrasp")][5])  # a kind the task model does not know
    assert [r[0] for r in t.rows][:1] == ["no-phase"]  # policies in the suite's order
    assert "no spread at all (the same duration in every episode): prepare A1" in t.reading


def test_episodes_that_ended_early_are_listed_with_their_reasons():
    records = [record("pace", 0, 0, 0), record("pace", 1, 0, 0, reason="part lost: left_side"),
               record("pace", 2, 0, 0, reason="part lost: left_side"),
               record("no-phase", 0, 0, 0, reason="truncated at the decision limit")]
    t = ended_early_table(records, ORDER)
    assert t.rows == [["no-phase", 1, 1, "truncated at the decision limit (1)"],
                      ["pace", 3, 2, "part lost: left_side (2)"]]
    assert "3 of 4 episodes ended early" in t.reading
    assert waits_table("w", "w", records, ORDER).rows[1][7] == 2


def test_end_reason_prefers_the_drivers_own_and_none_for_a_completed_assembly():
    done = {"joint_actions_done": 3, "truncated": False, "sim_time_s": 90.0, "reason": "assembly done"}
    assert twin_part._end_reason(done, float("inf")) is None
    lost = {"joint_actions_done": 1, "truncated": False, "sim_time_s": 40.0, "reason": "key 0 lost"}
    assert twin_part._end_reason(lost, float("inf")) == "key 0 lost"
    cut = {"joint_actions_done": 0, "truncated": False, "sim_time_s": 2.0}
    assert twin_part._end_reason(cut, 2.0) == "cut at 2 s of simulated time"
    assert twin_part._end_reason({**cut, "truncated": True}, float("inf")) == "truncated at the decision limit"


def test_twin_vs_pomdp_pairs_each_seed_and_counts_matched_human_timings():
    pomdp = [record(p, s, 1.0 + s, 4.0, timings={"rail_placing": 20.0, "screwing": 30.0})
             for p in ("no-phase", "pace") for s in range(6)]
    twin = []
    for s in range(6):
        # no-phase: the same world, the twin's robot waits 2 s longer, human timings within tolerance
        twin.append(record("no-phase", s, 1.0 + s, 6.0 + 0.1 * (-1) ** s,
                           timings={"rail_placing": 20.04, "screwing": 30.0}))
        # pace: the twin agrees on average, but replays its own human timings
        twin.append(record("pace", s, 1.0 + s + 0.3 * (-1) ** s, 4.0, timings={"rail_placing": 23.0}))
        twin.append(record("pace", s, 1.0 + s + 2.0, 4.0, faults={"grasp_slip": 0.1}))
    t = twin_vs_pomdp_table(twin, pomdp, ORDER, tolerance_s=0.1, faults_note="Faults on: grasp_slip=0.1.")
    rows = {(r[0], r[1]): r for r in t.rows}
    assert set(rows) == {("no-phase", "off"), ("pace", "off"), ("pace", "on")}
    nop = rows[("no-phase", "off")]
    assert nop[2] == pytest.approx(0.0) and nop[5] == pytest.approx(2.0) and nop[6] > 0  # robot: clearly apart
    assert nop[-2] == 6 and nop[-1] == "6/6"
    assert rows[("pace", "off")][-1] == "0/6" and rows[("pace", "off")][3] < 0 < rows[("pace", "off")][4]
    assert rows[("pace", "on")][2] == pytest.approx(2.0)
    assert "With faults off, the twin and the POMDP agree within the paired 95 % interval" in t.reading
    assert "no-phase robot wait" in t.reading and "With faults on" in t.reading
    assert "Human timings matched on 6 of 12 faults-off episodes" in t.reading
    assert t.reading.endswith("Faults on: grasp_slip=0.1.")
    assert twin_vs_pomdp_table(twin, [], ORDER, tolerance_s=0.1, faults_note="") is None


def test_the_faults_effect_is_on_minus_off_on_the_same_seeds():
    off = [record("pace", s, 1.0, 5.0 + s) for s in range(5)] + [record("no-phase", s, 1.0, 5.0) for s in range(5)]
    on = [record("pace", s, 1.0, 7.0 + s + 0.1 * (-1) ** s, faults={"grasp_slip": 0.1}) for s in range(4)]
    on += [record("no-phase", s, 1.0, 5.0 + 0.1 * (-1) ** s, faults={"grasp_slip": 0.1}) for s in range(4)]
    t = faults_effect_table(off, on, ORDER, "grasp_slip=0.1")
    rows = {r[0]: r for r in t.rows}
    assert rows["pace"][4] == pytest.approx(2.0) and rows["pace"][-1] == 4 and rows["pace"][5] > 0
    assert rows["no-phase"][5] < 0 < rows["no-phase"][6]
    assert t.reading.startswith("The faults change the cost (paired interval excluding 0) for pace +2.00")
    assert faults_effect_table(off, [], ORDER, "") is None


def test_human_timings_compare_only_the_actions_both_have():
    a = {"human_durations": {"rail_placing": 20.0, "screwing": 31.0}}
    assert human_timings_matched(a, {"human_durations": {"rail_placing": 20.05}}, 0.1) is True
    assert human_timings_matched(a, {"human_durations": {"screwing": 30.0}}, 0.1) is False
    assert human_timings_matched(a, {"human_durations": {}}, 0.1) is None


def _quick(**changes):
    from pace_twin.bench import suite_config

    return suite_config("quick", base_estimators=("os-dtw-wp",), policies=("no-phase", "pace"), **changes)


def test_plan_spreads_seed_chunks_and_runs_faults_only_where_the_driver_takes_them(monkeypatch):
    config = _quick(twin_seeds=25, twin_chunk=10, twin_fault_seeds=5)
    monkeypatch.setattr(twin_part, "driver_options", lambda: frozenset({"seed", "dataset"}))
    cells = twin_part.plan(config)
    twin = [c for c in cells if c.kind == "twin"]
    assert sorted({c.seeds for c in twin}) == [(0, 10), (10, 20), (20, 25)] and len(twin) == 6
    assert not any("faults" in c.params for c in cells)
    pomdp = [c for c in cells if c.kind == "twin-pomdp"]
    assert {c.params["label"] for c in pomdp} == {"no-phase", "pace"}
    assert {s for c in pomdp for s in c.seed_list} == set(range(25))
    assert "takes no `faults` option" in twin_part._faults_note(config)

    monkeypatch.setattr(twin_part, "driver_options", lambda: frozenset({"seed", "faults"}))
    faulty = [c for c in twin_part.plan(config) if c.params.get("faults")]
    assert len(faulty) == 2 and {c.seeds for c in faulty} == {(0, 5)}
    assert faulty[0].params["faults"] == config.twin_faults and faulty[0].label.endswith("-faults")
    assert len({c.id for c in twin_part.plan(config)}) == len(twin_part.plan(config))
    assert "grasp_slip=0.1" in twin_part._faults_note(config)
    assert not [c for c in twin_part.plan(config.replace(twin_faults={})) if c.params.get("faults")]


def test_driver_options_read_the_runner_signature():
    assert {"dataset", "split", "estimator"} <= twin_part.driver_options()


def test_the_paper_suite_runs_at_least_200_twin_episodes_per_policy():
    from pace_twin.bench import SUITES

    assert SUITES["paper"].twin_seeds >= 200


def test_bench_episodes_sets_the_twin_episode_count(monkeypatch, tmp_path):
    from pace_twin.bench import suites
    from pace_twin.cli import main

    seen = {}

    def fake_run_suite(config, out, **kwargs):
        seen["config"] = config
        raise SystemExit(0)

    monkeypatch.setattr(suites, "run_suite", fake_run_suite)
    with pytest.raises(SystemExit):
        main(["bench", "twin", "--episodes", "7", "--out", str(tmp_path / "o"), "--no-progress"])
    assert seen["config"].twin_seeds == 7
    assert main(["bench", "twin", "--episodes", "0", "--out", str(tmp_path / "o")]) == 2


@pytest.mark.slow
def test_twin_part_end_to_end_on_two_seeds(tmp_path):
    from pace_twin.bench import LocalExecutor, run_suite

    config = _quick(parts=("twin",), twin_seeds=2, twin_chunk=1, twin_max_time_s=12.0)
    with LocalExecutor(2) as ex:
        result = run_suite(config, tmp_path, executor=ex, progress=False)
    assert result.failures == [] and result.manifest["aggregate_failures"] == []
    t = {p.stem: json.loads(p.read_text()) for p in (tmp_path / "tables").glob("*.json")}
    assert {"twin_waits", "twin_paired", "twin_safety", "twin_robot_durations", "twin_ended_early",
            "twin_vs_pomdp"} <= set(t)
    assert [r[0] for r in t["twin_waits"]["rows"]] == ["no-phase", "pace"]
    assert t["twin_ended_early"]["rows"][0][2:] == [2, "cut at 12 s of simulated time (2)"]
    versus = {(r[0], r[1]): r for r in t["twin_vs_pomdp"]["rows"]}
    assert versus[("pace", "off")][-2] == 2
    raw = json.loads((tmp_path / "raw" / "twin_pomdp.json").read_text())
    assert {r["seed"] for r in raw} == {0, 1} and all(r["human_durations"] for r in raw)
    assert "Twin minus POMDP" in (tmp_path / "report.md").read_text()
    assert (tmp_path / "figures" / "twin_differences.png").read_bytes()[:4] == b"\x89PNG"
    if "faults" in twin_part.driver_options():  # a driver with fault injection: the faults-on rows too
        assert versus[("pace", "on")][-2] == 2 and "twin_faults_effect" in t
