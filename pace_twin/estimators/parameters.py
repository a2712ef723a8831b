"""The versioned file of tuned estimator parameters, and a user's file that overrides it.

The packaged file ``pace_twin/estimators/params.json`` holds, per action and estimator, the parameters
``pace-twin tune`` found (with the MSE reached and the provenance: command, seed, date, versions), and
per estimator the parameters used when no action is given. A user's own file of the same format
overrides it entry by entry: the file named by the environment variable ``PACE_TWIN_PARAMS``, else
``params.json`` in the user data directory (:func:`pace_twin.userdata.user_data_dir`, where
``pace-twin tune --write-defaults`` writes) if it exists. Every command, suite and
:func:`pace_twin.estimators.make` reads both, the user's entries winning; :func:`params_files` names
the files read (suite manifests record them).

Layout::

    {"format": "pace-twin-estimator-params/1",
     "estimators": {"os-dtw-eu": {"gamma": 0.02}, ...},                     # no action given
     "actions": {"rail_placing": {"os-dtw-eu": {"params": {...}, "mse": 0.001,
                                                 "provenance": {...}}, ...}, ...},
     "truth": {"rail_placing": {"gamma": 0.3, "metric": "sqeuclidean"}, ...}}   # offline soft-DTW truth
"""

from __future__ import annotations

import json
import logging
import math
import os
from pathlib import Path
from typing import Any

from pace_twin.exceptions import ModelError
from pace_twin.files import atomic_write_text

__all__ = [
    "FORMAT",
    "PACKAGED_PARAMS",
    "PARAMS_ENV",
    "user_params_path",
    "user_default_params_path",
    "params_files",
    "read_params_file",
    "load_params",
    "tuned_params",
    "truth_params",
    "write_tuned_entry",
    "write_truth_entry",
]

FORMAT = "pace-twin-estimator-params/1"
PACKAGED_PARAMS = Path(__file__).with_name("params.json")
#: Environment variable naming a user's parameter file that overrides the packaged one.
PARAMS_ENV = "PACE_TWIN_PARAMS"

log = logging.getLogger(__name__)


def user_params_path() -> Path | None:
    """The user's parameter file named by ``$PACE_TWIN_PARAMS``, or None when it is unset or empty."""
    value = os.environ.get(PARAMS_ENV, "").strip()
    return Path(value).expanduser() if value else None


def user_default_params_path() -> Path:
    """``params.json`` in the user data directory: what ``tune --write-defaults`` writes."""
    from pace_twin.userdata import user_data_dir

    return user_data_dir() / "params.json"


def _overlay_path() -> Path | None:
    """The user's file that overrides the packaged one: ``$PACE_TWIN_PARAMS``, else the user data
    directory's ``params.json`` where it exists, else None."""
    user = user_params_path()
    if user is not None:
        return user
    default = user_default_params_path()
    return default if default.exists() else None


def params_files() -> list[Path]:
    """The parameter files :func:`load_params` reads, in overlay order (packaged first)."""
    overlay = _overlay_path()
    return [PACKAGED_PARAMS] + ([overlay] if overlay is not None else [])


def _empty() -> dict[str, Any]:
    return {"format": FORMAT, "estimators": {}, "actions": {}, "truth": {}}


def read_params_file(path: str | os.PathLike[str], *, missing_ok: bool = False) -> dict[str, Any]:
    """Read and check one parameter file; ``missing_ok`` returns an empty document for a missing file."""
    path = Path(path)
    if not path.exists():
        if missing_ok:
            return _empty()
        raise FileNotFoundError(f"{path}: parameter file not found (set by ${PARAMS_ENV} or --out)")
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ModelError(f"{path}: field 'format': expected {FORMAT!r}, got {doc.get('format') if isinstance(doc, dict) else doc!r}")
    for key in ("estimators", "actions", "truth"):
        value = doc.setdefault(key, {})
        if not isinstance(value, dict):
            raise ModelError(f"{path}: field {key!r}: expected an object, got {type(value).__name__}")
    for action, entries in doc["actions"].items():
        if not isinstance(entries, dict):
            raise ModelError(f"{path}: field 'actions.{action}': expected an object of estimators")
        for name, entry in entries.items():
            if not isinstance(entry, dict) or not isinstance(entry.get("params"), dict):
                raise ModelError(f"{path}: field 'actions.{action}.{name}.params': expected an object")
    return doc


