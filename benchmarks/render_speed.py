"""Rendering speed of twin videos: frames/s of render + HUD + MP4 encoding, side by side.

Usage: ``.venv/bin/python benchmarks/render_speed.py [--frames 40] [--rounds 3] [--gl osmesa]``

Records ``--frames`` consecutive twin states (1/30 s apart, from ``--warmup`` s on) of one episode,
then replays the same states through each configuration (shadows / reflections / multisampling on or
off, three resolutions), in ``--rounds`` interleaved rounds so that load from other processes on a
shared machine hits all configurations alike; reports the median over rounds of frames per second for
the whole pipeline (render + HUD + encode) and for each stage, the scene's triangle count, and the
end-to-end ``render_episode`` speed (physics and all twin logic included).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pace_twin.render import configure  # noqa: E402

# The GL backend has to be chosen before mujoco is imported: --gl is read ahead of the other options.
_pre = argparse.ArgumentParser(add_help=False)
_pre.add_argument("--gl", choices=("egl", "osmesa"), default=None)
BACKEND = configure(_pre.parse_known_args()[0].gl)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from pace_twin.policies import twin_runner  # noqa: E402
from pace_twin.render import FrameRenderer, RenderSettings, VideoWriter, draw_hud, render_episode  # noqa: E402

FPS = 30
STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def triangles(model: mujoco.MjModel, settings: RenderSettings) -> dict[str, int]:
    """Triangles MuJoCo draws for the model's visible geoms (groups 0-2): meshes exactly, primitives
    from the tessellation MuJoCo uses for them (``vis.quality.numslices`` x ``numstacks``)."""
    option = mujoco.MjvOption()
    visible = [g for g in range(model.ngeom) if model.geom_group[g] < 6 and option.geomgroup[model.geom_group[g]]]
    slices, stacks = int(model.vis.quality.numslices), int(model.vis.quality.numstacks)
    mesh = prim = 0
    G = mujoco.mjtGeom
    for g in visible:
        kind = model.geom_type[g]
        if model.geom_rgba[g, 3] == 0:
            continue
        if kind == G.mjGEOM_MESH:
            mesh += int(model.mesh_facenum[model.geom_dataid[g]])
        elif kind == G.mjGEOM_BOX:
            prim += 12
        elif kind in (G.mjGEOM_SPHERE, G.mjGEOM_ELLIPSOID):
            prim += 2 * slices * stacks
        elif kind == G.mjGEOM_CAPSULE:
            prim += 2 * slices * stacks + 2 * slices
        elif kind == G.mjGEOM_CYLINDER:
            prim += 4 * slices
        elif kind == G.mjGEOM_PLANE:
            prim += 2
    return {"geoms": len(visible), "mesh_triangles": mesh, "primitive_triangles": prim}


def record_states(policy: str, seed: int, frames: int, warmup_s: float):
    runner = twin_runner(policy, seed)
    runner.advance(warmup_s)  # into the episode, where the robot moves
    states, statuses = [], []
    size = mujoco.mj_stateSize(runner.model, STATE)
    for _ in range(frames):
        state = np.empty(size)
        mujoco.mj_getState(runner.model, runner.data, state, STATE)
        states.append(state)
        statuses.append(runner.status())
        runner.advance(1.0 / FPS)
    return runner, states, statuses


def measure(runner, states, statuses, settings: RenderSettings, camera: str, reflective: bool, tmp: Path) -> dict:
    model, data = runner.model, runner.data
    saved = model.mat_reflectance.copy()
    if reflective:  # the twin's floor is matte: give it a reflectance so that reflections cost something
        model.mat_reflectance[:] = np.maximum(model.mat_reflectance, 0.3)
    t_render = t_hud = t_encode = 0.0
    with FrameRenderer(model, settings) as renderer, VideoWriter(tmp / "bench.mp4", FPS, (settings.width, settings.height)) as video:
        renderer.render(data, camera)  # first frame compiles shaders: not timed
        for state, status in zip(states, statuses):
            mujoco.mj_setState(model, data, state, STATE)
            mujoco.mj_forward(model, data)
            t0 = time.perf_counter()
            frame = renderer.render(data, camera)
            t1 = time.perf_counter()
            draw_hud(frame, status)
            t2 = time.perf_counter()
            video.write(frame)
            t3 = time.perf_counter()
            t_render, t_hud, t_encode = t_render + t1 - t0, t_hud + t2 - t1, t_encode + t3 - t2
    model.mat_reflectance[:] = saved
    n = len(states)
    return {
        "fps": n / (t_render + t_hud + t_encode),
        "render_ms": 1e3 * t_render / n,
        "hud_ms": 1e3 * t_hud / n,
        "encode_ms": 1e3 * t_encode / n,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--policy", default="explicit")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--camera", default="overview")
    parser.add_argument("--warmup", type=float, default=5.0, help="simulated seconds before the recorded states")
    parser.add_argument("--gl", choices=("egl", "osmesa"), default=None, help="insist on a GL backend")
    parser.add_argument("--episode-seconds", type=float, default=10.0, help="length of the end-to-end render")
    args = parser.parse_args(argv)

    runner, states, statuses = record_states(args.policy, args.seed, args.frames, args.warmup)
    configs = [
        ("640x480 shadows off, reflections off (default)", RenderSettings(640, 480), False),
        ("640x480 shadows on, reflections off", RenderSettings(640, 480, shadows=True), False),
        ("640x480 shadows off, reflections on", RenderSettings(640, 480, reflections=True), True),
        ("640x480 shadows on, reflections on", RenderSettings(640, 480, shadows=True, reflections=True), True),
        ("640x480 4x multisampling", RenderSettings(640, 480, multisamples=4), False),
        ("320x240 default", RenderSettings(320, 240), False),
        ("1280x720 default", RenderSettings(1280, 720), False),
    ]
    results: dict[str, list[dict]] = {name: [] for name, _, _ in configs}
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            for name, settings, reflective in configs:
                cast = runner.model.light_castshadow.copy()
                results[name].append(measure(runner, states, statuses, settings, args.camera, reflective, Path(tmp)))
                runner.model.light_castshadow[:] = cast  # FrameRenderer turns a light on for shadows
        t0 = time.perf_counter()
        e2e = render_episode(args.policy, args.seed, Path(tmp) / "episode.mp4", camera=args.camera,
                             seconds=args.episode_seconds, progress=False)
        e2e_wall = time.perf_counter() - t0
    load_after = os.getloadavg()

    tri = triangles(runner.model, RenderSettings())
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    print(f"# render_speed  {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC")
    print(f"machine: {cpu}, {os.cpu_count()} cores; GL backend {BACKEND}; mujoco {mujoco.__version__}")
    print(f"load average before/after: {load_before[0]:.2f} / {load_after[0]:.2f}")
    print(f"scene: {tri['geoms']} visible geoms, {tri['mesh_triangles']} mesh triangles + "
          f"~{tri['primitive_triangles']} primitive triangles; camera {args.camera}; "
          f"{args.frames} frames x {args.rounds} rounds, median")
    print()
    print("| configuration | frames/s (render+HUD+encode) | render ms | HUD ms | encode ms |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for name, runs in results.items():
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        print(f"| {name} | {med['fps']:.1f} | {med['render_ms']:.1f} | {med['hud_ms']:.2f} | {med['encode_ms']:.1f} |")
    print()
    print(f"end to end: render_episode({args.policy!r}, seed={args.seed}, {args.episode_seconds:g} s, 640x480, "
          f"{e2e.codec}): {e2e.frames} frames in {e2e_wall:.1f} s = {e2e.frames / e2e_wall:.1f} frames/s "
          "(twin physics and logic included)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
