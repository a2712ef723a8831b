"""One twin episode on one core: its real-time factor, where the time goes, and what `bench twin --episodes
200` costs for five policies on two cores (issue 12, section 6).

    PYTHONPATH=. MUJOCO_GL=egl .venv/bin/python benchmarks/bench_twin_episode.py [--policy pace] [--seed 0]
        [--cpu 0] [--estimate-seeds 2] [--episodes 200] [--workers 2] [--json out.json]

1. The process is pinned to one CPU (``--cpu``) with one thread per numerical library, as a suite worker is.
2. A warm-up episode pays the process's one-time costs (imports, numba compilation, estimator preparation
   caches): what each suite worker pays once; reported as the worker's start-up.
3. The timed episode (``--policy``, ``--seed``), plain: wall and CPU time from building the runner to the
   end of the episode; the real-time factor is the simulated time (from the robot's start) over the wall time.
4. The same episode again with explicit timers around the twin's existing functions (wrapped for the run,
   restored afterwards; nothing else changes): physics (``mujoco.mj_step``), IK
   (``InverseKinematics.solve``), planning (``motion.plan``), distance queries (``mujoco.mj_geomDistance``)
   and the separation monitor, the human body, the hand sensor, estimator updates, the skills' per-step
   command tables, scene building and estimator preparation. Time is charged to the innermost timed
   function (an IK solve inside planning counts as IK only); "other" is the rest (the episode driver's own
   logic, hand paths, mj_forward). A component the twin does not have is listed as absent.
5. The estimate: ``--estimate-seeds`` episodes of each of the five paper policies, CPU time per episode;
   ``bench twin --episodes N`` on ``--workers`` cores is then about one worker start-up plus the sum of
   ``N x mean CPU per episode`` over the policies divided by the workers (each worker with a core to itself;
   the wall-time version uses the wall times measured here, at this machine's load).
"""

from __future__ import annotations

import argparse
import collections
import importlib
import inspect
import json
import os
import platform
import sys
import time
from contextlib import contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
os.environ.setdefault("MUJOCO_GL", "egl")
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as the suites' workers (pace_twin.bench.executors.WORKER_ENV)

import numpy as np  # noqa: E402

POLICIES = ("explicit", "no-phase", "pace-eu", "pace", "oracle")

#: (component, module, attribute path): what the breakdown times, innermost wins.
TIMED = (
    ("physics (mj_step)", "mujoco", "mj_step"),
    ("distance queries (mj_geomDistance)", "mujoco", "mj_geomDistance"),
    ("separation monitor (besides distance queries)", "pace_twin.twin.safety", "SeparationMonitor.update"),
    ("human body (pose, apply)", "pace_twin.twin.body", "HumanBody.pose"),
    ("human body (pose, apply)", "pace_twin.twin.body", "HumanBody.apply"),
    ("hand sensor (sample, reading)", "pace_twin.twin.sensor", "HandSensor.sample"),
    ("hand sensor (sample, reading)", "pace_twin.twin.sensor", "HandSensor.reading"),
    ("IK (InverseKinematics.solve)", "pace_twin.twin.motion", "InverseKinematics.solve"),
    ("planning (motion.plan)", "pace_twin.twin.motion", "plan"),
    ("skill command tables (SkillExecutor.step)", "pace_twin.twin.skills", "SkillExecutor.step"),
    ("scene build and compile (build_scene)", "pace_twin.twin.scene", "build_scene"),
    ("estimator preparation (prepared)", "pace_twin.estimators.preparation", "prepared"),
)
ESTIMATOR_UPDATES = "estimator updates"
_ESTIMATOR_PACKAGES = ("pace_twin.estimators", "pace_twin.dtw")


class Timers:
    """Exclusive time per component: a call's time minus that of the timed calls inside it."""

    def __init__(self):
        self.seconds = collections.Counter()
        self.calls = collections.Counter()
        self._stack: list[float] = []

    def wrap(self, component: str, fn):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            self._stack.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - t0
                inner = self._stack.pop()
                self.seconds[component] += elapsed - inner
                self.calls[component] += 1
                if self._stack:
                    self._stack[-1] += elapsed

        timed.__wrapped__ = fn
        return timed


def _targets():
    """``(component, owner, name, original)`` for every timed function this twin has, and the components it
    lacks."""
    found, absent = [], []
    for component, module, path in TIMED:
        try:
            owner = importlib.import_module(module)
        except ImportError:
            absent.append(component)
            continue
        *outer, name = path.split(".")
        for part in outer:
            owner = getattr(owner, part, None)
        if owner is None or not hasattr(owner, name):
            absent.append(component)
            continue
        found.append((component, owner, name, getattr(owner, name)))
    for modname, module in sorted(sys.modules.items()):
        if module is None or not modname.startswith(_ESTIMATOR_PACKAGES):
            continue
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ == modname and inspect.isfunction(cls.__dict__.get("update")):
                found.append((ESTIMATOR_UPDATES, cls, "update", cls.__dict__["update"]))
    return found, sorted(set(absent) - {c for c, *_ in found})


_INHERITED = object()  # a timed method its class inherits: restored by deleting the wrapper


