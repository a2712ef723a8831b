"""The benchmark suites and the runner that plans their cells, runs them and writes the report.

A suite is a set of parts at given sizes:

=============  ====================================================================================
part           reproduces
=============  ====================================================================================
phase          Fig. 9 (phase MSE per quartile, task and estimator; exact and Soft-DTW truth), Figs. 7-8
completion     Table 1 (completion-time MAE per quartile) and Fig. 10 (error curves)
assembly       Tables 3 (train split) and 4 (test split): waits and cost of every policy over N seeds
twin           the same policies in the MuJoCo twin (fewer seeds): waits, cost, robot durations
robustness     (beyond the paper) phase MSE and completion MAE of every estimator under perturbations
findings       (no cells) the paper's findings checked against the tables above, one row each
video          one evaluation video of the twin with the HUD (and its contact sheet)
leaderboard    one row per estimator: phase MSE, completion MAE, robustness, PACE cost (POMDP and
               twin) with its own policy, latency and memory (:mod:`pace_twin.bench.leaderboard`)
=============  ====================================================================================

Suites ``phase``, ``completion``, ``assembly``, ``twin`` and ``robustness`` run one part each;
``leaderboard`` runs phase, completion and leaderboard; ``quick`` runs all of them small (robustness at
two levels per axis; what ``make bench`` runs), ``paper`` all of them at the paper's sizes (retraining a
PACE policy per estimator).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Protocol

import pace_twin.bench.assembly as assembly_part
import pace_twin.bench.completion as completion_part
import pace_twin.bench.findings as findings_part
import pace_twin.bench.leaderboard as leaderboard_part
import pace_twin.bench.phase as phase_part
import pace_twin.bench.robustness as robustness_part
import pace_twin.bench.twin as twin_part
import pace_twin.bench.video as video_part
from pace_twin.bench._common import DEFAULT_ESTIMATORS, input_files, inputs_fingerprint, load_data
from pace_twin.bench.cells import Cell, CellRun, run_cells
from pace_twin.bench.executors import Executor, make_executor
from pace_twin.bench.report import Report
from pace_twin.files import atomic_write_text, output_folder, staged_folder
from pace_twin.provenance import library_versions
from pace_twin.tasks import HUMAN_ONLY_ACTIONS

_log = logging.getLogger(__name__)

__all__ = ["SuiteConfig", "SUITES", "Part", "PARTS", "PAPER_POLICIES", "suite_config", "run_suite", "SuiteResult",
           "prepare_gl"]

#: The policies of the paper's Tables 2-4, in its order.
PAPER_POLICIES = ("explicit", "no-phase", "pace-eu", "pace", "oracle")



class Part(Protocol):
    """One part of a suite (each module ``pace_twin.bench.<part>`` is one).

    ``plan(config)`` gives the part's cells; each cell names the ``run_cell(cell, scratch) -> dict`` that a
    worker runs (:attr:`Cell.fn <pace_twin.bench.cells.Cell>`); ``aggregate(config, run, report)`` turns
    the completed cells into the part's tables and figures and returns its summary.
    """

    def plan(self, config: SuiteConfig) -> list[Cell]: ...

    def aggregate(self, config: SuiteConfig, run: CellRun, report: Report) -> dict: ...


#: Part name -> the :class:`Part`, in report order.
PARTS: dict[str, Part] = {
    "phase": phase_part,
    "completion": completion_part,
    "assembly": assembly_part,
    "twin": twin_part,
    "robustness": robustness_part,
    "findings": findings_part,
    "video": video_part,
    "leaderboard": leaderboard_part,
}


@dataclass(frozen=True)
class SuiteConfig:
    """Everything that decides a suite's numbers (recorded in the manifest).

    Attributes:
        name: suite name. parts: parts it runs (keys of :data:`PARTS`), in report order.
        actions: human-only actions scored by phase/completion. estimators: estimator names or
            ``module:attr`` paths (the paper's five, then plug-ins). test_limit: at most this many test
            trajectories per action (None: all).
        policies: policies of assembly/twin (plug-ins add ``pace`` variants fed their phase).
        assembly_seeds, assembly_chunk: seeds per policy and split, seeds per cell. assembly_splits:
            ``("train", "test")`` for Tables 3 and 4.
        twin_seeds: episodes per policy in physics. twin_max_time_s: stop an episode after this much
            simulated time (None: run to the end).
        video: ``{"policy", "seed", "seconds", "size", "fps", "camera"}`` of the evaluation video.
        robustness_levels: ``"full"`` (every level of each perturbation axis) or ``"quick"`` (none and
            the most severe).
        data: dataset folder, or None for the built-in data. data_key: fingerprint of the data and of the
            other inputs (estimator parameters, duration model, trained policies; set by the runner).
        plugins: the estimators given on the command line (they also get a PACE variant).
        estimator_keys: spec -> :func:`pace_twin.estimators.registry.fingerprint` of each estimator
            (its code, distribution version and parameters; set by the runner, part of the cells' ids).
        leaderboard_seeds, leaderboard_twin_seeds: POMDP seeds and twin episodes per leaderboard row.
        retrain_policies: train a PACE policy on each estimator's phase (``retrain_timesteps`` PPO steps,
            seed 0, under ``OUT/policies/``) for the leaderboard; own_policies: spec -> that folder (set
            by the runner).
    """

    name: str
    parts: tuple[str, ...]
    actions: tuple[str, ...] = HUMAN_ONLY_ACTIONS
    estimators: tuple[str, ...] = DEFAULT_ESTIMATORS
    test_limit: int | None = None
    policies: tuple[str, ...] = PAPER_POLICIES
    assembly_seeds: int = 1000
    assembly_chunk: int = 100
    assembly_splits: tuple[str, ...] = ("train", "test")
    twin_seeds: int = 10
    twin_max_time_s: float | None = None
    video: dict = field(default_factory=lambda: {"policy": "pace", "seed": 0, "seconds": 30.0,
                                                  "size": [480, 360], "fps": 15, "camera": "overview"})
    robustness_levels: str = "full"
    data: str | None = None
    data_key: str = ""
    plugins: tuple[str, ...] = ()
    estimator_keys: dict = field(default_factory=dict)
    leaderboard_seeds: int = 200
    leaderboard_twin_seeds: int = 3
    retrain_policies: bool = False
    retrain_timesteps: int = 200_000
    own_policies: dict = field(default_factory=dict)

    def replace(self, **changes) -> "SuiteConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


_ALL = ("phase", "completion", "robustness", "assembly", "twin", "video", "findings", "leaderboard")

#: The suites and their sizes. ``--seeds`` replaces ``assembly_seeds`` (and ``twin_seeds`` of ``twin``).
SUITES: dict[str, SuiteConfig] = {
    "phase": SuiteConfig("phase", ("phase",)),
    "completion": SuiteConfig("completion", ("completion",)),
    "assembly": SuiteConfig("assembly", ("assembly",), assembly_seeds=1000, assembly_chunk=100),
    "twin": SuiteConfig("twin", ("twin",), twin_seeds=20),
    "robustness": SuiteConfig("robustness", ("robustness",)),
    "leaderboard": SuiteConfig("leaderboard", ("phase", "completion", "leaderboard"), leaderboard_seeds=1000,
                               assembly_chunk=100, leaderboard_twin_seeds=10),
    "quick": SuiteConfig("quick", _ALL, assembly_seeds=200, assembly_chunk=50, twin_seeds=3, robustness_levels="quick",
                         leaderboard_seeds=100, leaderboard_twin_seeds=1,
                         video={"policy": "pace", "seed": 0, "seconds": 60.0, "size": [480, 360], "fps": 15,
                                "camera": "overview"}),
    "paper": SuiteConfig("paper", _ALL, assembly_seeds=1000, assembly_chunk=100, twin_seeds=20,
                         leaderboard_seeds=1000, leaderboard_twin_seeds=10, retrain_policies=True,
                         video={"policy": "pace", "seed": 0, "seconds": None, "size": [640, 480], "fps": 30,
                                "camera": "overview"}),
}


def suite_config(name: str, *, estimators=(), seeds: int | None = None, data: str | None = None,
                 base_estimators=None, **overrides) -> SuiteConfig:
    """The configuration of suite ``name`` with plug-in ``estimators`` added and ``seeds`` applied.

    ``estimators`` are plug-ins (names or ``module:attr``): appended to ``base_estimators`` (default the
    paper's five and the families beyond it, :data:`~pace_twin.bench._common.DEFAULT_ESTIMATORS`) and each also gets a ``pace[...]`` policy variant. ``overrides`` replace other fields of
    :class:`SuiteConfig` (sizes).

    Raises:
        ValueError: unknown suite, bad seed count, or an estimator that does not resolve.
    """
    if name not in SUITES:
        raise ValueError(f"suite: unknown suite {name!r}; expected one of {', '.join(SUITES)}")
    config = SUITES[name]
    base = tuple(config.estimators if base_estimators is None else base_estimators)
    plugins = []
    for spec in estimators or ():
        _check_estimator_spec(spec)
        if spec not in base and spec not in plugins:
            plugins.append(spec)
    changes: dict = {"estimators": base + tuple(plugins), "plugins": tuple(plugins), "data": data}
    if seeds is not None:
        if int(seeds) < 1:
            raise ValueError(f"--seeds: expected an integer >= 1, got {seeds!r}")
        changes["assembly_seeds"] = int(seeds)
        changes["twin_seeds"] = int(seeds) if name == "twin" else min(int(seeds), config.twin_seeds)
    changes.update(overrides)
    _check_policies(changes.get("policies", config.policies))
    unknown = set(changes.get("parts", config.parts)) - set(PARTS)
    if unknown:
        raise ValueError(f"parts: unknown part(s) {sorted(unknown)}; expected {', '.join(PARTS)}")
    return config.replace(**changes)


def _check_policies(policies) -> None:
    from pace_twin.policies import resolve

    for p in policies:
        try:
            resolve(p)
        except ValueError as exc:
            raise type(exc)(f"--policy {p}: {exc}") from None


def _check_estimator_spec(spec: str) -> None:
    from pace_twin.estimators import resolve

    if not isinstance(spec, str) or not spec:
        raise ValueError(f"--estimator: expected a name or 'module:attr', got {spec!r}")
    resolve(spec)  # raises ValueError naming the estimator when it cannot be found


@dataclass
class SuiteResult:
    """What :func:`run_suite` wrote: the output folder, report, manifest, and the cells' fate."""

    out: Path
    report: Path
    manifest: dict
    run: CellRun

    @property
    def failures(self) -> list[dict]:
        return self.run.failures


def prepare_gl(config: SuiteConfig) -> str | None:
    """Choose the OpenGL backend (``pace_twin.view.configure``: EGL, OSMesa fallback) in this process when
    the suite renders a video, so every worker inherits ``MUJOCO_GL`` before it first imports mujoco.

    Returns the backend, or None when there is no video part or no backend starts (the video cell then
    fails with the reason and the other cells still run).
    """
    if "video" not in config.parts:
        return None
    from pace_twin.view.gl import GLUnavailableError, configure

    try:
        return configure()
    except (GLUnavailableError, ValueError):
        return None


def run_suite(config: SuiteConfig, out: str | os.PathLike, *, executor: Executor | None = None,
              progress: bool = True, command: list[str] | None = None, force: bool = False) -> SuiteResult:
    """Check the estimators, plan ``config``'s cells, run the ones not cached under ``out`` (all of them
    with ``force``), aggregate and write the report.

    Every estimator goes through :func:`~pace_twin.estimators.check_estimator` first; one that fails is
    left out of every part and listed with its failed checks in the report and manifest. ``executor``
    defaults to a local pool of ``os.cpu_count()`` workers (closed afterwards; a given one is left open).
    Failing cells are listed in the report and manifest; the rest still aggregate.
    """
    out = Path(out)
    with output_folder(out):  # a suite that fails before its first cell leaves no empty folder behind
        return _run_suite(config, out, executor, progress, command, force)


def check_one(spec: str) -> dict:
    """``{"passed", "failures", "update_us"}``: :func:`~pace_twin.estimators.check_estimator` of ``spec``
    (one that cannot even be made fails with that reason)."""
    from pace_twin.estimators import check_estimator, make

    try:
        report = check_estimator(make(spec), raise_on_error=False)
    except ValueError as exc:  # cannot be made with these parameters
        return {"passed": False, "failures": [f"make: {exc}"], "update_us": None}
    return {"passed": report.passed, "failures": list(report.failures),
            "update_us": None if report.update_s is None else report.update_s * 1e6}


def check_estimators(specs) -> dict[str, dict]:
    """``{spec: check_one(spec)}`` in this process."""
    return {spec: check_one(spec) for spec in specs}


def run_check_cell(cell, scratch) -> dict:
    """The cell form of :func:`check_one` (kind ``check``)."""
    return {"estimator": cell.params["estimator"], **check_one(cell.params["estimator"])}


def _run_checks(config: SuiteConfig, out: Path, executor, progress: bool, force: bool) -> dict[str, dict]:
    """:func:`check_one` of every estimator of ``config``, as cached cells on ``executor``; a check cell
    that fails (the plug-in crashed its worker, hung past the cell timeout) fails the check with that."""
    from pace_twin.bench.cells import Cell
    from pace_twin.estimators.registry import fingerprint

    cells = {spec: Cell(config.name, "check", "pace_twin.bench.suites:run_check_cell",
                        {"estimator": spec, "estimator_key": fingerprint(spec)}, None, spec)
             for spec in config.estimators}
    run = run_cells(list(cells.values()), out, executor, progress=progress, desc="check estimators", force=force)
    failed = {f["id"]: f for f in run.failures}
    checks = {}
    for spec, cell in cells.items():
        if cell.id in run.results:
            result = dict(run.results[cell.id]["result"])
            result.pop("estimator", None)
            checks[spec] = result
        else:
            last = failed[cell.id]["traceback"].strip().splitlines()[-1] if cell.id in failed else "no result"
            checks[spec] = {"passed": False, "failures": [f"the check did not complete: {last}"], "update_us": None}
    return checks


def _checked(config: SuiteConfig, checks: dict[str, dict]) -> SuiteConfig:
    """``config`` without the estimators that failed their check, with every estimator's fingerprint."""
    from pace_twin.estimators.registry import fingerprint

    bad = {s for s, c in checks.items() if not c["passed"]}
    estimators = tuple(e for e in config.estimators if e not in bad)
    return config.replace(estimators=estimators, plugins=tuple(p for p in config.plugins if p not in bad),
                          estimator_keys={e: fingerprint(e) for e in estimators})


def retrain_policies(config: SuiteConfig, out: Path, progress: bool = True) -> dict[str, str]:
    """Train a PACE policy on the phase of each estimator without a shipped one (``pace`` is os-dtw-wp's,
    ``pace-eu`` os-dtw-eu's): ``OUT/policies/<estimator>-<fingerprint>/``, reused while it is complete (the
    fingerprint covers the estimator's code and parameters). Returns ``{spec: folder}``."""
    import re

    from pace_twin.bench.leaderboard import SHIPPED_OWN
    from pace_twin.policies import is_policy_folder
    from pace_twin.policies.ppo import train

    own = {}
    for spec in config.estimators:
        if spec in SHIPPED_OWN:
            continue
        slug = re.sub(r"[^A-Za-z0-9.-]+", "_", spec).strip("_")
        folder = out / "policies" / f"{slug}-{config.estimator_keys[spec]}-{config.retrain_timesteps}"
        if not is_policy_folder(folder):
            if progress:
                _log.info("training a PACE policy on %s's phase (%d steps) -> %s", spec, config.retrain_timesteps,
                          folder)
            train(folder, estimator=spec, timesteps=config.retrain_timesteps, seed=0, progress=progress,
                  command=f"pace-twin bench {config.name} --retrain-policies")
        own[spec] = str(folder)
    return own


def _run_suite(config: SuiteConfig, out: Path, executor: Executor | None, progress: bool,
               command: list[str] | None, force: bool = False) -> SuiteResult:
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    dataset = load_data(config.data)
    missing = [a for a in config.actions if a not in dataset.actions]
    if missing:
        raise ValueError(f"--data {config.data or '(built-in)'}: no demonstrations of {', '.join(missing)}")
    # the data's and the other inputs' fingerprints go into every cell's parameters, hence its id
    config = config.replace(data_key=f"{dataset.fingerprint()}-{inputs_fingerprint()}")
    gl_backend = prepare_gl(config)
    own = executor is None
    executor = executor or make_executor("local")
    try:
        # every estimator's check_estimator runs first, as cells (a plug-in that hangs or crashes in the
        # check is contained like any cell, and reported as failing it)
        checks = _run_checks(config, out, executor, progress, force)
        config = _checked(config, checks)
        if config.retrain_policies and "leaderboard" in config.parts:
            config = config.replace(own_policies=retrain_policies(config, out, progress))
        cells = [cell for part in config.parts for cell in PARTS[part].plan(config)]
        t_plan = time.perf_counter() - t0
        run = run_cells(cells, out, executor, progress=progress, desc=f"bench {config.name}", force=force)
        executor_info = executor.describe()
    finally:
        if own:
            executor.close()
    t_cells = time.perf_counter() - t0 - t_plan

    # report, tables, figures, raw results and manifest are staged and moved into place together: tables
    # of this run only (a part whose aggregation fails leaves none of its old tables behind)
    with staged_folder(out, replace=REPORT_FOLDERS, last=("report.md", "manifest.json")) as stage:
        return _aggregate(config, out, stage, run, dataset, executor_info, gl_backend, command, started, t0,
                          t_plan, t_cells, checks)


#: Sub-folders of a suite's output that hold one run's report files (replaced as a whole by each run).
REPORT_FOLDERS = ("tables", "figures", "raw")


def _aggregate(config, out, stage, run, dataset, executor_info, gl_backend, command, started, t0, t_plan,
               t_cells, checks) -> SuiteResult:
    report = Report(stage, f"pace-twin benchmark: `{config.name}` suite", _intro(config, dataset))
    _skipped_section(report, checks)
    aggregate_errors = []
    for part in config.parts:
        try:
            PARTS[part].aggregate(config, run, report)
        except Exception as exc:  # one broken aggregation must not lose the other parts' tables
            import traceback

            aggregate_errors.append({"part": part, "traceback": traceback.format_exc()})
            report.section(f"{part}: aggregation failed", f"`{type(exc).__name__}: {exc}` (see manifest.json)")
    _failures_section(report, run, aggregate_errors)
    report_path = out / report.write().relative_to(stage)
    t_total = time.perf_counter() - t0
    counts = {s: sum(1 for v in run.status.values() if v["status"] == s) for s in ("ran", "cached", "failed")}
    manifest = {
        "format": "pace-twin-bench-manifest/1",
        "suite": config.name,
        "command": command if command is not None else sys.argv,
        "started_utc": started.isoformat(timespec="seconds"),
        "versions": library_versions(),
        "parameters": config.to_dict(),
        "seeds": {"assembly": [0, config.assembly_seeds] if "assembly" in config.parts else None,
                  "twin": [0, config.twin_seeds] if "twin" in config.parts else None,
                  "video": config.video.get("seed") if "video" in config.parts else None},
        "data": {"path": config.data, "fingerprint": config.data_key.split("-")[0],
                 "inputs_fingerprint": config.data_key.split("-")[1], "meta": _jsonable(dataset.meta),
                 "actions": list(dataset.actions), "dt": dataset.dt,
                 "params_file": os.environ.get("PACE_TWIN_PARAMS") or None},
        "input_files": input_files(),
        "executor": executor_info,
        "gl_backend": gl_backend,
        "timings": {"total_s": t_total, "plan_s": t_plan, "cells_s": t_cells,
                    "aggregate_s": t_total - t_plan - t_cells, "cells": counts, "per_cell": run.status},
        "failures": run.failures,
        "aggregate_failures": aggregate_errors,
        "estimator_checks": checks,
    }
    atomic_write_text(stage / "manifest.json", json.dumps(manifest, indent=1, sort_keys=True, default=str))
    report.write_html(manifest, media_root=out)
    return SuiteResult(out=out, report=report_path, manifest=manifest, run=run)


def _jsonable(obj):
    return json.loads(json.dumps(obj, default=str))


def _intro(config: SuiteConfig, dataset) -> str:
    data = config.data or "the built-in synthetic dataset"
    data_fp, inputs_fp = config.data_key.split("-")
    lines = [f"Data: {data} (fingerprint `{data_fp}`, dt = {dataset.dt} s; estimator parameters, duration model "
             f"and trained policies: `{inputs_fp}`). "
             f"Parts: {', '.join(config.parts)}."]
    if config.plugins:
        lines.append(f"Plug-in estimators: {', '.join(f'`{p}`' for p in config.plugins)} (scored in every part; "
                     "in the policy parts as the paper's PACE policy fed the plug-in's phase).")
    lines.append("Versions, parameters, seeds and timings: [manifest.json](manifest.json); per-episode and "
                 "per-trajectory results: `raw/`; every table also as CSV and JSON under `tables/`.")
    return "\n\n".join(lines)


def _skipped_section(report: Report, checks: dict[str, dict]) -> None:
    bad = {s: c for s, c in checks.items() if not c["passed"]}
    if not bad:
        return
    text = [f"{len(bad)} estimator(s) failed `check_estimator` and were left out of every part "
            "(`pace-twin check-estimator NAME` runs the check alone):"]
    for spec, c in bad.items():
        text.append(f"- `{spec}`: " + "; ".join(c["failures"]))
    report.section("Estimators skipped", "\n".join(text))


def _failures_section(report: Report, run: CellRun, aggregate_errors: list[dict]) -> None:
    if not run.failures and not aggregate_errors:
        return
    text = [f"{len(run.failures)} cell(s) failed; their results are missing from the tables above and a re-run "
            "retries them (completed cells are cached). Tracebacks are in manifest.json."]
    for f in run.failures:
        last = f["traceback"].strip().splitlines()[-1] if f["traceback"].strip() else "?"
        text.append(f"- `{f['id']}` ({f['kind']}): `{last}`")
    for f in aggregate_errors:
        text.append(f"- aggregation of part `{f['part']}`: `{f['traceback'].strip().splitlines()[-1]}`")
    report.section("Failures", "\n".join(text))
