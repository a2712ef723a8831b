"""Trajectory files (CSV ``t,x,y,z[,phase]``, NPZ, Xsens MVNX) and dataset directories with a manifest.

A dataset directory holds one CSV per trajectory, ``<action>/<split>/sSS_tTT.csv`` (and, for one that
carries the motion before the sensor's errors, ``sSS_tTT.clean.csv``), and ``manifest.json``
(format, version, units, dt, provenance, and per action and split the files with subject, trial, length
and metadata). Floats are written as the shortest text that reads back to the same float, so a dataset
saved and loaded again is equal, and the same dataset always gives the same bytes.

Recorded data are resampled to the dataset's ``dt`` by linear interpolation on their own time base: the
grid starts at the first sample and runs while it stays within the recording. A dataset is written to a
staging folder inside the target and moved into place, the manifest last, so a failed write leaves the
target as it was.

Imported recordings must respect :class:`ImportLimits` (duration, sample count, gaps) and look like a
hand in metres and seconds (speed and distance from the origin): a recording that breaks a bound is
refused with the bound named and, for units, the likely unit suggested; ``units`` given explicitly
skips the unit check.
"""

from __future__ import annotations

import functools
import io
import json
import os
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pace_twin.data.mvnx import read_mvnx
from pace_twin.data.recording import IMPORT_LIMITS, UNITS, ImportLimits, check_dt, recorded_trajectory, resample
from pace_twin.data.trajectory import STORED_SPLITS, Dataset, Trajectory
from pace_twin.exceptions import ConfigurationError, DataError
from pace_twin.files import atomic_write_bytes, atomic_write_text, inside, staged_folder
from pace_twin.tasks.chair_assembly import check_action

__all__ = [
    "UNITS",
    "TIME_UNITS",
    "ImportLimits",
    "IMPORT_LIMITS",
    "check_dt",
    "MANIFEST",
    "FORMAT",
    "FORMAT_VERSION",
    "resample",
    "read_csv",
    "write_csv",
    "read_npz",
    "write_npz",
    "read_trajectory",
    "save_dataset",
    "load_dataset",
    "import_files",
    "builtin_dataset",
]

MANIFEST = "manifest.json"
FORMAT = "pace-twin-dataset"
FORMAT_VERSION = 1


#: Time units accepted for CSV/NPZ times on import, as seconds per unit.
TIME_UNITS = {"s": 1.0, "ms": 0.001}
def _scale(units: str, where: str, table: dict = UNITS) -> float:
    if not isinstance(units, str) or units not in table:
        raise ConfigurationError(f"{where}: unknown units {units!r}; expected one of {', '.join(table)}")
    return table[units]


# --- CSV --------------------------------------------------------------------------------------------------

_CSV_HEADERS = (("t", "x", "y", "z"), ("t", "x", "y", "z", "phase"))


def read_csv(path: str | os.PathLike, action: str, subject: int = 0, trial: int = 0, *, dt: float = 0.1,
             units: str | None = None, time_units: str = "s",
             limits: ImportLimits | None = IMPORT_LIMITS) -> Trajectory:
    """Read a CSV trajectory: header ``t,x,y,z`` or ``t,x,y,z,phase``, time in ``time_units`` (s or ms),
    positions in ``units`` (m, cm, mm; None: metres, checked for plausibility). A UTF-8 byte-order mark
    is allowed. ``limits``: see :class:`ImportLimits` (None: no limits).

    Errors name the file, the line and the field.
    """
    path = Path(path)
    scale = _scale(units or "m", f"{path}: units")
    time_scale = _scale(time_units, f"{path}: time units", TIME_UNITS)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not a text CSV file ({exc})") from None
    if not lines:
        raise DataError(f"{path}: empty file; expected a header t,x,y,z")
    header = tuple(h.strip() for h in lines[0].split(","))
    if header not in _CSV_HEADERS:
        raise DataError(f"{path}: line 1: header {','.join(header)!r}; expected 't,x,y,z' or 't,x,y,z,phase'")
    rows, numbers = [], []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        numbers.append(number)
        cells = line.split(",")
        if len(cells) != len(header):
            raise DataError(f"{path}: line {number}: {len(cells)} fields, expected {len(header)} ({','.join(header)})")
        row = []
        for name, cell in zip(header, cells):
            try:
                value = float(cell)
            except ValueError:
                raise DataError(f"{path}: line {number}: field {name!r}: not a number: {cell.strip()!r}") from None
            if not np.isfinite(value):
                raise DataError(f"{path}: line {number}: field {name!r}: {cell.strip()} (NaN/inf)")
            row.append(value)
        rows.append(row)
    data = np.array(rows, dtype=np.float64).reshape(-1, len(header))
    phase = data[:, 4] if len(header) == 5 else None
    return recorded_trajectory(path, action, subject, trial, dt, data[:, 0] * time_scale, data[:, 1:4] * scale, phase,
                   source=str(path), name=lambda i: f"line {numbers[i]}", what="data line", limits=limits,
                   check_units=units is None)


