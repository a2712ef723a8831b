"""Reliability (issue 17): a suite that survives a bad plug-in, estimators that survive a bad sample,
inputs with limits, one-line CLI errors. Hostile inputs live under ``tests/data/hostile/``."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pace_twin.bench.cells import CELL_SCHEMA, Cell, run_cells
from pace_twin.bench.executors import LocalExecutor

HOSTILE = Path(__file__).parent / "data" / "hostile"
ROOT = Path(__file__).parents[1]


@pytest.fixture(autouse=True)
def _hostile_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(HOSTILE))  # spawned workers inherit sys.path


def _cell(fn, label):
    return Cell("t", "x", f"hostile_plugins:{fn}", {}, None, label)


def test_a_dying_worker_charges_only_its_own_cell_and_a_rerun_retries_only_it(tmp_path):
    cells = [_cell("ok", f"ok{i}") for i in range(5)] + [_cell("die", "die")]
    with LocalExecutor(2, max_retries=1) as ex:
        run = run_cells(cells, tmp_path, ex, progress=False)
        assert [f["id"] for f in run.failures] == [cells[-1].id]
        assert "died 2 times" in run.failures[0]["traceback"]
        assert sorted(r["result"]["label"] for r in run.results.values()) == [f"ok{i}" for i in range(5)]
        again = run_cells(cells, tmp_path, ex, progress=False)
    assert [v["status"] for v in again.status.values()].count("cached") == 5
    assert [f["id"] for f in again.failures] == [cells[-1].id]


def test_a_cell_may_start_processes_of_its_own(tmp_path):
    with LocalExecutor(1) as ex:
        run = run_cells([_cell("spawns", "s")], tmp_path, ex, progress=False)
    assert run.failures == [] and next(iter(run.results.values()))["result"] == {"label": "s", "child_exit": 0}


def test_a_hanging_cell_times_out_and_its_worker_is_replaced(tmp_path):
    cells = [_cell("hang", "hang"), _cell("ok", "a"), _cell("ok", "b")]
    t0 = time.monotonic()
    with LocalExecutor(1, cell_timeout=3.0) as ex:
        run = run_cells(cells, tmp_path, ex, progress=False)
    assert time.monotonic() - t0 < 60
    assert [f["id"] for f in run.failures] == [cells[0].id]
    assert "cell timeout of 3 s" in run.failures[0]["traceback"]
    assert sorted(r["result"]["label"] for r in run.results.values()) == ["a", "b"]


_ORPHANED_WORKER = """
import multiprocessing as mp, sys
sys.path.insert(0, sys.argv[1])
from pace_twin.bench.cells import Cell
from pace_twin.bench.executors import _worker_main
if __name__ == "__main__":
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    worker = ctx.Process(target=_worker_main, args=(child, {}))
    worker.start()
    child.close()
    parent.send(Cell("t", "x", "hostile_plugins:ok", {}, None, "a").to_dict())
    parent.close()  # gone before the worker can report (as an interrupted parent is)
    worker.join(60)
    print("exit", worker.exitcode)
