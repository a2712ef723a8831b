"""The path a plug-in estimator travels: the README's example, specs with parameters, fingerprints in
cell ids, the checker before every suite, ``check-estimator``, ``tune``, and the example package
installed into a temporary directory."""

import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import pace_twin.estimators as E
from pace_twin.estimators.registry import fingerprint, parse_spec

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "plugin-estimator"
EXAMPLE_CODE = EXAMPLE / "src" / "greedy_tracker" / "__init__.py"

#: The README's example as it stood before issue 14: no input checks (NaN accepted, a string raising
#: a numpy UFuncTypeError).
UNCHECKED = textwrap.dedent('''
    import numpy as np

    class Unchecked:
        def __init__(self, lookahead=10):
            self.lookahead = lookahead
        def prepare(self, reference, training, dt):
            self.reference = np.asarray(reference, dtype=float)
        def start(self):
            self.j = 0
        def update(self, sample):
            window = self.reference[self.j : self.j + self.lookahead]
            self.j += int(np.argmin(np.linalg.norm(window - sample, axis=1)))
            return self.j / (len(self.reference) - 1)
''')


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    return next(b for b in blocks if "class GreedyTracker" in b)


def test_the_readme_example_is_the_example_package_and_passes_the_checker():
    code = readme_example()
    assert code == EXAMPLE_CODE.read_text()
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    report = E.check_estimator(namespace["GreedyTracker"](), raise_on_error=False)
    assert report.passed, str(report)


def test_the_old_readme_example_fails_the_checker_on_bad_samples(tmp_path, monkeypatch):
    (tmp_path / "unchecked_mod.py").write_text(UNCHECKED)
    monkeypatch.syspath_prepend(str(tmp_path))
    report = E.check_estimator("unchecked_mod:Unchecked", raise_on_error=False)
    assert not report.passed
    assert any("NaN was accepted" in f and "a string raised" in f for f in report.failures), report.failures


@pytest.mark.parametrize("spec, expected", [
    ("os-dtw-wp", ("os-dtw-wp", {})),
    ("pkg.mod:Cls", ("pkg.mod:Cls", {})),
    ("os-dtw-wp:gamma=0.3,window=12", ("os-dtw-wp", {"gamma": 0.3, "window": 12})),
    ("pkg.mod:Cls:metric=wp,flag=true", ("pkg.mod:Cls", {"metric": "wp", "flag": True})),
])
def test_parse_spec(spec, expected):
    assert parse_spec(spec) == expected


def test_spec_parameters_reach_the_estimator_and_files_work(tmp_path):
    assert E.make("os-dtw-wp:gamma=0.3,window=12", action="screwing").params == {"gamma": 0.3, "window": 12}
    (tmp_path / "p.toml").write_text("gamma = 0.2\nwindow = 7\n")
    (tmp_path / "p.json").write_text(json.dumps({"gamma": 0.4}))
    assert E.make(f"os-dtw-wp:{tmp_path / 'p.toml'}").params == {"gamma": 0.2, "window": 7}
    assert E.make(f"os-dtw-eu:{tmp_path / 'p.json'}").params == {"gamma": 0.4}
    with pytest.raises(ValueError, match="key=value"):
        parse_spec("os-dtw-wp:gamma=0.3,oops")
    with pytest.raises(ValueError, match="missing.toml"):
        E.make("os-dtw-wp:missing.toml")


def test_bench_keeps_the_commas_of_a_parameter_list():
    from pace_twin.bench.cli import split_specs

    assert split_specs(["a,b", "os-dtw-wp:gamma=0.3,window=12,c"]) == ["a", "b", "os-dtw-wp:gamma=0.3,window=12", "c"]


def test_editing_a_plugin_changes_its_fingerprint_and_its_cell_ids(tmp_path, monkeypatch):
    from pace_twin.bench import phase
    from pace_twin.bench.suites import _checked, check_estimators, suite_config

    module = tmp_path / "edited_plugin.py"
    module.write_text(EXAMPLE_CODE.read_text())
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = "edited_plugin:GreedyTracker"
    config = suite_config("phase", estimators=[spec], base_estimators=("nominal",), actions=("screwing",))

    def ids():
        checked = _checked(config, check_estimators(config.estimators))
        return {c.params["estimator"]: c.id for c in phase.plan(checked)}

    before = ids()
    assert fingerprint(spec) != fingerprint(spec + ":lookahead=11")
    module.write_text(EXAMPLE_CODE.read_text().replace("lookahead: int = 10", "lookahead: int = 12"))
    after = ids()
    assert before["nominal"] == after["nominal"] and before[spec] != after[spec]


def test_a_plugin_failing_the_checker_is_skipped_with_its_report(tmp_path, monkeypatch):
    from pace_twin.bench import LocalExecutor, run_suite, suite_config

    (tmp_path / "unchecked_mod.py").write_text(UNCHECKED)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}:{ROOT}")
    spec = "unchecked_mod:Unchecked"
    config = suite_config("phase", estimators=[spec], base_estimators=("nominal",), actions=("screwing",),
                          test_limit=1)
    with LocalExecutor(1) as ex:
        result = run_suite(config, tmp_path / "out", executor=ex, progress=False)
    checks = result.manifest["estimator_checks"]
    assert checks["nominal"]["passed"] and not checks[spec]["passed"]
    assert [c["cell"]["params"]["estimator"] for c in result.run.results.values()] == ["nominal"]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "Estimators skipped" in report and spec in report and "NaN was accepted" in report
    assert not result.failures
    with LocalExecutor(1) as ex:
        cached = run_suite(config, tmp_path / "out", executor=ex, progress=False).manifest["timings"]["cells"]
        forced = run_suite(config, tmp_path / "out", executor=ex, progress=False, force=True).manifest["timings"]["cells"]
    assert cached == {"ran": 0, "cached": 1, "failed": 0} and forced == {"ran": 1, "cached": 0, "failed": 0}


def test_check_estimator_command(capsys):
    from pace_twin.cli import main

    assert main(["check-estimator", "os-dtw-wp:window=8"]) == 0
    out = capsys.readouterr().out
    assert "PASSED" in out and "bad samples raise ValueError" in out and "per-step cost" in out


def test_tune_accepts_an_estimator_declaring_a_search_space(monkeypatch):
    from pace_twin.estimators.tuning import search_space, tune

    monkeypatch.syspath_prepend(str(EXAMPLE / "src"))
    assert search_space("greedy_tracker:GreedyTracker")["lookahead"].kind == "int"
    result = tune("screwing", "greedy_tracker:GreedyTracker", trials=2, progress=False)
    assert set(result.params) == {"lookahead"} and 2 <= result.params["lookahead"] <= 40
    assert np.isfinite(result.mse)
    with pytest.raises(ValueError, match="declares no search space"):
        search_space("nominal")


def test_the_example_package_installs_and_its_entry_point_runs_through_the_cli(tmp_path):
    target = tmp_path / "site"
    pip = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                          "--target", str(target), str(EXAMPLE)], capture_output=True, text=True, timeout=300)
    assert pip.returncode == 0, pip.stderr
    env = {**__import__("os").environ, "PYTHONPATH": f"{target}:{ROOT}"}
    run = subprocess.run([sys.executable, "-m", "pace_twin", "check-estimator", "greedy-tracker:lookahead=5"],
                         capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "check_estimator(greedy-tracker:lookahead=5): PASSED" in run.stdout
