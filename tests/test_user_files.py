"""User outputs never go into the installed package: the user data directory, --out, or the files that
$PACE_TWIN_PARAMS / $PACE_TWIN_DURATIONS name; suite manifests say which files were read."""

from __future__ import annotations

import json

import pytest

from pace_twin.bench._common import input_files
from pace_twin.cli import main
from pace_twin.estimators.parameters import PACKAGED_PARAMS, params_files, read_params_file, tuned_params
from pace_twin.tasks.durations import DEFAULT_DURATION_FILE, DurationModel, duration_model_path


@pytest.fixture
def data_home(tmp_path, monkeypatch):
    home = tmp_path / "xdg"
    monkeypatch.setenv("XDG_DATA_HOME", str(home))
    monkeypatch.delenv("PACE_TWIN_PARAMS", raising=False)
    monkeypatch.delenv("PACE_TWIN_DURATIONS", raising=False)
    return home / "pace-twin"


def test_duration_model_is_read_from_env_then_user_dir_then_package(data_home, tmp_path, monkeypatch):
    assert duration_model_path() == DEFAULT_DURATION_FILE
    packaged = DurationModel.load()
    mine = DurationModel(**{**packaged.__dict__, "source": "my measurement"})
    mine.save(data_home / "duration_model.json")
    assert DurationModel.load().source == "my measurement"
    other = tmp_path / "other.json"
    DurationModel(**{**packaged.__dict__, "source": "another file"}).save(other)
    monkeypatch.setenv("PACE_TWIN_DURATIONS", str(other))
    assert DurationModel.load().source == "another file"
    assert input_files()["duration_model"] == str(other.resolve())
    monkeypatch.setenv("PACE_TWIN_DURATIONS", str(tmp_path / "missing.json"))
    with pytest.raises(FileNotFoundError, match="missing.json: duration model not found"):
        DurationModel.load()


def test_tune_write_defaults_goes_to_the_user_data_dir(data_home, capsys):
    before = PACKAGED_PARAMS.read_bytes()
    assert main(["tune", "--task", "screw_placing", "--estimator", "os-dtw-eu", "--trials", "2",
                 "--write-defaults", "--no-progress"]) == 0
    assert PACKAGED_PARAMS.read_bytes() == before  # the installed package is never written
    user = data_home / "params.json"
    tuned = read_params_file(user)["actions"]["screw_placing"]["os-dtw-eu"]["params"]
    assert params_files() == [PACKAGED_PARAMS, user]  # every command now reads it ...
    assert tuned_params("os-dtw-eu", "screw_placing") == tuned
    assert input_files()["estimator_params"] == [str(PACKAGED_PARAMS.resolve()), str(user.resolve())]
    assert (data_home / "tuning_trials" / "tune_trials_screw_placing_os-dtw-eu.csv").is_file()


def test_old_tune_spellings_still_work_with_a_warning(data_home, tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["tune", "--task", "screwing", "--select-truth", "--dataset", str(tmp_path / "nothing"),
                 "--out", str(out), "--quiet"]) == 2  # --dataset reaches --data: the missing folder is named
    err = capsys.readouterr().err
    assert "--dataset is deprecated; use --data" in err and "nothing" in err
    assert "--quiet is deprecated; use --no-progress" in err


def test_fit_durations_writes_the_user_file_and_warns_on_one_seed(data_home, capsys):
    before = DEFAULT_DURATION_FILE.read_bytes()
    assert main(["-v", "twin", "fit-durations", "--seeds", "1", "--no-progress"]) == 0
    assert DEFAULT_DURATION_FILE.read_bytes() == before
    doc = json.loads((data_home / "duration_model.json").read_text())
    assert doc["extra"]["few_samples"]["joint_A1"] == 1
    err = capsys.readouterr().err
    assert "pace-twin: warning: fit-durations: " in err and "standard deviations are not meaningful" in err
    assert "pace-twin: info: fit-durations: seed 0: " in err  # -v: what the library does
    assert DurationModel.load().source.startswith("pace-twin twin fit-durations --seeds 1")
