"""The Panda model and its motion stack: mesh size, physics rate, IK and planning times, reach durations.

    .venv/bin/python benchmarks/robot_motion_speed.py [--json OUT]

1. Triangles of the generated low-polygon visual meshes (``assets/panda/*.obj``).
2. Physics steps/s of the Panda alone (2 ms step, position actuators following a planned trajectory,
   and holding still), best of 3.
3. IK solve time (``InverseKinematics.solve`` from home) for the workcell's cube, bin and handover goals
   and for poses of random (self-collision-free) configurations; the median and max, and the iterations;
   the time to the UnreachableGoalError of a goal beyond the arm's reach and of one within it (a TCP
   pointing down 1.75 m above the floor behind the robot).
4. Planning time of ``plan`` (three waypoints) and the durations of a typical reach (home -> above the
   cube tray) and of a whole cube-sorting motion (home, above a tray slot, the slot, above it, above a
   bin, home; the twin's skills add 0.7 s of gripper time) at full limits and at the default scaling.
5. Tracking: the largest joint error while the position actuators follow a sorting motion at full
   limits and at the default scaling.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import mujoco
import numpy as np
import trimesh
from pace_twin.assets import asset_path

from pace_twin.tasks import workcell as wc
from pace_twin.twin.motion import (
    DEFAULT_ACCELERATION_SCALING,
    DEFAULT_VELOCITY_SCALING,
    InverseKinematics,
    plan,
    top_down_rotation,
)
from pace_twin.twin.robot import HOME_Q, PANDA_LIMITS, load_panda


def triangles() -> int:
    return sum(len(trimesh.load(str(p), force="mesh").faces) for p in sorted(asset_path("panda").glob("*.obj")))


def track(model, robot, traj) -> tuple[float, float]:
    """(max joint error rad, physics steps/s) following ``traj`` in MuJoCo."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    step = model.opt.timestep
    n = int(np.ceil(traj.duration / step)) + 100
    q_ref, qd_ref, _ = traj.sample_grid(step * np.arange(1, n + 1))
    err = 0.0
    t0 = time.perf_counter()
    for k in range(n):
        robot.command(data, q_ref[k], qd_ref[k])
        mujoco.mj_step(model, data)
        err = max(err, float(np.abs(data.qpos[robot.qpos_adr] - q_ref[k]).max()))
    return err, n / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = parser.parse_args()
    out: dict = {"machine": platform.platform(), "python": platform.python_version(), "mujoco": mujoco.__version__}
    out["visual_triangles"] = triangles()

    model, robot = load_panda()
    ik = InverseKinematics()
    goals = [(wc.CUBE_SPAWN_CENTRE + [dx, dy, dz], yaw) for dx in (-0.08, 0.08) for dy in (-0.08, 0.08)
             for dz in (0.0, 0.12) for yaw in (0.0, 0.6)]
    goals += [(wc.BINS[c] + [0, 0, 0.2], 0.0) for c in wc.CUBE_COLOURS] + [(wc.HANDOVER_POINT, 0.0)]
    times, cpu, iters = [], [], []
    for p, yaw in goals:
        t0, c0 = time.perf_counter(), time.process_time()
        r = ik.solve(p, top_down_rotation(yaw), q_init=HOME_Q)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        iters.append(r.iterations)
    out["ik_workcell_ms"] = {"median": 1e3 * float(np.median(times)), "max": 1e3 * float(np.max(times)),
                             "cpu_median": 1e3 * float(np.median(cpu)),
                             "iterations_median": float(np.median(iters)), "goals": len(goals)}
    free = InverseKinematics(obstacles=())
    rng = np.random.default_rng(0)
    lo, hi = PANDA_LIMITS.q_min, PANDA_LIMITS.q_max
    times = []
    while len(times) < 50:
        q = rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))
        if free.clearance(q) < 0.01:
            continue  # the hand inside the robot's own base: not a pose to reach
        p, rot = free.tcp_pose(q)
        t0 = time.perf_counter()
        free.solve(p, rot, q_init=HOME_Q)
        times.append(time.perf_counter() - t0)
    out["ik_random_pose_ms"] = {"median": 1e3 * float(np.median(times)), "max": 1e3 * float(np.max(times)), "goals": 50}
    for label, goal in (("beyond_reach", [1.6, 0.0, 1.0]), ("within_reach", [-0.3, 0.0, 1.75])):
        t0 = time.perf_counter()
        try:
            ik.solve(goal, top_down_rotation(), q_init=HOME_Q)
        except ValueError:
            pass
        out[f"ik_unreachable_{label}_ms"] = 1e3 * (time.perf_counter() - t0)

    slot = wc.CUBE_SPAWN_CENTRE
    q_above = ik.solve(slot + [0, 0, 0.12], top_down_rotation(), q_init=HOME_Q).q
    q_at = ik.solve(slot, top_down_rotation(), q_init=HOME_Q).q
    q_bin = ik.solve(wc.BINS["yellow"] + [0, 0, 0.2], top_down_rotation(), q_init=HOME_Q).q
    sorting = np.array([HOME_Q, q_above, q_at, q_above, q_bin, HOME_Q])
    t0 = time.perf_counter()
    for _ in range(200):
        plan(sorting[:3])
    out["plan_3_waypoints_ms"] = 1e3 * (time.perf_counter() - t0) / 200
    for label, scaling in (("full", 1.0), ("default", DEFAULT_VELOCITY_SCALING)):
        acc = 1.0 if scaling == 1.0 else DEFAULT_ACCELERATION_SCALING
        reach = plan(sorting[:2], velocity_scaling=scaling, acceleration_scaling=acc)
        sort = plan(sorting, velocity_scaling=scaling, acceleration_scaling=acc)
        err, rate = max((track(model, robot, sort) for _ in range(3)), key=lambda x: x[1])
        out[f"{label}_scaling"] = {"velocity_scaling": scaling, "acceleration_scaling": acc,
                                   "reach_s": reach.duration, "sorting_motion_s": sort.duration,
                                   "tracking_max_error_rad": err, "steps_per_s_tracking": rate}
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(10000):
            mujoco.mj_step(model, data)
        best = max(best, 10000 / (time.perf_counter() - t0))
    out["steps_per_s_holding"] = best
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        from pace_twin.files import atomic_write_text

        atomic_write_text(args.json, text + "\n")


if __name__ == "__main__":
    main()
