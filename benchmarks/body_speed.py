"""What the human's body costs per physics step, beside the physics step itself.

    .venv/bin/python benchmarks/body_speed.py [--json OUT]

Per human-only action, the first test demonstration replayed at the physics rate (the hand path the twin
follows, ``ReplayPath``): ``HumanBody.pose`` alone, ``pose`` then ``apply`` (the mocap writes), and
``mujoco.mj_step`` of the full scene (Panda at rest, body posed), each the best of 3 passes over the path,
in microseconds per step; and how many of the path's targets were out of reach (clamped).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import mujoco

from pace_twin.data import builtin_dataset
from pace_twin.twin.body import HumanBody
from pace_twin.twin.hand import ReplayPath
from pace_twin.twin.scene import TIMESTEP, build_scene


def _best(fn, n: int, rounds: int = 3) -> float:
    best = float("inf")
    for _ in range(rounds):
        t = time.perf_counter()
        fn()
        best = min(best, (time.perf_counter() - t) / n)
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the numbers here too")
    args = parser.parse_args()
    scene = build_scene()
    m, d = scene.model, mujoco.MjData(scene.model)
    dataset = builtin_dataset()
    rows = {}
    for action in dataset.actions:
        traj = dataset.split(action, "test")[0]
        body = HumanBody.for_trajectory(traj).bind(m)
        path = ReplayPath(traj.positions, traj.dt, 0.0, TIMESTEP)
        targets = [path.position(k * TIMESTEP) for k in range(int(round(path.duration / TIMESTEP)) + 1)]
        body.apply(d, body.pose(targets[0]))  # compiles the kernels (cached on disk after the first run)

        def poses():
            for p in targets:
                body.pose(p)

        def applied():
            for p in targets:
                body.apply(d, body.pose(p))

        def steps():
            for _ in targets:
                mujoco.mj_step(m, d)

        rows[action] = {"steps": len(targets), "pose_us": round(_best(poses, len(targets)), 2),
                        "pose_apply_us": round(_best(applied, len(targets)), 2),
                        "mj_step_us": round(_best(steps, len(targets)), 2)}
        body.clamped = 0
        poses()
        rows[action]["clamped"] = body.clamped
    out = {"machine": platform.processor() or platform.machine(), "mujoco": mujoco.__version__, "rows": rows}
    print("action         steps  pose us  pose+apply us  mj_step us  clamped")
    for action, r in rows.items():
        print(f"{action:14s} {r['steps']:6d} {r['pose_us']:8.2f} {r['pose_apply_us']:14.2f} {r['mj_step_us']:11.2f}"
              f" {r['clamped']:8d}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
