"""Provenance: the versions of Python, the platform and the libraries that produced a result.

One place gathers them (from the installed distributions' metadata, each looked up once per process) for
every manifest and metadata file pace-twin writes: benchmark reports, policy training and evaluation,
estimator tuning and training, rendered episodes. Keys are distribution names (``pace-twin``,
``stable-baselines3``, ``opencv-python-headless``); a library that is not installed is recorded as None.
"""

from __future__ import annotations

import functools
import platform
import sys
from importlib import metadata

__all__ = ["KEY_LIBRARIES", "library_version", "library_versions"]

#: Libraries whose versions every benchmark manifest records.
KEY_LIBRARIES = ("pace-twin", "numpy", "numba", "scipy", "torch", "mujoco", "mink", "ruckig", "gymnasium",
                 "stable-baselines3", "optuna", "ray", "matplotlib", "opencv-python-headless")


@functools.cache
def library_version(name: str) -> str | None:
    """The installed version of distribution ``name``, or None when it is not installed."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def library_versions(names: tuple[str, ...] = KEY_LIBRARIES) -> dict[str, str | None]:
    """``{"python", "platform", name: version or None for each of names}`` (default :data:`KEY_LIBRARIES`)."""
    out: dict[str, str | None] = {"python": sys.version.split()[0], "platform": platform.platform()}
    out.update((name, library_version(name)) for name in names)
    return out
