"""The progress-estimator interface: the :class:`ProgressEstimator` protocol and a small base class.

A progress estimator turns a stream of hand positions into the phase (fraction of the action done, in
[0, 1]) of a human action, one sample at a time. The life cycle is::

    est.prepare(reference, training, dt)   # once per action: reference (n, d), training [(m_k, d)], dt s
    est.start()                            # before each stream
    tau = est.update(sample)               # per sample (d,) -> float in [0, 1]
    taus = est.update_many(samples)        # k samples (k, d) -> (k,), equal to k calls of update
    est.confidence                         # optional per-step confidence in [0, 1], or None

Third-party estimators only need ``prepare``, ``start`` and ``update``; :class:`BaseEstimator` adds input
checking and a default ``update_many``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["ProgressEstimator", "BaseEstimator", "check_reference", "check_training", "check_dt", "check_int",
           "check_positive"]


@runtime_checkable
class ProgressEstimator(Protocol):
    """What every progress estimator provides (``confidence`` and ``update_many`` are optional)."""

    def prepare(self, reference: np.ndarray, training: Sequence[np.ndarray], dt: float) -> None:
        """Learn from one action's reference (n, d) and training trajectories [(m_k, d)], dt in s."""

    def start(self) -> None:
        """Forget the current stream; the next ``update`` is the stream's first sample."""

    def update(self, sample: np.ndarray) -> float:
        """Consume one sample (d,) and return the phase estimate in [0, 1]."""


def check_reference(reference: ArrayLike, where: str = "reference") -> np.ndarray:
    """``reference`` as a finite float64 (n, d) array with n >= 2, or a ValueError naming ``where``."""
    arr = np.asarray(reference, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 1:
        raise ValueError(f"{where}: expected an (n, d) array with n >= 2 samples, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{where}: expected finite values, found NaN or inf")
    return np.ascontiguousarray(arr)


def check_training(training: Iterable[ArrayLike], dim: int, where: str = "training") -> list[np.ndarray]:
    """Each training trajectory as a finite float64 (m_k, dim) array with m_k >= 2."""
    if isinstance(training, np.ndarray) and training.ndim == 2:
        raise ValueError(f"{where}: expected a list of (m_k, {dim}) arrays, got a single array")
    out = []
    for k, traj in enumerate(training):
        arr = check_reference(traj, where=f"{where}[{k}]")
        if arr.shape[1] != dim:
            raise ValueError(f"{where}[{k}]: expected {dim} columns like the reference, got shape {arr.shape}")
        out.append(arr)
    return out


def check_dt(dt: object, where: str = "dt") -> float:
    """``dt`` as a positive finite float (seconds)."""
    return check_positive(dt, where, expected="a positive number of seconds")


def check_int(value: Any, what: str, *, low: int) -> int:
    """``value`` as an int >= ``low`` (bools refused), or a ValueError naming ``what`` ("name: param")."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{what}: expected an integer >= {low}, got {value!r}")
    return int(value)


def check_positive(value: Any, what: str, *, expected: str = "a number > 0") -> float:
    """``value`` as a finite float > 0, or a ValueError naming ``what`` ("name: param") and ``expected``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected {expected}, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{what}: expected {expected}, got {value!r}")
    return v


def _real(values: ArrayLike) -> np.ndarray:
    """``values`` as an array of real numbers (bool, integer or float), or a TypeError: complex numbers
    (whose imaginary part a float conversion would silently drop), strings and objects are refused."""
    arr = np.asarray(values)
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"dtype {arr.dtype}")
    return arr


