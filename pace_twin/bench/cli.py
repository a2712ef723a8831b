"""``pace-twin bench SUITE [--estimator NAME|module:attr ...] [--data DIR] [--seeds N] [--executor local|ray]
[--address ADDR] [--workers N] [--cell-timeout S] [--out DIR] [--force]``."""

from __future__ import annotations

import argparse

SUITE_NAMES = ("phase", "completion", "assembly", "twin", "robustness", "leaderboard", "quick", "paper")


def add_commands(subparsers) -> None:
    p = subparsers.add_parser(
        "bench", help="run a benchmark suite and write its report",
        description="Run a benchmark suite headless and write report.md, CSV/JSON tables, PNG plots, raw "
                    "results and a manifest. Completed cells are cached under OUT/cells and skipped on a "
                    "re-run (which also re-aggregates); failing cells are reported and retried next time.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="suites: phase (Fig. 9, Figs. 7-8), completion (Table 1, Fig. 10), assembly (Tables 3-4), "
               "twin (policies in physics), robustness (every estimator under perturbations of the test split), leaderboard (one row per estimator), quick (all, small, with one video: `make bench`), paper (all, "
               "paper sizes)")
    p.add_argument("suite", choices=SUITE_NAMES, help="which suite to run")
    p.add_argument("--estimator", action="append", default=[], metavar="NAME|module:attr",
                   help="add an estimator (registered name, entry point of group pace_twin.estimators, or "
                        "module:attr); scored in every part beside the paper's; repeatable")
    p.add_argument("--policy", action="append", default=[], metavar="NAME|DIR",
                   help="add a policy to the assembly and twin parts: a name (built-in or entry point of group "
                        "pace_twin.policies), module:attr, or a trained policy folder (e.g. "
                        "one `pace-twin train --estimator PLUGIN` wrote); repeatable")
    p.add_argument("--data", default=None, metavar="DIR", help="dataset folder (default: the built-in data)")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help="evaluation seeds per policy (assembly; twin: its episode count, at most the suite's "
                        "own in quick/paper); default per suite (1000 for assembly and paper)")
    p.add_argument("--executor", choices=("local", "ray"), default="local", help="local process pool or Ray")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="Ray cluster address (auto or HOST:PORT); without it a local Ray instance is started")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes (local) or CPUs of the local Ray instance (default: all CPUs)")
    p.add_argument("--cell-timeout", type=float, default=None, metavar="S",
                   help="seconds a cell may run before it is reported as timed out and its worker replaced "
                        "(default 14400; 0: no limit)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default: results/SUITE/)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--retrain-policies", action=argparse.BooleanOptionalAction, default=None,
                   help="for the leaderboard, train a PACE policy on each estimator's phase (a PACE policy is "
                        "specific to its estimator's error profile) instead of feeding it to the shipped one; "
                        "default: on in paper, off elsewhere")
    p.add_argument("--retrain-timesteps", type=int, default=None, metavar="N",
                   help="PPO steps of each retrained policy (default 200000)")
    p.add_argument("--force", action="store_true",
                   help="recompute every cell, ignoring the cache under OUT/cells (which is then refreshed)")
    p.set_defaults(func=_bench)


def split_specs(args: list[str]) -> list[str]:
    """``--estimator`` values as specs: ``"a,b"`` is two estimators, but the commas of a parameter list
    (``"os-dtw-wp:gamma=0.3,window=12"``) stay in their spec: a piece holding ``=`` and no ``:`` continues
    the previous spec."""
    specs: list[str] = []
    for arg in args:
        for piece in (s.strip() for s in arg.split(",")):
            if not piece:
                continue
            if specs and "=" in piece and ":" not in piece and "=" in specs[-1]:
                specs[-1] += "," + piece
            else:
                specs.append(piece)
    return specs


def _bench(args) -> int:
    import sys
    from pathlib import Path

    from pace_twin.bench.executors import DEFAULT_CELL_TIMEOUT_S, make_executor
    from pace_twin.bench.suites import SUITES, prepare_gl, run_suite, suite_config
    from pace_twin.files import check_output_folder

    specs = split_specs(args.estimator)
    if args.data is not None and not Path(args.data).is_dir():
        raise FileNotFoundError(f"--data {args.data}: no such dataset folder")
    extra = {"policies": (*SUITES[args.suite].policies, *args.policy)} if args.policy else {}
    if args.retrain_policies is not None:
        extra["retrain_policies"] = args.retrain_policies
    if args.retrain_timesteps is not None:
        if args.retrain_timesteps < 1:
            raise ValueError(f"--retrain-timesteps: expected an integer >= 1, got {args.retrain_timesteps}")
        extra["retrain_timesteps"] = args.retrain_timesteps
    config = suite_config(args.suite, estimators=specs, seeds=args.seeds, **extra,
                          data=str(Path(args.data).resolve()) if args.data else None)
    out = check_output_folder(Path(args.out) if args.out else Path("results") / args.suite)
    command = ["pace-twin", "bench", args.suite, *[f"--estimator={s}" for s in specs],
               *[f"--policy={p}" for p in args.policy], *(["--force"] if args.force else [])]
    if args.retrain_policies is not None:
        command.append("--retrain-policies" if args.retrain_policies else "--no-retrain-policies")
    if args.retrain_timesteps is not None:
        command.append(f"--retrain-timesteps={args.retrain_timesteps}")
    for flag in ("data", "seeds", "executor", "address", "workers", "cell_timeout", "out"):
        if getattr(args, flag) is not None:
            command.append(f"--{flag.replace('_', '-')}={getattr(args, flag)}")
    prepare_gl(config)  # before Ray starts its workers with this environment
    timeout = DEFAULT_CELL_TIMEOUT_S if args.cell_timeout is None else (args.cell_timeout or None)
    with make_executor(args.executor, workers=args.workers, address=args.address, cell_timeout=timeout) as executor:
        result = run_suite(config, out, executor=executor, progress=not args.no_progress, command=command,
                           force=args.force)
    t = result.manifest["timings"]
    print(f"wrote {result.report} ({t['cells']['ran']} cells run, {t['cells']['cached']} cached, "
          f"{t['cells']['failed']} failed; {t['total_s']:.1f} s)")
    for f in result.failures:
        print(f"failed cell {f['id']}: {f['traceback'].strip().splitlines()[-1]}", file=sys.stderr)
    return 1 if result.failures or result.manifest["aggregate_failures"] else 0
