"""Finding estimators by name: built-ins, :func:`register`, entry points and ``module:attr`` paths.

A name resolves, in this order, to

1. an estimator registered in this process with :func:`register` (the built-ins are registered so),
2. an entry point of the group ``pace_twin.estimators`` of an installed distribution, e.g. in its
   ``pyproject.toml``: ``[project.entry-points."pace_twin.estimators"] my-est = "my_pkg.est:MyEstimator"``,
3. a ``module:attr`` path (``"my_pkg.est:MyEstimator"``), imported on demand.

The object found is a factory: a class or function called with the keyword parameters that returns
an object with ``prepare``, ``start`` and ``update`` (see :class:`~pace_twin.estimators.base.ProgressEstimator`).
"""

from __future__ import annotations

import functools
import inspect
from importlib import metadata
from typing import Callable

from pace_twin.estimators.base import ProgressEstimator
from pace_twin.estimators.parameters import tuned_params
from pace_twin.exceptions import EstimatorError
from pace_twin.plugins import load_attr

__all__ = ["ENTRY_POINT_GROUP", "register", "available", "resolve", "make", "check_factory"]

ENTRY_POINT_GROUP = "pace_twin.estimators"

_REGISTRY: dict[str, Callable[..., ProgressEstimator]] = {}


def register(name: str, factory: Callable[..., ProgressEstimator], *, overwrite: bool = False) -> None:
    """Make ``factory`` (class or function taking keyword parameters) available as ``name``."""
    if not isinstance(name, str) or not name or ":" in name:
        raise EstimatorError(f"name: expected a non-empty estimator name without ':', got {name!r}")
    if not callable(factory):
        raise EstimatorError(f"factory for {name!r}: expected a class or function, got {type(factory).__name__}")
    if name in _REGISTRY and not overwrite and _REGISTRY[name] is not factory:
        raise EstimatorError(f"name: estimator {name!r} is already registered (pass overwrite=True to replace it)")
    _REGISTRY[name] = factory


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def available() -> list[str]:
    """Names usable with :func:`make`: registered estimators and installed entry points, sorted.

    ``module:attr`` paths work too but are not listed.
    """
    return sorted(set(_REGISTRY) | set(_entry_points()))


def resolve(name: str) -> Callable[..., ProgressEstimator]:
    """The factory behind ``name`` (registered name, entry point, or ``module:attr``)."""
    if not isinstance(name, str):
        raise EstimatorError(f"estimator: expected a name or 'module:attr' string, got {type(name).__name__}")
    if name in _REGISTRY:
        return _REGISTRY[name]
    eps = _entry_points()
    if name in eps:
        try:
            obj = eps[name].load()
        except Exception as exc:
            raise EstimatorError(f"estimator {name!r}: entry point {eps[name].value!r} of group "
                                 f"{ENTRY_POINT_GROUP!r} failed to load: {exc}") from exc
        check_factory(obj, name)
        return obj
    if ":" in name:
        obj = load_attr(name, what="estimator", error=EstimatorError)
        check_factory(obj, name)
        return obj
    raise EstimatorError(f"estimator: unknown name {name!r}; expected one of {', '.join(available())} "
                         "or a 'module:attr' path")


def check_factory(obj, name: str) -> None:
    """Check, without calling it, that ``obj`` can be an estimator factory: a class with ``prepare``,
    ``start`` and ``update``, or a Python function (built-ins such as ``print`` are refused).

    Raises:
        EstimatorError: naming ``name`` and what ``obj`` is.
    """
    if inspect.isclass(obj):
        missing = [m for m in ("prepare", "start", "update") if not callable(getattr(obj, m, None))]
        if missing:
            raise EstimatorError(f"estimator {name!r}: class {obj.__name__} lacks {', '.join(missing)} "
                                 "(expected the ProgressEstimator interface)")
        return
    # A name in the builtins module is refused by its name too: others may have replaced it by a Python
    # wrapper (Ray wraps builtins.print in a driver, for instance).
    from_builtins = name.split(":", 1)[0].strip() == "builtins"
    if not from_builtins and (inspect.isfunction(obj) or inspect.ismethod(obj) or isinstance(obj, functools.partial)):
        return
    kind = "a built-in function" if from_builtins or inspect.isbuiltin(obj) else f"a {type(obj).__name__}"
    raise EstimatorError(f"estimator {name!r}: is {kind}, not an estimator class or factory function")


def make(name: str, *, action: str | None = None, **params) -> ProgressEstimator:
    """A new estimator ``name`` with the tuned parameters for ``action``; keyword ``params`` override.

    Tuned parameters come from the packaged ``params.json`` overlaid with ``$PACE_TWIN_PARAMS`` (see
    :mod:`pace_twin.estimators.parameters`); without ``action``, the estimator's action-free defaults.
    """
    if action is not None:
        from pace_twin.tasks.chair_assembly import check_action

        check_action(action, where="make(action=...)")
    factory = resolve(name)
    merged = {**tuned_params(name, action), **params}
    try:
        estimator = factory(**merged)
    except TypeError as exc:  # an unknown or missing keyword parameter
        if "argument" not in str(exc):
            raise
        raise EstimatorError(f"estimator {name!r}: bad parameters {sorted(merged)}: {exc}") from None
    missing = [m for m in ("prepare", "start", "update") if not callable(getattr(estimator, m, None))]
    if missing:
        raise EstimatorError(f"estimator {name!r}: the factory returned {type(estimator).__name__}, which lacks "
                             f"{', '.join(missing)} (expected the ProgressEstimator interface)")
    return estimator
