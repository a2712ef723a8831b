"""A fresh `pace-twin train` with phase streams, cold and warm phase-stream cache, against no-op environments.

    .venv/bin/python benchmarks/train_overhead.py [--timesteps 8192] [--repeat 2] [--cold-numba]

Every run is a fresh process, ``python -m pace_twin train --timesteps N --seed S --no-progress`` (the
training defaults: 8 DummyVecEnv envs, PPO n_steps 128, one torch thread), timed from outside: wall time
and CPU time (user + system of the child, from ``getrusage``), side by side in one run, the kinds
alternated in each round and the best of ``--repeat`` rounds kept. Kinds:

- ``no-phase``: the yardstick, an environment whose phase source costs nothing. ``PaceAssembly-v0`` with
  ``--no-phase`` (the phase entry of the observation is the constant 0; no estimator is built, no phase
  stream is computed or read): the same episodes, durations, rewards and process start-up as the phase
  runs, so the ratio to it is exactly what the phase streams cost a training.
- ``phase, cold cache``: ``--estimator`` (default os-dtw-wp) with an empty ``$PACE_TWIN_CACHE``: every phase
  stream an episode needs is computed (and stored).
- ``phase, warm cache``: the same command again in a new process, the folder now filled by the cold run.
  Target (issue 18): warm / no-phase <= 1.3, and warm / no-op env <= 1.3 (the stricter yardstick).
- ``no-op env``: for context, the same ``train`` with ``benchmarks/env_speed.NoOpEnv`` (same spaces, constant
  observation, 7-decision episodes) in place of ``PaceAssembly-v0``: PPO, torch and the process alone.
- ``phase, cold cache and cold numba`` (``--cold-numba``): also an empty ``$NUMBA_CACHE_DIR``, as on the
  first run after an install (the kernels are compiled).

The numba cache is otherwise left as it is (warm once any earlier run compiled the kernels). The line
``trained N steps in X s`` of each run gives the time in PPO's ``learn`` (the rest is start-up: imports,
the built-in dataset, the environments, saving). Prints a Markdown report; ``--out`` writes JSON too.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: ``train`` with env_speed's NoOpEnv in place of PaceAssembly-v0 (``pace_twin.policies.ppo.training_env``).
_NOOP_CHILD = (
    "import sys\n"
    f"sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})\n"
    "from env_speed import NoOpEnv\n"
    "import pace_twin.policies.ppo as ppo\n"
    "ppo.training_env = lambda **kwargs: NoOpEnv(7)\n"
    "from pace_twin.cli import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)


def _run(argv: list[str], env: dict[str, str]) -> dict[str, float]:
    """Run one child process; its wall and CPU seconds and the ``learn`` seconds it printed."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"train_overhead: {' '.join(argv)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    learn = re.search(r"trained \d+ steps in ([\d.]+) s", proc.stdout)
    return {"wall_s": wall, "cpu_s": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "learn_s": float(learn.group(1)) if learn else float("nan")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--timesteps", type=int, default=8192, help="PPO timesteps of each training (default 8192)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--estimator", default="os-dtw-wp")
    parser.add_argument("--repeat", type=int, default=2, help="rounds; the best of each kind is kept (default 2)")
    parser.add_argument("--cold-numba", action="store_true", help="add a run with empty phase and numba caches")
    parser.add_argument("--out", type=Path, help="also write the results as JSON here")
    args = parser.parse_args()

    kinds = ["no-phase", "phase, cold cache", "phase, warm cache", "no-op env"]
    if args.cold_numba:
        kinds.append("phase, cold cache and cold numba")
    best: dict[str, dict[str, float]] = {}
    load = [os.getloadavg()[0]]
    scratch = Path(tempfile.mkdtemp(prefix="pace-twin-train-overhead-"))
    try:
        # one unrecorded run first: the first process after a while pays for the file system's caches
        _run([sys.executable, "-m", "pace_twin", "train", "--timesteps", "1024", "--no-phase", "--no-progress",
              "--out", str(scratch / "warm-up")], {**os.environ, "PYTHONPATH": str(ROOT)})
        for round_ in range(args.repeat):
            phase_cache = scratch / f"phase-cache-{round_}"  # empty at this round's cold run
            # the baselines first in even rounds, last in odd ones; the warm run always right after the cold one
            order = kinds if round_ % 2 == 0 else [k for k in kinds if "phase," not in k][::-1] + \
                [k for k in kinds if "phase," in k]
            for kind in order:
                out = scratch / f"out-{round_}-{kinds.index(kind)}"
                common = ["train", "--timesteps", str(args.timesteps), "--seed", str(args.seed), "--out", str(out),
                          "--no-progress"]
                env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
                       "PACE_TWIN_CACHE": str(phase_cache), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
                if kind == "no-phase":
                    argv = [sys.executable, "-m", "pace_twin", *common, "--no-phase"]
                elif kind == "no-op env":
                    argv = [sys.executable, "-c", _NOOP_CHILD, *common, "--no-phase"]
                else:
                    argv = [sys.executable, "-m", "pace_twin", *common, "--estimator", args.estimator]
                    if kind.endswith("cold numba"):
                        env["PACE_TWIN_CACHE"] = str(scratch / f"phase-cache-numba-{round_}")
                        env["NUMBA_CACHE_DIR"] = str(scratch / f"numba-cache-{round_}")
                result = _run(argv, env)
                print(f"round {round_ + 1}, {kind}: wall {result['wall_s']:.2f} s, CPU {result['cpu_s']:.2f} s, "
                      f"learn {result['learn_s']:.1f} s", file=sys.stderr, flush=True)
                kept = best.setdefault(kind, dict(result))
                for key, value in result.items():
                    kept[key] = min(kept[key], value)
                shutil.rmtree(out, ignore_errors=True)
            load.append(os.getloadavg()[0])
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

    base = best["no-phase"]
    lines = [f"Fresh-process `pace-twin train --timesteps {args.timesteps} --seed {args.seed}`, estimator "
             f"{args.estimator}, best of {args.repeat} rounds; {platform.node()} ({platform.machine()}, "
             f"{os.cpu_count()} CPUs), {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average "
             f"(1 min) {' / '.join(f'{x:.1f}' for x in load)} (start / after each round).", "",
             "| run | wall s | CPU s | in `learn` s | wall / no-phase | CPU / no-phase |",
             "| --- | --- | --- | --- | --- | --- |"]
    for kind in kinds:
        r = best[kind]
        lines.append(f"| {kind} | {r['wall_s']:.2f} | {r['cpu_s']:.2f} | {r['learn_s']:.1f} | "
                     f"{r['wall_s'] / base['wall_s']:.2f}x | {r['cpu_s'] / base['cpu_s']:.2f}x |")
    warm, noop = best["phase, warm cache"], best["no-op env"]
    lines += ["", f"Target: a fresh train with the cache warm <= 1.3x the no-phase environment: CPU "
                  f"{warm['cpu_s'] / base['cpu_s']:.2f}x, wall {warm['wall_s'] / base['wall_s']:.2f}x; "
                  f"against the no-op env (`NoOpEnv`): CPU {warm['cpu_s'] / noop['cpu_s']:.2f}x, "
                  f"wall {warm['wall_s'] / noop['wall_s']:.2f}x."]
    print("\n".join(lines))
    if args.out is not None:
        args.out.write_text(json.dumps({"timesteps": args.timesteps, "seed": args.seed, "estimator": args.estimator,
                                        "repeat": args.repeat, "load_average": load, "results": best},
                                       indent=2) + "\n")


if __name__ == "__main__":
    main()
