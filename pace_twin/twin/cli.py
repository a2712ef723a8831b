"""``pace-twin twin run`` (one episode headless) and ``pace-twin twin fit-durations`` (measure the robot)."""

from __future__ import annotations

import logging

from pace_twin.cli_options import (
    add_data,
    add_json,
    add_no_progress,
    add_out,
    add_seed,
    add_seeds,
    dataset_kwargs,
    write_json,
)

log = logging.getLogger(__name__)

#: Fewer measured durations of an action than this and its fitted standard deviation means little.
MIN_SPREAD_SAMPLES = 3

__all__ = ["add_commands", "fit_durations", "duration_model_from"]


def add_commands(subparsers) -> None:
    p = subparsers.add_parser("twin", help="the MuJoCo digital twin: run an episode, measure durations",
                              description="The MuJoCo digital twin of the workcell.")
    sub = p.add_subparsers(dest="twin_command", metavar="TWIN_COMMAND")
    r = sub.add_parser("run", help="one episode of a policy headless; writes the JSON summary",
                       description="Run one episode of a policy in the twin (physics, IK and planning "
                                   "included) and write its summary: sim_time_s, wall_time_s, cubes_sorted, "
                                   "joint_actions_done, waits, cost, actions, ik_residuals.")
    r.add_argument("--policy", required=True,
                   help="explicit, no-phase, pace-eu, pace, oracle, or a trained policy folder")
    add_seed(r, "episode seed (default 0)")
    r.add_argument("--split", default="test", help="demonstrations the human replays (default test)")
    add_data(r)
    r.add_argument("--estimator", default=None, help="override the estimator the policy uses")
    r.add_argument("--lam", type=float, default=3.0, help="weight of human idle time (default 3)")
    r.add_argument("--max-decisions", type=int, default=100, help="stop after this many decisions (default 100)")
    r.add_argument("--faults", default=None, metavar="KEY=VALUE[,KEY=VALUE]",
                   help="inject faults: grasp_slip (probability a robot grasp slips), part_offset (metres of "
                        "random misplacement of the side and keys on the warehouse table), hand_late (seconds "
                        "the hand arrives late at each hand-over); e.g. grasp_slip=0.2,hand_late=1.5")
    r.add_argument("--unstretched", action="store_true",
                   help="replay the drawn demonstrations at their recorded durations (default: time-warped to the "
                        "human durations PaceAssembly-v0 draws on the same seed)")
    r.add_argument("--sensor", choices=("xsens", "ideal"), default="xsens",
                   help="the hand sensor the estimator reads: Xsens MVN's errors and latency (default) or ideal")
    add_json(r, "write the episode summary as JSON to PATH ('-': stdout)")
    r.set_defaults(func=_run)

    f = sub.add_parser("fit-durations", help="measure the robot's durations in the twin; write the duration model",
                       description="Run episodes in the twin and fit, from their physics-timed actions, the "
                                   "Gaussians of the sorting moves (per colour), the preparatory, joint and "
                                   "homing actions (per joint action); write the duration model that "
                                   "PaceAssembly-v0 loads (human durations kept from the current model).")
    add_seeds(f, 5, f"episodes (seeds 0..N-1), default 5; fewer than {MIN_SPREAD_SAMPLES} samples of an action "
                    "make its spread meaningless (a warning says so)")
    f.add_argument("--policy", default="explicit", help="policy driving the episodes (default explicit)")
    f.add_argument("--split", default="test", help="demonstrations the human replays (default test)")
    add_data(f)
    add_out(f, "output JSON (default: duration_model.json in the user data directory, which every command "
               "then loads unless $PACE_TWIN_DURATIONS names another file)", metavar="FILE")
    add_no_progress(f)
    f.set_defaults(func=_fit)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _run(args) -> int:
    from pathlib import Path

    from pace_twin.files import check_output_folder
    from pace_twin.policies.twin import run_twin_episode
    from pace_twin.twin.faults import parse_faults

    faults = parse_faults(args.faults or "")  # a bad key or value: a one-line error before anything runs
    if args.json and args.json != "-":
        check_output_folder(Path(args.json).parent, "--json")
    summary = run_twin_episode(args.policy, args.seed, split=args.split, estimator=args.estimator, lam=args.lam,
                               max_decisions=args.max_decisions, faults=faults, unstretched=args.unstretched,
                               sensor=args.sensor, **dataset_kwargs(args))
    write_json(args.json, summary)
    if args.json == "-":
        return 0
    print(f"{summary['policy']} seed {summary['seed']}: {summary['sim_time_s']:.1f} s simulated in "
          f"{summary['wall_time_s']:.1f} s ({summary['real_time_factor']:.0f}x real time), "
          f"{summary['cubes_sorted']} cubes sorted, {summary['joint_actions_done']} joint actions, "
          f"cost {summary['cost']:.1f}, {summary['end_reason']}" + (f" -> {args.json}" if args.json else ""))
    return 0


