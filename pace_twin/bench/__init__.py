"""Benchmark suites: the paper's experiments headless, with reports, plug-in estimators and executors.

    from pace_twin.bench import suite_config, run_suite, make_executor
    config = suite_config("quick", estimators=["my_pkg.est:MyEstimator"])
    with make_executor("local", workers=2) as ex:
        result = run_suite(config, "results/quick", executor=ex)
    result.report                       # results/quick/report.md

``pace-twin bench SUITE`` is the same from the command line. A suite is split into :class:`Cell` s (one
unit of work with a stable id, cached as JSON under ``<out>/cells/``), run by a local process pool or Ray,
and aggregated in the parent into tables, plots and ``report.md`` (see :mod:`pace_twin.bench.report`).
"""

from pace_twin.bench.cells import Cell, CellCache, CellRun, execute_cell, run_cells
from pace_twin.bench.executors import Executor, LocalExecutor, RayExecutor, make_executor
from pace_twin.bench.report import Report, Table
from pace_twin.bench.suites import PARTS, SUITES, SuiteConfig, SuiteResult, run_suite, suite_config

__all__ = [
    "Cell", "CellCache", "CellRun", "execute_cell", "run_cells",
    "Executor", "LocalExecutor", "RayExecutor", "make_executor",
    "Report", "Table",
    "PARTS", "SUITES", "SuiteConfig", "SuiteResult", "run_suite", "suite_config",
]
