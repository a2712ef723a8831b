"""``module:attr`` names of plug-ins (estimators, cell functions): checked, then imported.

A name is checked for its form (dotted Python identifiers on both sides of one colon) before anything is
imported, and what it names is returned without being called: callers check the object (a class with the
right methods, a Python function) before they call it.
"""

from __future__ import annotations

import importlib
import re
from typing import Any

from pace_twin.exceptions import ConfigurationError

__all__ = ["split_name", "load_attr"]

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
