"""Cost of the separation monitor and the hand sensor per physics step, on a twin episode (issue 12, 3-4).

    .venv/bin/python benchmarks/safety_speed.py [--seed 0] [--seconds 30]

Runs the twin (explicit policy, the first 8 s of each test demonstration) one physics step at a time and,
after every step, times `SeparationMonitor.update` and `HandSensor.sample` (perf_counter around each
call), next to the time of the step itself (physics and the twin's logic) in the same run. Prints the
mean, median and 99th percentile in microseconds, the monitor's `mj_geomDistance` calls per update and the
share of a 2 ms physics step budget at 30x real time (66.7 us). The numba kernels are compiled (or loaded
from the on-disk cache) before the timing starts: a one-off of about a second per process.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated seconds to time")
    args = parser.parse_args()
    from pace_twin.data import Trajectory, builtin_dataset
    from pace_twin.policies import twin_runner
    from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS
    from pace_twin.twin import safety
    from pace_twin.twin.scene import TIMESTEP
    from pace_twin.twin.sensor import HandSensor

    ds = builtin_dataset()
    short = {}
    for action in HUMAN_ONLY_ACTIONS:
        t = ds.split(action, "test")[0]
        short[action] = Trajectory(action, t.subject, t.trial, t.dt, t.positions[:81], None, source="first 8 s")
    runner = twin_runner("explicit", seed=args.seed, demonstrations=short)
    monitor = safety.SeparationMonitor(runner.model)
    sensor = HandSensor(runner.model, np.random.default_rng(args.seed))
    monitor.update(runner.data, TIMESTEP)  # compile (or load) the numba kernels outside the timing
    monitor.reset()
    calls = [0]
    distance = mujoco.mj_geomDistance

    def counted(*a):
        calls[0] += 1
        return distance(*a)

    step_us, monitor_us, sensor_us, per_update = [], [], [], []
    while not runner.done and runner.time < args.seconds:
        t0 = time.perf_counter()
        runner.advance(TIMESTEP)
        t1 = time.perf_counter()
        calls[0] = 0
        safety.mujoco.mj_geomDistance = counted
        monitor.update(runner.data, TIMESTEP)
        safety.mujoco.mj_geomDistance = distance
        t2 = time.perf_counter()
        sensor.sample(runner.data, runner.time)
        t3 = time.perf_counter()
        step_us.append((t1 - t0) * 1e6)
        monitor_us.append((t2 - t1) * 1e6)
        sensor_us.append((t3 - t2) * 1e6)
        per_update.append(calls[0])
    monitor.reset()
    print(f"{len(step_us)} physics steps ({len(step_us) * TIMESTEP:.1f} s simulated), seed {args.seed}, "
          f"robot geoms {len(monitor.robot_geoms)}, human geoms {len(monitor.human_geoms)}")
    for name, xs in (("twin step (physics + logic)", step_us), ("SeparationMonitor.update", monitor_us),
                     ("HandSensor.sample", sensor_us)):
        xs = np.asarray(xs)
        print(f"  {name:30s} mean {xs.mean():7.1f} us  median {np.median(xs):7.1f} us  p99 {np.percentile(xs, 99):7.1f} us")
    calls_arr = np.asarray(per_update)
    print(f"  mj_geomDistance calls per update: mean {calls_arr.mean():.2f}, max {calls_arr.max()}, "
          f"zero in {np.mean(calls_arr == 0):.0%} of updates")
    print(f"  monitor + sensor share of the 66.7 us per-step budget at 30x real time: "
          f"{(np.mean(monitor_us) + np.mean(sensor_us)) / 66.7:.0%}")


if __name__ == "__main__":
    main()
