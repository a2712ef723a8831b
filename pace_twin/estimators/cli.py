"""``pace-twin tune`` and ``pace-twin check-estimator``: Bayesian tuning of estimator parameters into a
parameter file, and the estimator checker run alone.

    pace-twin tune --task screwing --estimator os-dtw-wp --trials 25 --truth exact --seed 0
    pace-twin tune --task all --estimator all --write-defaults      # the user's default parameter file
    pace-twin check-estimator my_pkg.estimators:MyEstimator

Results go to ``--out FILE`` (default: the file named by ``$PACE_TWIN_PARAMS``, else
``./pace_twin_params.json``); ``--write-defaults`` writes ``params.json`` in the user data directory,
which every command then reads over the packaged defaults. Nothing is written into the installed package
(a developer refreshes the packaged file with ``--write-defaults --out pace_twin/estimators/params.json``).
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pace_twin.cli_options import add_data, add_no_progress, add_out, add_seed, deprecated_alias

if TYPE_CHECKING:
    from pace_twin.data import Dataset

__all__ = ["add_commands"]

EPILOG = """examples:
  pace-twin tune --task screwing --estimator os-dtw-wp --trials 25 --truth exact --seed 0
  pace-twin tune --task all --estimator all --write-defaults    # becomes every command's default
  pace-twin tune --task all --select-truth --write-defaults     # per-task soft-DTW truth gamma
  pace-twin tune --task all --estimator all --write-defaults --out pace_twin/estimators/params.json
                                                                # (developers) refresh the packaged file

