"""On-disk cache of phase streams, shared by training, the benchmark suites and tuning.

A phase stream is what :func:`pace_twin.estimators.estimate_phases` returns for one stream of samples:
the estimator's phases from ``start()``. For the built-in DTW estimators it is a pure function of

- the estimator: its class, registry name and parameters;
- what it was prepared with: the reference, the training trajectories and ``dt`` (the data);
- the code: the pace-twin version, a digest of the modules that compute phases (``pace_twin/dtw``,
  the estimator base and built-ins, :func:`estimate_phases` and this module), the Python, numpy and numba
  versions and the machine's architecture;
- the stream itself (its float64 samples and shape),

and the cache keys it by exactly these (:func:`estimator_fingerprint`, then a digest of the stream), so
any change of estimator, parameters, data or code is a miss. The parameters are the estimator's
``params`` together with the attributes its computation reads (``gamma``, ``window``, ``metric``, ``k``,
``temperature``, the metric object), so an attribute changed after construction is a miss too. Plug-in
estimators are never cached (their code cannot be fingerprinted).

Each entry is one file: an 8-byte magic, a 16-byte checksum (BLAKE2b of the entry's name and the
payload) and the float64 phases. It is written to a temporary file beside its name and renamed into
place (:func:`pace_twin.files.atomic_write_bytes`), so concurrent workers can share the folder and a
reader never sees a partial entry; an entry that is missing, truncated, altered or unreadable is a miss
(recomputed and rewritten), never an error or wrong phases.

Folder: ``$PACE_TWIN_CACHE`` if set (``off``, ``0`` or an empty value disable the cache), else the user
cache folder (``$XDG_CACHE_HOME/pace-twin``, ``~/.cache/pace-twin``; ``~/Library/Caches/pace-twin`` on
macOS, ``%LOCALAPPDATA%\\pace-twin`` on Windows), never inside the installed package. Deleting the
folder is always safe.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["cache_dir", "estimator_fingerprint", "cached_phases", "store_phases"]

#: Environment variable naming the cache folder (``off`` / ``0`` / empty: no cache).
CACHE_ENV = "PACE_TWIN_CACHE"
_DISABLED = ("", "0", "off", "none", "false")
#: First bytes of every entry (the format's version: a new format is a new magic, old entries are misses).
MAGIC = b"PTPHASE1"
_CHECKSUM = 16
_HEADER = len(MAGIC) + _CHECKSUM
#: Attributes of an estimator that its phases depend on besides ``params`` (read if present).
_COMPUTATION_ATTRS = ("gamma", "window", "metric", "k", "temperature", "_metric")


def cache_dir() -> Path | None:
    """The phase-stream cache folder, or None when disabled by ``$PACE_TWIN_CACHE``."""
    value = os.environ.get(CACHE_ENV)
    if value is not None:
        return None if value.strip().lower() in _DISABLED else Path(value).expanduser() / "phases"
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "pace-twin" / "phases"


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """Digest of what computes phases: pace-twin's version, the phase-computing modules' sources (a
    development edit invalidates the cache without a version bump), the Python, numpy and numba versions
    and the machine's architecture."""
    import platform
    from importlib.metadata import version

    import pace_twin

    root = Path(pace_twin.__file__).parent
    # numba's version from its metadata: importing numba (0.4 s) is not needed to read the cache
    h = hashlib.sha256(f"{pace_twin.__version__}|python {platform.python_version()}|{platform.machine()}|"
                       f"numpy {np.__version__}|numba {version('numba')}".encode())
    for path in [*sorted((root / "dtw").glob("*.py")),
                 *(root / "estimators" / name for name in ("base.py", "builtin.py", "evaluation.py", "phase_cache.py"))]:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _cacheable(estimator: object) -> bool:
    from pace_twin.estimators.builtin import MultiReferenceEstimator, OnlineDTWEstimator

    return type(estimator).__module__ == "pace_twin.estimators.builtin" and isinstance(
        estimator, (OnlineDTWEstimator, MultiReferenceEstimator)) and getattr(estimator, "reference", None) is not None


def _update_array(h: Any, a: np.ndarray) -> None:
    a = np.ascontiguousarray(a, dtype=np.float64)
    h.update(repr(a.shape).encode())
    h.update(a.tobytes())


def _parameters(estimator: Any) -> str:
    """The estimator's parameters as the key sees them: ``params`` and the attributes its phases read."""
    attrs = {name: repr(getattr(estimator, name)) for name in _COMPUTATION_ATTRS if hasattr(estimator, name)}
    return json.dumps({"params": estimator.params, "attributes": attrs}, sort_keys=True, default=repr)


