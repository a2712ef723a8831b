"""Output files that appear whole or not at all: write to a temporary file beside the target, rename.

A command that fails leaves no half-written output behind, and a reader never sees a partial file.
Several files that belong together (a dataset, a report and its tables) are staged in a temporary folder
inside the destination and moved into place together (:func:`staged_folder`); folders a failed write
created are removed again when they are empty. Writes never follow a directory symlink out of their
destination (:func:`inside`).

A staging folder is named ``.staging-<host>-<pid>-<random>``. One left behind by a killed run (SIGKILL,
power loss) is removed by the next :func:`staged_folder` into the same destination when it is provably
stale (:func:`stale_stage`): its host is this host and its process is no longer alive, or (another
host's, or an unnamed one of an older version) nothing in it changed for :data:`STALE_STAGE_AGE_S`.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import socket
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

from pace_twin.exceptions import ConfigurationError

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "check_output_folder", "inside",
           "output_folder", "staged_folder", "stale_stage", "STALE_STAGE_AGE_S"]

#: A staging folder that does not name a process of this host is stale once nothing in it changed for
#: this long (s): a stage lives while its files are written, seconds to minutes, never a day.
STALE_STAGE_AGE_S = 24 * 3600.0
_STAGE = re.compile(r"\.staging-(?P<host>.+)-(?P<pid>\d+)-[a-z0-9_]+")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s folder; on success it is renamed to ``path``.

    ``suffix`` (default: ``path``'s own) keeps writers that infer the format from the name happy. On an
    exception the temporary file is removed and ``path`` is left as it was. The file gets the
    permissions an ordinary ``open()`` would give (not ``mkstemp``'s 0600).
    """
    path = Path(path)
    with output_folder(path.parent):
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix if suffix is None else suffix,
                                       dir=path.parent)
        except OSError as exc:  # name the file the caller asked for, not the temporary one
            raise type(exc)(exc.errno, exc.strerror, str(path)) from None
        os.close(fd)
        staged = Path(tmp)
        try:
            yield staged
            os.chmod(staged, 0o666 & ~_umask())
            os.replace(staged, path)
        finally:
            staged.unlink(missing_ok=True)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file in the same folder, then rename."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def check_output_folder(folder: str | os.PathLike, option: str = "--out") -> Path:
    """Check, before any work, that ``folder`` is or can become a writable folder.

    Raises:
        ConfigurationError: naming ``option`` and the path: it (or a parent) is a file, or the nearest
            existing folder is not writable.
    """
    folder = Path(folder)
    for candidate in (folder, *folder.parents):
        if candidate.exists():
            if not candidate.is_dir():
                raise ConfigurationError(f"{option} {folder}: {candidate} exists and is not a folder")
            if not os.access(candidate, os.W_OK | os.X_OK):
                raise ConfigurationError(f"{option} {folder}: {candidate} is not writable")
            break
    return folder


@contextlib.contextmanager
def output_folder(folder: str | os.PathLike) -> Iterator[Path]:
    """Create ``folder`` (and its missing parents) for the block; if the block fails, remove the folders
    it created that are still empty, so a failed command leaves no empty output folders behind.

    Raises:
        ConfigurationError: ``folder`` (or a parent) exists and is not a folder.
    """
    folder = Path(folder)
    created = []
    for candidate in (folder, *folder.parents):
        if candidate.exists() or candidate.is_symlink():
            if not candidate.is_dir():
                raise ConfigurationError(f"{candidate}: exists and is not a folder")
            break
        created.append(candidate)
    folder.mkdir(parents=True, exist_ok=True)
    try:
        yield folder
    except BaseException:
        for made in created:  # deepest first
            try:
                made.rmdir()
            except OSError:  # not empty (or gone): keep it
                break
        raise


