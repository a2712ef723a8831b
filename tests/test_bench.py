"""The benchmark machinery: cells, cache, executors (local pool and Ray), failures and retries.

The cell functions here are tiny real computations defined in this module (importable by workers: the
test folder is on ``sys.path`` and spawned workers inherit it).
"""

import json
import os
from pathlib import Path

import pytest

from pace_twin.bench.cells import Cell, CellCache, execute_cell, run_cells
from pace_twin.bench.executors import LocalExecutor, make_executor


def sum_of_squares(cell, scratch):
    """Sum of seed**2 over the cell's seeds; logs each execution and writes one artifact."""
    with open(cell.params["log"], "a") as f:
        f.write(cell.label + "\n")
    (scratch / "files").mkdir()
    (scratch / "files" / f"{cell.label}.txt").write_text(",".join(map(str, cell.seed_list)))
    return {"label": cell.label, "value": sum(s * s for s in cell.seed_list)}


def always_raises(cell, scratch):
    raise RuntimeError(f"deliberate failure in {cell.label}")


def dies_once(cell, scratch):
    """Kills its own worker process the first time it runs (a lost worker), succeeds the second time."""
    marker = Path(cell.params["marker"])
    if not marker.exists():
        marker.write_text("died")
        os._exit(17)
    return {"value": 42}


def _cells(log, n=4):
    return [Cell("t", "square", "test_bench:sum_of_squares", {"log": str(log)}, (10 * i, 10 * i + 10), f"c{i}")
            for i in range(n)]


def test_cell_id_is_stable_and_depends_on_everything_that_decides_the_numbers():
    a = Cell("quick", "phase", "m:f", {"action": "screwing", "estimator": "os-dtw-wp"}, None, "screwing-os-dtw-wp")
    same = Cell("quick", "phase", "m:f", {"estimator": "os-dtw-wp", "action": "screwing"}, None, "screwing-os-dtw-wp")
    assert a.id == same.id and a.id.startswith("phase-screwing-os-dtw-wp-")
    assert Cell.from_dict(a.to_dict()) == a
    others = [Cell("paper", "phase", "m:f", a.params, None, a.label),
              Cell("quick", "phase", "m:f", {**a.params, "action": "rail_placing"}, None, a.label),
              Cell("quick", "phase", "m:f", a.params, (0, 10), a.label)]
    assert len({a.id, *(c.id for c in others)}) == 4


def test_execute_cell_records_a_failure_with_its_traceback():
    record = execute_cell(Cell("t", "bad", "test_bench:always_raises", {}, None, "x").to_dict())
    assert record["status"] == "error" and "deliberate failure in x" in record["traceback"]
    missing = execute_cell(Cell("t", "bad", "test_bench:no_such_function", {}, None, "y").to_dict())
    assert missing["status"] == "error" and "no attribute 'no_such_function'" in missing["traceback"]


def test_rerun_skips_completed_cells_and_a_failing_cell_loses_nothing(tmp_path):
    log = tmp_path / "log.txt"
    cells = _cells(log) + [Cell("t", "bad", "test_bench:always_raises", {}, None, "bad")]
    with LocalExecutor(2) as ex:
        first = run_cells(cells, tmp_path / "out", ex, progress=False)
        assert [r["result"]["value"] for r in first.of_kind("square")] == \
            [sum(s * s for s in range(10 * i, 10 * i + 10)) for i in range(4)]
        assert [f["id"] for f in first.failures] == [cells[-1].id]
        assert "deliberate failure in bad" in first.failures[0]["traceback"]
        assert (tmp_path / "out" / "files" / "c2.txt").read_text() == ",".join(map(str, range(20, 30)))
        assert sorted(log.read_text().split()) == ["c0", "c1", "c2", "c3"]

        (tmp_path / "out" / "files" / "c3.txt").unlink()  # a lost artifact invalidates its cell
        second = run_cells(cells, tmp_path / "out", ex, progress=False)
    assert {c.label: second.status[c.id]["status"] for c in cells} == \
        {"c0": "cached", "c1": "cached", "c2": "cached", "c3": "ran", "bad": "failed"}
    assert sorted(log.read_text().split()) == ["c0", "c1", "c2", "c3", "c3"]
    assert [r["result"] for r in second.of_kind("square")] == [r["result"] for r in first.of_kind("square")]
    cached = json.loads(CellCache(tmp_path / "out").path(cells[0]).read_text())
    assert cached["cell"]["id"] == cells[0].id and cached["status"] == "ok"


def test_local_pool_retries_a_lost_worker(tmp_path):
    cell = Cell("t", "dies", "test_bench:dies_once", {"marker": str(tmp_path / "marker")}, None, "d")
    with LocalExecutor(1) as ex:
        run = run_cells([cell], tmp_path / "out", ex, progress=False)
    assert run.failures == [] and run.results[cell.id]["result"] == {"value": 42}


def test_executor_arguments_are_checked():
    with pytest.raises(ValueError, match="--executor"):
        make_executor("dask")
    with pytest.raises(ValueError, match="--workers"):
        make_executor("local", workers=0)
    with pytest.raises(ValueError, match="--address"):
        make_executor("local", address="auto")


@pytest.mark.slow
def test_ray_gives_the_same_results_and_retries_a_lost_worker(tmp_path, ray_instance):
    from pace_twin.bench.executors import RayExecutor

    cells = _cells(tmp_path / "log.txt") + [
        Cell("t", "dies", "test_bench:dies_once", {"marker": str(tmp_path / "marker")}, None, "d")]
    with RayExecutor(2) as ex:  # uses the instance already started (the shared one), and leaves it open
        on_ray = run_cells(cells, tmp_path / "ray", ex, progress=False)
    assert ray_instance.is_initialized()
    with LocalExecutor(2) as ex:
        local = run_cells(cells[:-1], tmp_path / "local", ex, progress=False)
    assert on_ray.failures == []
    assert on_ray.results[cells[-1].id]["result"] == {"value": 42}  # its worker died once and was retried
    assert [r["result"] for r in on_ray.of_kind("square")] == [r["result"] for r in local.of_kind("square")]
