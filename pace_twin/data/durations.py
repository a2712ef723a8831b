"""Gaussian fits of the human-only actions' durations from demonstrations (paper 2.4.3).

    >>> from pace_twin.tasks import DurationModel
    >>> model = DurationModel.from_task().with_human(fit_human_durations(builtin_dataset()))
"""

from __future__ import annotations

import os

import numpy as np

from pace_twin.data.trajectory import SPLITS, Dataset
from pace_twin.tasks.durations import DurationModel

__all__ = ["fit_human_durations", "default_durations"]


def fit_human_durations(dataset: Dataset, split: str = "training", *, include_reference: bool = True
                        ) -> dict[str, tuple[float, float]]:
    """Per action, the Gaussian ``(mean, std)`` in seconds of the trajectory durations ``(m - 1) * dt``.

    Args:
        dataset: the demonstrations.
        split: which split to fit (default ``training``: train + validation, 20 per action).
        include_reference: also count the reference demonstration (default True: the paper tunes and
            trains on 21 trajectories per action, and docs/methods.md's nominal duration ``t_bar`` averages
            the training trajectories and the reference). Ignored when ``split`` is ``reference``.

    Returns:
        ``{action: (mean, std)}`` for every action of the dataset; ``std`` is the sample standard deviation
        (ddof = 1; 0 for a single trajectory).
    """
    if split not in SPLITS:
        raise ValueError(f"fit_human_durations: unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    fits = {}
    for action in dataset.actions:
        trajs = dataset.split(action, split)
        if include_reference and split != "reference":
            trajs = trajs + dataset.split(action, "reference")
        if not trajs:
            raise ValueError(f"fit_human_durations: action {action!r} has no trajectories in split {split!r}")
        durations = np.array([t.duration for t in trajs])
        std = float(durations.std(ddof=1)) if len(durations) > 1 else 0.0
        fits[action] = (float(durations.mean()), std)
    return fits


def default_durations(dataset: Dataset, split: str, path: str | os.PathLike[str] | None = None) -> DurationModel:
    """``DurationModel.load(path)`` with the human-only durations fitted from ``split`` of ``dataset``: the
    model ``PaceAssembly-v0`` samples its episodes from (and the twin, to sample the same human timings).
    ``path`` None: the file :func:`~pace_twin.tasks.durations.duration_model_path` names."""
    human = fit_human_durations(dataset, split=split)
    where = "DurationModel.load()" if path is None else f"DurationModel.load({str(path)!r})"
    return DurationModel.load(path).with_human(human, source=f"{where} + human fitted on split {split!r}")
