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

Layout: one folder per fingerprint, ``<folder>/<fingerprint>/``, holding

- one pack, ``streams.pack``, with every stream of that fingerprint a process has packed: an 8-byte magic
  (``PTPACK02``), a 16-byte checksum (BLAKE2b of the pack's name ``<fingerprint>/streams.pack`` and the
  body), then the body: the entry count, per entry its stream digest and length, the recipe count, per
  recipe its digest and its stream's digest, then all the float64 phases. A process reads it once, on its
  first look-up under that fingerprint (one file read and one checksum, not one per stream), and serves
  every look-up it holds from memory. The recipes (:func:`recipe_digest`: what a caller that makes its
  streams, such as ``PaceAssembly-v0`` stretching a demonstration, knows before making one) let such a
  caller find the phases without making the stream;
- loose entries, ``<stream digest>.f64``, one per stream computed since the last packing: an 8-byte magic,
  a 16-byte checksum (BLAKE2b of the entry's name ``<fingerprint>/<stream digest>`` and the payload) and
  the float64 phases.

A computed stream is written as a loose entry at once (so a killed process loses nothing), and at exit
(:func:`flush`, run by ``atexit``) each process that computed or read loose entries merges them into the
pack: it lists the loose entries, reads them, then reads the pack, writes the union and only then deletes
the loose entries the new pack holds, so packers running at the same time lose no entry (whoever renames
last read a pack or loose entries that hold the other's). Every file is written to a temporary file
beside its name and renamed into place (:func:`pace_twin.files.atomic_write_bytes`), so concurrent
workers can share the folder and a reader never sees a partial file; a pack or entry that is missing,
truncated, altered, misplaced or unreadable, or holds values that are not phases, is a miss (recomputed
and rewritten), never an error or wrong phases. A damaged pack is replaced whole by the next packing.

Folder: ``$PACE_TWIN_CACHE`` if set (``off``, ``0`` or an empty value disable the cache), else the user
cache folder (``$XDG_CACHE_HOME/pace-twin``, ``~/.cache/pace-twin``; ``~/Library/Caches/pace-twin`` on
macOS, ``%LOCALAPPDATA%\\pace-twin`` on Windows), never inside the installed package. Deleting the
folder is always safe.
"""

from __future__ import annotations

import atexit
import copy
import functools
import hashlib
import json
import os
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["cache_dir", "estimator_fingerprint", "cached_phases", "store_phases", "recipe_digest", "cached_recipe",
           "store_recipe", "flush"]

#: Environment variable naming the cache folder (``off`` / ``0`` / empty: no cache).
CACHE_ENV = "PACE_TWIN_CACHE"
_DISABLED = ("", "0", "off", "none", "false")
#: First bytes of every loose entry (the format's version: a new format is a new magic, old entries are misses).
MAGIC = b"PTPHASE1"
#: First bytes of every pack.
PACK_MAGIC = b"PTPACK02"
#: The pack's file name inside a fingerprint's folder.
PACK_NAME = "streams.pack"
_CHECKSUM = 16
_HEADER = len(MAGIC) + _CHECKSUM
_DIGEST = 16
#: One index record of a pack: the stream digest and the number of phases.
_INDEX = np.dtype([("digest", f"V{_DIGEST}"), ("length", "<u8")])  # (V, not S: S drops trailing zero bytes)
#: One recipe record of a pack: the recipe digest and the digest of the stream it makes.
_RECIPES = np.dtype([("recipe", f"V{_DIGEST}"), ("digest", f"V{_DIGEST}")])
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
    h.update(a)  # (its C-ordered bytes, as a.tobytes(), without the copy)


def _attributes(estimator: Any) -> tuple[Any, ...]:
    """The attributes its phases read, as values with their types (compared to the memo by equality)."""
    return tuple((name, type(value), value) for name in _COMPUTATION_ATTRS
                 if (value := getattr(estimator, name, _ABSENT)) is not _ABSENT)


_ABSENT = object()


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
    # identity, so a new prepare() is always a new token), dt, a copy of ``params`` and the attributes the
    # phases read (compared by type and value: an attribute or parameter changed since is a new key)
    memo = estimator.__dict__.get("_phase_fingerprint")
    if memo is not None and memo[0] is estimator.reference and memo[1] is estimator.training and \
            memo[2] == (estimator.dt, code_version(), _attributes(estimator)) and memo[3] == estimator.params:
        memoised: str = memo[4]
        return memoised
    fingerprint = _fingerprint(estimator, _parameters(estimator))
    estimator.__dict__["_phase_fingerprint"] = (estimator.reference, estimator.training,
                                                (estimator.dt, code_version(), _attributes(estimator)),
                                                copy.deepcopy(estimator.params), fingerprint)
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


def _stream_digest(stream: np.ndarray) -> bytes:
    """16 bytes naming a stream: BLAKE2b of its shape and float64 samples."""
    h = hashlib.blake2b(digest_size=_DIGEST)
    _update_array(h, stream)
    return h.digest()


_FOLDERS: dict[tuple[str | None, ...], str | None] = {}


def _folder() -> str | None:
    """:func:`cache_dir` as a string, memoised on the environment variables it reads (a look-up asks for
    it every time: building the path cost more than the rest of a hit)."""
    env = os.environ
    value = env.get(CACHE_ENV)
    key = (value,) if value is not None else (None, env.get("XDG_CACHE_HOME"), env.get("LOCALAPPDATA"),
                                               env.get("HOME"), env.get("USERPROFILE"))
    try:
        return _FOLDERS[key]
    except KeyError:
        folder = cache_dir()
        _FOLDERS[key] = found = None if folder is None else str(folder)
        return found


def _checksum(name: str, payload: bytes | memoryview) -> bytes:
    """BLAKE2b of the file's name (fingerprint and stream digest, or the pack's) and its payload: a file
    copied under another name, or with any byte changed, fails it."""
    h = hashlib.blake2b(f"{name}|".encode(), digest_size=_CHECKSUM)
    h.update(payload)
    return h.digest()


class _Pack:
    """A fingerprint's pack as this process read it, and the entries it adds at exit.

    ``entries``: stream digest -> (offset in ``payload`` in float64 units, length); ``signature``: the
    file's (size, mtime, inode) when read (None: no pack, or a damaged one); ``pending``: stream digest ->
    phases this process computed or read from loose entries, merged into the pack by :func:`flush`."""

    def __init__(self, folder: str, fingerprint: str):
        self.folder, self.fingerprint = folder, fingerprint
        self.path = f"{folder}/{fingerprint}/{PACK_NAME}"
        self.entries: dict[bytes, tuple[int, int]] = {}
        self.payload = np.empty(0)
        self.signature: tuple[int, int, int] | None = None
        self.pending: dict[bytes, np.ndarray] = {}
        self.recipes: dict[bytes, bytes] = {}
        self.pending_recipes: dict[bytes, bytes] = {}
        self.reload()

    def reload(self) -> None:
        """Read the pack from disk; a missing, unreadable or damaged one holds nothing."""
        self.entries, self.payload, self.signature, self.recipes = {}, np.empty(0), None, {}
        try:
            with open(self.path, "rb") as f:
                stat = os.fstat(f.fileno())
                raw = f.read()
        except OSError:
            return
        parsed = _parse_pack(raw, f"{self.fingerprint}/{PACK_NAME}")
        if parsed is not None:
            self.entries, self.recipes, self.payload = parsed
            self.signature = (stat.st_size, stat.st_mtime_ns, stat.st_ino)

    def changed(self) -> bool:
        """Whether the file on disk is not the one read (another process packed since)."""
        try:
            stat = os.stat(self.path)
        except OSError:
            return self.signature is not None
        return (stat.st_size, stat.st_mtime_ns, stat.st_ino) != self.signature

    def get(self, digest: bytes, m: int) -> np.ndarray | None:
        hit = self.entries.get(digest)
        if hit is None or hit[1] != m:
            return None
        offset, length = hit
        return self.payload[offset:offset + length].copy()


def _parse_pack(raw: bytes, name: str
                ) -> tuple[dict[bytes, tuple[int, int]], dict[bytes, bytes], np.ndarray] | None:
    """A pack's index, recipes and phases, or None when it is damaged in any way (magic, checksum, sizes,
    values)."""
    head = len(PACK_MAGIC) + _CHECKSUM
    if len(raw) < head + 16 or raw[:len(PACK_MAGIC)] != PACK_MAGIC:
        return None
    body = memoryview(raw)[head:]
    if raw[len(PACK_MAGIC):head] != _checksum(name, body):
        return None
    count = int.from_bytes(body[:8], "little")
    index_end = 8 + count * _INDEX.itemsize
    if index_end + 8 > len(body):
        return None
    n_recipes = int.from_bytes(body[index_end:index_end + 8], "little")
    recipes_end = index_end + 8 + n_recipes * _RECIPES.itemsize
    if recipes_end > len(body) or (len(body) - recipes_end) % 8:
        return None
    index = np.frombuffer(body, dtype=_INDEX, count=count, offset=8)
    recipes = np.frombuffer(body, dtype=_RECIPES, count=n_recipes, offset=index_end + 8)
    lengths = index["length"].astype(np.int64)
    payload = np.frombuffer(body, dtype=np.float64, offset=recipes_end)
    if int(lengths.sum()) != payload.size or (payload.size and not (payload.min() >= 0.0 and payload.max() <= 1.0)):
        return None  # (a NaN fails both comparisons)
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).tolist() if count else []
    entries = dict(zip(index["digest"].tolist(), zip(offsets, lengths.tolist())))
    return entries, dict(zip(recipes["recipe"].tolist(), recipes["digest"].tolist())), payload


def _pack_bytes(name: str, entries: dict[bytes, np.ndarray], recipes: dict[bytes, bytes] | None = None) -> bytes:
    """The pack file holding ``entries`` (stream digest -> phases), in digest order, and those of the
    ``recipes`` (recipe digest -> stream digest) whose stream it holds."""
    digests = sorted(entries)
    index = np.empty(len(digests), dtype=_INDEX)
    index["digest"] = digests
    index["length"] = [len(entries[d]) for d in digests]
    kept = sorted((r, d) for r, d in (recipes or {}).items() if d in entries)
    table = np.empty(len(kept), dtype=_RECIPES)
    table["recipe"] = [r for r, _ in kept]
    table["digest"] = [d for _, d in kept]
    payload = np.concatenate([np.empty(0), *(entries[d] for d in digests)]).astype(np.float64).tobytes()
    body = len(digests).to_bytes(8, "little") + index.tobytes() + len(kept).to_bytes(8, "little") + \
        table.tobytes() + payload
    return PACK_MAGIC + _checksum(name, body) + body


_PACKS: dict[tuple[str, str], _Pack] = {}


def _pack(folder: str, fingerprint: str) -> _Pack:
    pack = _PACKS.get((folder, fingerprint))
    if pack is None:
        pack = _PACKS[(folder, fingerprint)] = _Pack(folder, fingerprint)
    return pack


def _read_entry(path: str, name: str, m: int) -> np.ndarray | None:
    """A loose entry's phases (m,), or None: missing, unreadable, wrong size, magic or checksum, or values
    that are not phases."""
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


def cached_phases(fingerprint: str, stream: np.ndarray) -> np.ndarray | None:
    """The stored phases (m,) of ``stream`` (m, d) under ``fingerprint``, or None: a miss, or an entry that
    is unreadable, has the wrong size, magic or checksum, or holds values that are not phases.

    Looked up in the fingerprint's pack (read once per process), then, if the pack on disk changed since,
    in the new one, then in the loose entries."""
    folder = _folder()
    if folder is None:
        return None
    digest = _stream_digest(stream)
    m = stream.shape[0]
    pack = _pack(folder, fingerprint)
    phases = pack.get(digest, m)
    if phases is not None:
        return phases
    if pack.changed():
        pack.reload()
        phases = pack.get(digest, m)
        if phases is not None:
            return phases
    hexdigest = digest.hex()
    phases = _read_entry(f"{folder}/{fingerprint}/{hexdigest}.f64", f"{fingerprint}/{hexdigest}", m)
    if phases is not None:
        pack.pending[digest] = phases
    return phases


def recipe_digest(*parts: str | int | bytes | np.ndarray) -> bytes:
    """16 bytes naming how a stream is made: BLAKE2b of ``parts`` (strings, integers, bytes such as another
    recipe digest, arrays by shape and samples). The caller names everything the stream depends on, the
    code that makes it included."""
    h = hashlib.blake2b(b"recipe|", digest_size=_DIGEST)
    for part in parts:
        if isinstance(part, np.ndarray):
            h.update(b"array:")
            _update_array(h, part)
        elif isinstance(part, bytes):
            h.update(b"bytes:%d:" % len(part) + part)
        elif isinstance(part, (str, int)) and not isinstance(part, bool):
            h.update(f"{type(part).__name__}:{len(str(part))}:{part}|".encode())
        else:
            raise TypeError(f"recipe_digest: expected str, int, bytes or an array, got {type(part).__name__}")
    return h.digest()


def cached_recipe(fingerprint: str, recipe: bytes) -> np.ndarray | None:
    """The stored phases of the stream that ``recipe`` (:func:`recipe_digest`) makes, from the fingerprint's
    pack, or None (then make the stream, look it up or compute it, and :func:`store_recipe`)."""
    folder = _folder()
    if folder is None:
        return None
    pack = _pack(folder, fingerprint)
    digest = pack.recipes.get(recipe)
    if digest is None and pack.changed():
        pack.reload()
        digest = pack.recipes.get(recipe)
    hit = None if digest is None else pack.entries.get(digest)
    if hit is None:
        return None
    offset, length = hit
    return pack.payload[offset:offset + length].copy()


def store_recipe(fingerprint: str, recipe: bytes, stream: np.ndarray) -> None:
    """Record that ``recipe`` makes ``stream`` (whose phases are stored): kept in the pack at exit."""
    folder = _folder()
    if folder is not None:
        _pack(folder, fingerprint).pending_recipes[recipe] = _stream_digest(stream)


def store_phases(fingerprint: str, stream: np.ndarray, phases: np.ndarray) -> None:
    """Store the phases (m,) of ``stream`` (m, d) as a loose entry, atomically (staged beside the entry,
    then renamed), and keep them for this process's packing at exit. A folder that cannot be written is
    reported once per process (a warning naming it and ``$PACE_TWIN_CACHE``) and otherwise skipped: the
    phases are still returned, only not kept."""
    from pace_twin.exceptions import ConfigurationError
    from pace_twin.files import atomic_write_bytes

    folder = _folder()
    if folder is None:
        return
    digest = _stream_digest(stream)
    name = f"{fingerprint}/{digest.hex()}"
    payload = np.ascontiguousarray(phases, dtype=np.float64)
    try:
        atomic_write_bytes(f"{folder}/{name}.f64", MAGIC + _checksum(name, payload.tobytes()) + payload.tobytes())
    except (OSError, ConfigurationError) as exc:  # (ConfigurationError: a parent is not a folder)
        _warn_unwritable(exc)
        return
    _pack(folder, fingerprint).pending[digest] = payload.copy()


def _warn_unwritable(exc: Exception) -> None:
    global _WARNED
    if not _WARNED:
        _WARNED = True
        warnings.warn(f"phase-stream cache {_folder()}: not writable "
                      f"({getattr(exc, 'strerror', None) or exc}); "
                      f"phases are recomputed (set {CACHE_ENV} to another folder, or to 'off')", stacklevel=3)


def flush() -> None:
    """Merge the loose entries this process computed or read into their fingerprints' packs (run at exit).

    Per fingerprint: list the loose entries, read those this process does not hold, read the pack, write
    the union (atomically), then delete the loose entries it holds. Never raises: a folder that cannot be
    written keeps its loose entries (still hits, one file each)."""
    from pace_twin.exceptions import ConfigurationError
    from pace_twin.files import atomic_write_bytes

    for pack in list(_PACKS.values()):
        if not pack.pending and pack.pending_recipes.keys() <= pack.recipes.keys():
            continue
        where = f"{pack.folder}/{pack.fingerprint}"
        try:
            names = [n for n in os.listdir(where) if n.endswith(".f64") and len(n) == 2 * _DIGEST + 4]
        except OSError:
            continue  # the folder is gone: nothing to merge into
        merged = dict(pack.pending)
        for n in names:
            try:
                digest = bytes.fromhex(n[:-4])
            except ValueError:
                continue
            if digest not in merged:
                raw = _read_any_entry(f"{where}/{n}", f"{pack.fingerprint}/{n[:-4]}")
                if raw is not None:
                    merged[digest] = raw
        pack.reload()  # after the listing: a packer that deleted loose entries wrote them into this pack first
        for digest, (offset, length) in pack.entries.items():
            merged.setdefault(digest, pack.payload[offset:offset + length])
        recipes = {**pack.recipes, **pack.pending_recipes}
        try:
            atomic_write_bytes(pack.path, _pack_bytes(f"{pack.fingerprint}/{PACK_NAME}", merged, recipes))
        except (OSError, ConfigurationError):
            continue
        for n in names:
            if bytes.fromhex(n[:-4]) in merged:
                try:
                    os.unlink(f"{where}/{n}")
                except OSError:
                    pass
        pack.pending, pack.pending_recipes = {}, {}
        pack.reload()


def _read_any_entry(path: str, name: str) -> np.ndarray | None:
    """A loose entry's phases whatever its length (for packing), or None when it is damaged."""
    try:
        size = os.path.getsize(path)
    except OSError:
        return None
    if size < _HEADER or (size - _HEADER) % 8:
        return None
    return _read_entry(path, name, (size - _HEADER) // 8)


_WARNED = False
atexit.register(flush)
