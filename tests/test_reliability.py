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

from pace_twin.bench.cells import CELL_SCHEMA, Cell, CellCache, run_cells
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


def test_a_hanging_cell_times_out_and_its_worker_is_replaced(tmp_path):
    cells = [_cell("hang", "hang"), _cell("ok", "a"), _cell("ok", "b")]
    t0 = time.monotonic()
    with LocalExecutor(1, cell_timeout=3.0) as ex:
        run = run_cells(cells, tmp_path, ex, progress=False)
    assert time.monotonic() - t0 < 60
    assert [f["id"] for f in run.failures] == [cells[0].id]
    assert "cell timeout of 3 s" in run.failures[0]["traceback"]
    assert sorted(r["result"]["label"] for r in run.results.values()) == ["a", "b"]


def _cli(*args, env=None, **kw):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(HOSTILE)]), "MUJOCO_GL": "egl", **(env or {})}
    return subprocess.Popen([sys.executable, "-m", "pace_twin", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT, **kw)


def test_sigint_stops_a_suite_stuck_in_a_plugin_within_seconds_and_exits_130(tmp_path):
    proc = _cli("bench", "phase", "--estimator", "hostile_plugins:HangsInPrepare", "--workers", "2",
                "--no-progress", "--out", str(tmp_path / "out"))
    cells = tmp_path / "out" / "cells"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (cells.is_dir() and any(cells.iterdir())):
        time.sleep(0.2)  # wait until at least one cell completed: the others hang or run
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    out, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 15
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted:" in err and "cell(s) completed" in err
