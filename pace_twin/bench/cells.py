"""Cells: the units of work a benchmark suite is split into, and their on-disk cache.

A :class:`Cell` is one chunk of work with a stable id derived from its suite, kind, parameters and seed
range (for example "phase MSE of ``os-dtw-wp`` on ``rail_placing``" or "policy ``pace`` on seeds
200-299"). Its function runs in a worker process (local pool or Ray), returns a plain JSON-serialisable
dict, and may write files (a video) into a scratch folder that travel back to the parent as bytes, so a
cell works the same on a remote Ray node. The parent caches every successful result as
``<out>/cells/<id>.json`` and skips cached cells on a re-run; a cell that raises is recorded with its id
and traceback and does not stop the others. A cell file carries its schema version and a sha256 checksum
of its content: a file of another schema, edited by hand or truncated is not trusted but recomputed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import shutil
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from pace_twin.files import atomic_write_bytes, atomic_write_text, inside
from pace_twin.plugins import load_attr

_log = logging.getLogger(__name__)

__all__ = ["Cell", "CellCache", "CellRun", "execute_cell", "resolve_callable", "run_cells",
           "CELL_SCHEMA"]

_SLUG = re.compile(r"[^A-Za-z0-9.-]+")
#: Version of the cell-file layout; files of another version are recomputed.
CELL_SCHEMA = 2


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class Cell:
    """One unit of benchmark work.

    Attributes:
        suite: suite that planned it (``"quick"``, ``"phase"``...).
        kind: what it computes (``"phase"``, ``"completion"``, ``"assembly"``, ``"twin"``, ``"video"``).
        fn: ``"module:attr"`` of the function ``fn(cell, scratch: Path) -> dict`` that computes it.
        params: JSON-serialisable parameters (action, estimator, policy, data fingerprint...).
        seeds: the seeds it covers (``range`` start, stop), or None for seedless work.
        label: short human-readable part of the id (``"rail_placing-os-dtw-wp"``).
    """

    suite: str
    kind: str
    fn: str
    params: dict = field(default_factory=dict)
    seeds: tuple[int, int] | None = None
    label: str = ""

    @property
    def id(self) -> str:
        """``<kind>-<label>-<10 hex digits of the hash of suite, kind, params and seeds>``."""
        digest = hashlib.sha256(
            _canonical({"suite": self.suite, "kind": self.kind, "params": self.params,
                        "seeds": list(self.seeds) if self.seeds else None}).encode()
        ).hexdigest()[:10]
        label = _SLUG.sub("_", self.label).strip("_")
        seeds = f"-s{self.seeds[0]}-{self.seeds[1]}" if self.seeds else ""
        return "-".join(p for p in (self.kind, label) if p) + seeds + "-" + digest

    @property
    def seed_list(self) -> list[int]:
        """The seeds as a list (empty when the cell has none)."""
        return list(range(*self.seeds)) if self.seeds else []

    def to_dict(self) -> dict:
        return {"id": self.id, "suite": self.suite, "kind": self.kind, "fn": self.fn,
                "params": self.params, "seeds": list(self.seeds) if self.seeds else None,
                "label": self.label}

    @classmethod
    def from_dict(cls, d: dict) -> "Cell":
        seeds = tuple(d["seeds"]) if d.get("seeds") else None
        return cls(d["suite"], d["kind"], d["fn"], dict(d.get("params") or {}), seeds, d.get("label", ""))


def resolve_callable(spec: str, *, what: str = "function") -> Callable:
    """Import ``"package.module:attr"`` (attr may be dotted) and return the object.

    Raises:
        ConfigurationError: ``spec`` is not ``module:attr``, the module does not import or the attribute is
            missing.
    """
    return load_attr(spec, what=what)


def execute_cell(cell_dict: dict) -> dict:
    """Run one cell in the current process (the worker side of every executor).

    Returns a record ``{"id", "status": "ok"|"error", "result" | "traceback", "wall_s", "pid",
    "artifacts": {relative path: bytes}}``; never raises for an error inside the cell.
    """
    cell = Cell.from_dict(cell_dict)
    scratch = Path(tempfile.mkdtemp(prefix="pace-twin-cell-"))
    start = time.perf_counter()
    record: dict[str, Any] = {"id": cell.id, "pid": os.getpid()}
    try:
        fn = resolve_callable(cell.fn, what="cell function")
        result = fn(cell, scratch)
        if not isinstance(result, dict):
            raise TypeError(f"cell function {cell.fn} returned {type(result).__name__}, expected dict")
        _canonical(result)  # must be plain JSON (no NaN, no arrays)
        artifacts = {str(p.relative_to(scratch)): p.read_bytes()
                     for p in sorted(scratch.rglob("*")) if p.is_file()}
        record.update(status="ok", result=result, artifacts=artifacts)
    except Exception:  # a failing cell must not lose the others: record it
        record.update(status="error", traceback=traceback.format_exc(), artifacts={})
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    record["wall_s"] = time.perf_counter() - start
    return record


class CellCache:
    """``<out>/cells/<id>.json`` for every completed cell; artifacts go under ``<out>/`` itself."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.folder = self.out / "cells"

    def path(self, cell: Cell) -> Path:
        return self.folder / f"{cell.id}.json"

    def load(self, cell: Cell) -> dict | None:
        """The cached record of ``cell``, or None when absent, unreadable, of another schema, failing its
        checksum (edited or truncated), or when its artifacts are gone or changed."""
        path = self.path(cell)
        if not path.is_file():
            return None
        try:
            record = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return None
        if not isinstance(record, dict) or record.get("schema") != CELL_SCHEMA:
            return None
        body = {k: v for k, v in record.items() if k != "checksum"}
        try:
            if record.get("checksum") != _checksum(body):
                return None
        except ValueError:  # NaN/inf edited in
            return None
        if record.get("cell", {}).get("id") != cell.id or record.get("status") != "ok":
            return None
        if not isinstance(record.get("result"), dict) or not isinstance(record.get("artifacts"), dict):
            return None
        for rel, digest in record["artifacts"].items():
            try:
                file = inside(self.out, rel, what="cell artifact")
            except ValueError:
                return None
            if not file.is_file() or hashlib.sha256(file.read_bytes()).hexdigest() != digest:
                return None
        return record

    def store(self, cell: Cell, record: dict) -> dict:
        """Write the artifacts of a successful ``record`` and cache it; returns the cached form."""
        artifacts = {}
        for rel, data in sorted(record.get("artifacts", {}).items()):
            atomic_write_bytes(inside(self.out, rel, what="cell artifact"), data)
            artifacts[rel] = hashlib.sha256(data).hexdigest()
        cached = {"schema": CELL_SCHEMA, "cell": cell.to_dict(), "status": "ok", "result": record["result"],
                  "artifacts": artifacts, "wall_s": record["wall_s"]}
        cached["checksum"] = _checksum(cached)
        atomic_write_text(inside(self.out, self.path(cell).relative_to(self.out), what="cell file"),
                          json.dumps(cached, indent=1, sort_keys=True))
        return cached


