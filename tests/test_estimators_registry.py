"""Registry: built-in names, tuned parameters (packaged file and $PACE_TWIN_PARAMS), plug-ins through a
real entry point of an installed distribution and through ``module:attr``."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import pace_twin.estimators as E
from pace_twin.estimators.parameters import FORMAT, PACKAGED_PARAMS, read_params_file
from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS

BUILTINS = ["nominal", "oe-dtw-eu", "oe-dtw-wp", "os-dtw-eu", "os-dtw-wp", "os-dtw-multi"]

PLUGIN = textwrap.dedent('''
    """A third-party estimator: progress at a constant speed relative to the reference's duration."""
    import numpy as np

    class TinyEstimator:
        name = "tiny"

        def __init__(self, speed=1.0):
            self.speed = float(speed)

        def prepare(self, reference, training, dt):
            self.n = len(reference)
            self.dim = np.asarray(reference).shape[1]

        def start(self):
            self.i = 0

        def update(self, sample):
            x = np.asarray(sample, dtype=float)
            if x.shape != (self.dim,) or not np.all(np.isfinite(x)):
                raise ValueError(f"sample: expected a finite ({self.dim},) vector, got {x!r}")
            tau = min(1.0, self.speed * self.i / (self.n - 1))
            self.i += 1
            return tau
''')


def test_builtins_available_and_made():
    assert set(BUILTINS) <= set(E.available())
    for name in BUILTINS:
        est = E.make(name)
        assert isinstance(est, E.ProgressEstimator)
        assert est.name == name


def test_bad_names_and_params_are_clear():
    with pytest.raises(ValueError, match="unknown name 'os-dtw-xx'.*os-dtw-eu"):
        E.make("os-dtw-xx")
    with pytest.raises(ValueError, match="gamma"):
        E.make("os-dtw-eu", gamma=0.0)
    with pytest.raises(ValueError, match="window"):
        E.make("os-dtw-wp", window=1)
    with pytest.raises(ValueError, match="bad parameters"):
        E.make("oe-dtw-eu", gamma=0.1)  # open-end DTW has gamma = 0 by definition
    with pytest.raises(ValueError, match="unknown action 'sawing'"):
        E.make("os-dtw-eu", action="sawing")
    with pytest.raises(ValueError, match="no attribute"):
        E.make("pace_twin.estimators.builtin:NoSuchThing")
    with pytest.raises(ValueError, match="already registered"):
        E.register("os-dtw-eu", lambda: None)


def test_packaged_parameter_file_covers_every_tuned_estimator_and_action():
    doc = read_params_file(PACKAGED_PARAMS)
    assert doc["format"] == FORMAT
    for name in ["oe-dtw-wp", "os-dtw-eu", "os-dtw-wp", "os-dtw-multi"]:
        assert name in doc["estimators"]
        for action in HUMAN_ONLY_ACTIONS:
            entry = doc["actions"][action][name]
            assert np.isfinite(entry["mse"]) and entry["mse"] >= 0
            assert {"command", "seed", "date", "versions", "truth"} <= set(entry["provenance"])
            est = E.make(name, action=action)
            assert est.params == {**est.params, **entry["params"]}


def test_user_parameter_file_overrides_the_packaged_one(tmp_path, monkeypatch):
    user = tmp_path / "mine.json"
    user.write_text(json.dumps({
        "format": FORMAT,
        "estimators": {"os-dtw-eu": {"gamma": 0.123}},
        "actions": {"screwing": {"os-dtw-wp": {"params": {"gamma": 0.7, "window": 17}, "mse": 0.0,
                                               "provenance": {}}}},
    }))
    monkeypatch.setenv(E.PARAMS_ENV, str(user))
    assert E.make("os-dtw-eu").gamma == 0.123
    est = E.make("os-dtw-wp", action="screwing")
    assert (est.gamma, est.window) == (0.7, 17)
    assert E.make("os-dtw-wp", action="screwing", window=5).window == 5  # keywords override files
    user.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(ValueError, match=r"mine\.json: field 'format'"):
        E.make("os-dtw-eu")
    monkeypatch.setenv(E.PARAMS_ENV, str(tmp_path / "missing.json"))
    with pytest.raises(FileNotFoundError, match="missing.json"):
        E.make("os-dtw-eu")


def test_register_and_module_attr(tmp_path, monkeypatch):
    (tmp_path / "tiny_est_mod.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    est = E.make("tiny_est_mod:TinyEstimator", speed=2.0)
    assert est.speed == 2.0
    assert E.check_estimator(est).passed
    E.register("tiny-registered", est.__class__)
    assert "tiny-registered" in E.available()
    assert E.make("tiny-registered").speed == 1.0


def test_entry_point_of_an_installed_distribution(tmp_path):
    """A real installed distribution (dist-info with METADATA and entry_points.txt on sys.path)."""
    site = tmp_path / "site"
    (site / "tiny_est_plugin").mkdir(parents=True)
    (site / "tiny_est_plugin" / "__init__.py").write_text(PLUGIN)
    info = site / "tiny_est_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: tiny-est-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[pace_twin.estimators]\ntiny = tiny_est_plugin:TinyEstimator\n")
    (info / "RECORD").write_text("")
    code = textwrap.dedent("""
        import sys
        sys.path.insert(0, sys.argv[1])
        import pace_twin.estimators as E
        assert "tiny" in E.available(), E.available()
        est = E.make("tiny", speed=3.0)
        report = E.check_estimator(est)
        print(type(est).__module__, est.speed, report.passed)
    """)
    out = subprocess.run([sys.executable, "-c", code, str(site)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["tiny_est_plugin", "3.0", "True"]


def test_write_tuned_entry_refreshes_action_free_defaults(tmp_path):
    from pace_twin.estimators.parameters import write_tuned_entry

    path = tmp_path / "p.json"
    write_tuned_entry(path, "rail_placing", "os-dtw-wp", {"params": {"gamma": 0.01, "window": 9}, "mse": 1.0,
                                                           "provenance": {}}, update_estimator_defaults=True)
    doc = write_tuned_entry(path, "screwing", "os-dtw-wp", {"params": {"gamma": 0.04, "window": 16}, "mse": 2.0,
                                                            "provenance": {}}, update_estimator_defaults=True)
    assert doc["estimators"]["os-dtw-wp"] == {"gamma": pytest.approx(0.02), "window": 12}  # geometric means
    assert read_params_file(path) == doc
    doc = write_tuned_entry(path, "screwing", "os-dtw-eu", {"params": {"gamma": 0.5}, "mse": 2.0, "provenance": {}})
    assert "os-dtw-eu" not in doc["estimators"]  # a user's file keeps its action-free defaults as they are
