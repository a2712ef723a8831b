"""Plug-ins (estimators, policies, cell functions): ``module:attr`` names, entry points, registration.

A ``module:attr`` name is checked for its form (dotted Python identifiers on both sides of one colon)
before anything is imported, and what it names is returned without being called: callers check the object
(a class with the right methods, a Python function) before they call it. The estimator and policy
registries share the rest: adding a factory under a name (:func:`register_factory`), the entry points of
a group (:func:`entry_points`, :func:`load_entry_point`), the order a name is looked up in
(:func:`lookup_factory`), calling a factory with a user's parameters (:func:`call_factory`) and what
identifies a plug-in's code (:func:`code_digest`).
"""

from __future__ import annotations

import importlib
import inspect
import re
import sys
from collections.abc import Callable, Mapping, MutableMapping
from importlib import metadata
from pathlib import Path
from typing import Any, TypeVar

from pace_twin.exceptions import ConfigurationError

__all__ = ["split_name", "load_attr", "register_factory", "entry_points", "load_entry_point", "lookup_factory",
           "call_factory", "code_digest"]

F = TypeVar("F", bound=Callable[..., Any])
T = TypeVar("T")

_DOTTED = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


def split_name(spec, *, what: str = "plug-in") -> tuple[str, str]:
    """``"package.module:attr"`` as (module, attr), both dotted Python names; nothing is imported.

    Raises:
        ConfigurationError: ``spec`` is not of that form.
    """
    if not isinstance(spec, str):
        raise ConfigurationError(f"{what}: expected a 'module:attr' string, got {type(spec).__name__}")
    module_name, sep, attr = spec.partition(":")
    if not sep or not _DOTTED.fullmatch(module_name) or not _DOTTED.fullmatch(attr):
        raise ConfigurationError(f"{what} {spec!r}: expected 'module:attr' (dotted Python names)")
    return module_name, attr


def load_attr(spec: str, *, what: str = "plug-in", error=ConfigurationError) -> Any:
    """Import the module of ``"package.module:attr"`` and return the attribute (attr may be dotted).

    Raises:
        ``error`` (a ConfigurationError by default): bad form, the module does not import, or the
            attribute is missing.
    """
    module_name, attr = split_name(spec, what=what)
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise error(f"{what} {spec!r}: cannot import module {module_name!r} ({exc})") from exc
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise error(f"{what} {spec!r}: module {module_name!r} has no attribute {attr!r}") from None
    return obj


def register_factory(registry: MutableMapping[str, F], name: str, factory: F, *, what: str,
                     error: type[Exception], overwrite: bool = False) -> None:
    """Add ``factory`` to ``registry`` as ``name`` (a non-empty name without ':'; a different factory under
    a taken name needs ``overwrite``).

    Raises:
        ``error``: naming ``what`` (``"estimator"``, ``"policy"``) and the problem.
    """
    if not isinstance(name, str) or not name or ":" in name:
        raise error(f"name: expected a non-empty {what} name without ':', got {name!r}")
    if not callable(factory):
        raise error(f"factory for {name!r}: expected a class or function, got {type(factory).__name__}")
    if name in registry and not overwrite and registry[name] is not factory:
        raise error(f"name: {what} {name!r} is already registered (pass overwrite=True to replace it)")
    registry[name] = factory


def entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    """The installed distributions' entry points of ``group``, by name."""
    return {ep.name: ep for ep in metadata.entry_points(group=group)}


def load_entry_point(ep: metadata.EntryPoint, *, what: str, error: type[Exception]) -> Any:
    """What entry point ``ep`` names, imported.

    Raises:
        ``error``: the entry point failed to load (its exception chained).
    """
    try:
        return ep.load()
    except Exception as exc:
        raise error(f"{what} {ep.name!r}: entry point {ep.value!r} of group {ep.group!r} failed to load: "
                    f"{exc}") from exc


def lookup_factory(name: str, registry: Mapping[str, F], eps: Mapping[str, metadata.EntryPoint], *, what: str,
                   error: type[Exception], check: Callable[[object, str], None],
                   local: Callable[[str], F | None] | None = None) -> F | None:
    """The factory behind ``name``, looked up in this order: ``registry``, the entry points ``eps``,
    ``local(name)`` (e.g. a trained policy folder; None: not one), a ``module:attr`` path. An entry point's
    or a path's object is checked with ``check(obj, name)``; None when ``name`` is none of these.

    Raises:
        ``error``: an entry point or module that does not load, or what ``check`` raises.
    """
    if name in registry:
        return registry[name]
    obj: Any
    if name in eps:
        obj = load_entry_point(eps[name], what=what, error=error)
    else:
        found = local(name) if local is not None else None
        if found is not None:
            return found
        if ":" not in name:
            return None
        obj = load_attr(name, what=what, error=error)
    check(obj, name)
    factory: F = obj
    return factory


def call_factory(factory: Callable[..., T], params: Mapping[str, Any], *, label: str,
                 error: type[Exception]) -> T:
    """``factory(**params)``; a keyword it does not take (or a missing one) raises ``error`` naming ``label``
    (e.g. ``"policy 'pace'"``) and the parameters given. Any other TypeError is a bug and propagates."""
    try:
        return factory(**params)
    except TypeError as exc:  # an unknown or missing keyword parameter
        if "argument" not in str(exc):
            raise
        raise error(f"{label}: bad parameters {sorted(params)}: {exc}") from None


def code_digest(h: Any, factory: object, ep: metadata.EntryPoint | None = None,
                files: tuple[str, ...] = ()) -> None:
    """Feed ``h`` (a hashlib object) what identifies a plug-in's code: the source file of the module that
    defines ``factory`` (editing a plug-in on disk changes it), any further ``files``, and the name and
    version of the distribution providing its entry point ``ep``."""
    module = sys.modules.get(getattr(factory, "__module__", "") or "", None) or inspect.getmodule(factory)
    for file in (getattr(module, "__file__", None), *files):
        if file and Path(file).is_file():
            h.update(Path(file).read_bytes())
    if ep is not None and ep.dist is not None:
        h.update(f"{ep.dist.name}=={ep.dist.version}".encode())

