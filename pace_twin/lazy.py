"""Lazy package exports (PEP 562): a package names what its submodules define, and a name's module is
imported on first use, so importing the package stays cheap (no ``mujoco``, ``numba`` or ``torch`` until
they are needed)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, MutableMapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(package: str, table: Mapping[str, str], namespace: MutableMapping[str, Any]
                 ) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package`` that imports ``table[name]`` (a submodule name, relative
    to ``package``, or a full ``pace_twin.`` module path) on first use of ``name`` and keeps the value in
    ``namespace`` (the package's ``globals()``), so later look-ups are plain attribute reads."""

    def __getattr__(name: str) -> Any:
        module = table.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        path = module if module.startswith("pace_twin.") else f"{package}.{module}"
        value = getattr(importlib.import_module(path), name)
        namespace[name] = value
        return value

    return __getattr__
