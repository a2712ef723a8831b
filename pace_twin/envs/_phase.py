"""Phase streams of stretched demonstrations (paper 2.4.3), computed once and shared.

Per episode, each human-only action replays one demonstration whose time axis is stretched linearly to
the sampled duration ``S``: the samples revealed to the robot are the demonstration resampled at its own
rate ``dt`` (10 Hz) on the stretched axis. The duration is rounded to the sample grid for this,
``n = round(S / dt) + 1`` samples spanning ``(n - 1) * dt`` seconds (at most ``dt / 2`` off ``S``), so the
stream is a function of (action, demonstration, n) and its phases are computed once per process and
reused by every environment with the same estimator (:func:`shared_streams`). The estimator runs
online over the stream (``start()`` then ``update_many``); because it is causal, the phase after the
first ``i`` samples is the ``i``-th entry of the whole stream's output, exactly what feeding the samples
decision by decision gives (a test checks it).

On disk the phases are the estimator's entries in the phase-stream cache
(:mod:`pace_twin.estimators.phase_cache`), keyed by the stretched stream like every other caller's; each
is also recorded under its recipe (the demonstration's samples, ``n`` and the source of
:mod:`pace_twin.data.trajectory`, which stretches), so a new process finds a stream's phases without
stretching the demonstration and hashing the result first.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections import OrderedDict
from pathlib import Path

import numpy as np

from pace_twin.data.trajectory import sample_count, stretch
from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS

__all__ = ["stretch", "sample_count", "PhaseStreams", "shared_streams"]


class PhaseStreams:
    """Prepared estimators (one per human-only action) and a cache of phase streams.

    Args:
        dataset: a :class:`pace_twin.data.Dataset`.
        split: the split whose demonstrations the episodes replay.
        estimator: registry name for :func:`pace_twin.estimators.make`.
        estimator_params: keyword parameters overriding the tuned defaults.
        max_cached: streams kept (least recently used dropped first).
    """

    def __init__(self, dataset, split: str, estimator: str, estimator_params: dict | None = None,
                 max_cached: int = 50_000):
        from pace_twin.estimators import phase_cache
        from pace_twin.estimators.preparation import prepared

        self.split = split
        self.estimator = estimator
        self.estimator_params = dict(estimator_params or {})
        self.demos: dict[str, list[np.ndarray]] = {}
        self.dt: dict[str, float] = {}
        self._estimators = {}
        self._recipes: dict[str, list[bytes]] = {}
        for action in HUMAN_ONLY_ACTIONS:
            demos = dataset.split(action, split)
            if not demos:
                raise ValueError(f"split {split!r}: no demonstrations of action {action!r}")
            self._estimators[action] = prepared(estimator, dataset, action, self.estimator_params)
            self.demos[action] = [t.positions for t in demos]
            self._recipes[action] = [phase_cache.recipe_digest("stretch", _stretch_code(), p) for p in self.demos[action]]
            self.dt[action] = float(dataset.reference(action).dt)
        self._cache: OrderedDict[tuple[str, int, int], np.ndarray] = OrderedDict()
        self.max_cached = int(max_cached)

    def stream(self, action: str, demo: int, n: int) -> np.ndarray:
        """Phases (n,) in [0, 1] of demonstration ``demo`` of ``action`` stretched to ``n`` samples."""
        key = (action, demo, n)
        cached = self._cache.get(key)
        if cached is not None:
            self._cache.move_to_end(key)
            return cached
        # estimate_phases: start(), then update_many, or update for plug-ins without it
        from pace_twin.estimators import estimate_phases, phase_cache

        est = self._estimators[action]
        fingerprint = phase_cache.estimator_fingerprint(est)  # None: a plug-in, never cached
        recipe = phase_cache.recipe_digest(self._recipes[action][demo], int(n)) if fingerprint is not None else None
        phases = phase_cache.cached_recipe(fingerprint, recipe) if fingerprint is not None and recipe else None
        if phases is None:
            samples = stretch(self.demos[action][demo], n)
            phases = estimate_phases(est, [samples], names=[f"{action} demonstration {demo} (stretched to {n} samples)"])[0]
            if fingerprint is not None and recipe is not None:
                phase_cache.store_recipe(fingerprint, recipe, samples)
        phases.setflags(write=False)
        self._cache[key] = phases
        if len(self._cache) > self.max_cached:
            self._cache.popitem(last=False)
        return phases


_SHARED: OrderedDict[tuple, PhaseStreams] = OrderedDict()
_MAX_SHARED = 16


def shared_streams(dataset, split: str, estimator: str, estimator_params: dict | None = None) -> PhaseStreams:
    """The process-wide :class:`PhaseStreams` for this data, split and estimator configuration (keyed by
    the data's content, :meth:`~pace_twin.data.Dataset.fingerprint`, not by the dataset object)."""
    key = (dataset.fingerprint(), split, estimator, json.dumps(estimator_params or {}, sort_keys=True, default=str))
    streams = _SHARED.get(key)
    if streams is None:
        streams = PhaseStreams(dataset, split, estimator, estimator_params)
        _SHARED[key] = streams
        if len(_SHARED) > _MAX_SHARED:
            _SHARED.popitem(last=False)
    else:
        _SHARED.move_to_end(key)
    return streams


@functools.lru_cache(maxsize=1)
def _stretch_code() -> str:
    """Digest of the module that stretches demonstrations (a change of it is a new recipe)."""
    import pace_twin.data.trajectory as trajectory

    return hashlib.sha256(Path(trajectory.__file__).read_bytes()).hexdigest()[:16]
