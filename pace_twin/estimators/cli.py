"""``pace-twin tune``: Bayesian tuning of estimator parameters into a parameter file."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from pace_twin.cli_options import add_data, add_no_progress, add_out, add_seed, deprecated_alias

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


def add_commands(subparsers) -> None:
    p = subparsers.add_parser(
        "tune", help="tune estimator parameters (Optuna Gaussian-process sampler)",
        description="Tune gamma (log scale) and window (integer) of a DTW progress estimator to minimise the "
                    "mean phase MSE on the training trajectories of the built-in dataset (or --data DIR).",
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    p.add_argument("--task", required=True, help="action id (rail_placing, screw_placing, screwing) or 'all'")
    p.add_argument("--estimator", default=None,
                   help="oe-dtw-eu, oe-dtw-wp, os-dtw-eu, os-dtw-wp, os-dtw-multi, or 'all'")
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


def run_tune(args) -> int:
    from pace_twin.estimators.parameters import user_params_path, write_tuned_entry
    from pace_twin.estimators.tuning import SEARCH_SPACES, trials_csv, tune
    from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS, check_action
    from pace_twin.files import atomic_write_text

    tasks = list(HUMAN_ONLY_ACTIONS) if args.task == "all" else [check_action(args.task, where="--task")]
    if args.select_truth:
        return _select_truth(args, tasks)
    if args.estimator is None:
        raise ValueError("--estimator: required (a tunable estimator or 'all') unless --select-truth is given")
    if args.estimator == "all":
        names = list(SEARCH_SPACES)
    elif args.estimator in SEARCH_SPACES:
        names = [args.estimator]
    else:
        raise ValueError(f"--estimator: expected one of {', '.join(SEARCH_SPACES)} or 'all', got {args.estimator!r}")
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
    if user_params_path() is not None and user_params_path().resolve() != out.resolve():
        print(f"note: $PACE_TWIN_PARAMS names {user_params_path()}, which overrides {out}")
    elif not args.write_defaults and user_params_path() is None:
        print(f"use these parameters with: export PACE_TWIN_PARAMS={shlex.quote(str(out.resolve()))}")
    return 0


#: Soft-DTW gammas tried by ``--select-truth`` (squared Euclidean distance, positions in metres).
TRUTH_GAMMAS = (0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0)


def _output(args) -> Path:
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


def _dataset(args):
    if args.data:
        from pace_twin.data import load_dataset

        return load_dataset(args.data)
    from pace_twin.data import builtin_dataset

    return builtin_dataset()


def _select_truth(args, tasks) -> int:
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