def inside(root: str | os.PathLike, relative: str | os.PathLike, *, what: str = "path") -> Path:
    """``root / relative``, checked to stay inside ``root`` once symlinks are resolved.

    Raises:
        ConfigurationError: ``relative`` is absolute, climbs out with ``..``, or passes through a
            symlink that leads out of ``root``.
    """
    root = Path(root)
    path = root / relative
    real_root = root.resolve()
    real = path.resolve()
    if Path(relative).is_absolute() or (real != real_root and real_root not in real.parents):
        raise ConfigurationError(f"{what} {str(relative)!r}: leads outside {root} (to {real})")
    return path


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9.]", "_", socket.gethostname()) or "host"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    except OverflowError:  # not a pid this system can have
        return False
    return True


def _last_change(folder: Path) -> float:
    times = [folder.lstat().st_mtime]
    for p in folder.rglob("*"):
        with contextlib.suppress(OSError):
            times.append(p.lstat().st_mtime)
    return max(times)


def stale_stage(folder: str | os.PathLike, now: float | None = None) -> bool:
    """Whether ``folder`` is a staging folder (``.staging-*``) that no running write still uses.

    Stale: named with this host and a pid that is not alive; or, named for another host (or without a
    host and pid, as older versions named them), nothing in it changed for :data:`STALE_STAGE_AGE_S`.
    A folder named with a live pid of this host is never stale (if the pid was reused meanwhile, the
    folder waits until that process ends: the safe side).
    """
    folder = Path(folder)
    if not folder.name.startswith(".staging-") or folder.is_symlink() or not folder.is_dir():
        return False
    match = _STAGE.fullmatch(folder.name)
    if match and match["host"] == _host():
        return not _alive(int(match["pid"]))
    try:
        return (time.time() if now is None else now) - _last_change(folder) > STALE_STAGE_AGE_S
    except OSError:  # gone meanwhile
        return False


def _remove_stale_stages(destination: Path) -> None:
    with contextlib.suppress(OSError):
        for candidate in destination.glob(".staging-*"):
            if stale_stage(candidate):
                shutil.rmtree(candidate, ignore_errors=True)


@contextlib.contextmanager
def staged_folder(destination: str | os.PathLike, *, replace: Iterable[str] = (),
                  last: Iterable[str] = ()) -> Iterator[Path]:
    """Stage a multi-file write: yield a temporary folder inside ``destination``; when the block succeeds,
    move every file written there to the same relative path under ``destination``, the ``last`` ones
    (e.g. a manifest, a report: the files that claim the others) after all others. The sub-folders named
    in ``replace`` are replaced as a whole: files of the destination's copy that the stage does not hold
    are removed (before the ``last`` files move in). If the block fails, the
    stage is deleted and ``destination`` is as it was (folders it created while empty are removed too).
Stale staging folders of killed runs in ``destination`` are removed first (:func:`stale_stage`).

    Raises:
        ConfigurationError: a file would land outside ``destination`` (through a directory symlink).
    """
    destination = Path(destination)
    last = tuple(last)
    with output_folder(destination):
        _remove_stale_stages(destination)
        try:
            stage = Path(tempfile.mkdtemp(prefix=f".staging-{_host()}-{os.getpid()}-", dir=destination))
        except OSError as exc:  # name the destination, not the temporary folder
            raise type(exc)(exc.errno, f"{exc.strerror} (cannot write in this folder)", str(destination)) from None
        try:
            yield stage
            files = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file() and not p.is_symlink())
            targets = [(stage / rel, inside(destination, rel, what="output file")) for rel in files]
            for src, dst in targets:  # everything but the files that claim the others
                if str(src.relative_to(stage)) not in last:
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(src, dst)
            keep = {str(rel) for rel in files}
            for sub in replace:  # then the stale files of the replaced folders go
                old = destination / sub
                if old.is_dir() and not old.is_symlink():
                    for p in sorted(old.rglob("*")):
                        if (p.is_file() or p.is_symlink()) and str(p.relative_to(destination)) not in keep:
                            p.unlink()
            for src, dst in targets:  # and the claiming files (a manifest, a report) come last
                if str(src.relative_to(stage)) in last:
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(src, dst)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
