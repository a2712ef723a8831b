"""Cost of the separation monitor and the hand sensor per physics step, on a twin episode (issue 12, 3-4).

    .venv/bin/python benchmarks/safety_speed.py [--seed 0] [--seconds 30]

Runs the twin (explicit policy, the first 8 s of each test demonstration) one physics step at a time and,
after every step, times `SeparationMonitor.update` and `HandSensor.sample`, next to the step itself
(physics and the twin's logic) in the same run: the thread's CPU time per call (mean; steady on a shared
machine) and the wall time per call (median, 99th percentile), in microseconds; also the monitor's `mj_geomDistance` calls per update and the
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
    for _ in range(2):  # compile (or load) the numba kernels outside the timing (the second uses them all)
        monitor.update(runner.data, TIMESTEP)
    monitor.reset()
    calls = [0]
    distance = mujoco.mj_geomDistance

    def counted(*a):
        calls[0] += 1
        return distance(*a)

    wall = {"step": [], "monitor": [], "sensor": []}
    cpu = dict.fromkeys(wall, 0)
    per_update = []
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    while not runner.done and runner.time < args.seconds:
        w0, c0 = clock(), cpu_clock()
        runner.advance(TIMESTEP)
        w1, c1 = clock(), cpu_clock()
        monitor.update(runner.data, TIMESTEP)
        w2, c2 = clock(), cpu_clock()
        sensor.sample(runner.data, runner.time)
        w3, c3 = clock(), cpu_clock()
        for key, w, c in (("step", w1 - w0, c1 - c0), ("monitor", w2 - w1, c2 - c1), ("sensor", w3 - w2, c3 - c2)):
            wall[key].append(w / 1e3)
            cpu[key] += c / 1e3
    # the mj_geomDistance calls, counted in a second pass over the same episode (the counter costs time)
    runner = twin_runner("explicit", seed=args.seed, demonstrations=short)
    monitor.reset()
    safety.mujoco.mj_geomDistance = counted
    while not runner.done and runner.time < args.seconds:
        runner.advance(TIMESTEP)
        calls[0] = 0
        monitor.update(runner.data, TIMESTEP)
        per_update.append(calls[0])
    safety.mujoco.mj_geomDistance = distance
    steps = len(wall["step"])
    monitor.reset()
    print(f"{steps} physics steps ({steps * TIMESTEP:.1f} s simulated), seed {args.seed}, "
          f"robot geoms {len(monitor.robot_geoms)}, human geoms {len(monitor.human_geoms)}")
    for name, key in (("twin step (physics + logic)", "step"), ("SeparationMonitor.update", "monitor"),
                      ("HandSensor.sample", "sensor")):
        xs = np.asarray(wall[key])
        print(f"  {name:30s} CPU mean {cpu[key] / steps:6.1f} us   wall median {np.median(xs):6.1f} us  "
              f"p99 {np.percentile(xs, 99):6.1f} us")
    calls_arr = np.asarray(per_update)
    print(f"  mj_geomDistance calls per update: mean {calls_arr.mean():.2f}, max {calls_arr.max()}, "
          f"zero in {np.mean(calls_arr == 0):.0%} of updates")
    print(f"  monitor + sensor share of the 66.7 us per-step budget at 30x real time: "
          f"{(cpu['monitor'] + cpu['sensor']) / steps / 66.7:.0%} (CPU means)")


if __name__ == "__main__":
    main()