def _checksum(body: dict) -> str:
    return "sha256:" + hashlib.sha256(_canonical(body).encode()).hexdigest()


@dataclass
class CellRun:
    """What :func:`run_cells` gives back: the completed records and what happened to every cell."""

    results: dict[str, dict]  # id -> cached record ("cell", "result", "artifacts", "wall_s")
    status: dict[str, dict]  # id -> {"status": "ran"|"cached"|"failed", "wall_s", "kind", "label"}
    failures: list[dict]  # [{"id", "kind", "label", "traceback"}], sorted by id

    def of_kind(self, kind: str) -> list[dict]:
        """Results of the completed cells of ``kind``, sorted by cell id (deterministic aggregation)."""
        return [self.results[i] for i in sorted(self.results) if self.results[i]["cell"]["kind"] == kind]


def run_cells(cells: list[Cell], out: Path, executor, *, progress: bool = True, desc: str = "cells",
              force: bool = False) -> CellRun:
    """Run every cell not already cached under ``out`` (every cell with ``force``) on ``executor``; cache
    each success.

    Raises:
        ValueError: two cells share an id.
    """
    from tqdm.auto import tqdm

    cache = CellCache(out)
    by_id: dict[str, Cell] = {}
    for cell in cells:
        if cell.id in by_id:
            raise ValueError(f"cells: duplicate cell id {cell.id!r}")
        by_id[cell.id] = cell
    results: dict[str, dict] = {}
    status: dict[str, dict] = {}
    failures: list[dict] = []
    todo = []
    for cell in cells:
        record = None if force else cache.load(cell)
        if record is None:
            todo.append(cell)
        else:
            results[cell.id] = record
            status[cell.id] = {"status": "cached", "wall_s": record.get("wall_s", 0.0),
                               "kind": cell.kind, "label": cell.label}
    bar = tqdm(total=len(cells), initial=len(cells) - len(todo), desc=desc, unit="cell",
               disable=not progress, dynamic_ncols=True)
    finished = executor.run(todo) if todo else iter(())
    try:
        if todo:
            for cell, record in finished:
                if record["status"] == "ok":
                    try:
                        results[cell.id] = cache.store(cell, record)
                    except ValueError as exc:  # an artifact path leading out of ``out``: that cell fails
                        record = {**record, "status": "error", "traceback": f"{type(exc).__name__}: {exc}"}
                if record["status"] == "ok":
                    status[cell.id] = {"status": "ran", "wall_s": record["wall_s"],
                                       "kind": cell.kind, "label": cell.label}
                else:
                    failures.append({"id": cell.id, "kind": cell.kind, "label": cell.label,
                                     "traceback": record["traceback"]})
                    status[cell.id] = {"status": "failed", "wall_s": record["wall_s"],
                                       "kind": cell.kind, "label": cell.label}
                    bar.write(f"cell {cell.id} failed: {record['traceback'].strip().splitlines()[-1]}")
                bar.update(1)
    except KeyboardInterrupt:
        bar.close()
        done = sum(1 for v in status.values() if v["status"] == "ran")
        _log.warning("interrupted: %d cell(s) completed in this run and %d were cached before, all kept under "
                     "%s; %d of %d not done (a re-run resumes)", done, len(cells) - len(todo), cache.folder,
                     len(cells) - len(results), len(cells))
        raise
    finally:
        if hasattr(finished, "close"):
            finished.close()  # an executor's generator stops the cells still running
        bar.close()
    failures.sort(key=lambda f: f["id"])
    return CellRun(results=results, status=dict(sorted(status.items())), failures=failures)