"""


def test_a_worker_whose_parent_is_gone_exits_quietly_when_it_reports():
    # an interrupted suite's worker that finishes its cell after the parent closed the pipe: no
    # BrokenPipeError traceback on the terminal (the SIGINT test forbids one), a clean exit
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    done = subprocess.run([sys.executable, "-c", _ORPHANED_WORKER, str(HOSTILE)], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["exit", "0"], done.stderr
    assert "Traceback" not in done.stderr


#: the CLI, with SIGINT at Python's default handler (see the SIGINT test)
_CLI = ("-c", "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
              "sys.argv[0] = 'pace-twin'; runpy.run_module('pace_twin', run_name='__main__')")


def _cli(*args, env=None, **kw):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(HOSTILE)]), "MUJOCO_GL": "egl", **(env or {})}
    return subprocess.Popen([sys.executable, *_CLI, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT, **kw)


@pytest.mark.parametrize("executor", ["local", pytest.param("ray", marks=pytest.mark.slow)])
def test_sigint_stops_a_suite_stuck_in_a_plugin_within_seconds_and_exits_130(tmp_path, executor):
    if executor == "ray":  # a real local Ray instance (Ray 2.x has no local mode any more): about 10 s
        pytest.importorskip("ray")
    # a terminal's Ctrl-C reaches a foreground process whose SIGINT is at its default; a process started
    # with SIGINT ignored (as by a shell for a background job, and inherited through pytest) keeps ignoring
    # it, as Python does, and could never be interrupted: so the CLI starts with Python's default handler
    proc = _cli("bench", "phase", "--estimator", "hostile_plugins:HangsInPrepare", "--workers", "2",
                "--executor", executor, "--no-progress", "--out", str(tmp_path / "out"), start_new_session=True)
    cells = tmp_path / "out" / "cells"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (cells.is_dir() and any(cells.iterdir())):
        time.sleep(0.2)  # wait until at least one cell completed: the others hang or run
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    try:
        out, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:  # name where it is stuck (the CLI dumps its threads on SIGUSR1)
        proc.send_signal(signal.SIGUSR1)
        time.sleep(2)
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its workers (which hold the pipes open)
        err = proc.communicate(timeout=30)[1]
        pytest.fail(f"no exit within 30 s of SIGINT; the CLI's threads then:\n{err[-6000:]}")
    assert time.monotonic() - t0 < 15
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted:" in err and "cell(s) completed" in err


# --- CLI: every user-caused error is one line naming the path or option, exit code 2 -------------------


def _file(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    return f


IMPORT = ["data", "import", "--action", "rail_placing"]
CLI_ERRORS = [
    # (id, argv builder(tmp_path) -> argv, text the message must hold)
    ("mvnx-huge-span", lambda t: [*IMPORT, str(HOSTILE / "huge_span.mvnx"), "--out", str(t / "ds")],
     ["huge_span.mvnx", "normal frame 11", "--max-gap"]),
    ("csv-gap", lambda t: [*IMPORT, str(HOSTILE / "gap_1e5_s.csv"), "--out", str(t / "ds")],
     ["gap_1e5_s.csv", "line 8", "--max-gap"]),
    ("csv-millimetres", lambda t: [*IMPORT, str(HOSTILE / "millimetres.csv"), "--out", str(t / "ds")],
     ["millimetres.csv", "--units mm"]),
    ("csv-too-fast", lambda t: [*IMPORT, str(HOSTILE / "too_fast.csv"), "--out", str(t / "ds")],
     ["too_fast.csv", "line 7", "12 m/s, faster than 10 m/s", "check the units"]),
    ("csv-milliseconds", lambda t: [*IMPORT, str(HOSTILE / "milliseconds.csv"), "--out", str(t / "ds")],
     ["milliseconds.csv", "--time-units ms"]),
    ("mvnx-version", lambda t: [*IMPORT, str(HOSTILE / "version_banana.mvnx"), "--out", str(t / "ds")],
     ["version_banana.mvnx", "'4.banana'"]),
    ("mvnx-frame-rate", lambda t: [*IMPORT, str(HOSTILE / "frame_rate_zero.mvnx"), "--out", str(t / "ds")],
     ["frame_rate_zero.mvnx", "'frameRate'"]),
    ("npz-dt-array", lambda t: [*IMPORT, str(HOSTILE / "dt_array.npz"), "--out", str(t / "ds")],
     ["dt_array.npz", "'dt'"]),
    ("npz-string-positions", lambda t: [*IMPORT, str(HOSTILE / "string_positions.npz"), "--out", str(t / "ds")],
     ["string_positions.npz", "'positions'"]),
    ("npz-raw-pickle", lambda t: [*IMPORT, str(HOSTILE / "raw_pickle.npz"), "--out", str(t / "ds")],
     ["raw_pickle.npz"]),
    ("dt-zero", lambda t: [*IMPORT, str(HOSTILE / "ok.csv"), "--dt", "0", "--out", str(t / "ds")], ["--dt"]),
    ("dt-tiny", lambda t: [*IMPORT, str(HOSTILE / "ok.csv"), "--dt", "1e-9", "--out", str(t / "ds")], ["--dt"]),
    ("dt-nan", lambda t: [*IMPORT, str(HOSTILE / "ok.csv"), "--dt", "nan", "--out", str(t / "ds")], ["--dt"]),
    ("units-unknown", lambda t: [*IMPORT, str(HOSTILE / "ok.csv"), "--units", "furlong", "--out", str(t / "ds")],
     ["--units", "furlong"]),
    ("import-missing-file", lambda t: [*IMPORT, str(t / "nope.csv"), "--out", str(t / "ds")], ["nope.csv"]),
    ("import-out-is-a-file", lambda t: [*IMPORT, str(HOSTILE / "ok.csv"), "--out", str(_file(t))], ["a_file"]),
    ("manifest-dotdot", lambda t: ["data", "info", "--data", str(HOSTILE / "escape_dotdot")], ["'file'", "../ok.csv"]),
    ("manifest-absolute", lambda t: ["data", "info", "--data", str(HOSTILE / "escape_absolute")], ["'file'", "/etc/passwd"]),
    ("manifest-subject-type", lambda t: ["data", "info", "--data", str(HOSTILE / "subject_abc")], ["'subject'", "'abc'"]),
    ("manifest-actions-type", lambda t: ["data", "info", "--data", str(HOSTILE / "actions_list")], ["'actions'"]),
    ("plot-out-under-a-file", lambda t: ["data", "plot", "--out", str(_file(t) / "fig.png")], ["a_file"]),
    ("bench-out-is-a-file", lambda t: ["bench", "phase", "--out", str(_file(t))], ["--out", "a_file"]),
    ("bench-cell-timeout", lambda t: ["bench", "phase", "--cell-timeout", "-1", "--out", str(t / "b")],
     ["--cell-timeout"]),
    ("bench-workers", lambda t: ["bench", "phase", "--workers", "0", "--out", str(t / "b")], ["--workers"]),
    ("bench-builtin-plugin", lambda t: ["bench", "phase", "--estimator", "builtins:print", "--out", str(t / "b")],
     ["builtins:print", "built-in"]),
    ("bench-bad-plugin-name", lambda t: ["bench", "phase", "--estimator", "os:system;x", "--out", str(t / "b")],
     ["os:system;x"]),
    ("tune-out-is-a-folder", lambda t: ["tune", "--task", "screwing", "--estimator", "os-dtw-eu", "--out", str(t)],
     ["--out", "is a folder"]),
    ("tune-out-under-a-file", lambda t: ["tune", "--task", "screwing", "--estimator", "os-dtw-eu",
                                         "--out", str(_file(t) / "p.json")], ["--out", "a_file"]),
    ("eval-out-is-a-file", lambda t: ["eval", "--seeds", "1", "--out", str(_file(t))], ["--out", "a_file"]),
    ("train-out-is-a-file", lambda t: ["train", "--out", str(_file(t))], ["--out", "a_file"]),
    ("train-n-envs", lambda t: ["train", "--n-envs", "0", "--out", str(t / "tr")], ["--n-envs"]),
    ("render-size", lambda t: ["render", "--policy", "pace", "--seed", "0", "--size", "10000x10000",
                               "--out", str(t / "v.mp4")], ["--size", "10000x10000"]),
    ("twin-json-under-a-file", lambda t: ["twin", "run", "--policy", "explicit", "--json", str(_file(t) / "s.json")],
     ["--json", "a_file"]),
]


@pytest.mark.parametrize("argv, expected", [c[1:] for c in CLI_ERRORS], ids=[c[0] for c in CLI_ERRORS])
def test_cli_user_errors_are_one_line_naming_the_path_or_option_with_exit_code_2(argv, expected, tmp_path, capsys):
    from pace_twin.cli import main

    before = sorted(tmp_path.rglob("*"))
    assert main(argv(tmp_path)) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert all(text in lines[0] for text in expected), lines[0]
    assert "root:" not in lines[0]  # never echoes the content of a file outside the dataset
    assert captured.out == ""  # nothing ran (builtins:print was not called)
    assert sorted(p for p in tmp_path.rglob("*") if p.name != "a_file") == \
        [p for p in before if p.name != "a_file"]  # a failed command leaves nothing behind


def test_a_bug_keeps_its_traceback(monkeypatch):
    from pace_twin import cli

    def broken(args):
        raise KeyError("a bug")

    monkeypatch.setattr("pace_twin.data.cli._info", broken)
    with pytest.raises(KeyError):
        cli.main(["data", "info"])


# --- import limits and unit sanity ---------------------------------------------------------------------


def test_import_limits_refuse_a_huge_span_before_allocating_and_are_configurable():
    from pace_twin.data import ImportLimits, read_trajectory

    no_gap_limit = ImportLimits(max_gap_s=1e30)
    with pytest.raises(ValueError, match=r"spans 1e\+10 s, more than the limit of 3600 s"):
        read_trajectory(HOSTILE / "huge_span.mvnx", "rail_placing", limits=no_gap_limit)
    with pytest.raises(ValueError, match=r"more than the limit of 1000000 \(max_samples\)"):
        read_trajectory(HOSTILE / "huge_span.mvnx", "rail_placing",
                        limits=no_gap_limit._replace(max_duration_s=1e30))
    gap = read_trajectory(HOSTILE / "gap_1e5_s.csv", "rail_placing",
                          limits=ImportLimits(max_gap_s=2e5, max_duration_s=2e5, max_samples=2_000_000))
    assert len(gap) == 1_000_012  # what a bound-free import makes of one gap: 1e5 s at 0.1 s


def test_units_override_and_the_likely_units():
    from pace_twin.data import read_trajectory

    ok = read_trajectory(HOSTILE / "ok.csv", "rail_placing")
    mm = read_trajectory(HOSTILE / "millimetres.csv", "rail_placing", units="mm")
    np.testing.assert_allclose(mm.positions, ok.positions, rtol=1e-12)
    ms = read_trajectory(HOSTILE / "milliseconds.csv", "rail_placing", time_units="ms")
    np.testing.assert_allclose(ms.positions, ok.positions)
    as_is = read_trajectory(HOSTILE / "millimetres.csv", "rail_placing", units="m")  # the user insists
    assert as_is.positions.max() > 100
    bom = read_trajectory(HOSTILE / "bom.csv", "rail_placing")  # a UTF-8 byte-order mark is fine
    assert np.array_equal(bom.positions, ok.positions)


def test_import_into_an_existing_dataset_that_fails_midway_leaves_it_as_it_was(tmp_path, monkeypatch):
    from pace_twin.data import import_files, io, load_dataset

    ds = tmp_path / "ds"
    import_files([HOSTILE / "ok.csv"], "rail_placing", ds)
    before = {p: p.read_bytes() for p in sorted(ds.rglob("*")) if p.is_file()}
    other = tmp_path / "other.csv"  # another recording: the same one again would be refused as a duplicate
    lines = (HOSTILE / "ok.csv").read_text().splitlines()
    other.write_text("\n".join([lines[0]] + [",".join([t, str(float(x) + 0.01), y, z])
                                             for t, x, y, z in (row.split(",") for row in lines[1:])]) + "\n")
    real = io.csv_text
    calls = []

    def fails_on_the_second_file(traj):
        calls.append(traj.name)
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(ds))
        return real(traj)

    monkeypatch.setattr(io, "csv_text", fails_on_the_second_file)
    with pytest.raises(OSError):
        import_files([other], "rail_placing", ds)
    assert {p: p.read_bytes() for p in sorted(ds.rglob("*")) if p.is_file()} == before
    assert not list(ds.glob(".staging-*"))
    assert len(load_dataset(ds)) == 1


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_import_into_a_dataset_whose_top_folder_is_not_writable_writes_nothing(tmp_path, capsys):
    from pace_twin.cli import main
    from pace_twin.data import import_files

    ds = tmp_path / "ds"
    import_files([HOSTILE / "ok.csv"], "rail_placing", ds)
    before = sorted(ds.rglob("*"))
    ds.chmod(0o555)
    try:
        assert main([*IMPORT, str(HOSTILE / "ok.csv"), "--out", str(ds)]) == 2
    finally:
        ds.chmod(0o755)
    assert sorted(ds.rglob("*")) == before and str(ds) in capsys.readouterr().err


def test_a_failed_command_leaves_no_empty_output_folders(tmp_path):
    from pace_twin.data import import_files

    with pytest.raises(ValueError):
        import_files([HOSTILE / "millimetres.csv"], "rail_placing", tmp_path / "new" / "ds")
    assert list(tmp_path.iterdir()) == []


# --- suites: outputs validated, cells checked, report and tables together --------------------------------


def _phase_suite(*plugins):
    from pace_twin.bench import suite_config

    return suite_config("phase", estimators=plugins, base_estimators=("nominal",), actions=("rail_placing",),
                        test_limit=1)


def test_a_plugin_phase_outside_0_1_or_nan_fails_its_check_naming_estimator_and_step(tmp_path):
    """Such plug-ins fail check_estimator, which every suite runs first: they are skipped, with the failed
    check in the report and manifest (``estimate_phases`` still names the trajectory and step for one
    that passes the checker yet misbehaves on the real data)."""
    from pace_twin.bench import run_suite

    config = _phase_suite("hostile_plugins:PhaseFive", "hostile_plugins:NaNAfterThree")
    with LocalExecutor(2) as ex:
        result = run_suite(config, tmp_path, executor=ex, progress=False)
    assert not result.failures
    checks = result.manifest["estimator_checks"]
    assert "valid stream: update returned 5.0 at step 0, expected a finite phase in [0, 1]" in \
        checks["hostile_plugins:PhaseFive"]["failures"]
    assert "valid stream: update returned nan at step 3, expected a finite phase in [0, 1]" in \
        checks["hostile_plugins:NaNAfterThree"]["failures"]
    assert "hostile_plugins:PhaseFive" in (tmp_path / "report.md").read_text()
    rows = json.loads((tmp_path / "tables" / "phase_mse_exact.json").read_text())["rows"]
    assert [r[1] for r in rows] == ["nominal"]  # nothing of the bad plug-ins is scored


def test_an_empty_or_edited_cell_file_is_recomputed_and_failed_aggregation_leaves_no_stale_tables(tmp_path,
                                                                                                  monkeypatch):
    from pace_twin.bench import phase, run_suite

    config = _phase_suite()
    with LocalExecutor(1) as ex:
        first = run_suite(config, tmp_path, executor=ex, progress=False)
        tables = {p.name: p.read_bytes() for p in (tmp_path / "tables").iterdir()}
        (cell_file,) = (tmp_path / "cells").glob("phase-*.json")  # beside the estimators' check cells
        doc = json.loads(cell_file.read_text())
        assert doc["schema"] == CELL_SCHEMA and doc["checksum"].startswith("sha256:")
        for edit in ({**doc, "result": {}},
                     {**doc, "result": {**doc["result"], "wall_s": doc["result"]["wall_s"] + 1}}):
            cell_file.write_text(json.dumps(edit))
            again = run_suite(config, tmp_path, executor=ex, progress=False)
            assert again.manifest["timings"]["cells"] == {"ran": 1, "cached": 0, "failed": 0}
            assert {p.name: p.read_bytes() for p in (tmp_path / "tables").iterdir()} == tables

        def broken(config, run, report):
            raise RuntimeError("aggregation broke")

        monkeypatch.setattr(phase, "aggregate", broken)
        failed = run_suite(config, tmp_path, executor=ex, progress=False)
    assert failed.manifest["timings"]["cells"]["cached"] == 1 and failed.manifest["aggregate_failures"]
    assert "phase: aggregation failed" in (tmp_path / "report.md").read_text()
    assert not (tmp_path / "tables").exists() or not any((tmp_path / "tables").iterdir())
    assert not list(tmp_path.glob(".staging-*"))
    assert first.report == tmp_path / "report.md"


def test_a_plugin_killing_its_worker_in_a_suite_fails_only_its_own_check(tmp_path):
    from pace_twin.bench import run_suite

    spec = "hostile_plugins:DiesInPrepare"
    config = _phase_suite(spec).replace(actions=("rail_placing", "screwing"))
    with LocalExecutor(2, max_retries=1) as ex:
        result = run_suite(config, tmp_path, executor=ex, progress=False)
        check = result.manifest["estimator_checks"][spec]
        assert not check["passed"] and "the check did not complete: WorkerLost" in check["failures"][0]
        assert not result.failures and result.manifest["timings"]["cells"]["ran"] == 2  # nominal's cells
        again = run_suite(config, tmp_path, executor=ex, progress=False)
    assert not again.manifest["estimator_checks"][spec]["passed"]  # a failed check is retried, not cached
    assert again.manifest["timings"]["cells"] == {"ran": 0, "cached": 2, "failed": 0}


# --- plug-in names, samples, actions, paths ---------------------------------------------------------------


def test_module_attr_names_are_validated_before_anything_is_called(capsys):
    from pace_twin.bench.cells import resolve_callable
    from pace_twin.estimators import make

    for name in ("builtins:print", "os:system", "builtins:eval"):
        with pytest.raises(ValueError, match="built-in function, not an estimator"):
            make(name)
    with pytest.raises(ValueError, match="class dict lacks prepare, start"):
        make("builtins:dict")
    for bad in ("os:system;rm", "os :path", "a:b:c", ":x", "x:"):
        with pytest.raises(ValueError, match="expected 'module:attr'"):
            resolve_callable(bad)
    assert capsys.readouterr().out == ""


def test_a_complex_or_string_sample_is_refused_and_the_state_is_unchanged():
    import warnings

    from pace_twin.data import builtin_dataset
    from pace_twin.estimators import make

    ds = builtin_dataset()
    est = make("os-dtw-eu", action="rail_placing")
    est.prepare(ds.reference("rail_placing").positions, [t.positions for t in ds.split("rail_placing", "training")],
                ds.dt)
    stream = ds.split("rail_placing", "test")[0].positions
    est.start()
    for x in stream[:5]:
        est.update(x)
    ref = make("os-dtw-eu", action="rail_placing")
    ref.prepare(est.reference, est.training, est.dt)
    ref.start()
    for x in stream[:5]:
        ref.update(x)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning either
        for bad in (stream[5] + 1j, np.array(["0.1", "0.2", "0.3"]), [0.1, None, 0.3]):
            with pytest.raises(ValueError, match="real numbers"):
                est.update(bad)
        with pytest.raises(ValueError, match="real numbers"):
            est.update_many(stream[5:8] * (1 + 0j))
    assert est.update(stream[5]) == ref.update(stream[5])


def test_an_action_of_half_is_refused_not_taken_as_0():
    from pace_twin.envs.assembly import PaceAssemblyEnv

    env = PaceAssemblyEnv()
    env.reset(seed=0)
    for bad in (0.5, 2, -1, "1", [0, 1], None):
        with pytest.raises(ValueError, match="expected 0 \\(continue\\) or 1 \\(assist\\)"):
            env.step(bad)
    for good in (0, 1.0, np.int64(1), np.array(0), np.array([1])):
        env.step(good)


def test_manifest_entries_may_not_leave_the_dataset_through_a_symlink(tmp_path):
    import shutil

    from pace_twin.data import load_dataset

    ds = tmp_path / "ds"
    shutil.copytree(HOSTILE / "subject_abc", ds)
    doc = json.loads((ds / "manifest.json").read_text())
    doc["actions"]["rail_placing"]["test"][0]["subject"] = 1
    (ds / "manifest.json").write_text(json.dumps(doc))
    assert len(load_dataset(ds)) == 1
    outside = tmp_path / "outside"
    (ds / "rail_placing" / "test").rename(outside)
    (ds / "rail_placing" / "test").symlink_to(outside, target_is_directory=True)
    with pytest.raises(ValueError, match="field 'file' 'rail_placing/test/s01_t01.csv': leads outside"):
        load_dataset(ds)


def test_suite_outputs_do_not_follow_a_directory_symlink_out_of_out(tmp_path):
    from pace_twin.files import staged_folder

    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "tables").symlink_to(elsewhere, target_is_directory=True)
    with pytest.raises(ValueError, match="output file 'tables/t.csv': leads outside"):
        with staged_folder(out, replace=("tables",)) as stage:
            (stage / "tables").mkdir()
            (stage / "tables" / "t.csv").write_text("a\n")
    assert list(elsewhere.iterdir()) == [] and sorted(p.name for p in out.iterdir()) == ["tables"]


@pytest.mark.slow
def test_ray_charges_a_lost_worker_to_its_task_only_and_cancels_a_hanging_one(tmp_path, ray_instance):
    from pace_twin.bench.executors import RayExecutor

    # the hanging cell first: its timeout runs out while the other slot runs the rest. Ray's timeout counts
    # from submission, so each healthy cell must finish within it: the lost one's retry waits for a fresh
    # Ray worker (1-3 s here); 10 s leaves room for a loaded machine without waiting out 20
    cells = [_cell("hang", "hang")] + [_cell("ok", f"ok{i}") for i in range(3)] + [_cell("die", "die")]
    with RayExecutor(2, max_retries=1, cell_timeout=10.0) as ex:
        run = run_cells(cells, tmp_path, ex, progress=False)
    failed = {f["label"]: f["traceback"] for f in run.failures}
    assert sorted(failed) == ["die", "hang"]
    assert "cell timeout of 10 s" in failed["hang"] and "cell timeout" not in failed["die"]
    assert sorted(r["result"]["label"] for r in run.results.values()) == ["ok0", "ok1", "ok2"]


def test_a_cell_artifact_is_not_written_through_a_directory_symlink_out_of_out(tmp_path):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "sub").symlink_to(elsewhere, target_is_directory=True)
    cells = [_cell("escapes", "escapes"), _cell("ok", "ok")]
    with LocalExecutor(1) as ex:
        run = run_cells(cells, out, ex, progress=False)
    assert [f["id"] for f in run.failures] == [cells[0].id]
    assert "cell artifact 'sub/x.txt': leads outside" in run.failures[0]["traceback"]
    assert list(elsewhere.iterdir()) == [] and list(run.results) == [cells[1].id]


def test_a_bad_parameter_file_or_duration_model_is_a_model_error_in_one_line(tmp_path, monkeypatch, capsys):
    from pace_twin.cli import main
    from pace_twin.exceptions import ModelError
    from pace_twin.tasks import DurationModel

    params = tmp_path / "params.json"
    params.write_text('{"format": "pace-twin-estimator-params/1", "actions": []}')
    monkeypatch.setenv("PACE_TWIN_PARAMS", str(params))
    assert main(["bench", "phase", "--out", str(tmp_path / "b")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert str(params) in line and "'actions'" in line and not (tmp_path / "b").exists()
    with pytest.raises(ModelError, match="field 'joint' must be a list"):
        DurationModel.from_dict({**DurationModel.from_task().to_dict(), "joint": 3})


def test_a_builtin_replaced_by_a_python_wrapper_is_still_refused_without_being_called(monkeypatch):
    """Ray, for one, replaces ``builtins.print`` with a Python wrapper in a driver process."""
    import builtins

    from pace_twin.estimators import make

    calls = []
    monkeypatch.setattr(builtins, "print", lambda *a, **k: calls.append(a))
    with pytest.raises(ValueError, match="built-in function, not an estimator"):
        make("builtins:print")
    assert calls == []
