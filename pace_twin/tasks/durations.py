"""Gaussian duration model of the collaboration, in one place (paper 2.4.3).

Every duration is ``N(mean, std^2)`` in seconds: human-only actions (fitted from demonstrations,
``pace_twin.data.fit_human_durations``), joint actions, and per joint action the robot's preparatory and
homing actions, and the robot-task (cube-sorting) actions. Defaults come from the task definitions; the
twin measures the robot's durations (``pace-twin twin fit-durations``) and writes a file that
``DurationModel.load`` reads: the file named by ``$PACE_TWIN_DURATIONS``, else ``duration_model.json`` in
the user data directory (where ``fit-durations`` writes without ``--out``) if it exists, else the packaged
one (:func:`duration_model_path` says which).
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from pace_twin.exceptions import ModelError
from pace_twin.files import atomic_write_text
from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, HUMAN_ONLY_ACTIONS, JOINT_ACTIONS
from pace_twin.tasks.cube_sorting import ROBOT_TASK_ACTIONS

__all__ = ["Gaussian", "DurationModel", "DEFAULT_DURATION_FILE", "DURATIONS_ENV", "duration_model_path",
           "user_duration_path"]

#: The packaged, twin-measured model (``fit-durations --out`` it to refresh); loaded when no user file is.
DEFAULT_DURATION_FILE = Path(__file__).with_name("duration_model.json")
#: Environment variable naming a duration model file to load instead.
DURATIONS_ENV = "PACE_TWIN_DURATIONS"


def user_duration_path() -> Path:
    """``duration_model.json`` in the user data directory: where ``fit-durations`` writes by default."""
    from pace_twin.userdata import user_data_dir

    return user_data_dir() / "duration_model.json"


def duration_model_path() -> Path | None:
    """The file ``DurationModel.load()`` reads: ``$PACE_TWIN_DURATIONS``, else the user's, else the
    packaged one where they exist; None: the task definitions' numbers."""
    value = os.environ.get(DURATIONS_ENV, "").strip()
    if value:
        path = Path(value).expanduser()
        if not path.exists():
            raise FileNotFoundError(f"{path}: duration model not found (set by ${DURATIONS_ENV})")
        return path
    for path in (user_duration_path(), DEFAULT_DURATION_FILE):
        if path.exists():
            return path
    return None

Gaussian = tuple[float, float]  # (mean, std), seconds

log = logging.getLogger(__name__)


def _check_gaussian(value: Any, where: str) -> Gaussian:
    try:
        mean, std = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ModelError(f"{where}: expected [mean, std] in seconds, got {value!r}") from None
    if not (np.isfinite(mean) and np.isfinite(std) and mean > 0 and std >= 0):
        raise ModelError(f"{where}: expected a finite mean > 0 and std >= 0, got [{mean}, {std}]")
    return mean, std


@dataclass
class DurationModel:
    """All the Gaussians of one collaboration.

    Attributes:
        human: per human-only action id, (mean, std) s.
        joint, prepare, homing: per joint action (L entries, in order A1..AL), (mean, std) s.
        robot_task: per robot-task action (M entries), (mean, std) s.
        source: where the numbers came from (for manifests).
    """

    human: dict[str, Gaussian]
    joint: list[Gaussian]
    prepare: list[Gaussian]
    homing: list[Gaussian]
    robot_task: list[Gaussian]
    source: str = "task definitions"
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_task(cls) -> "DurationModel":
        """The task definitions' durations (docs/workcell.md means; this project's spreads)."""
        return cls(
            human={a.name: cast(Gaussian, a.duration) for a in HUMAN_ACTIONS if not a.is_joint},
            joint=[j.joint for j in JOINT_ACTIONS],
            prepare=[j.prepare for j in JOINT_ACTIONS],
            homing=[j.homing for j in JOINT_ACTIONS],
            robot_task=[r.duration for r in ROBOT_TASK_ACTIONS],
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str] | None = None) -> "DurationModel":
        """Read a model from JSON; ``None`` reads :func:`duration_model_path`'s file, or the task's numbers."""
        if path is None:
            path = duration_model_path()
            if path is None:
                log.debug("duration model: the task definitions' numbers")
                return cls.from_task()
            log.debug("duration model: %s", path)
        path = Path(path)
        try:
            doc = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ModelError(f"{path}: not valid JSON ({exc})") from None
        return cls.from_dict(doc, where=str(path))

    @classmethod
    def from_dict(cls, doc: dict[str, Any], where: str = "duration model") -> "DurationModel":
        if not isinstance(doc, dict):
            raise ModelError(f"{where}: expected an object, got {type(doc).__name__}")
        for key, kind in (("human", dict), ("joint", (list, tuple)), ("prepare", (list, tuple)), ("homing", (list, tuple)),
                          ("robot_task", (list, tuple))):
            if key not in doc:
                raise ModelError(f"{where}: missing field {key!r}")
            if not isinstance(doc[key], kind):
                raise ModelError(f"{where}: field {key!r} must be {'an object' if kind is dict else 'a list'}, "
                                 f"got {type(doc[key]).__name__}")
        human = {}
        for name in HUMAN_ONLY_ACTIONS:
            if name not in doc["human"]:
                raise ModelError(f"{where}: field 'human' lacks action {name!r}")
            human[name] = _check_gaussian(doc["human"][name], f"{where}: human.{name}")
        lists = {}
        for key, n in (("joint", len(JOINT_ACTIONS)), ("prepare", len(JOINT_ACTIONS)),
                       ("homing", len(JOINT_ACTIONS)), ("robot_task", len(ROBOT_TASK_ACTIONS))):
            if len(doc[key]) != n:
                raise ModelError(f"{where}: field {key!r} needs {n} entries, got {len(doc[key])}")
            lists[key] = [_check_gaussian(v, f"{where}: {key}[{i}]") for i, v in enumerate(doc[key])]
        return cls(human=human, source=str(doc.get("source", where)), extra=dict(doc.get("extra", {})), **lists)

    def to_dict(self) -> dict[str, Any]:
        return {
            "human": {k: list(v) for k, v in self.human.items()},
            "joint": [list(v) for v in self.joint],
            "prepare": [list(v) for v in self.prepare],
            "homing": [list(v) for v in self.homing],
            "robot_task": [list(v) for v in self.robot_task],
            "source": self.source,
            "extra": self.extra,
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    def with_human(self, human: dict[str, Gaussian], source: str | None = None) -> "DurationModel":
        """A copy with the human-only durations replaced (e.g. fitted from a dataset)."""
        merged = dict(self.human)
        merged.update({k: _check_gaussian(v, f"human.{k}") for k, v in human.items()})
        return DurationModel(merged, list(self.joint), list(self.prepare), list(self.homing),
                             list(self.robot_task), source or self.source, dict(self.extra))

    @staticmethod
    def sample(gaussian: Gaussian, rng: np.random.Generator, minimum: float = 0.5) -> float:
        """One draw of ``N(mean, std^2)``, clipped below at ``minimum`` s (durations are positive)."""
        mean, std = gaussian
        return float(max(minimum, rng.normal(mean, std)))
