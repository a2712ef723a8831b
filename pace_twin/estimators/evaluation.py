"""NumPy-level evaluation of estimators on a dataset: phase MSE (Fig. 9) and completion MAE (Table 1).

Deterministic: the estimators are deterministic and the data are traversed in split order. The
benchmark suites (``pace-twin bench phase|completion``) build their tables from these records.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Sequence, cast

import numpy as np

from pace_twin.estimators import phase_cache
from pace_twin.estimators.base import _real
from pace_twin.estimators.completion import HybridPredictor, completion_mae, t_bar
from pace_twin.estimators.metrics import QUARTILES, nanmean, phase_mse
from pace_twin.estimators.parameters import truth_params
from pace_twin.estimators.preparation import build_estimator, prepared
from pace_twin.estimators.truth import phase_truth
from pace_twin.exceptions import EstimatorError

if TYPE_CHECKING:
    from pace_twin.data import Dataset, Trajectory
    from pace_twin.estimators.base import ProgressEstimator

__all__ = ["build_estimator", "prepare_predictor", "estimate_phases", "check_phases", "evaluate_phase",
           "evaluate_completion", "mean_phase_mse"]


def _name_of(estimator: Any, built: Any) -> str:
    return estimator if isinstance(estimator, str) else getattr(built, "name", type(built).__name__)


def estimate_phases(estimator: Any, streams: Sequence[np.ndarray], *, names: Sequence[str] | None = None,
                    label: str | None = None) -> list[np.ndarray]:
    """Run a prepared estimator over each stream (m_k, d) from ``start()``: phases [(m_k,)].

    Every output is checked: one finite phase in [0, 1] per sample. Built-in DTW estimators read and fill
    the on-disk phase-stream cache (:mod:`~pace_twin.estimators.phase_cache`, keyed by estimator,
    parameters, data, code and stream): a stream found there is not run through the estimator.
    Single-reference DTW estimators compute several missing streams at once, in parallel across streams
    (numba ``prange``), with the same results as one ``update_many`` each.

    Raises:
        EstimatorError: an output is not a phase; the message names the estimator (``label``), the
            trajectory (``names[k]``, default "stream k") and the step.
    """
    many = getattr(estimator, "update_many", None)
    label = label or getattr(estimator, "name", None) or type(estimator).__name__

    def where(k: int) -> str:
        return f"estimator {label!r} on trajectory {names[k] if names is not None else f'stream {k}'}"

    fingerprint = phase_cache.estimator_fingerprint(estimator)
    streams = list(streams)
    out: list[np.ndarray | None] = [None] * len(streams)
    all_real = fingerprint is not None
    if fingerprint is not None:
        for k, s in enumerate(streams):
            try:
                streams[k] = s = np.ascontiguousarray(_real(s), dtype=np.float64)
            except (TypeError, ValueError):
                all_real = False  # not real numbers: update_many below gives the estimator's own error
                continue
            out[k] = phase_cache.cached_phases(fingerprint, s)
    todo = [k for k, phases in enumerate(out) if phases is None]
    batch = getattr(estimator, "_batch_phases", None) if all_real else None  # built-ins, real streams
    if callable(batch) and len(todo) >= 2:
        try:
            computed = batch([streams[k] for k in todo])
        except ValueError:
            computed = None  # a bad stream: the loop below raises the estimator's own message
        if computed is not None and fingerprint is not None:  # (a batch runs only with a fingerprint)
            for k, phases in zip(todo, computed):
                out[k] = checked = check_phases(np.asarray(phases, dtype=np.float64), len(streams[k]), where(k))
                phase_cache.store_phases(fingerprint, streams[k], checked)
            todo = []
    for k in todo:
        s = streams[k]
        estimator.start()
        try:
            if callable(many):
                phases = np.asarray(many(s), dtype=np.float64)
            else:
                phases = np.array([float(estimator.update(x)) for x in s])
        except (TypeError, ValueError) as exc:
            if isinstance(exc, EstimatorError):
                raise
            raise EstimatorError(f"{where(k)}: returned something that is not a phase ({exc})") from exc
        out[k] = checked = check_phases(phases, len(s), where(k))
        if fingerprint is not None:
            phase_cache.store_phases(fingerprint, s, checked)
    return cast("list[np.ndarray]", out)  # every entry is filled by now


def check_phases(phases: np.ndarray, n: int, where: str) -> np.ndarray:
    """``phases`` if it is ``n`` finite values in [0, 1], else an EstimatorError naming ``where`` and the step."""
    if phases.shape != (n,):
        raise EstimatorError(f"{where}: returned {phases.shape} phases for {n} samples")
    bad = ~(np.isfinite(phases) & (phases >= 0.0) & (phases <= 1.0))
    if bad.any():
        step = int(np.argmax(bad))
        raise EstimatorError(f"{where}: step {step}: phase {float(phases[step])!r}; expected a finite value in [0, 1]")
    return phases


def _load(dataset: Dataset | None) -> Dataset:
    if dataset is None:
        from pace_twin.data import builtin_dataset

        return builtin_dataset()
    return dataset


def _prepared(estimator: Any, dataset: Dataset, action: str, params: dict[str, Any] | None, training_split: str
              ) -> tuple[ProgressEstimator, Trajectory, list[Trajectory]]:
    est = prepared(estimator, dataset, action, params, training_split=training_split)
    return est, dataset.reference(action), dataset.split(action, training_split)


def prepare_predictor(estimator: Any, dataset: Dataset | None = None, action: str = "rail_placing", *, params: dict[str, Any] | None = None,
                      training_split: str = "training") -> tuple[ProgressEstimator, float, HybridPredictor]:
    """``(estimator, t_bar, hybrid)`` for ``action``: the estimator prepared on the reference and
    ``training_split``, their nominal duration (s) and the hybrid completion predictor fitted on the
    estimator's phases over them (what Table 1 and the live pipeline use)."""
    dataset = _load(dataset)
    est, ref, training = _prepared(estimator, dataset, action, params, training_split)
    nominal = t_bar([ref.duration, *[t.duration for t in training]])
    phases = estimate_phases(est, [t.positions for t in training], names=[t.name for t in training],
                             label=_name_of(estimator, est))
    hybrid = HybridPredictor.fit(phases, ref.dt, nominal)
    return est, nominal, hybrid


