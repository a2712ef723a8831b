"""Demonstration data: generation speed and the synthetic dataset's statistics against docs/workcell.md.

    .venv/bin/python benchmarks/data_stats.py [--seeds 20] [--population 300]

Prints a Markdown block for benchmarks/RESULTS.md: time to generate the built-in dataset (best of 3),
save/load times and size, per action and split the mean duration, peak counts (4 per rail, 5 with a
blunder; 3 after the screw-placing transient), the references' height amplitude, the population mean
duration over many subjects (what `_TIME_SCALE` in synthetic.py is calibrated against), and across seeds
the largest deviation of a training-split mean from 22 / 18 / 40 s.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
from scipy.signal import find_peaks

from pace_twin.data import generate_dataset, generate_trajectory, load_dataset, save_dataset

TARGET = {"rail_placing": 22.0, "screw_placing": 18.0, "screwing": 40.0}


def height_peaks(z: np.ndarray) -> int:
    lo, hi = z.min(), z.max()
    # padded with the minimum at the end: a tall subject's rest pose is only ~0.1 m below the last peak
    return len(find_peaks(np.append(z, lo), height=lo + 0.6 * (hi - lo), prominence=0.15)[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--population", type=int, default=300)
    args = parser.parse_args()

    best = min(_timed(generate_dataset)[0] for _ in range(3))
    ds = generate_dataset()
    with tempfile.TemporaryDirectory() as tmp:
        save_s, _ = _timed(lambda: save_dataset(ds, tmp))
        size = sum(p.stat().st_size for p in Path(tmp).rglob("*") if p.is_file())
        load_s, _ = _timed(lambda: load_dataset(tmp))
    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, python {platform.python_version()}")
    print(f"- generate_dataset() (built-in, 3 x 45 trajectories): {best:.3f} s (best of 3)")
    print(f"- save_dataset: {save_s:.2f} s, {size / 1e6:.2f} MB; load_dataset: {load_s:.2f} s")
    print()
    print("| action | split | n | mean duration (s) | std (s) | peaks |")
    print("| --- | --- | --- | --- | --- | --- |")
    for action in ds.actions:
        for split in ("reference", "training", "test"):
            trajs = ds.split(action, split)
            d = np.array([t.duration for t in trajs])
            peaks = Counter()
            for t in trajs:
                z = t.positions[:, 2]
                if action == "screw_placing":
                    z = z[t.phase > t.meta["transient_end_phase"]]
                if action != "screwing":
                    peaks[height_peaks(z)] += 1
            std = f"{d.std(ddof=1):.2f}" if len(d) > 1 else "-"
            shown = ", ".join(f"{k}: {v}" for k, v in sorted(peaks.items())) or "-"
            print(f"| {action} | {split} | {len(d)} | {d.mean():.2f} | {std} | {shown} |")
    print()
    amps = {a: np.ptp(ds.reference(a).positions[:, 2]) for a in ds.actions}
    print("- reference height amplitude (m): " + ", ".join(f"{a} {v:.3f}" for a, v in amps.items()))
    pop = {a: np.array([generate_trajectory(a, s, 1, seed=7).duration for s in range(100, 100 + args.population)])
           for a in ds.actions}
    print(f"- population over {args.population} subjects (seed 7): "
          + ", ".join(f"{a} {v.mean():.2f} s (cv {v.std() / v.mean():.2f})" for a, v in pop.items()))
    worst = {a: 0.0 for a in ds.actions}
    for seed in range(args.seeds):
        other = generate_dataset(seed)
        for a in other.actions:
            mean = np.mean([t.duration for t in other.split(a, "training")])
            worst[a] = max(worst[a], abs(mean / TARGET[a] - 1))
    print(f"- seeds 0..{args.seeds - 1}: largest |training mean / target - 1|: "
          + ", ".join(f"{a} {100 * v:.1f} %" for a, v in worst.items()))


def _timed(fn):
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


if __name__ == "__main__":
    main()
