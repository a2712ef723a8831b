"""Perturbations (pace_twin.data.perturbations) and the robustness suite part (pace_twin.bench.robustness)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pace_twin.bench import LocalExecutor, run_suite, suite_config
from pace_twin.bench.robustness import levels_of
from pace_twin.data import GeneratorConfig, builtin_dataset
from pace_twin.data.perturbations import AXES, perturb

GENERATOR = (builtin_dataset().meta["generator"]["seed"],
             GeneratorConfig.from_dict(dict(builtin_dataset().meta["generator"]["config"])))
PLUGIN = "test_bench_suites:NearestSampleEstimator"


@pytest.fixture(scope="module")
def sample():
    ds = builtin_dataset()
    return [t for action in ds.actions for t in ds.split(action, "test")[:4]]


def size_of_change(axis, original, changed) -> float:
    """How far ``changed`` is from ``original`` along ``axis``."""
    if axis in ("pauses", "tempo"):
        return changed.duration - original.duration
    if axis == "dropped":
        return float(np.mean(np.all(changed.positions[1:] == changed.positions[:-1], axis=1)))
    return float(np.mean(np.linalg.norm(changed.positions - original.positions, axis=1)))


def test_level_none_leaves_the_data_unchanged(sample):
    for axis, spec in AXES.items():
        for traj in sample:
            same = perturb(traj, axis, spec.none, seed=3, generator=GENERATOR)
            assert same.positions.tobytes() == traj.positions.tobytes() and same.phase.tobytes() == traj.phase.tobytes()
    # a regenerating axis at a level that changes nothing gives back the same bytes too
    traj = sample[0]
    from pace_twin.data.synthetic import SubjectStyle, generate_trajectory

    style = SubjectStyle.draw(GENERATOR[0], traj.subject, GENERATOR[1])
    again = generate_trajectory(traj.action, traj.subject, traj.trial, GENERATOR[0], GENERATOR[1],
                                blunder=bool(traj.meta.get("blunders", 0)) or None, style=style.moved(dx=0.0))
    assert again.positions.tobytes() == traj.positions.tobytes()


def test_each_axis_grows_with_its_level_and_keeps_the_exact_phase(sample):
    for axis, spec in AXES.items():
        for traj in sample:
            sizes = []
            for level in spec.levels:
                changed = perturb(traj, axis, level, seed=3, generator=GENERATOR)
                assert changed.phase[0] == 0.0 and changed.phase[-1] == 1.0, (axis, level)
                assert np.all(np.diff(changed.phase) >= 0), (axis, level)
                assert changed.action == traj.action and changed.subject == traj.subject
                sizes.append(size_of_change(axis, traj, changed))
            if axis == "handedness":  # a subject either switches hands or not: never back again
                switched = [s > 0 for s in sizes]
                assert switched == sorted(switched) and not switched[0], (axis, traj.name, sizes)
            else:
                assert all(b > a for a, b in zip(sizes, sizes[1:])), (axis, traj.name, sizes)
    # with every subject on the other hand, every trajectory changes
    assert all(size_of_change("handedness", t, perturb(t, "handedness", 1.0, generator=GENERATOR)) > 0.01
               for t in sample)


def test_perturbations_are_seeded_and_checked(sample):
    traj = sample[1]
    a = perturb(traj, "pauses", 0.5, seed=1)
    assert a.positions.tobytes() == perturb(traj, "pauses", 0.5, seed=1).positions.tobytes()
    assert a.positions.tobytes() != perturb(traj, "pauses", 0.5, seed=2).positions.tobytes()
    with pytest.raises(ValueError, match="unknown axis"):
        perturb(traj, "wobble", 0.1)
    with pytest.raises(ValueError, match="level must be in"):
        perturb(traj, "offset", 1.0)
    with pytest.raises(ValueError, match="needs synthetic data"):
        perturb(traj, "stance", 0.2)
    assert levels_of("offset", "quick") == (0.0, 0.2)
    with pytest.raises(ValueError, match="robustness levels"):
        levels_of("offset", "medium")


@pytest.mark.slow
def test_robustness_suite_scores_every_estimator_per_level(tmp_path):
    config = suite_config("robustness", estimators=(PLUGIN,), actions=("rail_placing",),
                          base_estimators=("nominal", "os-dtw-eu"), test_limit=2, robustness_levels="quick")
    with LocalExecutor(2) as ex:
        result = run_suite(config, tmp_path, executor=ex, progress=False)
    assert result.failures == [] and result.manifest["aggregate_failures"] == []
    summary = json.loads((tmp_path / "tables" / "robustness_summary.json").read_text())
    assert summary["columns"][:3] == ["estimator", "robustness_score", "completion_score"]
    assert set(summary["columns"][3:]) == set(AXES)
    rows = {r[0]: r for r in summary["rows"]}
    assert set(rows) == {"nominal", "os-dtw-eu", PLUGIN}
    assert rows["nominal"][1] == pytest.approx(1.0)  # the baseline against itself
    per_level = json.loads((tmp_path / "tables" / "robustness.json").read_text())
    assert len(per_level["rows"]) == len(AXES) * 3 and per_level["columns"][-2:] == ["level 0", "level 1"]
    # the time-only baseline ignores the hand: sensor and offset axes leave it unchanged, pauses hurt it
    nominal = {r[0]: r[3:] for r in per_level["rows"] if r[2] == "nominal"}
    assert nominal["offset"][0] == nominal["offset"][1] and nominal["pauses"][1] > nominal["pauses"][0]
    report = (tmp_path / "report.md").read_text()
    for axis in AXES:
        assert f"figures/robustness_{axis}.png" in report and (tmp_path / "figures" / f"robustness_{axis}.png").is_file()
