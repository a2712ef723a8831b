"""Finding estimators by name: built-ins, :func:`register`, entry points and ``module:attr`` paths.

A name resolves, in this order, to

1. an estimator registered in this process with :func:`register` (the built-ins are registered so),
2. an entry point of the group ``pace_twin.estimators`` of an installed distribution, e.g. in its
   ``pyproject.toml``: ``[project.entry-points."pace_twin.estimators"] my-est = "my_pkg.est:MyEstimator"``,
3. a ``module:attr`` path (``"my_pkg.est:MyEstimator"``), imported on demand.

A spec may carry constructor parameters after a last colon: ``"os-dtw-wp:gamma=0.3,window=12"``,
``"my_pkg.est:MyEstimator:speed=2"`` (values parsed as JSON, else kept as strings), or the path of a JSON
or TOML file of them: ``"os-dtw-wp:params.toml"`` (see :func:`parse_spec`).

The object found is a factory: a class or function called with the keyword parameters that returns
an object with ``prepare``, ``start`` and ``update`` (see :class:`~pace_twin.estimators.base.ProgressEstimator`).
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

from pace_twin.estimators.base import ProgressEstimator
from pace_twin.estimators.parameters import tuned_params
from pace_twin.exceptions import EstimatorError
from pace_twin.plugins import call_factory, code_digest, entry_points, lookup_factory, register_factory

__all__ = ["DEFAULT_ESTIMATOR", "ENTRY_POINT_GROUP", "register", "available", "resolve", "make", "check_factory", "parse_spec",
           "fingerprint"]

ENTRY_POINT_GROUP = "pace_twin.estimators"
#: The estimator the twin and the environments use unless told otherwise (OS-DTW-WP, the paper's choice).
DEFAULT_ESTIMATOR = "os-dtw-wp"

_REGISTRY: dict[str, Callable[..., ProgressEstimator]] = {}


def register(name: str, factory: Callable[..., ProgressEstimator], *, overwrite: bool = False) -> None:
    """Make ``factory`` (class or function taking keyword parameters) available as ``name``."""
    register_factory(_REGISTRY, name, factory, what="estimator", error=EstimatorError, overwrite=overwrite)


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return entry_points(ENTRY_POINT_GROUP)


def available() -> list[str]:
    """Names usable with :func:`make`: registered estimators and installed entry points, sorted.

    ``module:attr`` paths work too but are not listed.
    """
    return sorted(set(_REGISTRY) | set(_entry_points()))


def _value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _params_file(path: Path, spec: str) -> dict[str, Any]:
    try:
        if path.suffix == ".toml":
            import tomllib

            doc = tomllib.loads(path.read_text())
        else:
            doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise EstimatorError(f"--estimator {spec!r}: parameter file {path}: cannot read it ({exc})") from None
    if not isinstance(doc, dict):
        raise EstimatorError(f"--estimator {spec!r}: parameter file {path}: expected a table of parameters")
    return doc


def parse_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """Split an estimator spec into (name, parameters); nothing is imported.

    ``"name"`` and ``"module:attr"`` have no parameters; ``"NAME:key=value,key=value"`` gives them inline
    (each value read as JSON: ``0.3``, ``true``, ``"wp"``, ``[1, 2]``; anything else is a string);
    ``"NAME:FILE.json"`` or ``"NAME:FILE.toml"`` reads them from a file (one table of key = value).

    Raises:
        EstimatorError: a malformed ``key=value`` list or an unreadable parameter file.
    """
    if not isinstance(spec, str):
        raise EstimatorError(f"estimator: expected a name or 'module:attr' string, got {type(spec).__name__}")
    head, sep, tail = spec.rpartition(":")
    if not sep or not head:
        return spec, {}
    if tail.endswith((".json", ".toml")):
        return head, _params_file(Path(tail), spec)
    if "=" not in tail:
        return spec, {}
    params = {}
    for item in tail.split(","):
        key, eq, value = item.partition("=")
        if not eq or not key.strip().isidentifier():
            raise EstimatorError(f"--estimator {spec!r}: parameters: expected key=value[,key=value...], got {item!r}")
        params[key.strip()] = _value(value.strip())
    return head, params


def fingerprint(spec: str) -> str:
    """16 hex digits identifying what an estimator spec computes: the spec and its parameters, the
    source file of the module defining its factory (a plug-in edited on disk changes it), the version of
    the distribution providing its entry point, and any files the factory lists in ``fingerprint_files``
    (e.g. shipped weights). Part of every benchmark cell's id that uses the estimator."""
    name, params = parse_spec(spec)
    factory = resolve(name)
    h = hashlib.sha256(json.dumps([name, params], sort_keys=True, default=repr).encode())
    code_digest(h, factory, _entry_points().get(name), tuple(getattr(factory, "fingerprint_files", ())))
    return h.hexdigest()[:16]


def resolve(name: str) -> Callable[..., ProgressEstimator]:
    """The factory behind ``name`` (registered name, entry point, or ``module:attr``; parameters after a
    last colon are ignored here, see :func:`parse_spec`)."""
    name = parse_spec(name)[0]
    factory: Callable[..., ProgressEstimator] | None = lookup_factory(
        name, _REGISTRY, _entry_points(), what="estimator", error=EstimatorError, check=check_factory)
    if factory is not None:
        return factory
    raise EstimatorError(f"estimator: unknown name {name!r}; expected one of {', '.join(available())} "
                         "or a 'module:attr' path")


def check_factory(obj: object, name: str) -> None:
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


def make(name: str, *, action: str | None = None, **params: Any) -> ProgressEstimator:
    """A new estimator ``name`` with the tuned parameters for ``action``; parameters in the spec
    (``"name:key=value,..."``, see :func:`parse_spec`) override them, and keyword ``params`` override both.

    Tuned parameters come from the packaged ``params.json`` overlaid with ``$PACE_TWIN_PARAMS`` (see
    :mod:`pace_twin.estimators.parameters`); without ``action``, the estimator's action-free defaults.
    """
    if action is not None:
        from pace_twin.tasks.chair_assembly import check_action

        check_action(action, where="make(action=...)")
    name, spec_params = parse_spec(name)
    factory = resolve(name)
    merged = {**tuned_params(name, action), **spec_params, **params}
    estimator = call_factory(factory, merged, label=f"estimator {name!r}", error=EstimatorError)
    missing = [m for m in ("prepare", "start", "update") if not callable(getattr(estimator, m, None))]
    if missing:
        raise EstimatorError(f"estimator {name!r}: the factory returned {type(estimator).__name__}, which lacks "
                             f"{', '.join(missing)} (expected the ProgressEstimator interface)")
    return estimator
