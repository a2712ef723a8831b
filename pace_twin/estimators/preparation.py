"""One way to get an estimator ready for an action of a dataset: :func:`prepared`.

An estimator is prepared on the action's reference demonstration and a training split (``prepare(
reference, training, dt)``). Every caller (the twin, the environments' phase streams, evaluation, the
live pipeline and the benchmark suites) goes through :func:`prepared`, which keeps the prepared
estimators of the process in a small least-recently-used cache keyed by what preparing depends on: the
registry name, the parameters, the action, the split and the dataset's content fingerprint
(:meth:`~pace_twin.data.Dataset.fingerprint`; never ``id()`` of a dataset, so a dataset that is
garbage-collected and another allocated at the same address cannot be confused). Each call returns its own copy, whose online state is the caller's.

This is the in-memory cache of prepared estimators; the on-disk cache of their phase streams is
:mod:`~pace_twin.estimators.phase_cache`.
"""

from __future__ import annotations

import copy
import json
from collections import OrderedDict
from typing import TYPE_CHECKING, Any

from pace_twin.estimators.base import ProgressEstimator

if TYPE_CHECKING:
    from pace_twin.data import Dataset

__all__ = ["prepared", "build_estimator"]

_CACHE: OrderedDict[tuple[Any, ...], ProgressEstimator] = OrderedDict()
_MAX_CACHED = 64


def build_estimator(estimator: Any, action: str | None = None, params: dict[str, Any] | None = None
                    ) -> ProgressEstimator:
    """An estimator from a registry name (tuned for ``action``, ``params`` overriding), a factory
    (called with ``**params``) or an instance (used as it is; ``params`` must then be empty)."""
    params = dict(params or {})
    if isinstance(estimator, str):
        from pace_twin.estimators.registry import make

        return make(estimator, action=action, **params)
    if callable(getattr(estimator, "prepare", None)):
        if params:
            raise ValueError("params: an estimator instance was given; pass a name or a factory to set params")
        instance: ProgressEstimator = estimator
        return instance
    if callable(estimator):
        built: ProgressEstimator = estimator(**params)
        return built
    raise ValueError(f"estimator: expected a name, a factory or an estimator, got {type(estimator).__name__}")


def prepared(spec: Any, dataset: Dataset, action: str, params: dict[str, Any] | None = None, *, training_split: str = "training",
             cache: bool = True) -> ProgressEstimator:
    """An estimator for ``action``, prepared on ``dataset``'s reference and ``training_split``.

    Args:
        spec: a registry name (made by :func:`~pace_twin.estimators.make`, tuned for ``action``,
            ``params`` overriding), a factory (called with ``**params``) or an instance (prepared in
            place; ``params`` must then be empty).
        dataset: a :class:`pace_twin.data.Dataset`.
        action: the human action.
        params: keyword parameters for the estimator.
        training_split: the split passed to ``prepare`` as its training trajectories.
        cache: False prepares a new estimator and keeps nothing (what a measurement of preparing's
            memory or time needs).

    Returns:
        The prepared estimator. For a registry name it is a fresh copy of a cached one (the cache key is
        name, parameters, action, split and the dataset's fingerprint); factories and instances are not
        cached.
    """
    if not cache or not isinstance(spec, str):
        return _prepare(build_estimator(spec, action, params), dataset, action, training_split)
    key = (spec, action, json.dumps(params or {}, sort_keys=True, default=str), training_split,
           dataset.fingerprint())
    est = _CACHE.get(key)
    if est is None:
        est = _prepare(build_estimator(spec, action, params), dataset, action, training_split)
        _CACHE[key] = est
        if len(_CACHE) > _MAX_CACHED:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return copy.deepcopy(est)


def _prepare(est: ProgressEstimator, dataset: Dataset, action: str, training_split: str) -> ProgressEstimator:
    reference = dataset.reference(action)
    est.prepare(reference.positions, [t.positions for t in dataset.split(action, training_split)], reference.dt)
    return est
