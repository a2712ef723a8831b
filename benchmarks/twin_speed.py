"""Speed of the digital twin: full episodes headless, IK and planning included (issue 6, section 6).

    .venv/bin/python benchmarks/twin_speed.py [--seeds 3] [--policy explicit] [--json out.json]

For each seed: build the twin (scene compile, IK of every goal, planning of every skill, estimators
prepared), run the episode to its end, and time it: wall clock and process CPU time (on a shared machine
the CPU time is the steadier number). The real-time factor is simulated time (from the robot's start,
including the part of its first move before the human starts) over the time taken, construction
included. Also reported: MuJoCo's bare stepping rate of the same scene (robot and cubes at rest), the
skills' durations at the default motion scaling (sorting move per tray slot x bin, the preparatory,
joint and homing actions) and the IK residuals of every workcell goal.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402


def bare_stepping_rate(steps: int = 5000) -> float:
    from pace_twin.twin.robot import HOME_Q
    from pace_twin.twin.scene import build_scene

    scene = build_scene()
    d = mujoco.MjData(scene.model)
    scene.robot.set_q(d, HOME_Q)
    for _ in range(200):
        mujoco.mj_step(scene.model, d)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(scene.model, d)
    return steps / (time.perf_counter() - t0)


def skill_durations() -> dict:
    from pace_twin.tasks.workcell import CUBE_COLOURS
    from pace_twin.twin.runner import nominal_joint_durations
    from pace_twin.twin.scene import TRAY_SLOTS, build_scene
    from pace_twin.twin.skills import SkillLibrary

    lib = SkillLibrary(build_scene().robot)
    moves = {c: [lib.sort(s, c, "cube_0").duration for s in range(len(TRAY_SLOTS))] for c in CUBE_COLOURS}
    out = {
        "sorting_move_s": {c: {"mean": float(np.mean(v)), "min": float(min(v)), "max": float(max(v))}
                           for c, v in moves.items()},
        "sorting_move_mean_s": float(np.mean([x for v in moves.values() for x in v])),
        "prepare_s": [lib.prepare_side().duration, lib.prepare_key(0).duration, lib.prepare_key(1).duration],
        "joint_s": list(nominal_joint_durations(lib)),
        "homing_s": [lib.home_from_side().duration, lib.home_from_handover(0).duration,
                     lib.home_from_handover(1).duration],
        "velocity_scaling": lib.velocity_scaling,
        "acceleration_scaling": lib.acceleration_scaling,
    }
    res = lib.residuals
    out["ik"] = {"goals": len(res), "max_position_mm": 1e3 * max(v[0] for v in res.values()),
                 "max_orientation_deg": float(np.degrees(max(v[1] for v in res.values())))}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--policy", default="explicit")
    parser.add_argument("--json", default=None, help="also write the results here")
    args = parser.parse_args(argv)

    from pace_twin.data import builtin_dataset
    from pace_twin.policies import twin_runner

    builtin_dataset()  # generated once per process, not part of an episode
    twin_runner(args.policy, seed=0)  # warm-up: imports, numba compilation, estimator preparation caches
    episodes = []
    for seed in range(args.seeds):
        w0, c0 = time.perf_counter(), time.process_time()
        runner = twin_runner(args.policy, seed=seed)
        build_wall = time.perf_counter() - w0
        summary = runner.run()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        sim = summary["sim_time_s"] + summary["robot_offset_s"]
        episodes.append({"seed": seed, "sim_s": sim, "wall_s": wall, "cpu_s": cpu, "build_wall_s": build_wall,
                         "rtf_wall": sim / wall, "rtf_cpu": sim / cpu, "cubes_sorted": summary["cubes_sorted"],
                         "cubes_missed": summary["cubes_missed"], "decisions": summary["decisions"]})
        e = episodes[-1]
        print(f"seed {seed}: {sim:6.1f} s simulated, {wall:5.2f} s wall ({e['rtf_wall']:4.1f}x), "
              f"{cpu:5.2f} s CPU ({e['rtf_cpu']:4.1f}x), build {build_wall:.2f} s, "
              f"{e['cubes_sorted']} cubes sorted ({e['cubes_missed']} missed)")
    rate = bare_stepping_rate()
    skills = skill_durations()
    result = {
        "command": "benchmarks/twin_speed.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}",
        "mujoco": mujoco.__version__,
        "policy": args.policy,
        "episodes": episodes,
        "rtf_wall_mean": float(np.mean([e["rtf_wall"] for e in episodes])),
        "rtf_cpu_mean": float(np.mean([e["rtf_cpu"] for e in episodes])),
        "bare_steps_per_s": rate,
        "skills": skills,
    }
    print(f"mean real-time factor: {result['rtf_wall_mean']:.1f}x wall, {result['rtf_cpu_mean']:.1f}x CPU; "
          f"bare mj_step {rate:.0f} steps/s ({rate * 0.002:.0f}x)")
    print(f"sorting move {skills['sorting_move_mean_s']:.2f} s (mean of 9 slots x 4 bins); prepare "
          + " / ".join(f"{x:.2f}" for x in skills["prepare_s"]) + " s; joint "
          + " / ".join(f"{x:.2f}" for x in skills["joint_s"]) + " s; homing "
          + " / ".join(f"{x:.2f}" for x in skills["homing_s"]) + " s")
    print(f"IK: {skills['ik']['goals']} goals, max residual {skills['ik']['max_position_mm']:.3f} mm, "
          f"{skills['ik']['max_orientation_deg']:.3f} deg")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