def evaluate_phase(estimator: Any, dataset: Dataset | None = None, action: str = "rail_placing", *, truth: str = "exact",
                   split: str = "test", params: dict[str, Any] | None = None, training_split: str = "training") -> list[dict[str, Any]]:
    """Phase MSE of ``estimator`` on every trajectory of ``split``, one record per trajectory.

    The estimator (name, factory or instance; see :func:`build_estimator`) is prepared with the
    action's reference and ``training_split``. ``truth``: "exact", "soft-dtw" (settings from the
    ``truth`` section of the parameter files) or "linear". Record keys: ``action``, ``estimator``,
    ``trajectory``, ``subject``, ``trial``, ``n_samples``, ``duration`` (s), ``truth``, ``q1``..``q4``
    and ``overall`` (MSE).
    """
    dataset = _load(dataset)
    est, ref, _ = _prepared(estimator, dataset, action, params, training_split)
    trajs = dataset.split(action, split)
    name = _name_of(estimator, est)
    phases = estimate_phases(est, [t.positions for t in trajs], names=[t.name for t in trajs], label=name)
    tp = truth_params(action) if truth == "soft-dtw" else {}
    records = []
    for traj, est_phase in zip(trajs, phases):
        errors = phase_mse(est_phase, phase_truth(traj, ref, truth, **tp))
        records.append({"action": action, "estimator": name, "trajectory": traj.name, "subject": traj.subject,
                        "trial": traj.trial, "n_samples": len(traj), "duration": traj.duration, "truth": truth,
                        **errors})
    return records


def mean_phase_mse(records: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Mean of the per-trajectory MSEs (q1..q4, overall) over ``records``."""
    if not records:
        raise ValueError("records: expected at least one phase record")
    return {k: nanmean(r[k] for r in records) for k in (*QUARTILES, "overall")}


def evaluate_completion(estimator: Any, dataset: Dataset | None = None, action: str = "rail_placing", *, split: str = "test",
                        params: dict[str, Any] | None = None, training_split: str = "training") -> dict[str, Any]:
    """Completion-time MAE (s) per quartile for time-only, nominal, linear and hybrid (Table 1 layout).

    ``t_bar`` comes from the reference and ``training_split``; the hybrid's ``t*`` and ``tau*`` are fitted
    on the estimator's phases over ``training_split``; errors are measured on ``split``. Returns
    ``{"action", "estimator", "split", "t_bar", "t_star", "tau_star", "n_trajectories",
    "rows": {method: {"q1".."q4", "overall"}}}``.
    """
    dataset = _load(dataset)
    est, nominal, hybrid = prepare_predictor(estimator, dataset, action, params=params, training_split=training_split)
    ref = dataset.reference(action)
    name = _name_of(estimator, est)
    trajs = dataset.split(action, split)
    rows = completion_mae(estimate_phases(est, [t.positions for t in trajs], names=[t.name for t in trajs],
                                          label=name), ref.dt, nominal, hybrid)
    return {"action": action, "estimator": name, "split": split, "t_bar": nominal,
            "t_star": hybrid.t_star, "tau_star": hybrid.tau_star, "n_trajectories": len(trajs), "rows": rows}