def _fmt(value: float) -> str:
    text = repr(float(value))
    return "0.0" if text == "-0.0" else text


def csv_text(traj: Trajectory) -> str:
    """The CSV text of ``traj`` (shortest exact floats; ``t`` = i * dt to 1e-9 s)."""
    has_phase = traj.phase is not None
    out = io.StringIO()
    out.write("t,x,y,z,phase\n" if has_phase else "t,x,y,z\n")
    times = np.round(traj.times, 9)
    for i in range(len(traj)):
        x, y, z = traj.positions[i]
        out.write(f"{_fmt(times[i])},{_fmt(x)},{_fmt(y)},{_fmt(z)}")
        out.write(f",{_fmt(traj.phase[i])}\n" if traj.phase is not None else "\n")
    return out.getvalue()


def write_csv(path: str | os.PathLike, traj: Trajectory) -> None:
    """Write ``traj`` as CSV (atomic)."""
    atomic_write_text(path, csv_text(traj))


# --- NPZ --------------------------------------------------------------------------------------------------


def read_npz(path: str | os.PathLike, action: str, subject: int = 0, trial: int = 0, *, dt: float = 0.1,
             units: str | None = None, time_units: str = "s",
             limits: ImportLimits | None = IMPORT_LIMITS) -> Trajectory:
    """Read an NPZ trajectory: ``positions`` (k, 3), and ``t`` (k,) or a scalar ``dt`` in ``time_units``
    (s or ms); optional ``phase`` (k,) and ``units`` (a string; ``units`` given here overrides it; default
    m, checked for plausibility unless ``units`` is given here or in the file). Pickled data are refused."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, AttributeError, TypeError) as exc:
        # AttributeError/TypeError: a bare .npy array (or pickle) is not an archive of named fields
        raise DataError(f"{path}: not a readable NPZ archive of named arrays ({exc})") from None
    if "positions" not in arrays:
        raise DataError(f"{path}: missing field 'positions' (k, 3); has {', '.join(sorted(arrays)) or 'nothing'}")
    positions = _npz_numbers(path, arrays, "positions")
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise DataError(f"{path}: field 'positions' must have shape (k, 3), got {positions.shape}")
    bad = ~np.isfinite(positions).all(axis=1)
    if bad.any():
        raise DataError(f"{path}: field 'positions': NaN/inf at sample {int(np.argmax(bad))}")
    given = units
    if units is None and "units" in arrays:
        if arrays["units"].shape != () or arrays["units"].dtype.kind != "U":
            raise DataError(f"{path}: field 'units' must be a string (m, cm, mm), got {arrays['units']!r:.60}")
        units = given = str(arrays["units"])
    positions = positions * _scale(units or "m", f"{path}: field 'units'")
    time_scale = _scale(time_units, f"{path}: time units", TIME_UNITS)
    if "t" in arrays:
        times: np.ndarray = _npz_numbers(path, arrays, "t") * time_scale
        if times.shape != (len(positions),):
            raise DataError(f"{path}: field 't' must have shape ({len(positions)},), got {times.shape}")
    elif "dt" in arrays:
        period = _npz_numbers(path, arrays, "dt")
        if period.shape != ():
            raise DataError(f"{path}: field 'dt' must be a scalar period, got an array of shape {period.shape}")
        step = float(period) * time_scale
        if not (np.isfinite(step) and step > 0):
            raise DataError(f"{path}: field 'dt' must be a period > 0 s, got {step}")
        times = np.arange(len(positions)) * step
    else:
        raise DataError(f"{path}: needs field 't' (k,) or 'dt' (scalar), in seconds")
    phase = None
    if "phase" in arrays:
        phase = _npz_numbers(path, arrays, "phase")
        if phase.shape != (len(positions),):
            raise DataError(f"{path}: field 'phase' must have shape ({len(positions)},), got {phase.shape}")
    return recorded_trajectory(path, action, subject, trial, dt, times, positions, phase, source=str(path), limits=limits,
                   check_units=given is None)


def _npz_numbers(path: Path, arrays: dict, key: str) -> np.ndarray:
    """Field ``key`` of an NPZ as float64, or a DataError naming the file and field (strings, complex...)."""
    arr = arrays[key]
    if arr.dtype.kind not in "biuf":
        raise DataError(f"{path}: field {key!r} must hold real numbers, got dtype {arr.dtype}")
    return np.asarray(arr, dtype=np.float64)


def npz_bytes(traj: Trajectory) -> bytes:
    """NPZ bytes of ``traj`` (``t``, ``positions``, ``dt``, ``units``, ``phase`` if known), byte-stable:
    fixed member timestamps, unlike ``numpy.savez``."""
    arrays = {"t": traj.times, "positions": traj.positions, "dt": np.float64(traj.dt), "units": np.str_("m")}
    if traj.phase is not None:
        arrays["phase"] = traj.phase
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, array in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, member.getvalue())
    return buffer.getvalue()


def write_npz(path: str | os.PathLike, traj: Trajectory) -> None:
    """Write ``traj`` as NPZ (atomic, byte-stable)."""
    atomic_write_bytes(path, npz_bytes(traj))


def read_trajectory(path: str | os.PathLike, action: str, subject: int = 0, trial: int = 0, *,
                    dt: float = 0.1, units: str | None = None, time_units: str = "s",
                    limits: ImportLimits | None = IMPORT_LIMITS) -> Trajectory:
    """Read any supported file by its extension: ``.mvnx`` (Xsens: metres, milliseconds), ``.csv``, ``.npz``.

    ``units`` (m, cm, mm) and ``time_units`` (s, ms) apply to CSV/NPZ; ``units=None`` means metres,
    checked for plausibility against ``limits`` (given units are trusted).
    """
    path = Path(path)
    check_action(action, where=f"{path}: action")
    if not path.is_file():
        raise FileNotFoundError(2, "no such file" if not path.exists() else "not a file", str(path))
    suffix = path.suffix.lower()
    if suffix == ".mvnx":
        if units not in (None, "m") or time_units != "s":
            _scale(units or "m", f"{path}: units")
            raise ConfigurationError(f"{path}: --units/--time-units: MVNX positions are in metres and times in "
                                     f"milliseconds by the format; got units {units!r}, time units {time_units!r}")
        return read_mvnx(path, action, subject, trial, dt=dt, limits=limits, check_units=units is None)
    if suffix == ".csv":
        return read_csv(path, action, subject, trial, dt=dt, units=units, time_units=time_units, limits=limits)
    if suffix == ".npz":
        return read_npz(path, action, subject, trial, dt=dt, units=units, time_units=time_units, limits=limits)
    raise DataError(f"{path}: unknown file type {suffix!r}; expected .mvnx, .csv or .npz")


# --- dataset directories ----------------------------------------------------------------------------------


def _relpath(split: str, traj: Trajectory) -> str:
    return f"{traj.action}/{split}/s{traj.subject:02d}_t{traj.trial:02d}.csv"


def _clean_relpath(split: str, traj: Trajectory) -> str:
    """The file of a trajectory's clean positions (``t,x,y,z``), beside its recorded one."""
    return _relpath(split, traj)[:-len(".csv")] + ".clean.csv"


