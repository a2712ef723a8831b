"""The wheel builds without a single packaging warning and ships every data file the package loads."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _source_copy(dest: Path) -> Path:
    """The repository's sources without caches, venvs or earlier build outputs (a stale build/ folder
    would leak deleted files into the wheel)."""
    skip = {".git", ".venv", "build", "dist", "results", ".pytest_cache", "__pycache__", ".hypothesis"}
    return Path(shutil.copytree(ROOT, dest, ignore=lambda d, names: [n for n in names if n in skip
                                                                   or n.endswith(".egg-info")]))


def test_wheel_builds_without_warnings(tmp_path):
    pytest.importorskip("build")
    src = _source_copy(tmp_path / "src")
    env = dict(os.environ, PYTHONWARNINGS="error")  # reaches the setuptools backend's own process
    proc = subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--skip-dependency-check",
                           "--outdir", str(tmp_path / "dist"), str(src)],
                          capture_output=True, text=True, env=env, timeout=600)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-4000:]
    warnings = [line for line in log.splitlines()
                if "warning" in line.lower() and "byte-compiling is disabled" not in line]
    assert not warnings, "\n".join(warnings)

    (wheel,) = (tmp_path / "dist").glob("pace_twin-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for required in ("pace_twin/estimators/params.json", "pace_twin/tasks/duration_model.json",
                     "pace_twin/policies/trained/pace/model.zip", "pace_twin/assets/panda/panda.xml"):
        assert required in names, f"{required} missing from {wheel.name}"
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(meta).decode()
    assert "License-Expression: MIT" in text
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert "Project-URL:" in text


def test_metadata_has_no_exact_pins_and_extras_split():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    requirements = project["dependencies"] + [r for reqs in project["optional-dependencies"].values() for r in reqs]
    assert not [r for r in requirements if "==" in r], "exact pins belong in scripts/setup.sh, not the metadata"
    core = " ".join(project["dependencies"])
    for optional in ("ray", "optuna", "trimesh", "pytest"):
        assert optional not in core, f"{optional} is an extra, not a core dependency"
    assert set(project["optional-dependencies"]) >= {"ray", "tune", "assets", "dev"}
