"""Trajectory files (CSV ``t,x,y,z[,phase]``, NPZ, Xsens MVNX) and dataset directories with a manifest.

A dataset directory holds one CSV per trajectory, ``<action>/<split>/sSS_tTT.csv``, and ``manifest.json``
(format, version, units, dt, provenance, and per action and split the files with subject, trial, length
and metadata). Floats are written as the shortest text that reads back to the same float, so a dataset
saved and loaded again is equal, and the same dataset always gives the same bytes.

Recorded data are resampled to the dataset's ``dt`` by linear interpolation on their own time base: the
grid starts at the first sample and runs while it stays within the recording. Every write goes to a
temporary file in the target folder and is renamed into place; the manifest is written last.
"""

from __future__ import annotations

import functools
import io
import json
import os
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from pace_twin.data.trajectory import MIN_SAMPLES, STORED_SPLITS, Dataset, Trajectory
from pace_twin.tasks.chair_assembly import check_action
from pace_twin.files import atomic_write_bytes, atomic_write_text

__all__ = [
    "UNITS",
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

#: Length units accepted on import, as metres per unit.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
MANIFEST = "manifest.json"
FORMAT = "pace-twin-dataset"
FORMAT_VERSION = 1


def _scale(units: str, where: str) -> float:
    if units not in UNITS:
        raise ValueError(f"{where}: unknown units {units!r}; expected one of {', '.join(UNITS)}")
    return UNITS[units]


# --- resampling -----------------------------------------------------------------------------------------


def resample(times: np.ndarray, values: np.ndarray, dt: float, *, where: str = "trajectory",
             name: Callable[[int], str] = "sample {}".format) -> np.ndarray:
    """Linear interpolation of ``values`` (k, d) sampled at ``times`` (k,) s onto ``t0 + i * dt``.

    Times must be finite and strictly increasing (the error names the first offending sample, as
    ``name(index)``: e.g. a file's line).
    The grid runs from the first time while it stays within the last (a tail shorter than ``dt`` is
    dropped). When the times already are that grid (to 1e-9 s), the values come back unchanged.
    """
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if times.ndim != 1 or values.shape[:1] != times.shape:
        raise ValueError(f"{where}: {len(times)} times for {len(values)} samples")
    bad = ~np.isfinite(times)
    if bad.any():
        raise ValueError(f"{where}: {name(int(np.argmax(bad)))}: time is NaN/inf")
    step = np.diff(times)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0)) + 1
        kind = "duplicate" if step[i - 1] == 0 else "non-monotonic (earlier than the one before)"
        raise ValueError(f"{where}: {name(i)}: {kind} timestamp {times[i]!r} after {times[i - 1]!r}; "
                         f"times must increase strictly")
    if len(times) and np.allclose(step, dt, rtol=0, atol=1e-9):
        return values
    span = times[-1] - times[0] if len(times) else 0.0
    m = int(np.floor(span / dt + 1e-9)) + 1
    grid = times[0] + np.arange(m) * dt
    return np.stack([np.interp(grid, times, values[:, k]) for k in range(values.shape[1])], axis=1)


def _finish(path, action, subject, trial, dt, times, positions, phase, source, meta=None,
            name: Callable[[int], str] = "sample {}".format, what: str = "sample") -> Trajectory:
    """Resample (positions, phase) to ``dt`` and build the Trajectory, with errors naming ``path``."""
    where = str(path)
    if len(times) < MIN_SAMPLES:
        raise ValueError(f"{where}: too short to use: {len(times)} {what}s, need at least {MIN_SAMPLES}")
    columns = positions if phase is None else np.column_stack([positions, phase])
    out = resample(times, columns, dt, where=where, name=name)
    if len(out) < MIN_SAMPLES:
        raise ValueError(f"{where}: too short to use: {len(out)} samples at dt = {dt} s "
                         f"({times[-1] - times[0]:.3f} s), need at least {MIN_SAMPLES}")
    new_phase = None
    if phase is not None:
        new_phase = out[:, 3].copy()
        if new_phase[-1] > 0:  # the tail dropped by resampling (< dt) held the last bit of phase
            new_phase = np.clip(new_phase / new_phase[-1], 0.0, 1.0)
    try:
        return Trajectory(action, subject, trial, dt, out[:, :3], new_phase, source=source, meta=meta or {})
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


# --- CSV --------------------------------------------------------------------------------------------------

_CSV_HEADERS = (("t", "x", "y", "z"), ("t", "x", "y", "z", "phase"))


