"""Per-step cost of every built-in progress estimator (the paper's and the families beyond it) on the
built-in dataset.

For each action and estimator (tuned parameters from params.json): microseconds per ``update`` call and
per sample through ``update_many`` in blocks of 80 samples (what the PACE environment reveals per
decision step), over the action's test trajectories, best of ``--repeats`` passes. Prints a Markdown
table and, with ``--json FILE``, writes the numbers.

    .venv/bin/python benchmarks/estimators_speed.py [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import time

BLOCK = 80


def measure(est, streams, repeats: int) -> tuple[float, float]:
    n = sum(len(s) for s in streams)
    best_update = best_many = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for s in streams:
            est.start()
            for x in s:
                est.update(x)
        best_update = min(best_update, (time.perf_counter() - t0) / n)
        t0 = time.perf_counter()
        for s in streams:
            est.start()
            for i in range(0, len(s), BLOCK):
                est.update_many(s[i:i + BLOCK])
        best_many = min(best_many, (time.perf_counter() - t0) / n)
    return best_update, best_many


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()

    from pace_twin.data import builtin_dataset
    from pace_twin.estimators import FAMILIES, available, make

    ds = builtin_dataset()
    names = [n for n in ("nominal", "oe-dtw-eu", "oe-dtw-wp", "os-dtw-eu", "os-dtw-wp", "os-dtw-multi", *FAMILIES)
             if n in available()]
    rows = []
    for action in ds.actions:
        ref = ds.reference(action)
        training = [t.positions for t in ds.split(action, "training")]
        streams = [t.positions for t in ds.split(action, "test")]
        for name in names:
            est = make(name, action=action)
            est.prepare(ref.positions, training, ref.dt)
            est.start()
            est.update_many(streams[0][:5])  # compile / warm up
            upd, many = measure(est, streams, args.repeats)
            rows.append({"action": action, "n_reference": len(ref), "estimator": name, "params": est.params,
                         "update_us": upd * 1e6, "update_many_us_per_sample": many * 1e6,
                         "block_of_80_us": many * 1e6 * BLOCK})
    print(f"{dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, best of {args.repeats}\n")
    print("| action (n ref) | estimator | update (us/step) | update_many (us/sample) | block of 80 (us) |")
    print("| --- | --- | ---: | ---: | ---: |")
    for r in rows:
        print(f"| {r['action']} ({r['n_reference']}) | {r['estimator']} | {r['update_us']:.1f} | "
              f"{r['update_many_us_per_sample']:.2f} | {r['block_of_80_us']:.0f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