Results go to --out FILE (default: the file named by $PACE_TWIN_PARAMS, else ./pace_twin_params.json);
every command reads the file that $PACE_TWIN_PARAMS names. --write-defaults also refreshes each
estimator's action-free defaults (the geometric mean over the tuned actions) and, without --out, writes
params.json in the user data directory, which every command reads when $PACE_TWIN_PARAMS is unset; the
installed package is never written. The trials of each (task, estimator) are saved as
tune_trials_<task>_<estimator>.csv in tuning_trials/ next to the parameter file (or in --trials-dir).
"""


def add_commands(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "tune", help="tune estimator parameters (Optuna Gaussian-process sampler)",
        description="Tune gamma (log scale) and window (integer) of a DTW progress estimator to minimise the "
                    "mean phase MSE on the training trajectories of the built-in dataset (or --data DIR).",
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    p.add_argument("--task", required=True, help="action id (rail_placing, screw_placing, screwing) or 'all'")
    p.add_argument("--estimator", default=None,
                   help="an estimator with a search space (the DTW built-ins, or any plug-in whose class "
                        "declares search_space = {param: (kind, low, high)}), or 'all'")
    p.add_argument("--select-truth", action="store_true",
                   help="instead of tuning an estimator, pick each task's soft-DTW ground-truth gamma (squared "
                        "Euclidean) on a grid as the one that best matches the exact phase of the training split")
    p.add_argument("--trials", type=int, default=25, help="trials per (task, estimator) (default 25)")
    p.add_argument("--truth", default="exact", choices=["exact", "soft-dtw", "linear"],
                   help="ground-truth phase (default exact: the synthetic generator's; the paper used soft-dtw)")
    add_seed(p, "sampler seed (default 0)")
    data = add_data(p)
    deprecated_alias(p, "--dataset", data)
    add_out(p, "parameter file to write (default $PACE_TWIN_PARAMS, else ./pace_twin_params.json; with "
               "--write-defaults: the user data directory's params.json)", metavar="FILE")
    p.add_argument("--write-defaults", action="store_true",
                   help="make the results every command's defaults (see below); never writes the installed package")
    p.add_argument("--trials-dir", default=None, metavar="DIR",
                   help="folder for the trials CSV tables (default: tuning_trials/ next to the parameter file)")
    deprecated_alias(p, "--quiet", add_no_progress(p), flag=True)
    p.set_defaults(func=run_tune)

    c = subparsers.add_parser(
        "check-estimator", help="run check_estimator on one estimator (the check every suite runs first)",
        description="Run pace_twin.estimators.check_estimator on an estimator: interface, outputs in [0, 1], "
                    "determinism, reset, long streams, bad samples raising ValueError with the state "
                    "unchanged, update_many and confidence; prints every check and the per-step cost. Exit "
                    "status 1 when a check fails.")
    c.add_argument("name", metavar="NAME",
                   help="registered name, entry point, or module:attr, optionally with parameters "
                        "(NAME:key=value,... or NAME:FILE.json|FILE.toml)")
    c.add_argument("--json", default=None, metavar="PATH", help="also write the report as JSON to PATH")
    c.set_defaults(func=run_check)


def run_check(args: argparse.Namespace) -> int:
    import dataclasses
    import json

    from pace_twin.estimators import check_estimator, make
    from pace_twin.files import atomic_write_text

    report = check_estimator(make(args.name), raise_on_error=False)
    print(str(report).replace(f"check_estimator({report.estimator})", f"check_estimator({args.name})", 1))
    if args.json:
        atomic_write_text(Path(args.json), json.dumps({"spec": args.name, "passed": report.passed,
                                                       **dataclasses.asdict(report)}, indent=1))
    return 0 if report.passed else 1


def run_tune(args: argparse.Namespace) -> int:
    from pace_twin.estimators.parameters import user_params_path, write_tuned_entry
    from pace_twin.estimators.tuning import search_space, trials_csv, tunable, tune
    from pace_twin.files import atomic_write_text
    from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS, check_action

    tasks = list(HUMAN_ONLY_ACTIONS) if args.task == "all" else [check_action(args.task, where="--task")]
    if args.select_truth:
        return _select_truth(args, tasks)
    if args.estimator is None:
        raise ValueError("--estimator: required (a tunable estimator or 'all') unless --select-truth is given")
    if args.estimator == "all":
        names = tunable()
    else:
        try:
            search_space(args.estimator)
        except ValueError as exc:
            raise ValueError(f"--estimator: {exc} (tunable here: {', '.join(tunable())}, or 'all')") from None
        names = [args.estimator]
    if args.trials < 1:
        raise ValueError(f"--trials: expected an integer >= 1, got {args.trials}")
    out = _output(args)
    trials_dir = Path(args.trials_dir) if args.trials_dir else out.parent / "tuning_trials"
    dataset = _dataset(args)
    command = (f"pace-twin tune --task {args.task} --estimator {args.estimator} --trials {args.trials} "
               f"--truth {args.truth} --seed {args.seed}" + (f" --data {args.data}" if args.data else "")
               + (" --write-defaults" if args.write_defaults else ""))
    for task in tasks:
        for name in names:
            result = tune(task, name, dataset=dataset, trials=args.trials, truth=args.truth, seed=args.seed,
                          progress=not args.no_progress, command=command)
            write_tuned_entry(out, task, name, result.entry(), update_estimator_defaults=args.write_defaults)
            csv_path = trials_dir / f"tune_trials_{task}_{name}.csv"
            atomic_write_text(csv_path, trials_csv(result.trials))
            print(f"{task} {name}: {result.params} mean phase MSE {result.mse:.3g} "
                  f"({len(result.trials)} trials, {result.provenance['seconds']} s) -> {out}, {csv_path}")
    user_path = user_params_path()
    if user_path is not None and user_path.resolve() != out.resolve():
        print(f"note: $PACE_TWIN_PARAMS names {user_params_path()}, which overrides {out}")
    elif not args.write_defaults and user_params_path() is None:
        print(f"use these parameters with: export PACE_TWIN_PARAMS={shlex.quote(str(out.resolve()))}")
    return 0


#: Soft-DTW gammas tried by ``--select-truth`` (squared Euclidean distance, positions in metres).
TRUTH_GAMMAS = (0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0)


def _output(args: argparse.Namespace) -> Path:
    from pace_twin.estimators.parameters import user_default_params_path, user_params_path
    from pace_twin.files import check_output_folder

    if args.out:
        out = Path(args.out)
    elif args.write_defaults:
        out = user_default_params_path()
    else:
        out = user_params_path() or Path("pace_twin_params.json")
    check_output_folder(out.parent)  # before the trials, not after them
    if out.is_dir():
        from pace_twin.exceptions import ConfigurationError

        raise ConfigurationError(f"--out {out}: is a folder; expected a parameter file name")
    return out


def _dataset(args: argparse.Namespace) -> Dataset:
    if args.data:
        from pace_twin.data import load_dataset

        return load_dataset(args.data)
    from pace_twin.data import builtin_dataset

    return builtin_dataset()


def _select_truth(args: argparse.Namespace, tasks: list[str]) -> int:
    import datetime as dt

    from pace_twin.estimators.parameters import write_truth_entry
    from pace_twin.estimators.truth import select_soft_dtw_truth

    out = _output(args)
    dataset = _dataset(args)
    for task in tasks:
        training = dataset.split(task, "training")
        gamma, scores = select_soft_dtw_truth(training, dataset.reference(task), TRUTH_GAMMAS)
        write_truth_entry(out, task, {"gamma": gamma, "metric": "sqeuclidean", "provenance": {
            "command": f"pace-twin tune --task {args.task} --select-truth"
                       + (" --write-defaults" if args.write_defaults else ""),
            "how": "the gamma whose offline soft-DTW phase best matches the exact phase (mean MSE over the "
                   "training split)",
            "mse_vs_exact": {str(g): v for g, v in scores.items()},
            "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")}})
        print(f"{task}: soft-DTW truth gamma {gamma} (MSE vs exact {scores[gamma]:.3g}) -> {out}")
    return 0
