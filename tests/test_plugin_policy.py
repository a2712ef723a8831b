"""A PACE policy trained on a plug-in estimator's phase is a folder that eval, twin run, render and bench
accept by path (and the HUD names the estimator)."""

import json
from pathlib import Path

import pytest

from pace_twin.cli import main

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = "greedy_tracker:GreedyTracker"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    import sys

    sys.path.insert(0, str(ROOT / "examples" / "plugin-estimator" / "src"))
    out = tmp_path_factory.mktemp("policy") / "pace-greedy"
    assert main(["train", "--estimator", f"{PLUGIN}:lookahead=8", "--timesteps", "256", "--n-envs", "1",
                 "--out", str(out), "--no-progress"]) == 0
    yield out
    sys.path.remove(str(ROOT / "examples" / "plugin-estimator" / "src"))


def test_eval_accepts_the_folder(trained, tmp_path):
    assert main(["eval", "--policies", f"{trained},explicit", "--seeds", "2", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    results = json.loads((tmp_path / "results.json").read_text())
    policy = results["meta"]["policies"]["pace-greedy"]
    assert policy["env_kwargs"]["estimator"] == f"{PLUGIN}:lookahead=8"


def test_twin_run_accepts_the_folder(trained, tmp_path):
    out = tmp_path / "episode.json"
    assert main(["twin", "run", "--policy", str(trained), "--seed", "0", "--max-decisions", "2",
                 "--json", str(out)]) == 0
    assert json.loads(out.read_text())["policy"] == "pace-greedy"


def test_render_accepts_the_folder_and_an_estimator_and_the_hud_names_it(trained, tmp_path):
    from pace_twin.view import draw_hud

    pytest.importorskip("av")
    out = tmp_path / "clip.mp4"
    assert main(["render", "--policy", str(trained), "--estimator", "nominal", "--seed", "0", "--seconds", "1",
                 "--fps", "2", "--size", "160x120", "--out", str(out)]) == 0
    assert out.is_file()
    manifest = json.loads(out.with_suffix(".json").read_text())
    assert "nominal" in json.dumps(manifest)
    import numpy as np

    with_name = draw_hud(np.zeros((240, 320, 3), np.uint8), {"policy": "pace", "estimator": "nominal"})
    without = draw_hud(np.zeros((240, 320, 3), np.uint8), {"policy": "pace"})
    assert not np.array_equal(with_name, without)


def test_bench_plans_the_folder_as_a_policy(trained):
    from pace_twin.bench import assembly
    from pace_twin.bench.suites import suite_config

    config = suite_config("assembly", policies=("explicit", str(trained)), seeds=2)
    cells = assembly.plan(config)
    ours = [c for c in cells if c.params["policy"] == str(trained)]
    assert ours and all(c.params["policy_key"] for c in ours)
    with pytest.raises(ValueError, match="trained policy folder"):
        suite_config("assembly", policies=("explicit", str(trained.parent / "nope")))
