"""Bayesian tuning of estimator parameters (paper 2.2.2) with Optuna's Gaussian-process sampler.

The objective is the mean phase MSE over an action's ``training`` trajectories (20: train +
validation) against a ground truth ("exact" by default: the synthetic generator supplies it; the paper
used an offline Soft-DTW alignment, ``truth="soft-dtw"``; or "linear"). Each trajectory is scored by
an estimator prepared with the reference and the *other subjects'* training trajectories
(leave-one-subject-out), so estimators that learn from the training set (``os-dtw-multi``, whose
medoids come from it) are not scored on the trajectories they learnt from. For single-reference DTW
estimators the training set plays no part and this equals scoring all trajectories at once.

Search spaces (:data:`SEARCH_SPACES`): ``gamma`` on a log scale, ``window`` integer. Any other
estimator (a plug-in, a newer built-in) is tunable when its factory declares a class attribute
``search_space = {"param": ("log" | "float" | "int", low, high), ...}`` (see :func:`search_space`). The
same seed gives the same trials. The trials are returned (and saved by the CLI) as a table.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from pace_twin.estimators.metrics import QUARTILES, phase_mse
from pace_twin.estimators.parameters import truth_params
from pace_twin.estimators.truth import TRUTHS, phase_truth
from pace_twin.provenance import library_versions

if TYPE_CHECKING:
    from pace_twin.data import Dataset

__all__ = ["SEARCH_SPACES", "Space", "search_space", "tunable", "optimise", "TuneResult", "tune", "tuning_objective", "trials_csv"]


@dataclass(frozen=True)
class Space:
    """One tuned parameter: ``kind`` "log" (float, log scale), "float" (linear) or "int", in [low, high]."""

    kind: str
    low: float
    high: float


#: What ``tune`` searches for each built-in (an empty space: evaluated once, nothing to tune).
SEARCH_SPACES: dict[str, dict[str, Space]] = {
    "oe-dtw-eu": {},
    "oe-dtw-wp": {"window": Space("int", 2, 50)},
    "os-dtw-eu": {"gamma": Space("log", 1e-4, 1.0)},
    "os-dtw-wp": {"gamma": Space("log", 1e-3, 10.0), "window": Space("int", 2, 50)},
    "os-dtw-multi": {"gamma": Space("log", 1e-4, 1.0), "temperature": Space("log", 1e-4, 10.0)},
}


def search_space(estimator: str) -> dict[str, Space]:
    """The search space of ``estimator``: :data:`SEARCH_SPACES` for the paper's DTW estimators, else
    the ``search_space`` class attribute of its factory (``{"param": (kind, low, high)}`` or Spaces).

    Raises:
        ValueError: the estimator declares no search space, or a malformed one.
    """
    from pace_twin.estimators.registry import parse_spec, resolve

    name = parse_spec(estimator)[0]
    if name in SEARCH_SPACES:
        return SEARCH_SPACES[name]
    declared = getattr(resolve(name), "search_space", None)
    if not isinstance(declared, dict):
        raise ValueError(f"estimator {estimator!r}: declares no search space; expected a class attribute "
                         "search_space = {'param': ('log' | 'float' | 'int', low, high)}")
    space = {}
    for key, sp in declared.items():
        sp = sp if isinstance(sp, Space) else Space(*sp) if isinstance(sp, (tuple, list)) and len(sp) == 3 else None
        if sp is None or sp.kind not in ("log", "float", "int") or not float(sp.low) < float(sp.high) \
                or (sp.kind == "log" and float(sp.low) <= 0):
            raise ValueError(f"estimator {estimator!r}: search_space[{key!r}]: expected (kind, low, high) with "
                             f"kind 'log' (low > 0), 'float' or 'int' and low < high, got {declared[key]!r}")
        space[key] = sp
    return space


def tunable() -> list[str]:
    """Available estimators that :func:`tune` accepts (a search space in SEARCH_SPACES or declared)."""
    from pace_twin.estimators.registry import available

    out = []
    for name in available():
        try:
            search_space(name)
        except ValueError:
            continue
        out.append(name)
    return out


def optimise(objective: Callable[[dict[str, Any]], float], space: dict[str, Space], trials: int, seed: int = 0, *,
             progress: bool = False, description: str = "tune") -> tuple[dict[str, Any], float, list[dict[str, Any]]]:
    """Minimise ``objective(params) -> float`` over ``space`` with Optuna's GPSampler (seeded).

    Returns ``(best_params, best_value, table)``; ``table`` has one dict per trial: ``trial``, the
    parameters, ``value`` and ``seconds``. An empty space evaluates the objective once.
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials: expected an integer >= 1, got {trials!r}")
    if not space:
        t0 = time.perf_counter()
        value = float(objective({}))
        return {}, value, [{"trial": 0, "value": value, "seconds": time.perf_counter() - t0}]
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    sampler = optuna.samplers.GPSampler(seed=seed, n_startup_trials=min(10, max(2, trials // 3)))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    table: list[dict[str, Any]] = []

    def run(trial: Any) -> float:
        params: dict[str, Any] = {}
        for key, sp in space.items():
            if sp.kind == "log":
                params[key] = trial.suggest_float(key, sp.low, sp.high, log=True)
            elif sp.kind == "float":
                params[key] = trial.suggest_float(key, sp.low, sp.high)
            elif sp.kind == "int":
                params[key] = trial.suggest_int(key, int(sp.low), int(sp.high))
            else:
                raise ValueError(f"space[{key!r}].kind: expected 'log', 'float' or 'int', got {sp.kind!r}")
        t0 = time.perf_counter()
        value = float(objective(params))
        table.append({"trial": trial.number, **params, "value": value, "seconds": time.perf_counter() - t0})
        return value if np.isfinite(value) else 1e9

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=trials, desc=description, unit="trial", file=sys.stderr)
    callbacks: list[Any] = [lambda study, trial: (bar.update(1), bar.set_postfix(best=f"{study.best_value:.4g}"))
                            ] if bar else []
    try:
        study.optimize(run, n_trials=trials, callbacks=callbacks)
    finally:
        if bar is not None:
            bar.close()
    return dict(study.best_params), float(study.best_value), table


def tuning_objective(estimator: str, dataset: Dataset, action: str, truth: str = "exact", *,
                     fixed: dict[str, Any] | None = None
                     ) -> Callable[[dict[str, Any]], tuple[float, dict[str, float]]]:
    """``f(params) -> (mean MSE, per-quartile means)`` over the action's training trajectories.

    Each trajectory is scored with an estimator prepared on the reference and the other subjects'
    training trajectories (leave-one-subject-out). ``fixed`` parameters are added to every call.
    """
    from pace_twin.estimators.evaluation import estimate_phases
    from pace_twin.estimators.preparation import build_estimator

    if truth not in TRUTHS:
        raise ValueError(f"truth: expected one of {', '.join(TRUTHS)}, got {truth!r}")
    ref = dataset.reference(action)
    training = dataset.split(action, "training")
    tp = truth_params(action) if truth == "soft-dtw" else {}
    truths = [phase_truth(t, ref, truth, **tp) for t in training]
    subjects = sorted({t.subject for t in training})
    folds = [[i for i, t in enumerate(training) if t.subject == s] for s in subjects]
    fixed = dict(fixed or {})

    def objective(params: dict[str, Any]) -> tuple[float, dict[str, float]]:
        per: list[Any] = [None] * len(training)
        for fold in folds:
            held = set(fold)
            rest = [training[i].positions for i in range(len(training)) if i not in held]
            est = build_estimator(estimator, action, {**fixed, **params})
            est.prepare(ref.positions, rest, ref.dt)
            phases = estimate_phases(est, [training[i].positions for i in fold])
            for i, p in zip(fold, phases):
                per[i] = phase_mse(p, truths[i])
        means = {k: float(np.mean([r[k] for r in per])) for k in (*QUARTILES, "overall")}
        return means["overall"], means

    return objective


@dataclass
class TuneResult:
    """The outcome of :func:`tune`: best parameters, the MSE they reach, every trial, and provenance."""

    action: str
    estimator: str
    params: dict[str, Any]
    mse: float
    mse_quartiles: dict[str, Any]
    trials: list[dict[str, Any]] = field(repr=False)
    provenance: dict[str, Any] = field(repr=False)

    def entry(self) -> dict[str, Any]:
        """The parameter-file entry: ``params``, ``mse``, ``mse_quartiles``, ``provenance``."""
        return {"params": self.params, "mse": self.mse, "mse_quartiles": self.mse_quartiles,
                "provenance": self.provenance}


def _dataset_provenance(dataset: Dataset) -> dict[str, Any]:
    """The scalar facts of ``dataset.meta`` (source, generator name/version/seed; not the knobs)."""
    meta = dict(getattr(dataset, "meta", {}) or {})
    out = {k: v for k, v in meta.items() if isinstance(v, (str, int, float, bool))}
    generator = meta.get("generator")
    if isinstance(generator, dict):
        out.update({f"generator_{k}": v for k, v in generator.items() if isinstance(v, (str, int, float, bool))})
    return out


def tune(action: str, estimator: str, *, dataset: Dataset | None = None, trials: int = 25, truth: str = "exact", seed: int = 0,
         progress: bool = True, command: str | None = None) -> TuneResult:
    """Tune an estimator with a search space (:func:`search_space`) for ``action`` on the training split (see the module docstring).

    ``dataset`` defaults to the built-in one. Returns a :class:`TuneResult` whose ``params`` include the
    estimator's fixed parameters as tuned (e.g. ``k`` and ``metric`` of ``os-dtw-multi``).
    """
    from pace_twin.estimators.preparation import build_estimator
    from pace_twin.tasks.chair_assembly import check_action

    check_action(action, where="tune(action=...)")
    space = search_space(estimator)
    if dataset is None:
        from pace_twin.data import builtin_dataset

        dataset = builtin_dataset()
    # the untuned parameters stay as the estimator's own defaults (not the tuned file's: reproducible)
    from pace_twin.estimators.registry import resolve

    base = dict(getattr(resolve(estimator)(), "params", None) or {})
    fixed = {k: v for k, v in base.items() if k not in space}
    objective = tuning_objective(estimator, dataset, action, truth, fixed=fixed)
    quartiles: dict[tuple[Any, ...], dict[str, float]] = {}

    def scalar(params: dict[str, Any]) -> float:
        value, q = objective(params)
        quartiles[tuple(sorted(params.items()))] = q
        return value

    t0 = time.perf_counter()
    best, value, table = optimise(scalar, space, trials, seed, progress=progress,
                                  description=f"tune {estimator} {action}")
    params = {**fixed, **best}
    params = dict(getattr(build_estimator(estimator, None, params), "params", None) or params) if params else {}
    provenance = {
        "command": command or f"pace_twin.estimators.tune({action!r}, {estimator!r}, trials={trials}, "
                              f"truth={truth!r}, seed={seed})",
        "seed": seed, "trials": len(table), "truth": truth, "split": "training",
        "objective": "mean phase MSE, leave-one-subject-out", "sampler": "optuna.samplers.GPSampler",
        "search_space": {k: [s.kind, s.low, s.high] for k, s in space.items()},
        "dataset": _dataset_provenance(dataset),
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "seconds": round(time.perf_counter() - t0, 1), "versions": library_versions(("pace-twin", "numpy", "numba", "optuna")),
    }
    return TuneResult(action=action, estimator=estimator, params=params, mse=value,
                      mse_quartiles=quartiles[tuple(sorted(best.items()))], trials=table, provenance=provenance)


def trials_csv(table: list[dict[str, Any]]) -> str:
    """The trials table as CSV text (columns: trial, parameters, value, seconds)."""
    columns = ["trial"] + sorted({k for row in table for k in row} - {"trial", "value", "seconds"}) + ["value", "seconds"]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in table:
        writer.writerow({k: row.get(k, "") for k in columns})
    return buf.getvalue()
