"""``pace-twin train`` and ``pace-twin eval``."""

from __future__ import annotations

from pace_twin.cli_options import add_data, add_no_progress, add_out, add_seed, add_seeds, dataset_kwargs

__all__ = ["add_commands"]


def add_commands(subparsers) -> None:
    p = subparsers.add_parser("train", help="train a PACE policy with PPO in PaceAssembly-v0",
                              description="Train a PACE policy (SB3 PPO, CPU) in the abstract POMDP; writes "
                                          "model.zip, vecnormalize.pkl, config.json, learning_curve.csv and "
                                          "learning_curve.png, all together once training is done.")
    p.add_argument("--estimator", default="os-dtw-wp", help="progress estimator name (default os-dtw-wp)")
    p.add_argument("--no-phase", action="store_true", help="PACE w/o phase (the phase entry is 0)")
    p.add_argument("--timesteps", type=int, default=200_000, help="PPO timesteps (decisions), default 200000")
    add_seed(p, "seed of PPO and of the environments (default 0)")
    p.add_argument("--split", default="train", help="demonstrations replayed in training (default train)")
    p.add_argument("--lam", type=float, default=3.0, help="weight of human idle time (default 3)")
    p.add_argument("--n-envs", type=int, default=None, help="vectorised environments (default 8)")
    p.add_argument("--net-arch", default=None, help="hidden layer sizes, e.g. 64,64")
    add_data(p, "dataset folder whose demonstrations training replays (default: the built-in dataset)")
    add_out(p, "output folder", required=True, metavar="DIR")
    add_no_progress(p)
    p.set_defaults(func=_train)

    e = subparsers.add_parser("eval", help="evaluate policies over seeds (the paper's Tables 3 and 4)",
                              description="Evaluate policies in PaceAssembly-v0 on the same seeds; writes "
                                          "results.json, results.md, results.csv and episodes.csv.")
    e.add_argument("--policies", default="explicit,no-phase,pace-eu,pace,oracle",
                   help="comma-separated policy names, module:attr paths or trained policy folders (default the "
                        "five names)")
    add_seeds(e, 1000, "number of seeds (0..N-1), default 1000")
    e.add_argument("--split", default="test", help="train or test (default test)")
    e.add_argument("--lam", type=float, default=3.0, help="weight of human idle time (default 3)")
    add_data(e)
    add_out(e, "output folder", required=True, metavar="DIR")
    add_no_progress(e)
    e.set_defaults(func=_eval)


def _train(args) -> int:
    from pace_twin.exceptions import ConfigurationError
    from pace_twin.files import check_output_folder
    from pace_twin.policies.ppo import train

    check_output_folder(args.out)
    if args.timesteps < 1:
        raise ConfigurationError(f"--timesteps: expected an integer >= 1, got {args.timesteps}")
    hp = {}
    if args.n_envs is not None:
        if args.n_envs < 1:
            raise ConfigurationError(f"--n-envs: expected an integer >= 1, got {args.n_envs}")
        hp["n_envs"] = args.n_envs
    if args.net_arch:
        try:
            hp["net_arch"] = [int(x) for x in args.net_arch.split(",")]
        except ValueError:
            raise ValueError(f"--net-arch: expected comma-separated integers, got {args.net_arch!r}") from None
    config = train(args.out, estimator=args.estimator, phase=not args.no_phase, timesteps=args.timesteps,
                   seed=args.seed, split=args.split, lam=args.lam, progress=not args.no_progress,
                   command=_train_command(args), **dataset_kwargs(args), **hp)
    print(f"trained {config['timesteps']} steps in {config['wall_time_s']} s; final mean episode cost "
          f"{config['final_mean_episode_cost']:.2f}; wrote {args.out}")
    return 0


def _train_command(args) -> str:
    """The ``pace-twin train`` command line that reproduces this run."""
    parts = ["pace-twin", "train", "--estimator", args.estimator]
    if args.no_phase:
        parts.append("--no-phase")
    parts += ["--timesteps", str(args.timesteps), "--seed", str(args.seed), "--split", args.split]
    if args.lam != 3.0:
        parts += ["--lam", str(args.lam)]
    if args.n_envs is not None:
        parts += ["--n-envs", str(args.n_envs)]
    if args.net_arch:
        parts += ["--net-arch", args.net_arch]
    if args.data is not None:
        parts += ["--data", args.data]
    return " ".join(parts + ["--out", args.out])


def _eval(args) -> int:
    from pace_twin.files import check_output_folder
    from pace_twin.policies import evaluate

    check_output_folder(args.out)
    names = [n.strip() for n in args.policies.split(",") if n.strip()]
    if not names:
        raise ValueError("--policies: expected at least one policy name")
    if args.seeds < 1:
        raise ValueError(f"--seeds: expected a number of seeds >= 1, got {args.seeds}")
    env_kwargs = {"lam": args.lam, **dataset_kwargs(args)}
    result = evaluate(names, args.seeds, args.split, env_kwargs=env_kwargs, progress=not args.no_progress)
    result.save(args.out)
    print(result.to_markdown())
    return 0
