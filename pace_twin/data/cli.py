"""``pace-twin data generate | import | info | plot``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from pace_twin.cli_options import add_data, add_json, add_no_progress, add_out, add_seed, write_json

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
    add_out(gen, "dataset directory to write", required=True, metavar="DIR")
    add_seed(gen, "generator seed (default 0)")
    gen.add_argument("--blunder-probability", type=float, default=None,
                     help="probability that a rail-placing trial has a blunder (default 0.1)")
    add_no_progress(gen)
    gen.set_defaults(func=_generate)

    imp = sub.add_parser("import", help="add recordings (.mvnx, .csv, .npz) to a dataset directory")
    imp.add_argument("files", nargs="+", metavar="FILE", help="recordings to import (.mvnx, .csv or .npz)")
    imp.add_argument("--action", required=True, help="rail_placing, screw_placing or screwing")
    add_out(imp, "dataset directory (created or extended)", required=True, metavar="DIR")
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
    _dataset_options(info)
    add_json(info, "write {action: {split: {count, mean_duration_s}}} as JSON to PATH ('-': stdout)",
             nargs="?", const="-")  # a bare --json (the old switch) prints to stdout
    info.set_defaults(func=_info)

    plot = sub.add_parser("plot", help="the paper's Fig. 6: references and all trials overlaid (PNG)")
    _dataset_options(plot)
    add_out(plot, "PNG file to write", required=True)
    plot.set_defaults(func=_plot)


def _dataset_options(parser) -> None:
    """``--data DIR``, and the old positional ``DIR`` (hidden, deprecated)."""
    add_data(parser)
    parser.add_argument("dataset", nargs="?", default=None, metavar="DIR", help=argparse.SUPPRESS)


def _dataset_arg(args) -> str | None:
    if args.dataset is not None and args.data is not None and args.dataset != args.data:
        raise ValueError(f"dataset given twice: --data {args.data} and {args.dataset}")
    if args.dataset is not None:
        print(f"pace-twin data {args.data_command}: a positional DIR is deprecated; use --data {args.dataset}",
              file=sys.stderr)
    return args.data if args.data is not None else args.dataset


def _generate(args: argparse.Namespace) -> int:
    from pace_twin.data.io import save_dataset
    from pace_twin.data.synthetic import generate_dataset

    knobs = {}
    if args.blunder_probability is not None:
        knobs["blunder_probability"] = args.blunder_probability
    ds = generate_dataset(args.seed, progress=not args.no_progress, **knobs)
    manifest = save_dataset(ds, args.out)
    print(f"wrote {len(ds)} trajectories ({', '.join(ds.actions)}), seed {args.seed}, to {args.out} ({manifest.name})")
    return 0


def _import(args: argparse.Namespace) -> int:
    from pace_twin.data.io import import_files
    from pace_twin.data.recording import IMPORT_LIMITS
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

    out: dict[str, Any] = {}
    for action in ds.actions:
        out[action] = {}
        for split in SPLITS:
            trajs = ds.split(action, split)
            mean = sum(t.duration for t in trajs) / len(trajs) if trajs else None
            out[action][split] = {"count": len(trajs), "mean_duration_s": None if mean is None else round(mean, 3)}
    return out


def _info(args: argparse.Namespace) -> int:
    from pace_twin.data.io import load_dataset

    data = _dataset_arg(args)
    ds = load_dataset(data)
    info = info_dict(ds)
    if args.json is not None:
        write_json(args.json, info)
        if args.json == "-":
            return 0
    gen = ds.meta.get("generator")
    made = f"synthetic, generator v{gen['version']}, seed {gen['seed']}" if gen else ds.meta.get("source", "imported")
    print(f"dataset: {data or 'built-in'} ({made}), dt = {ds.dt} s; count x mean duration per split")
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

    data = _dataset_arg(args)
    check_output_folder(Path(args.out).parent)
    ds = load_dataset(data)
    plot_dataset(ds, args.out, title=f"Demonstrations: {data or 'built-in dataset'}")
    print(f"wrote {args.out}")
    return 0
