"""Tuning: the GP optimiser finds a known optimum, is reproducible by seed; tune() and `pace-twin tune`."""

import csv
import json
import math

import numpy as np
import pytest

import pace_twin.estimators as E
from pace_twin.cli import main
from pace_twin.data import Dataset, Trajectory
from pace_twin.estimators.parameters import read_params_file
from pace_twin.estimators.tuning import Space, optimise

SPACE = {"gamma": Space("log", 1e-4, 10.0), "window": Space("int", 2, 50)}


def _toy(params):
    return (math.log10(params["gamma"]) - math.log10(0.05)) ** 2 + ((params["window"] - 12) / 10) ** 2


def test_optimiser_finds_known_optimum_within_budget():
    best, value, table = optimise(_toy, SPACE, trials=10, seed=1)
    assert len(table) == 10
    assert abs(math.log10(best["gamma"]) - math.log10(0.05)) < 0.3
    assert abs(best["window"] - 12) <= 3
    assert value == min(row["value"] for row in table) < 0.1


def test_optimiser_is_reproducible_by_seed():
    def strip(table):
        return [{k: v for k, v in row.items() if k != "seconds"} for row in table]

    a = optimise(_toy, SPACE, trials=4, seed=5)[2]
    b = optimise(_toy, SPACE, trials=4, seed=5)[2]
    c = optimise(_toy, SPACE, trials=4, seed=6)[2]
    assert strip(a) == strip(b)
    assert strip(a) != strip(c)
    with pytest.raises(ValueError, match="trials"):
        optimise(_toy, SPACE, trials=0)


def _warp_dataset():
    rng = np.random.default_rng(11)
    n = 80
    s = np.linspace(0, 1, n)
    ref = np.stack([0.3 * np.sin(3 * np.pi * s), 0.2 * np.cos(5 * np.pi * s), 0.4 * np.exp(-((s - 0.6) / 0.05) ** 2)], 1)

    def traj(subject, trial, ratio, a):
        f = np.linspace(0, 1, int(n * ratio))
        w = f + a * np.sin(np.pi * f) * (1 - f)
        q = np.stack([np.interp(w * (n - 1), np.arange(n), ref[:, k]) for k in range(3)], 1)
        return Trajectory("screwing", subject, trial, 0.1, q + rng.normal(0, 0.005, q.shape), w)

    splits = {"reference": [Trajectory("screwing", 9, 0, 0.1, ref, s)],
              "train": [traj(0, 0, 0.9, 0.2), traj(1, 0, 1.1, -0.2), traj(2, 0, 1.2, 0.25)],
              "validation": [traj(0, 1, 0.8, -0.25)], "test": [traj(3, 0, 1.0, 0.2)]}
    return Dataset({"screwing": splits})


def test_tune_on_a_dataset_beats_a_poor_setting():
    ds = _warp_dataset()
    result = E.tune("screwing", "os-dtw-eu", dataset=ds, trials=8, seed=0, progress=False)
    assert set(result.params) == {"gamma"} and 1e-4 <= result.params["gamma"] <= 1.0
    assert result.mse == min(row["value"] for row in result.trials)
    poor = E.mean_phase_mse(E.evaluate_phase("os-dtw-eu", ds, "screwing", split="training",
                                             params={"gamma": 1.0}))["overall"]
    assert result.mse < poor
    assert result.provenance["seed"] == 0 and result.provenance["truth"] == "exact"
    assert set(result.mse_quartiles) == {"q1", "q2", "q3", "q4", "overall"}
    with pytest.raises(ValueError, match="declares no search space"):
        E.tune("screwing", "nominal", dataset=ds)
    again = E.tune("screwing", "os-dtw-eu", dataset=ds, trials=8, seed=0, progress=False)
    assert (again.params, again.mse) == (result.params, result.mse)  # same seed, same trials


def test_cli_tune_writes_user_file_and_trials(tmp_path, monkeypatch):
    out = tmp_path / "my_params.json"
    rc = main(["tune", "--task", "screw_placing", "--estimator", "os-dtw-eu", "--trials", "3", "--seed", "2",
               "--out", str(out), "--no-progress"])
    assert rc == 0
    doc = read_params_file(out)
    entry = doc["actions"]["screw_placing"]["os-dtw-eu"]
    assert entry["provenance"]["command"].startswith("pace-twin tune --task screw_placing")
    assert entry["provenance"]["versions"]["optuna"]
    with open(tmp_path / "tuning_trials" / "tune_trials_screw_placing_os-dtw-eu.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 and {"trial", "gamma", "value", "seconds"} <= set(rows[0])
    assert min(float(r["value"]) for r in rows) == pytest.approx(entry["mse"])
    monkeypatch.setenv(E.PARAMS_ENV, str(out))
    assert E.make("os-dtw-eu", action="screw_placing").gamma == pytest.approx(entry["params"]["gamma"])
    assert main(["tune", "--task", "sawing", "--estimator", "os-dtw-eu", "--out", str(out)]) == 2
    assert json.loads(out.read_text()) == doc  # a failed command leaves the file as it was


def test_cli_select_truth_on_a_dataset_directory(tmp_path):
    from pace_twin.data import save_dataset

    save_dataset(_warp_dataset(), tmp_path / "ds")
    out = tmp_path / "p.json"
    assert main(["tune", "--task", "screwing", "--select-truth", "--data", str(tmp_path / "ds"),
                 "--out", str(out)]) == 0
    spec = read_params_file(out)["truth"]["screwing"]
    scores = spec["provenance"]["mse_vs_exact"]
    assert spec["metric"] == "sqeuclidean" and scores[str(spec["gamma"])] == min(scores.values())
    assert spec["gamma"] < 1.0  # the heaviest smoothing blurs the alignment of these sharp warps
    assert main(["tune", "--task", "screwing", "--out", str(out)]) == 2  # neither --estimator nor --select-truth