def _jsonable(value):
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def manifest_dict(ds: Dataset) -> dict:
    """The manifest of ``ds`` as saved (files relative to the dataset directory)."""
    actions = {}
    for action in ds.actions:
        entry: dict[str, list[Any]] = {split: [] for split in STORED_SPLITS}
        for split, traj in ds.trajectories(action):
            entry[split].append({
                "file": _relpath(split, traj),
                "subject": traj.subject,
                "trial": traj.trial,
                "n_samples": len(traj),
                "duration_s": round(traj.duration, 9),
                "has_phase": traj.phase is not None,
                "source": traj.source,
                "meta": _jsonable(traj.meta),
                **({"clean_file": _clean_relpath(split, traj)} if traj.clean_positions is not None else {}),
            })
        actions[action] = entry
    from pace_twin import __version__

    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "written_by": f"pace-twin {__version__}",
        "units": {"time": "s", "position": "m"},
        "frame": "workcell (z up)",
        "dt": ds.dt,
        "meta": ds.meta,
        "actions": actions,
    }


def save_dataset(ds: Dataset, directory: str | os.PathLike) -> Path:
    """Write ``ds`` to ``directory`` (created if needed): one CSV per trajectory (plus ``sSS_tTT.clean.csv``
    with its clean positions, manifest field ``clean_file``, when it has them), then ``manifest.json``.

    Returns the manifest's path.
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ConfigurationError(f"{directory}: exists and is not a folder")
    manifest = manifest_dict(ds)
    names = [_relpath(split, traj) for split, traj in ds.trajectories()]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise DataError(f"save_dataset: two trajectories would share the file {dup} (same action, split, "
                        f"subject and trial)")
    with staged_folder(directory, last=(MANIFEST,)) as stage:  # all files or none
        for split, traj in ds.trajectories():
            write_csv(stage / _relpath(split, traj), traj)
            if traj.clean_positions is not None:
                clean = Trajectory(traj.action, traj.subject, traj.trial, traj.dt, traj.clean_positions)
                write_csv(stage / _clean_relpath(split, traj), clean)
        atomic_write_text(stage / MANIFEST, json.dumps(manifest, indent=1, sort_keys=False) + "\n")
    return directory / MANIFEST


def _field(doc: dict, key: str, where: str, kind: type | tuple[type, ...] | None = None):
    if not isinstance(doc, dict):
        raise DataError(f"{where}: expected an object with field {key!r}, got {type(doc).__name__}")
    if key not in doc:
        raise DataError(f"{where}: missing field {key!r}")
    value = doc[key]
    if kind is not None and (not isinstance(value, kind) or (isinstance(value, bool) and kind is int)):
        names = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
        raise DataError(f"{where}: field {key!r} must be {names.replace('dict', 'an object').replace('list', 'a list')}"
                        f", got {value!r:.60}")
    return value


def load_dataset(path: str | os.PathLike | None = None) -> Dataset:
    """A dataset directory (or its ``manifest.json``); ``None``: the built-in dataset."""
    if path is None:
        return builtin_dataset()
    path = Path(path)
    manifest = path / MANIFEST if path.is_dir() else path
    if not manifest.is_file():
        raise FileNotFoundError(f"{path}: no dataset here (expected a directory with {MANIFEST})")
    where = str(manifest)
    try:
        doc = json.loads(manifest.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataError(f"{where}: not valid JSON ({exc})") from None
    if _field(doc, "format", where) != FORMAT:
        raise DataError(f"{where}: field 'format' is {doc['format']!r}, expected {FORMAT!r}")
    if _field(doc, "version", where) != FORMAT_VERSION:
        raise DataError(f"{where}: field 'version' is {doc['version']!r}, this reader knows {FORMAT_VERSION}")
    units = _field(doc, "units", where)
    if not isinstance(units, dict) or units.get("time") != "s" or units.get("position") != "m":
        raise DataError(f"{where}: field 'units': unknown units {units!r}; expected "
                        '{"time": "s", "position": "m"}')
    dt = _field(doc, "dt", where)
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not dt > 0:
        raise DataError(f"{where}: field 'dt' must be a period > 0 s, got {dt!r}")
    check_dt(dt, f"{where}: field 'dt'")
    if not isinstance(doc.get("meta", {}), dict):
        raise DataError(f"{where}: field 'meta' must be an object, got {doc['meta']!r:.60}")
    root = manifest.parent
    splits: dict[str, dict[str, list[Trajectory]]] = {}
    for action, entry in _field(doc, "actions", where, dict).items():
        check_action(action, where=f"{where}: field 'actions'")
        splits[action] = {}
        if not isinstance(entry, dict):
            raise DataError(f"{where}: actions.{action} must be an object of splits, got {entry!r:.60}")
        for split, items in entry.items():
            if split not in STORED_SPLITS:
                raise DataError(f"{where}: actions.{action}: unknown split {split!r}; "
                                f"expected {', '.join(STORED_SPLITS)}")
            if not isinstance(items, list):
                raise DataError(f"{where}: actions.{action}.{split} must be a list, got {items!r:.60}")
            for k, item in enumerate(items):
                iw = f"{where}: actions.{action}.{split}[{k}]"
                # confined to the dataset folder: no absolute paths, no '..', no symlink out of it
                file = inside(root, _field(item, "file", iw, str), what=f"{iw}: field 'file'")
                traj = read_csv(file, action, _field(item, "subject", iw, int), _field(item, "trial", iw, int),
                                dt=float(dt), limits=None)
                if "n_samples" in item and item["n_samples"] != len(traj):
                    raise DataError(f"{iw}: field 'n_samples' is {item['n_samples']}, file {file} has {len(traj)}")
                meta = item.get("meta", {})
                if not isinstance(meta, dict):
                    raise DataError(f"{iw}: field 'meta' must be an object, got {meta!r:.60}")
                clean = None
                if "clean_file" in item:
                    clean_file = inside(root, _field(item, "clean_file", iw, str), what=f"{iw}: field 'clean_file'")
                    clean = read_csv(clean_file, action, traj.subject, traj.trial, dt=float(dt), limits=None).positions
                    if clean.shape != traj.positions.shape:
                        raise DataError(f"{iw}: field 'clean_file': {clean_file} has {len(clean)} samples, "
                                        f"file {file} has {len(traj)}")
                traj = Trajectory(traj.action, traj.subject, traj.trial, traj.dt, traj.positions, traj.phase,
                                  source=str(item.get("source", file)), meta=meta, clean_positions=clean)
                splits[action].setdefault(split, []).append(traj)
    try:
        return Dataset(splits, doc.get("meta", {}))
    except ValueError as exc:
        raise DataError(f"{where}: {exc}") from None


def import_files(files: Sequence[str | os.PathLike], action: str, out: str | os.PathLike, *,
                 split: str = "test", subject: int | None = None, units: str | None = None,
                 time_units: str = "s", dt: float = 0.1, limits: ImportLimits = IMPORT_LIMITS) -> list[Trajectory]:
    """Read recordings and add them to the dataset directory ``out`` (created, or extended if it exists).

    Every file becomes one trial of ``subject`` (default: a new subject id) in ``split``, numbered after
    that subject's existing trials of ``action``. All files are read first: if any is bad, nothing is
    written; the dataset is then rewritten through a staging folder, so a failed write leaves it as it
    was. A recording already in the dataset (the same positions after resampling, under any name) or
    given twice is refused with a ValueError naming both. ``units``/``time_units``/``limits``: see
    :func:`read_trajectory` and :class:`ImportLimits`. Returns the new trajectories.
    """
    check_action(action, where="import: --action")
    if split not in STORED_SPLITS:
        raise ValueError(f"import: --split: unknown split {split!r}; expected one of {', '.join(STORED_SPLITS)}")
    if units is not None:
        _scale(units, "import: --units")
    _scale(time_units, "import: --time-units", TIME_UNITS)
    dt = check_dt(dt, "import: --dt")
    if subject is not None and (isinstance(subject, bool) or not isinstance(subject, int) or subject < 0):
        raise ConfigurationError(f"import: --subject: expected an integer >= 0, got {subject!r}")
    if not files:
        raise ValueError("import: no files given")
    out = Path(out)
    existing = load_dataset(out) if (out / MANIFEST).is_file() else Dataset({})
    if existing.dt is not None and existing.dt != dt:
        raise ValueError(f"import: {out} holds data at dt = {existing.dt} s, not {dt} s")
    if split == "reference":
        has_ref = action in existing.actions and existing.split(action, "reference")
        if len(files) != 1 or has_ref:
            raise ValueError(f"import: the reference split of {action!r} holds one trajectory "
                             f"({'it has one already' if has_ref else f'{len(files)} files given'})")
    taken = [t for _, t in existing.trajectories()] if existing.actions else []
    if subject is None:
        subject = max((t.subject for t in taken), default=0) + 1
    trial = max((t.trial for t in taken if t.subject == subject and t.action == action), default=0)
    new: list[Any] = []
    for file in files:
        trial += 1
        traj = read_trajectory(file, action, subject, trial, dt=dt, units=units, time_units=time_units,
                               limits=limits)
        known = [(f"{out}: {t.name} ({s})", t) for s, t in existing.trajectories() if t.action == action]
        known += [(str(t.source), t) for t in new]  # the same file given twice
        for where, other in known:
            if other.positions.shape == traj.positions.shape and np.array_equal(other.positions, traj.positions):
                raise ValueError(f"import: {file}: the same recording is already imported as {where}; "
                                 f"nothing was written")
        new.append(traj)
    splits = {a: {s: existing.split(a, s) for s in STORED_SPLITS} for a in existing.actions}
    splits.setdefault(action, {s: [] for s in STORED_SPLITS})[split].extend(new)
    meta = existing.meta or {"source": "imported"}
    save_dataset(Dataset(splits, meta), out)
    return new


@functools.lru_cache(maxsize=1)
def builtin_dataset() -> Dataset:
    """The built-in dataset: `generate_dataset` with the default seed and knobs, made once per process
    (trajectories are immutable, so every caller shares it)."""
    from pace_twin.data.synthetic import generate_dataset

    return generate_dataset()
