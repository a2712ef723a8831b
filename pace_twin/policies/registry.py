"""Finding policies by name: built-ins, :func:`register`, entry points, trained folders, ``module:attr``.

A policy name resolves, in this order, to

1. a policy registered in this process with :func:`register` (the built-ins ``explicit``, ``no-phase``,
   ``pace-eu``, ``pace`` and ``oracle`` are registered so),
2. an entry point of the group ``pace_twin.policies`` of an installed distribution, e.g. in its
   ``pyproject.toml``: ``[project.entry-points."pace_twin.policies"] my-policy = "my_pkg.policy:MyPolicy"``,
3. a trained policy folder (``model.zip`` and ``config.json``, as ``pace-twin train`` writes one), loaded
   as a :class:`~pace_twin.policies.ppo.PPOPolicy` that runs with the estimator its ``config.json`` names,
4. a ``module:attr`` path (``"my_pkg.policy:MyPolicy"``), imported on demand.

The object found is a factory: a class or function called with the keyword parameters of :func:`make`
that returns a :class:`~pace_twin.policies.base.Policy` (``name``, ``env_kwargs``, ``reset``, ``act``).
This is the shape of :mod:`pace_twin.estimators.registry`.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

from pace_twin.exceptions import ModelError
from pace_twin.plugins import call_factory, code_digest, entry_points, lookup_factory, register_factory
from pace_twin.policies.base import Policy
from pace_twin.policies.baselines import ExplicitQuery, Oracle

__all__ = ["ENTRY_POINT_GROUP", "TRAINED_POLICIES", "register", "available", "resolve", "make", "check_policy",
           "is_policy_folder", "policy_fingerprint"]

ENTRY_POINT_GROUP = "pace_twin.policies"
#: The shipped PPO policies: name -> (estimator, uses the phase); each loads ``trained/<name>/``.
TRAINED_POLICIES = {"no-phase": ("os-dtw-wp", False), "pace-eu": ("os-dtw-eu", True), "pace": ("os-dtw-wp", True)}

_REGISTRY: dict[str, Callable[..., Policy]] = {}


def register(name: str, factory: Callable[..., Policy], *, overwrite: bool = False) -> None:
    """Make ``factory`` (class or function taking keyword parameters, returning a policy) available as ``name``."""
    register_factory(_REGISTRY, name, factory, what="policy", error=ModelError, overwrite=overwrite)


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return entry_points(ENTRY_POINT_GROUP)


def available() -> tuple[str, ...]:
    """Names :func:`make` accepts: the registered policies (built-ins first, in registration order), then
    installed entry points, sorted. Trained policy folders and ``module:attr`` paths work too but are not listed."""
    return (*_REGISTRY, *sorted(set(_entry_points()) - set(_REGISTRY)))


def is_policy_folder(name: Any) -> bool:
    """Whether ``name`` is a path to a trained policy folder (``model.zip`` and ``config.json``)."""
    path = Path(str(name))
    return path.is_dir() and (path / "model.zip").is_file() and (path / "config.json").is_file()


def _folder_policy(path: Path) -> Callable[..., Policy]:
    def load() -> Policy:
        from pace_twin.policies.ppo import PPOPolicy

        return PPOPolicy(path)

    load.__name__ = f"policy folder {path}"
    return load


def resolve(name: str | os.PathLike) -> Callable[..., Policy]:
    """The factory behind ``name`` (registered name, entry point, trained policy folder, or ``module:attr``);
    nothing is built, so this also checks a name before a long run.

    Raises:
        ModelError: an unknown name, an entry point or module that does not load, or an object that
            cannot be a policy factory.
    """
    if isinstance(name, os.PathLike):
        name = str(name)
    if not isinstance(name, str):
        raise ModelError(f"policy: expected a name, a trained policy folder or 'module:attr', got {type(name).__name__}")
    factory = lookup_factory(name, _REGISTRY, _entry_points(), what="policy", error=ModelError,
                             check=_check_factory,
                             local=lambda n: _folder_policy(Path(n)) if is_policy_folder(n) else None)
    if factory is not None:
        return factory
    raise ModelError(f"policy: unknown name {name!r}; expected one of {', '.join(available())}, a trained policy "
                     "folder (with model.zip and config.json) or a 'module:attr' path")


def _check_factory(obj: Any, name: str) -> None:
    if inspect.isclass(obj):
        missing = [m for m in ("reset", "act") if not callable(getattr(obj, m, None))]
        if missing:
            raise ModelError(f"policy {name!r}: class {obj.__name__} lacks {', '.join(missing)} "
                             "(expected the Policy interface: name, env_kwargs, reset, act)")
        return
    if inspect.isfunction(obj) or inspect.ismethod(obj) or isinstance(obj, functools.partial):
        return
    raise ModelError(f"policy {name!r}: is a {type(obj).__name__}, not a policy class or factory function")


def check_policy(policy: Any, name: str) -> Policy:
    """``policy`` if it has the :class:`~pace_twin.policies.base.Policy` interface (a string ``name``, a
    dict ``env_kwargs``, callable ``reset`` and ``act``).

    Raises:
        ModelError: naming ``name`` and what is missing.
    """
    missing = [m for m in ("reset", "act") if not callable(getattr(policy, m, None))]
    if not isinstance(getattr(policy, "name", None), str):
        missing.append("name (a string)")
    if not isinstance(getattr(policy, "env_kwargs", None), dict):
        missing.append("env_kwargs (a dict)")
    if missing:
        raise ModelError(f"policy {name!r}: the factory returned {type(policy).__name__}, which lacks "
                         f"{', '.join(missing)} (expected the Policy interface)")
    return policy


def make(name: str | os.PathLike, /, **params: Any) -> Policy:
    """A new policy ``name`` (see the module docstring for how a name resolves), built with ``params``.

    ``explicit`` takes no parameters, ``oracle`` takes ``lam``; the shipped ``no-phase``, ``pace-eu`` and
    ``pace`` load ``pace_twin/policies/trained/<name>/``, or the folder given as ``path=``; a trained
    policy folder takes no parameters and runs with the estimator recorded in its ``config.json``.

    Raises:
        ModelError: see :func:`resolve`, or parameters the factory does not take.
    """
    label = str(name)
    factory = resolve(name)
    policy = call_factory(factory, params, label=f"policy {label!r}", error=ModelError)
    return check_policy(policy, label)


def policy_fingerprint(name: Any) -> str:
    """16 hex digits identifying what a policy computes where it is not part of this package: a trained
    folder's ``model.zip`` and ``config.json``; an entry point's or ``module:attr`` factory's source file
    (and the distribution's version). ``""`` for the built-ins: they are part of the benchmark's inputs
    fingerprint."""
    if is_policy_folder(name):
        h = hashlib.sha256()
        for f in ("model.zip", "config.json"):
            h.update((Path(str(name)) / f).read_bytes())
        return h.hexdigest()[:16]
    if not isinstance(name, str) or name in _REGISTRY:
        return ""
    h = hashlib.sha256(name.encode())
    code_digest(h, resolve(name), _entry_points().get(name))
    return h.hexdigest()[:16]


def _explicit() -> Policy:
    return ExplicitQuery()


def _shipped(name: str) -> Callable[..., Policy]:
    def load(path: str | os.PathLike | None = None) -> Policy:
        from pace_twin.policies.ppo import TRAINED_DIR, PPOPolicy

        return PPOPolicy(Path(path) if path is not None else TRAINED_DIR / name, name=name)

    load.__name__ = f"shipped policy {name}"
    return load


register("explicit", _explicit)
for _name in TRAINED_POLICIES:
    register(_name, _shipped(_name))
register("oracle", Oracle)
