"""The benchmark suites end to end on the real modules, at tiny sizes.

``NearestSampleEstimator`` and ``RaisingEstimator`` are the plug-ins, given as ``module:attr``
(``test_bench_suites:NearestSampleEstimator``; pytest puts this folder on ``sys.path`` and the workers
inherit it).
"""

import json
import os

import numpy as np
import pytest

from pace_twin.bench import LocalExecutor, run_suite, suite_config

# the Ray test reads the module fixture `quick_run`: the whole file runs where the shared Ray instance is
# (tests/conftest.py)
pytestmark = pytest.mark.xdist_group("ray")

PLUGIN = "test_bench_suites:NearestSampleEstimator"
BROKEN = "test_bench_suites:RaisingEstimator"


class NearestSampleEstimator:
    """Phase = running maximum of the index of the nearest reference sample, over (n - 1)."""

    def __init__(self, **params):
        self.params = params

    def prepare(self, reference, training, dt):
        self.reference = np.asarray(reference, dtype=float)

    def start(self):
        self.best = 0

    def update(self, sample):
        x = np.asarray(sample, dtype=float)
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            raise ValueError(f"sample: expected 3 finite numbers, got {x!r}")
        j = int(np.argmin(np.linalg.norm(self.reference - x, axis=1)))
        self.best = max(self.best, j)
        return self.best / (len(self.reference) - 1)


class RaisingEstimator(NearestSampleEstimator):
    """Passes check_estimator (its references have 60 samples), but breaks on the sixth sample of every
    stream against a longer reference (the built-in data's)."""

    def start(self):
        super().start()
        self.count = 0

    def update(self, sample):
        phase = super().update(sample)
        self.count += 1
        if self.count > 5 and len(self.reference) > 100:
            raise RuntimeError("RaisingEstimator: deliberate failure")
        return phase


def tiny(name="quick", *, estimators=(PLUGIN,), **changes):
    sizes = dict(actions=("rail_placing",), base_estimators=("nominal", "os-dtw-wp"), test_limit=2, assembly_chunk=4,
                 leaderboard_seeds=4, leaderboard_twin_seeds=1,
                 twin_max_time_s=2.0, video={"policy": "pace", "seed": 0, "seconds": 1.0, "size": [160, 120],
                                             "fps": 5, "camera": "overview"})
    sizes.update(changes)
    return suite_config(name, estimators=estimators, seeds=4, **sizes)


def tables(out):
    return {p.name: json.loads(p.read_text()) for p in sorted((out / "tables").glob("*.json"))}


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    config = tiny(twin_seeds=1)
    with LocalExecutor(2) as ex:
        result = run_suite(config, out, executor=ex, progress=False)
    return config, out, result


@pytest.mark.slow
def test_quick_suite_writes_every_file_and_scores_the_plugin_everywhere(quick_run):
    config, out, result = quick_run
    assert result.failures == [] and result.manifest["aggregate_failures"] == []
    report = (out / "report.md").read_text()
    t = tables(out)
    assert {"phase_mse_exact.json", "phase_mse_soft_dtw.json", "completion_mae.json", "completion_hybrid.json",
            "assembly_train.json", "assembly_test.json", "twin_waits.json", "twin_robot_durations.json",
            "leaderboard.json", "robustness_summary.json", "robustness.json"} <= set(t)
    for name in t:
        assert (out / "tables" / name.replace(".json", ".csv")).is_file()
        assert f"tables/{name}" in report
    for png in ("phase_mse_exact", "phase_mse_soft_dtw", "phase_alignment", "completion_curves", "assembly_costs"):
        path = out / "figures" / f"{png}.png"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"figures/{png}.png" in report
    for raw in ("phase", "completion", "assembly_train", "assembly_test", "twin"):
        assert json.loads((out / "raw" / f"{raw}.json").read_text())
    video = out / "video" / "pace_seed0.mp4"
    assert video.stat().st_size > 1000 and (out / "video" / "pace_seed0.png").is_file()
    assert "video/pace_seed0.mp4" in report

    # the plug-in given as module:attr is in every part's tables
    for name in ("phase_mse_exact", "phase_mse_soft_dtw", "completion_mae"):
        assert PLUGIN in {row[1] for row in t[f"{name}.json"]["rows"]}
    assert PLUGIN in {row[0] for row in t["robustness_summary.json"]["rows"]}
    assert t["robustness.json"]["columns"][-2:] == ["level 0", "level 1"]  # quick: none and the most severe
    for name in ("assembly_train", "assembly_test", "twin_waits"):
        policies = [row[0] for row in t[f"{name}.json"]["rows"]]
        assert policies == ["explicit", "no-phase", "pace-eu", "pace", "oracle", f"pace[{PLUGIN}]"]
        assert all(row[-1] == (4 if name != "twin_waits" else 1) for row in t[f"{name}.json"]["rows"])

    m = json.loads((out / "manifest.json").read_text())
    assert m["suite"] == "quick" and m["versions"]["pace-twin"] and m["versions"]["numpy"]
    assert m["parameters"]["plugins"] == [PLUGIN] and m["seeds"]["assembly"] == [0, 4]
    assert m["data"]["fingerprint"] and m["executor"]["name"] == "local"
    assert m["timings"]["cells"]["failed"] == 0 and m["timings"]["cells"]["cached"] == 0