def fit_durations(seeds: int = 5, policy: str = "explicit", split: str = "test", progress: bool = True, **kwargs):
    """Run ``seeds`` episodes of ``policy`` (a name or a policy object) and fit the robot's Gaussians from
    their actions (physics time): :func:`duration_model_from` of their summaries.

    Returns ``(DurationModel, samples)``: the current model (``DurationModel.load()``) with ``robot_task``
    (per colour), ``prepare``, ``joint`` and ``homing`` (per joint action) replaced by the measured mean
    and standard deviation, and the raw durations per key.
    """
    from tqdm.auto import tqdm

    from pace_twin.policies.twin import run_twin_episode

    if seeds < 1:
        raise ValueError(f"--seeds: expected at least 1 episode, got {seeds}")
    summaries = []
    for seed in tqdm(range(seeds), desc="twin episodes", unit="ep", disable=not progress):
        summaries.append(run_twin_episode(policy, seed, split=split, **kwargs))
        log.info("fit-durations: seed %d: %.1f s simulated, %d actions", seed, summaries[-1]["sim_time_s"],
                 len(summaries[-1]["actions"]))
    return duration_model_from(summaries, f"pace-twin twin fit-durations --seeds {seeds} --policy "
                                          f"{getattr(policy, 'name', policy)} --split {split}")


def duration_model_from(summaries: list[dict], source: str):
    """``(DurationModel, samples)`` fitted from twin episode summaries (``pace-twin twin run`` JSON): the
    robot's Gaussians from their actions, the human's kept from ``DurationModel.load()``. The homing after
    the last joint action never runs (the episode ends with that joint action): its duration is the
    planned skill's."""
    import numpy as np

    from pace_twin.tasks.chair_assembly import JOINT_ACTIONS
    from pace_twin.tasks.cube_sorting import ROBOT_TASK_ACTIONS
    from pace_twin.tasks.durations import DurationModel
    from pace_twin.twin.motion import DEFAULT_ACCELERATION_SCALING, DEFAULT_VELOCITY_SCALING

    samples: dict[str, list[float]] = {}
    planned: dict[str, float] = {}
    for summary in summaries:
        for j, h in zip(JOINT_ACTIONS, summary["timeline"]["homing"]):
            planned[f"homing_{j.id}"] = h
        for a in summary["actions"]:
            if a["actor"] == "robot":  # sort_<colour>, prepare_A<l>, homing_A<l>
                samples.setdefault(a["action"], []).append(a["duration"])
            elif a["actor"] == "joint":
                samples.setdefault(f"joint_{a['id']}", []).append(a["duration"])

    few: dict[str, int] = {}

    def gaussian(key: str) -> tuple[float, float]:
        x = samples.get(key)
        if not x and key in planned:  # the episode ends with the last joint action: its homing is planned only
            x = samples[key] = [planned[key]]
        elif x and len(x) < MIN_SPREAD_SAMPLES:
            few[key] = len(x)
        if not x:
            raise ValueError(f"fit-durations: no {key} action in {len(summaries)} episode(s); run more seeds")
        std = float(np.std(x, ddof=1)) if len(x) > 1 else 0.0
        return round(float(np.mean(x)), 4), round(std, 4)  # physics time comes in 2 ms steps

    base = DurationModel.load()
    fitted = {
        "joint": [gaussian(f"joint_{j.id}") for j in JOINT_ACTIONS],
        "prepare": [gaussian(f"prepare_{j.id}") for j in JOINT_ACTIONS],
        "homing": [gaussian(f"homing_{j.id}") for j in JOINT_ACTIONS],
        "robot_task": [gaussian(r.name) for r in ROBOT_TASK_ACTIONS],
    }
    if few:
        log.warning("fit-durations: %s measured fewer than %d times in %d episode(s): their standard deviations "
                    "are not meaningful (a single sample gives 0); run more seeds",
                    ", ".join(f"{k} ({n}x)" for k, n in sorted(few.items())), MIN_SPREAD_SAMPLES, len(summaries))
    model = DurationModel(
        human=dict(base.human),
        **fitted,
        source=source,
        extra={"samples": {k: len(v) for k, v in sorted(samples.items())},
               "few_samples": dict(sorted(few.items())),
               "human_source": base.source,
               "velocity_scaling": DEFAULT_VELOCITY_SCALING, "acceleration_scaling": DEFAULT_ACCELERATION_SCALING},
    )
    return model, samples


def _fit(args) -> int:
    from pace_twin.tasks.durations import DURATIONS_ENV, user_duration_path

    model, _ = fit_durations(args.seeds, args.policy, args.split, progress=not args.no_progress,
                             **dataset_kwargs(args))
    out = args.out or user_duration_path()
    model.save(out)
    names = ("red", "green", "blue", "yellow")
    print("sorting moves: " + ", ".join(f"{n} {m:.2f} ± {s:.2f} s" for n, (m, s) in zip(names, model.robot_task)))
    for key in ("prepare", "joint", "homing"):
        print(f"{key}: " + ", ".join(f"A{i + 1} {m:.2f} ± {s:.2f} s" for i, (m, s) in enumerate(getattr(model, key))))
    print(f"-> {out}")
    import os

    if os.environ.get(DURATIONS_ENV, "").strip():
        print(f"note: ${DURATIONS_ENV} names {os.environ[DURATIONS_ENV]}, which every command loads instead")
    elif args.out:
        print(f"use this model with: export {DURATIONS_ENV}={out}")
    return 0