class BaseEstimator:
    """Input checking and the default ``update_many`` for estimators built on this package.

    Subclasses implement ``_prepare(reference, training, dt)``, ``_start()`` and ``_update(sample) ->
    float``; the public methods check their arguments first, so a rejected call leaves the state as it
    was. ``name`` is the registry name; ``params`` the keyword parameters the estimator was made with.
    """

    name: str = "estimator"

    def __init__(self) -> None:
        self.params: dict[str, Any] = {}
        self.reference: np.ndarray | None = None
        self.training: list[np.ndarray] = []
        self.dt: float | None = None
        self._dim: int | None = None
        self._started = False

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{type(self).__name__}({args})"

    # -- the public interface -----------------------------------------------------------------------
    def prepare(self, reference: ArrayLike, training: Iterable[ArrayLike], dt: float) -> None:
        """Learn from the reference (n, d), the training trajectories [(m_k, d)] and the sample time dt."""
        # own copies: what the estimator learnt from cannot change under it (the phase-stream cache
        # fingerprints these arrays)
        ref = np.array(check_reference(reference))
        train = [np.array(t) for t in check_training(training, ref.shape[1])]
        step = check_dt(dt)
        self._prepare(ref, train, step)
        self.reference, self.training, self.dt, self._dim = ref, train, step, ref.shape[1]
        self._started = False

    def start(self) -> None:
        """Begin a new stream (resets all per-stream state)."""
        if self._dim is None:
            raise RuntimeError(f"{self.name}: call prepare(reference, training, dt) before start()")
        self._start()
        self._started = True

    def update(self, sample: ArrayLike) -> float:
        """Consume one sample (d,) (metres) and return the phase in [0, 1].

        Raises ValueError for a sample that is not a finite (d,) vector; the state is then unchanged.
        """
        x = self._check_sample(sample)
        return self._update(x)

    def update_many(self, samples: ArrayLike) -> np.ndarray:
        """Consume k samples (k, d) and return their k phases; equal to calling ``update`` k times.

        The whole block is checked first: a bad block raises ValueError and leaves the state unchanged.
        """
        xs = self._check_samples(samples)
        return self._update_many(xs)

    @property
    def confidence(self) -> float | None:
        """Confidence of the last estimate in [0, 1], or None where the estimator has none."""
        return None

    # -- for subclasses -----------------------------------------------------------------------------
    def _prepare(self, reference: np.ndarray, training: list[np.ndarray], dt: float) -> None:
        raise NotImplementedError

    def _start(self) -> None:
        raise NotImplementedError

    def _update(self, sample: np.ndarray) -> float:
        raise NotImplementedError

    def _update_many(self, samples: np.ndarray) -> np.ndarray:
        out = np.empty(samples.shape[0])
        for i in range(samples.shape[0]):
            out[i] = self._update(samples[i])
        return out

    # -- checks -------------------------------------------------------------------------------------
    def _require_started(self) -> None:
        if not self._started:
            raise RuntimeError(f"{self.name}: call start() before update()")

    def _check_sample(self, sample: ArrayLike) -> np.ndarray:
        self._require_started()
        try:
            x = np.asarray(_real(sample), dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name}.update: sample: expected a ({self._dim},) vector of real numbers, "
                             f"got {type(sample).__name__} {sample!r:.80}") from None
        if x.shape != (self._dim,):
            raise ValueError(f"{self.name}.update: sample: expected shape ({self._dim},), got {x.shape}")
        values = x.tolist()
        if not all(map(math.isfinite, values)):  # (a tenth of np.isfinite's cost on a (3,) vector)
            raise ValueError(f"{self.name}.update: sample: expected finite values, got {values}")
        return x

    def _check_samples(self, samples: ArrayLike) -> np.ndarray:
        self._require_started()
        try:
            xs = np.asarray(_real(samples), dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name}.update_many: samples: expected a (k, {self._dim}) array of real "
                             f"numbers, got {type(samples).__name__}") from None
        if xs.ndim != 2 or xs.shape[1] != self._dim:
            raise ValueError(f"{self.name}.update_many: samples: expected shape (k, {self._dim}), got {xs.shape}")
        if not np.all(np.isfinite(xs)):
            bad = int(np.argwhere(~np.isfinite(xs))[0, 0])
            raise ValueError(f"{self.name}.update_many: samples: expected finite values, row {bad} is "
                             f"{xs[bad].tolist()}")
        return np.ascontiguousarray(xs)
