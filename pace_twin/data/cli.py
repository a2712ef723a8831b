"""``pace-twin data generate | import | info | plot``."""

from __future__ import annotations

import argparse
import json

__all__ = ["add_commands", "info_dict"]


def add_commands(subparsers) -> None:
    data = subparsers.add_parser("data", help="demonstrations: generate, import, inspect, plot",
                                 description="Demonstration datasets (synthetic or imported Xsens/CSV/NPZ).")
    sub = data.add_subparsers(dest="data_command", metavar="SUBCOMMAND")

    def usage(args: argparse.Namespace) -> int:
        data.print_help()
        return 2

    data.set_defaults(func=usage)

    gen = sub.add_parser("generate", help="write a synthetic dataset directory")
    gen.add_argument("--out", required=True, help="dataset directory to write")
    gen.add_argument("--seed", type=int, default=None, help="seed (default: the built-in dataset's)")
    gen.add_argument("--blunder-probability", type=float, default=None,
                     help="probability that a rail-placing trial has a blunder (default 0.1)")
    gen.set_defaults(func=_generate)

    imp = sub.add_parser("import", help="add recordings (.mvnx, .csv, .npz) to a dataset directory")
    imp.add_argument("files", nargs="+", metavar="FILE")
    imp.add_argument("--action", required=True, help="rail_placing, screw_placing or screwing")
    imp.add_argument("--out", required=True, help="dataset directory (created or extended)")
    imp.add_argument("--split", default="test", help="reference, train, validation or test (default test)")
    imp.add_argument("--subject", type=int, default=None, help="subject id (default: a new one)")
    imp.add_argument("--units", default=None,
                     help="position units of CSV/NPZ files: m, cm, mm (default m, checked for a plausible hand; "
                          "given units are trusted)")
    imp.add_argument("--time-units", default="s", help="time units of CSV/NPZ files: s or ms (default s)")
    imp.add_argument("--dt", type=float, default=0.1, help="resample to this period, s (default 0.1)")
    imp.add_argument("--max-duration", type=float, default=None, metavar="S",
                     help="refuse recordings longer than this, s (default 3600)")
    imp.add_argument("--max-gap", type=float, default=None, metavar="S",
                     help="refuse recordings with a gap between samples longer than this, s (default 1)")
    imp.set_defaults(func=_import)

    info = sub.add_parser("info", help="count and mean duration per action and split")
    info.add_argument("dataset", nargs="?", default=None, metavar="DIR", help="default: the built-in dataset")
    info.add_argument("--json", action="store_true", help="print JSON {action: {split: {count, mean_duration_s}}}")
    info.set_defaults(func=_info)

    plot = sub.add_parser("plot", help="the paper's Fig. 6: references and all trials overlaid (PNG)")
    plot.add_argument("dataset", nargs="?", default=None, metavar="DIR", help="default: the built-in dataset")
    plot.add_argument("--out", required=True, help="PNG file to write")
    plot.set_defaults(func=_plot)


def _generate(args: argparse.Namespace) -> int:
    from pace_twin.data.io import save_dataset
    from pace_twin.data.synthetic import DEFAULT_SEED, generate_dataset

    knobs = {}
    if args.blunder_probability is not None:
        knobs["blunder_probability"] = args.blunder_probability
    seed = DEFAULT_SEED if args.seed is None else args.seed
    ds = generate_dataset(seed, progress=True, **knobs)
    manifest = save_dataset(ds, args.out)
    print(f"wrote {len(ds)} trajectories ({', '.join(ds.actions)}), seed {seed}, to {args.out} ({manifest.name})")
    return 0


def _import(args: argparse.Namespace) -> int:
    from pace_twin.data.io import IMPORT_LIMITS, import_files
    from pace_twin.exceptions import ConfigurationError

    limits = IMPORT_LIMITS
    for flag, field in (("max_duration", "max_duration_s"), ("max_gap", "max_gap_s")):
        value = getattr(args, flag)
        if value is not None:
            if not value > 0:
                raise ConfigurationError(f"--{flag.replace('_', '-')}: expected a number of seconds > 0, got {value}")
            limits = limits._replace(**{field: value})
    new = import_files(args.files, args.action, args.out, split=args.split, subject=args.subject,
                       units=args.units, time_units=args.time_units, dt=args.dt, limits=limits)
    for traj in new:
        print(f"{traj.source} -> {args.out}: {traj.name} ({args.split}), {len(traj)} samples, {traj.duration:.1f} s")
    return 0


def info_dict(ds) -> dict:
    """``{action: {split: {"count": n, "mean_duration_s": x | None}}}`` over every split name."""
    from pace_twin.data.trajectory import SPLITS

    out = {}
    for action in ds.actions:
        out[action] = {}
        for split in SPLITS:
            trajs = ds.split(action, split)
            mean = sum(t.duration for t in trajs) / len(trajs) if trajs else None
            out[action][split] = {"count": len(trajs), "mean_duration_s": None if mean is None else round(mean, 3)}
    return out


def _info(args: argparse.Namespace) -> int:
    from pace_twin.data.io import load_dataset

    ds = load_dataset(args.dataset)
    info = info_dict(ds)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    gen = ds.meta.get("generator")
    made = f"synthetic, generator v{gen['version']}, seed {gen['seed']}" if gen else ds.meta.get("source", "imported")
    print(f"dataset: {args.dataset or 'built-in'} ({made}), dt = {ds.dt} s; count x mean duration per split")
    splits = list(next(iter(info.values()))) if info else []
    print(f"{'action':<15}" + "".join(f"{s:>18}" for s in splits))
    for action, per in info.items():
        cells = [f"{v['count']:>3} x {v['mean_duration_s']:6.1f} s" if v["count"] else f"{0:>3}" for v in per.values()]
        print(f"{action:<15}" + "".join(f"{c:>18}" for c in cells))
    return 0


def _plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pace_twin.data.io import load_dataset
    from pace_twin.data.plot import plot_dataset
    from pace_twin.files import check_output_folder

    check_output_folder(Path(args.out).parent)
    ds = load_dataset(args.dataset)
    plot_dataset(ds, args.out, title=f"Demonstrations: {args.dataset or 'built-in dataset'}")
    print(f"wrote {args.out}")
    return 0