def load_params() -> dict[str, Any]:
    """The packaged parameters overlaid with the user's file (see :func:`params_files`), if any."""
    doc = read_params_file(PACKAGED_PARAMS, missing_ok=True)
    user = _overlay_path()
    log.debug("estimator parameters: %s%s", PACKAGED_PARAMS, f" overlaid with {user}" if user else "")
    if user is not None:
        mine = read_params_file(user)
        for name, params in mine["estimators"].items():
            doc["estimators"][name] = dict(params)
        for action, entries in mine["actions"].items():
            doc["actions"].setdefault(action, {}).update(entries)
        for action, spec in mine["truth"].items():
            doc["truth"][action] = dict(spec)
    return doc


def tuned_params(name: str, action: str | None = None, doc: dict[str, Any] | None = None) -> dict[str, Any]:
    """Parameters for estimator ``name``: tuned for ``action`` if the files have them, else its defaults.

    An estimator absent from both files gets ``{}`` (its own defaults).
    """
    doc = load_params() if doc is None else doc
    if action is not None:
        entry = doc["actions"].get(action, {}).get(name)
        if entry is not None:
            return dict(entry["params"])
    return dict(doc["estimators"].get(name, {}))


def truth_params(action: str | None, doc: dict[str, Any] | None = None) -> dict[str, Any]:
    """Offline soft-DTW ground-truth settings for ``action`` (gamma, metric, window), or {}."""
    doc = load_params() if doc is None else doc
    spec = doc["truth"].get(action, {}) if action is not None else {}
    return {k: spec[k] for k in ("gamma", "metric", "window") if k in spec}


def _geometric_mean(values: list[float]) -> float:
    return math.exp(sum(math.log(v) for v in values) / len(values))


def write_tuned_entry(path: str | os.PathLike[str], action: str, name: str, entry: dict[str, Any], *,
                      update_estimator_defaults: bool = False) -> dict[str, Any]:
    """Add ``entry`` (``params``, ``mse``, ``provenance``) for (action, name) to the file at ``path``.

    The file is created if missing and written atomically. With ``update_estimator_defaults`` the
    estimator's action-free parameters become the geometric mean over the actions tuned in that file
    (integers rounded; non-numeric values taken from the new entry). Returns the written document.
    """
    path = Path(path)
    doc = read_params_file(path, missing_ok=True)
    doc["actions"].setdefault(action, {})[name] = entry
    doc["actions"] = {a: dict(sorted(e.items())) for a, e in sorted(doc["actions"].items())}
    if update_estimator_defaults:
        tuned = [e[name]["params"] for e in doc["actions"].values() if name in e]
        merged = {}
        for key, value in entry["params"].items():
            vals = [p[key] for p in tuned if key in p]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or any(v <= 0 for v in vals):
                merged[key] = value
            elif isinstance(value, int):
                merged[key] = int(round(_geometric_mean(vals)))
            else:
                merged[key] = float(f"{_geometric_mean(vals):.6g}")
        doc["estimators"][name] = merged
        doc["estimators"] = dict(sorted(doc["estimators"].items()))
    atomic_write_text(path, json.dumps(doc, indent=2) + "\n")
    return doc


def write_truth_entry(path: str | os.PathLike[str], action: str, spec: dict[str, Any]) -> dict[str, Any]:
    """Set the offline soft-DTW truth settings (``gamma``, ``metric``, optional ``window``, and
    ``provenance``) of ``action`` in the file at ``path`` (created if missing, written atomically)."""
    path = Path(path)
    doc = read_params_file(path, missing_ok=True)
    doc["truth"][action] = spec
    doc["truth"] = dict(sorted(doc["truth"].items()))
    atomic_write_text(path, json.dumps(doc, indent=2) + "\n")
    return doc