def estimator_fingerprint(estimator: Any) -> str | None:
    """32 hex digits naming a prepared built-in DTW estimator's phases (class, name, parameters, reference,
    training trajectories, dt, :func:`code_version`); None for an estimator that is not cached."""
    if not _cacheable(estimator):
        return None
    # memoised on the estimator: the token holds the very objects it was prepared with (compared by
    # identity, so a new prepare() is always a new token) and the parameters as they are now
    params = _parameters(estimator)
    memo = estimator.__dict__.get("_phase_fingerprint")
    if memo is not None and memo[0] is estimator.reference and memo[1] is estimator.training and \
            memo[2] == (estimator.dt, params, code_version()):
        memoised: str = memo[3]
        return memoised
    fingerprint = _fingerprint(estimator, params)
    estimator.__dict__["_phase_fingerprint"] = (estimator.reference, estimator.training,
                                                (estimator.dt, params, code_version()), fingerprint)
    return fingerprint


def _fingerprint(estimator: Any, params: str) -> str:
    h = hashlib.sha256()
    cls = type(estimator)
    h.update(f"{cls.__module__}.{cls.__qualname__}|{estimator.name}|{code_version()}|dt {estimator.dt!r}|".encode())
    h.update(params.encode())
    _update_array(h, estimator.reference)
    h.update(f"|{len(estimator.training)}|".encode())
    for t in estimator.training:
        _update_array(h, t)
    return h.hexdigest()[:32]


def _entry(fingerprint: str, stream: np.ndarray) -> tuple[str, str] | None:
    """``(path, name)`` of ``stream``'s entry: ``<folder>/<fingerprint>/<stream digest>.f64`` and its name
    ``<fingerprint>/<stream digest>`` (what the checksum covers); None when the cache is disabled."""
    folder = _folder()
    if folder is None:
        return None
    h = hashlib.blake2b(digest_size=16)
    _update_array(h, stream)
    name = f"{fingerprint}/{h.hexdigest()}"
    return f"{folder}/{name}.f64", name


def _folder() -> str | None:
    folder = cache_dir()
    return None if folder is None else str(folder)


def _checksum(name: str, payload: bytes) -> bytes:
    """BLAKE2b of the entry's name (fingerprint and stream digest) and its payload: an entry copied under
    another name, or with any byte changed, fails it."""
    h = hashlib.blake2b(f"{name}|".encode(), digest_size=_CHECKSUM)
    h.update(payload)
    return h.digest()


def cached_phases(fingerprint: str, stream: np.ndarray) -> np.ndarray | None:
    """The stored phases (m,) of ``stream`` (m, d) under ``fingerprint``, or None: a miss, or an entry that
    is unreadable, has the wrong size, magic or checksum, or holds values that are not phases."""
    entry = _entry(fingerprint, stream)
    if entry is None:
        return None
    path, name = entry
    m = stream.shape[0]
    try:
        with open(path, "rb") as f:
            raw = f.read(_HEADER + 8 * m + 1)  # one byte more than an entry: a longer file is caught too
    except OSError:
        return None
    if len(raw) != _HEADER + 8 * m or raw[:len(MAGIC)] != MAGIC:
        return None
    payload = raw[_HEADER:]
    if raw[len(MAGIC):_HEADER] != _checksum(name, payload):
        return None
    phases = np.frombuffer(payload, dtype=np.float64).copy()
    if m and not (phases.min() >= 0.0 and phases.max() <= 1.0):  # (a NaN fails both comparisons)
        return None
    return phases


def store_phases(fingerprint: str, stream: np.ndarray, phases: np.ndarray) -> None:
    """Store the phases (m,) of ``stream`` (m, d), atomically (staged beside the entry, then renamed). A
    folder that cannot be written is reported once per process (a warning naming it and
    ``$PACE_TWIN_CACHE``) and otherwise skipped: the phases are still returned, only not kept."""
    global _WARNED
    from pace_twin.exceptions import ConfigurationError
    from pace_twin.files import atomic_write_bytes

    entry = _entry(fingerprint, stream)
    if entry is None:
        return
    path, name = entry
    payload = np.ascontiguousarray(phases, dtype=np.float64).tobytes()
    try:
        atomic_write_bytes(path, MAGIC + _checksum(name, payload) + payload)
    except (OSError, ConfigurationError) as exc:  # (ConfigurationError: a parent is not a folder)
        if not _WARNED:
            _WARNED = True
            warnings.warn(f"phase-stream cache {_folder()}: not writable "
                          f"({getattr(exc, 'strerror', None) or exc}); "
                          f"phases are recomputed (set {CACHE_ENV} to another folder, or to 'off')", stacklevel=2)


_WARNED = False
