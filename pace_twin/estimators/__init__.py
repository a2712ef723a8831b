"""pace_twin.estimators: progress estimators, completion-time prediction and tuning.

- Interface: :class:`ProgressEstimator` (``prepare``, ``start``, ``update``; optional ``confidence`` and
  ``update_many``), :class:`BaseEstimator`.
- Registry: :func:`make`, :func:`available`, :func:`register`; built-ins ``nominal``, ``oe-dtw-eu``,
  ``oe-dtw-wp``, ``os-dtw-eu``, ``os-dtw-wp``, ``os-dtw-multi``; families beyond the paper
  (:data:`FAMILIES`): ``hmm-phase`` (Bayesian tracker, :mod:`~pace_twin.estimators.bayes`),
  ``promp-phase`` (ProMP phase estimation after Maeda et al. 2017, :mod:`~pace_twin.estimators.promp`),
  ``gru-phase`` (a learned causal GRU regressor with shipped weights, :mod:`~pace_twin.estimators.learned`);
  plug-ins via the entry-point group
  ``pace_twin.estimators`` or ``module:attr``. Tuned defaults from ``params.json`` (override with a
  file named by ``$PACE_TWIN_PARAMS``).
- :func:`check_estimator`: the conformance check for third-party estimators.
- Ground truth and metrics: :func:`phase_truth`, :func:`phase_mse`; completion time:
  :mod:`pace_twin.estimators.completion` (``t_bar``, ``t_o``, ``t_nom``, ``t_lin``,
  :class:`HybridPredictor`, :func:`completion_mae`).
- Evaluation for the benchmark suites: :func:`evaluate_phase`, :func:`evaluate_completion`.
- Tuning: :func:`tune` (``pace-twin tune``).

A third-party estimator is any class with ``prepare``, ``start`` and ``update``::

    class MyEstimator:
        def __init__(self, speed=1.0): ...
        def prepare(self, reference, training, dt): ...   # (n, 3), [(m_k, 3)], s
        def start(self): ...
        def update(self, sample) -> float: ...           # (3,) -> phase in [0, 1]; ValueError for bad samples

    check_estimator(MyEstimator())                        # conformance, like gymnasium's check_env
    make("my_pkg.est:MyEstimator", speed=2.0)             # or register it / declare an entry point
"""

from pace_twin.estimators.base import BaseEstimator, ProgressEstimator
from pace_twin.estimators.bayes import HMMPhaseEstimator
from pace_twin.estimators.builtin import BUILTIN_ESTIMATORS
from pace_twin.estimators.check import CheckReport, EstimatorCheckError, check_estimator
from pace_twin.estimators.completion import (
    METHODS,
    HybridPredictor,
    completion_mae,
    completion_predictions,
    t_bar,
    t_lin,
    t_nom,
    t_o,
)
from pace_twin.estimators.evaluation import estimate_phases, evaluate_completion, evaluate_phase, mean_phase_mse
from pace_twin.estimators.learned import GRUPhaseEstimator
from pace_twin.estimators.metrics import QUARTILES, phase_mse
from pace_twin.estimators.parameters import PARAMS_ENV, load_params, tuned_params
from pace_twin.estimators.preparation import prepared
from pace_twin.estimators.promp import ProMPPhaseEstimator
from pace_twin.estimators.registry import DEFAULT_ESTIMATOR, ENTRY_POINT_GROUP, available, make, register, resolve
from pace_twin.estimators.truth import TRUTHS, phase_truth
from pace_twin.estimators.tuning import TuneResult, tune

#: Estimator families beyond the paper, built on the public API (:class:`BaseEstimator`, :func:`register`).
FAMILIES = {cls.name: cls for cls in (HMMPhaseEstimator, ProMPPhaseEstimator, GRUPhaseEstimator)}

for _name, _cls in {**BUILTIN_ESTIMATORS, **FAMILIES}.items():
    register(_name, _cls)
del _name, _cls

__all__ = [
    "ProgressEstimator",
    "BaseEstimator",
    "FAMILIES",
    "HMMPhaseEstimator",
    "ProMPPhaseEstimator",
    "GRUPhaseEstimator",
    "make",
    "prepared",
    "available",
    "register",
    "resolve",
    "ENTRY_POINT_GROUP",
    "DEFAULT_ESTIMATOR",
    "check_estimator",
    "CheckReport",
    "EstimatorCheckError",
    "phase_truth",
    "TRUTHS",
    "phase_mse",
    "QUARTILES",
    "t_bar",
    "t_o",
    "t_nom",
    "t_lin",
    "HybridPredictor",
    "completion_predictions",
    "completion_mae",
    "METHODS",
    "estimate_phases",
    "evaluate_phase",
    "evaluate_completion",
    "mean_phase_mse",
    "tune",
    "TuneResult",
    "load_params",
    "tuned_params",
    "PARAMS_ENV",
]

