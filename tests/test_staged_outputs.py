"""Multi-file outputs appear together or not at all: ``train`` and stale stages of killed runs (issue 17)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pace_twin.cli import main
from pace_twin.files import STALE_STAGE_AGE_S, staged_folder, stale_stage

REPO = Path(__file__).resolve().parents[1]
TINY = {"timesteps": 16, "n_envs": 1, "n_steps": 16, "batch_size": 16, "n_epochs": 1, "progress": False}

KILLED_MIDWAY = """
import os, signal, sys
from pace_twin.files import staged_folder
with staged_folder(sys.argv[1]) as stage:
    (stage / "half.csv").write_text("a,b\\n")
    os.kill(os.getpid(), signal.SIGKILL)
"""


def _stages(folder: Path) -> list[Path]:
    return sorted(folder.glob(".staging-*"))


def test_the_stage_of_a_sigkilled_run_is_removed_by_the_next_run_into_the_same_folder(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    killed = subprocess.Popen([sys.executable, "-c", KILLED_MIDWAY, str(tmp_path)], env=env)
    assert killed.wait(timeout=60) == -signal.SIGKILL
    [left] = _stages(tmp_path)
    assert f"-{killed.pid}-" in left.name and (left / "half.csv").exists()
    assert stale_stage(left)  # its process is gone
    with staged_folder(tmp_path) as stage:
        (stage / "whole.csv").write_text("a,b\n1,2\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["whole.csv"]


def test_a_stage_of_a_live_process_or_a_recent_unnamed_one_is_kept_and_an_old_unnamed_one_goes(tmp_path):
    with staged_folder(tmp_path) as stage:  # this process is alive: its own stage is never stale
        assert f"-{os.getpid()}-" in stage.name and not stale_stage(stage)
        with staged_folder(tmp_path) as inner:  # a second stage into the same folder leaves the first alone
            (inner / "b.txt").write_text("b")
        assert stage.is_dir()
        (stage / "a.txt").write_text("a")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]
    recent, old, other_host = tmp_path / ".staging-k2x9a_1q", tmp_path / ".staging-ab3d8zzq", \
        tmp_path / ".staging-elsewhere.example-1-abcd1234"
    for folder in (recent, old, other_host):
        folder.mkdir()
        (folder / "part.bin").write_bytes(b"x")
    then = time.time() - STALE_STAGE_AGE_S - 60
    for path in (old / "part.bin", old, other_host / "part.bin", other_host):
        os.utime(path, (then, then))
    assert not stale_stage(recent) and stale_stage(old) and stale_stage(other_host)
    assert not stale_stage(tmp_path / "a.txt")
    with staged_folder(tmp_path) as stage:
        (stage / "c.txt").write_text("c")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".staging-k2x9a_1q", "a.txt", "b.txt", "c.txt"]


def test_a_training_that_fails_while_saving_leaves_the_policy_folder_as_it_was(tmp_path, monkeypatch):
    from pace_twin.policies import ppo

    out = tmp_path / "policy"
    out.mkdir()
    for name in ("model.zip", ppo.VECNORMALIZE_FILE, "config.json", "learning_curve.csv"):
        (out / name).write_text(f"old {name}")

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(ppo, "_write_curve", broken)  # after model.zip and vecnormalize.pkl are written
    with pytest.raises(OSError, match="No space left"):
        ppo.train(out, phase=False, **TINY)
    assert sorted(p.name for p in out.iterdir()) == sorted(["model.zip", ppo.VECNORMALIZE_FILE, "config.json",
                                                              "learning_curve.csv"])
    assert all(p.read_text() == f"old {p.name}" for p in out.iterdir())
    with pytest.raises(OSError, match="No space left"):  # a new folder is not left behind, empty
        ppo.train(tmp_path / "new" / "policy", phase=False, **TINY)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy"]


@pytest.mark.filterwarnings("ignore:You have specified a mini-batch size")  # 16 steps of one environment
def test_train_data_trains_on_that_dataset_and_records_it(tmp_path, monkeypatch):
    from pace_twin.data import Dataset, builtin_dataset, save_dataset
    from pace_twin.policies import PPOPolicy, ppo

    builtin = builtin_dataset()
    few = {a: {s: builtin.split(a, s)[:2] for s in ("reference", "train", "test")} for a in builtin.actions}
    data = save_dataset(Dataset(few, meta={"source": "two demonstrations per action"}), tmp_path / "data")
    seen = []
    real = ppo.training_env
    monkeypatch.setattr(ppo, "training_env", lambda **kw: seen.append(kw["dataset"]) or real(**kw))
    out = tmp_path / "policy"
    assert main(["train", "--data", str(data), "--no-phase", "--timesteps", "16", "--n-envs", "1",
                 "--out", str(out), "--no-progress"]) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["dataset"]["source"] == "two demonstrations per action"
    assert config["command"].endswith(f"--data {data} --out {out}")
    assert [len(d.split("rail_placing", "train")) for d in seen] == [2]
    with pytest.warns(ppo.UntrustedPolicyWarning):
        assert PPOPolicy(out).config == config  # the whole folder moved in
    assert main(["train", "--data", str(tmp_path / "nothing"), "--timesteps", "16", "--out", str(out)]) == 2
