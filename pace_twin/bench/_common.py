"""What the parts of a suite share, on the worker side and in the parent: data, estimators, statistics."""

from __future__ import annotations

import functools
import hashlib

import numpy as np

#: The paper's estimators (Fig. 9, Table 1), in its order; ``nominal`` is the time-only baseline.
PAPER_ESTIMATORS = ("nominal", "oe-dtw-eu", "oe-dtw-wp", "os-dtw-eu", "os-dtw-wp")
#: What every suite scores by default: the paper's estimators, then the families beyond it.
DEFAULT_ESTIMATORS = (*PAPER_ESTIMATORS, "hmm-phase", "promp-phase", "gru-phase")
#: Columns of the per-quartile tables (the paper's Fig. 9 and Table 1).
QUARTILE_COLUMNS = ("q1", "q2", "q3", "q4", "overall")


def task_estimator_cells(config, part: str) -> list:
    """One cell per (task, estimator) of the suite ``config``, run by ``pace_twin.bench.<part>:run_cell``."""
    from pace_twin.bench.cells import Cell

    return [Cell(config.name, part, f"pace_twin.bench.{part}:run_cell",
                 {"action": action, "estimator": est, "estimator_key": config.estimator_keys.get(est, ""),
                  "test_limit": config.test_limit, "data": config.data, "data_key": config.data_key},
                 None, f"{action}-{est}")
            for action in config.actions for est in config.estimators]


@functools.lru_cache(maxsize=4)
def load_data(path: str | None):
    """The dataset at ``path`` (a folder written by ``pace-twin data``), or the built-in one; cached per process."""
    from pace_twin.data import builtin_dataset, load_dataset

    return builtin_dataset() if path is None else load_dataset(path)


def source_digest(root) -> str:
    """sha256 (hex) of the ``*.py`` files under ``root`` (a folder): their relative paths and contents."""
    from pathlib import Path

    root = Path(root)
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root).as_posix()).encode() + b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()


def inputs_fingerprint() -> str:
    """sha256 (16 hex digits) of what decides the numbers besides the data and the cell's own parameters:
    the pace-twin version and the digest of its source files (``pace_twin/**/*.py``: the code that computes
    the numbers, which changes between releases too), the estimator parameter files (packaged +
    ``$PACE_TWIN_PARAMS``), the duration model and the shipped trained policies. Part of every cell's id,
    so a re-run after any of them changed recomputes instead of reusing stale cells."""
    import json
    from pathlib import Path

    import pace_twin
    from pace_twin.estimators.parameters import load_params
    from pace_twin.tasks import DurationModel

    h = hashlib.sha256(pace_twin.__version__.encode())
    h.update(source_digest(Path(pace_twin.__file__).parent).encode())
    h.update(json.dumps(load_params(), sort_keys=True, default=str).encode())
    h.update(json.dumps(DurationModel.load().to_dict(), sort_keys=True, default=str).encode())
    trained = Path(pace_twin.__file__).parent / "policies" / "trained"
    for path in sorted(trained.rglob("*")):
        if path.is_file() and path.suffix in (".zip", ".json"):
            h.update(str(path.relative_to(trained)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def input_files() -> dict:
    """The parameter and duration files the numbers came from (packaged, user data directory or named by
    ``$PACE_TWIN_PARAMS`` / ``$PACE_TWIN_DURATIONS``), as absolute paths, for the manifest."""
    from pace_twin.estimators.parameters import params_files
    from pace_twin.tasks.durations import duration_model_path

    durations = duration_model_path()
    return {"estimator_params": [str(p.resolve()) for p in params_files()],
            "duration_model": str(durations.resolve()) if durations is not None else "task definitions"}


def fitted_predictors(estimator, action: str, dataset, label: str):
    """The completion-time predictors of a prepared ``estimator`` on ``action``, as the paper fits them:
    ``t_bar`` over the reference and training durations, and the hybrid predictor's switch points fitted
    on the estimator's phases of the training trajectories. Returns ``(t_bar, hybrid, training_phases)``."""
    from pace_twin.estimators import HybridPredictor, estimate_phases, t_bar

    reference = dataset.reference(action)
    training = dataset.split(action, "training")
    nominal = t_bar([reference.duration, *[t.duration for t in training]])
    phases = estimate_phases(estimator, [t.positions for t in training], names=[t.name for t in training],
                             label=label)
    return nominal, HybridPredictor.fit(phases, reference.dt, nominal), phases


def limited(dataset, action: str, test_limit: int | None):
    """``dataset`` restricted to ``action``, with only its first ``test_limit`` test trajectories (all: None)."""
    from pace_twin.data import STORED_SPLITS, Dataset

    splits = {name: dataset.split(action, name) for name in STORED_SPLITS if name != "reference"}
    if test_limit is not None:
        splits["test"] = splits["test"][: int(test_limit)]
    return Dataset({action: {"reference": [dataset.reference(action)], **splits}}, meta=dataset.meta)


def rounded(values, digits: int = 6) -> list[float]:
    """A float array as a JSON list, rounded to keep cell files small (plots only)."""
    return [round(float(x), digits) for x in np.asarray(values, dtype=np.float64)]