def read_csv(path: str | os.PathLike, action: str, subject: int = 0, trial: int = 0, *, dt: float = 0.1,
             units: str = "m") -> Trajectory:
    """Read a CSV trajectory: header ``t,x,y,z`` or ``t,x,y,z,phase``, time in s, positions in ``units``.

    Errors name the file, the line and the field.
    """
    path = Path(path)
    scale = _scale(units, f"{path}: units")
    try:
        lines = path.read_text().splitlines()
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text CSV file ({exc})") from None
    if not lines:
        raise ValueError(f"{path}: empty file; expected a header t,x,y,z")
    header = tuple(h.strip() for h in lines[0].split(","))
    if header not in _CSV_HEADERS:
        raise ValueError(f"{path}: line 1: header {','.join(header)!r}; expected 't,x,y,z' or 't,x,y,z,phase'")
    rows, numbers = [], []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        numbers.append(number)
        cells = line.split(",")
        if len(cells) != len(header):
            raise ValueError(f"{path}: line {number}: {len(cells)} fields, expected {len(header)} ({','.join(header)})")
        row = []
        for name, cell in zip(header, cells):
            try:
                value = float(cell)
            except ValueError:
                raise ValueError(f"{path}: line {number}: field {name!r}: not a number: {cell.strip()!r}") from None
            if not np.isfinite(value):
                raise ValueError(f"{path}: line {number}: field {name!r}: {cell.strip()} (NaN/inf)")
            row.append(value)
        rows.append(row)
    data = np.array(rows, dtype=np.float64).reshape(-1, len(header))
    phase = data[:, 4] if len(header) == 5 else None
    return _finish(path, action, subject, trial, dt, data[:, 0], data[:, 1:4] * scale, phase,
                   source=str(path), name=lambda i: f"line {numbers[i]}", what="data line")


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
        out.write(f",{_fmt(traj.phase[i])}\n" if has_phase else "\n")
    return out.getvalue()


def write_csv(path: str | os.PathLike, traj: Trajectory) -> None:
    """Write ``traj`` as CSV (atomic)."""
    atomic_write_text(path, csv_text(traj))


# --- NPZ --------------------------------------------------------------------------------------------------


def read_npz(path: str | os.PathLike, action: str, subject: int = 0, trial: int = 0, *, dt: float = 0.1,
             units: str | None = None) -> Trajectory:
    """Read an NPZ trajectory: ``positions`` (k, 3), and ``t`` (k,) s or a scalar ``dt`` s; optional
    ``phase`` (k,) and ``units`` (a string; ``units`` given here overrides it; default m)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: not a readable NPZ file ({exc})") from None
    if "positions" not in arrays:
        raise ValueError(f"{path}: missing field 'positions' (k, 3); has {', '.join(sorted(arrays)) or 'nothing'}")
    positions = np.asarray(arrays["positions"], dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"{path}: field 'positions' must have shape (k, 3), got {positions.shape}")
    bad = ~np.isfinite(positions).all(axis=1)
    if bad.any():
        raise ValueError(f"{path}: field 'positions': NaN/inf at sample {int(np.argmax(bad))}")
    if units is None:
        units = str(arrays["units"]) if "units" in arrays else "m"
    positions = positions * _scale(units, f"{path}: field 'units'")
    if "t" in arrays:
        times = np.asarray(arrays["t"], dtype=np.float64)
        if times.shape != (len(positions),):
            raise ValueError(f"{path}: field 't' must have shape ({len(positions)},), got {times.shape}")
    elif "dt" in arrays:
        step = float(arrays["dt"])
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"{path}: field 'dt' must be a period > 0 s, got {step}")
        times = np.arange(len(positions)) * step
    else:
        raise ValueError(f"{path}: needs field 't' (k,) or 'dt' (scalar), in seconds")
    phase = None
    if "phase" in arrays:
        phase = np.asarray(arrays["phase"], dtype=np.float64)
        if phase.shape != (len(positions),):
            raise ValueError(f"{path}: field 'phase' must have shape ({len(positions)},), got {phase.shape}")
    return _finish(path, action, subject, trial, dt, times, positions, phase, source=str(path))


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
                    dt: float = 0.1, units: str | None = None) -> Trajectory:
    """Read any supported file by its extension: ``.mvnx`` (Xsens, metres), ``.csv``, ``.npz``."""
    path = Path(path)
    check_action(action, where=f"{path}: action")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".mvnx":
        from pace_twin.data.mvnx import read_mvnx

        if units not in (None, "m"):
            _scale(units, f"{path}: units")
            raise ValueError(f"{path}: units: MVNX positions are in metres; got units {units!r}")
        return read_mvnx(path, action, subject, trial, dt=dt)
    if suffix == ".csv":
        return read_csv(path, action, subject, trial, dt=dt, units=units or "m")
    if suffix == ".npz":
        return read_npz(path, action, subject, trial, dt=dt, units=units)
    raise ValueError(f"{path}: unknown file type {suffix!r}; expected .mvnx, .csv or .npz")


# --- dataset directories ----------------------------------------------------------------------------------


def _relpath(split: str, traj: Trajectory) -> str:
    return f"{traj.action}/{split}/s{traj.subject:02d}_t{traj.trial:02d}.csv"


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
        entry = {split: [] for split in STORED_SPLITS}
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
    """Write ``ds`` to ``directory`` (created if needed): one CSV per trajectory, then ``manifest.json``.

    Returns the manifest's path.
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ValueError(f"{directory}: exists and is not a directory")
    manifest = manifest_dict(ds)
    names = [_relpath(split, traj) for split, traj in ds.trajectories()]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ValueError(f"save_dataset: two trajectories would share the file {dup} (same action, split, "
                         f"subject and trial)")
    for split, traj in ds.trajectories():
        write_csv(directory / _relpath(split, traj), traj)
    atomic_write_text(directory / MANIFEST, json.dumps(manifest, indent=1, sort_keys=False) + "\n")
    return directory / MANIFEST


