"""The paper's Fig. 6 for a dataset: per action, the reference's x, y, z over time, all trials overlaid."""

from __future__ import annotations

import io
import os

import numpy as np

from pace_twin.data.trajectory import Dataset
from pace_twin.files import atomic_write_bytes

__all__ = ["plot_dataset"]


def plot_dataset(ds: Dataset, out: str | os.PathLike, *, title: str | None = None, dpi: int = 110) -> None:
    """Write a PNG: one row per action, columns x, y, z (m) against time (s); the reference in colour,
    every other trajectory (train, validation, test) thin and grey behind it. Atomic write."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    if not ds.actions:
        raise ValueError("plot: the dataset has no trajectories")
    fig, axes = plt.subplots(len(ds.actions), 3, figsize=(13, 3.0 * len(ds.actions)), squeeze=False)
    colours = ("tab:red", "tab:green", "tab:blue")
    for row, action in zip(axes, ds.actions):
        others = [t for split, t in ds.trajectories(action) if split != "reference"]
        refs = ds.split(action, "reference")
        for k, ax in enumerate(row):
            lines = [np.column_stack([t.times, t.positions[:, k]]) for t in others]
            ax.add_collection(LineCollection(lines, colors="0.6", linewidths=0.5, alpha=0.45))
            ax.autoscale_view()
            for t in refs:
                ax.plot(t.times, t.positions[:, k], color=colours[k], lw=1.8, label="reference")
            ax.set_title(f"{action.replace('_', ' ')}: {'xyz'[k]}", fontsize=10)
            ax.set_xlabel("time (s)")
            ax.set_ylabel(f"{'xyz'[k]} (m)")
            ax.grid(alpha=0.3)
        row[0].plot([], [], color="0.6", lw=0.8, label=f"{len(others)} trials")
        row[0].legend(loc="best", fontsize=8)
    fig.suptitle(title or "Right-hand trajectories: reference (colour) and all trials (grey)")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    plt.close(fig)
    atomic_write_bytes(out, buffer.getvalue())