@contextmanager
def timed(timers: Timers):
    """Wrap every timed function (also where a module imported it by name) for the block; restore after."""
    found, _ = _targets()
    patched = []
    originals = {id(orig): (component, orig) for component, _, _, orig in found}
    for component, owner, name, orig in found:
        patched.append((owner, name, vars(owner).get(name, _INHERITED)))
        setattr(owner, name, timers.wrap(component, orig))
    for modname, module in list(sys.modules.items()):  # `from pace_twin.twin.motion import plan` and the like
        if module is None or not modname.startswith("pace_twin"):
            continue
        for attr, value in list(vars(module).items()):
            if not isinstance(value, type) and id(value) in originals and originals[id(value)][1] is value:
                patched.append((module, attr, value))
                setattr(module, attr, timers.wrap(originals[id(value)][0], value))
    try:
        yield
    finally:
        for owner, name, value in reversed(patched):
            if value is _INHERITED:
                delattr(owner, name)
            else:
                setattr(owner, name, value)


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def episode(policy: str, seed: int) -> dict:
    """One episode from building its runner to its end: wall, CPU, simulated time, real-time factor."""
    from pace_twin.policies.twin import twin_runner

    w0, c0 = time.perf_counter(), time.process_time()
    runner = twin_runner(policy, seed)
    build = time.perf_counter() - w0
    summary = runner.run()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    sim = float(summary["sim_time_s"]) + float(summary.get("robot_offset_s") or 0.0)
    return {"policy": policy, "seed": seed, "sim_s": sim, "wall_s": wall, "cpu_s": cpu, "build_s": build,
            "rtf_wall": sim / wall, "rtf_cpu": sim / cpu, "done": bool(summary["done"]),
            "decisions": int(summary["decisions"])}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="pace")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cpu", type=int, default=None, help="pin to this CPU (default: the first allowed)")
    parser.add_argument("--estimate-seeds", type=int, default=2, help="episodes per policy for the estimate")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per policy to estimate for")
    parser.add_argument("--workers", type=int, default=2, help="cores to estimate for")
    parser.add_argument("--json", default=None, help="also write the results here")
    args = parser.parse_args(argv)

    cpu = args.cpu if args.cpu is not None else min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    from pace_twin.data import builtin_dataset

    builtin_dataset()
    episode(args.policy, args.seed)  # warm-up
    first = time.perf_counter() - t0
    plain = episode(args.policy, args.seed)
    startup = first - plain["wall_s"]  # imports, data, numba compilation, preparation caches: once per worker
    timers = Timers()
    with timed(timers):
        profiled = episode(args.policy, args.seed)
    _, absent = _targets()
    rows = [{"component": c, "s": s, "share": s / profiled["wall_s"], "calls": timers.calls[c],
             "us_per_call": 1e6 * s / max(timers.calls[c], 1)} for c, s in timers.seconds.most_common()]
    other = profiled["wall_s"] - sum(timers.seconds.values())
    rows.append({"component": "other (driver logic, hand paths, mj_forward, ...)", "s": other,
                 "share": other / profiled["wall_s"], "calls": None, "us_per_call": None})

    per_policy = {}
    for policy in POLICIES:
        eps = [episode(policy, s) for s in range(args.estimate_seeds)]
        per_policy[policy] = {"cpu_s": float(np.mean([e["cpu_s"] for e in eps])),
                              "wall_s": float(np.mean([e["wall_s"] for e in eps])),
                              "sim_s": float(np.mean([e["sim_s"] for e in eps]))}
    cpu_total = sum(args.episodes * v["cpu_s"] for v in per_policy.values())
    wall_total = sum(args.episodes * v["wall_s"] for v in per_policy.values())
    estimate = {"episodes_per_policy": args.episodes, "policies": list(POLICIES), "workers": args.workers,
                "worker_startup_s": startup, "per_policy": per_policy,
                "estimate_cpu_s": startup + cpu_total / args.workers,
                "estimate_wall_s": startup + wall_total / args.workers}
    import mujoco

    result = {
        "command": "benchmarks/bench_twin_episode.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": f"{_cpu_model()}, {os.cpu_count()} cores, pinned to CPU {cpu}",
        "load_avg_start_end": [load0, os.getloadavg()[0]], "mujoco": mujoco.__version__,
        "plain": plain, "profiled": profiled, "breakdown": rows, "absent": absent, "estimate": estimate,
    }
    print(f"{args.policy} seed {args.seed}: {plain['sim_s']:.1f} s simulated in {plain['wall_s']:.2f} s wall "
          f"({plain['rtf_wall']:.1f}x real time), {plain['cpu_s']:.2f} s CPU ({plain['rtf_cpu']:.1f}x); build "
          f"{plain['build_s']:.2f} s; worker start-up {startup:.1f} s; load {load0:.1f}")
    print(f"timed run: {profiled['wall_s']:.2f} s wall ({profiled['rtf_wall']:.1f}x)")
    print("| component | s | share | calls | us/call |\n|---|---|---|---|---|")
    for r in rows:
        calls = "" if r["calls"] is None else r["calls"]
        per = "" if r["us_per_call"] is None else f"{r['us_per_call']:.1f}"
        print(f"| {r['component']} | {r['s']:.3f} | {100 * r['share']:.1f} % | {calls} | {per} |")
    print("absent in this twin: " + (", ".join(absent) or "none"))
    for policy, v in per_policy.items():
        print(f"{policy}: {v['cpu_s']:.2f} s CPU, {v['wall_s']:.2f} s wall per episode ({v['sim_s']:.0f} s simulated)")
    print(f"bench twin --episodes {args.episodes} x {len(POLICIES)} policies on {args.workers} cores: about "
          f"{estimate['estimate_cpu_s'] / 60:.1f} min with a free core per worker, "
          f"{estimate['estimate_wall_s'] / 60:.1f} min at this load")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