def _field(doc: dict, key: str, where: str):
    if not isinstance(doc, dict) or key not in doc:
        raise ValueError(f"{where}: missing field {key!r}")
    return doc[key]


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
        raise ValueError(f"{where}: not valid JSON ({exc})") from None
    if _field(doc, "format", where) != FORMAT:
        raise ValueError(f"{where}: field 'format' is {doc['format']!r}, expected {FORMAT!r}")
    if _field(doc, "version", where) != FORMAT_VERSION:
        raise ValueError(f"{where}: field 'version' is {doc['version']!r}, this reader knows {FORMAT_VERSION}")
    units = _field(doc, "units", where)
    if not isinstance(units, dict) or units.get("time") != "s" or units.get("position") != "m":
        raise ValueError(f"{where}: field 'units': unknown units {units!r}; expected "
                         '{"time": "s", "position": "m"}')
    dt = _field(doc, "dt", where)
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not dt > 0:
        raise ValueError(f"{where}: field 'dt' must be a period > 0 s, got {dt!r}")
    root = manifest.parent
    splits: dict[str, dict[str, list[Trajectory]]] = {}
    for action, entry in _field(doc, "actions", where).items():
        check_action(action, where=f"{where}: field 'actions'")
        splits[action] = {}
        for split, items in entry.items():
            if split not in STORED_SPLITS:
                raise ValueError(f"{where}: actions.{action}: unknown split {split!r}; "
                                 f"expected {', '.join(STORED_SPLITS)}")
            for k, item in enumerate(items):
                iw = f"{where}: actions.{action}.{split}[{k}]"
                file = root / _field(item, "file", iw)
                traj = read_csv(file, action, int(_field(item, "subject", iw)), int(_field(item, "trial", iw)),
                                dt=float(dt))
                if "n_samples" in item and item["n_samples"] != len(traj):
                    raise ValueError(f"{iw}: field 'n_samples' is {item['n_samples']}, file {file} has {len(traj)}")
                traj = Trajectory(traj.action, traj.subject, traj.trial, traj.dt, traj.positions, traj.phase,
                                  source=str(item.get("source", file)), meta=item.get("meta", {}))
                splits[action].setdefault(split, []).append(traj)
    try:
        return Dataset(splits, doc.get("meta", {}))
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def import_files(files: Sequence[str | os.PathLike], action: str, out: str | os.PathLike, *,
                 split: str = "test", subject: int | None = None, units: str | None = None,
                 dt: float = 0.1) -> list[Trajectory]:
    """Read recordings and add them to the dataset directory ``out`` (created, or extended if it exists).

    Every file becomes one trial of ``subject`` (default: a new subject id) in ``split``, numbered after
    that subject's existing trials of ``action``. All files are read first: if any is bad, nothing is
    written. A recording already in the dataset (the same positions after resampling, under any name) or
    given twice is refused with a ValueError naming both. Returns the new trajectories.
    """
    check_action(action, where="import: --action")
    if split not in STORED_SPLITS:
        raise ValueError(f"import: --split: unknown split {split!r}; expected one of {', '.join(STORED_SPLITS)}")
    if units is not None:
        _scale(units, "import: --units")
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
    new = []
    for file in files:
        trial += 1
        traj = read_trajectory(file, action, subject, trial, dt=dt, units=units)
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