@pytest.mark.slow
def test_a_rerun_skips_every_completed_cell_and_gives_the_same_tables(quick_run):
    config, out, first = quick_run
    before = tables(out)
    with LocalExecutor(1) as ex:
        again = run_suite(config, out, executor=ex, progress=False)
    counts = again.manifest["timings"]["cells"]
    assert counts["ran"] == 0 and counts["failed"] == 0 and counts["cached"] == len(first.run.status)
    assert tables(out) == before


def test_a_failing_cell_is_reported_with_its_id_and_the_others_complete(tmp_path):
    config = tiny("quick", estimators=(BROKEN,), parts=("phase", "assembly"), policies=("explicit",),
                  assembly_splits=("test",), assembly_chunk=4)
    with LocalExecutor(2) as ex:
        result = run_suite(config, tmp_path, executor=ex, progress=False)
    failed = {f["id"]: f for f in result.failures}
    assert {f["kind"] for f in failed.values()} == {"phase", "assembly"} and len(failed) == 2
    assert all("deliberate failure" in f["traceback"] for f in failed.values())
    report = (tmp_path / "report.md").read_text()
    assert all(f"`{cell_id}`" in report for cell_id in failed)
    t = tables(tmp_path)
    assert {row[1] for row in t["phase_mse_exact.json"]["rows"]} == {"nominal", "os-dtw-wp"}
    assert [row[0] for row in t["assembly_test.json"]["rows"]] == ["explicit"]
    assert result.manifest["failures"] == result.failures


def test_bench_command_rejects_an_unknown_estimator(capsys):
    from pace_twin.cli import main

    assert main(["bench", "phase", "--estimator", "no-such-estimator", "--out", os.devnull]) == 2
    assert "no-such-estimator" in capsys.readouterr().err


@pytest.mark.slow
def test_ray_and_the_local_pool_give_identical_tables(tmp_path, quick_run, ray_instance):
    from pace_twin.bench import RayExecutor

    config, local_out, _ = quick_run
    config = config.replace(parts=("phase", "completion", "robustness", "assembly", "twin", "findings"))
    with RayExecutor(2) as ex:
        result = run_suite(config, tmp_path, executor=ex, progress=False)
    assert [f["id"] for f in result.failures] == [] and result.manifest["executor"]["name"] == "ray"
    on_ray = tables(tmp_path)
    # the leaderboard (latencies: machine-dependent) is not run on Ray here; the video part has no table
    local = {name: t for name, t in tables(local_out).items() if name != "leaderboard.json"}
    assert set(on_ray) == set(local)
    differ = {name: [(a, b) for a, b in zip(on_ray[name]["rows"], local[name]["rows"]) if a != b] or "(not rows)"
              for name in on_ray if on_ray[name] != local[name]}
    assert differ == {}, f"tables differ, (Ray row, local row): {differ}"


def test_cells_are_recomputed_when_the_estimator_parameters_change(tmp_path, monkeypatch):
    from pace_twin.bench import phase

    config = tiny("phase", estimators=(), base_estimators=("os-dtw-eu",))
    before = {c.id for c in phase.plan(config.replace(data_key="d-" + _inputs()))}
    user = tmp_path / "params.json"
    user.write_text(json.dumps({"format": "pace-twin-estimator-params/1", "estimators": {"os-dtw-eu": {"gamma": 0.5}},
                                "actions": {}, "truth": {}}))
    monkeypatch.setenv("PACE_TWIN_PARAMS", str(user))
    after = {c.id for c in phase.plan(config.replace(data_key="d-" + _inputs()))}
    assert before and before.isdisjoint(after)


def test_source_digest_follows_every_source_file(tmp_path):
    """A change of the code (any ``.py`` file, its content or name) changes the cells' input fingerprint."""
    from pace_twin.bench._common import source_digest

    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    (tmp_path / "notes.txt").write_text("not code")
    first = source_digest(tmp_path)
    (tmp_path / "notes.txt").write_text("edited")
    assert source_digest(tmp_path) == first
    (tmp_path / "sub" / "b.py").write_text("y = 3\n")
    second = source_digest(tmp_path)
    assert second != first
    (tmp_path / "sub" / "b.py").rename(tmp_path / "sub" / "c.py")
    assert source_digest(tmp_path) not in (first, second)


def _inputs():
    from pace_twin.bench._common import inputs_fingerprint

    return inputs_fingerprint()
