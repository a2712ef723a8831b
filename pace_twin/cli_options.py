"""The options every ``pace-twin`` sub-command spells the same way (one vocabulary, one help text each).

``--data DIR`` (a dataset folder; default the built-in dataset), ``--seed N`` (default 0), ``--seeds N``,
``--out PATH``, ``--json PATH``, ``--no-progress``, ``--workers N``. Old spellings that scripts may use stay
as hidden, deprecated aliases (:func:`deprecated_alias`): ``tune --dataset`` and ``tune --quiet``,
``data info DIR`` / ``data plot DIR`` (positional dataset), ``data info --json`` without a path (stdout).
"""

from __future__ import annotations

import argparse
import logging
import sys

__all__ = ["add_data", "add_seed", "add_seeds", "add_out", "add_json", "add_no_progress", "add_workers",
           "deprecated_alias", "write_json", "dataset_kwargs", "configure_logging"]

def add_data(parser: argparse.ArgumentParser, help: str = "dataset folder (default: the built-in dataset)"):
    return parser.add_argument("--data", default=None, metavar="DIR", help=help)


def add_seed(parser: argparse.ArgumentParser, help: str = "random seed (default 0)"):
    return parser.add_argument("--seed", type=int, default=0, metavar="N", help=help)


def add_seeds(parser: argparse.ArgumentParser, default: int | None, help: str):
    return parser.add_argument("--seeds", type=int, default=default, metavar="N", help=help)


def add_out(parser: argparse.ArgumentParser, help: str, *, required: bool = False, metavar: str = "PATH"):
    return parser.add_argument("--out", required=required, default=None, metavar=metavar, help=help)


def add_json(parser: argparse.ArgumentParser, help: str = "also write the JSON summary to PATH ('-': stdout)",
             **kwargs):
    return parser.add_argument("--json", default=None, metavar="PATH", help=help, **kwargs)


def add_no_progress(parser: argparse.ArgumentParser):
    return parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def add_workers(parser: argparse.ArgumentParser, help: str = "worker processes (default: all CPUs)"):
    return parser.add_argument("--workers", type=int, default=None, metavar="N", help=help)


class _Deprecated(argparse.Action):
    """Stores into the new option's ``dest`` and says, once, on stderr, which spelling to use now."""

    def __init__(self, option_strings, dest, new: str, const=None, nargs=None, **kwargs):
        self.new = new
        super().__init__(option_strings, dest, nargs=nargs, const=const, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog}: {option_string} is deprecated; use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, self.const if self.nargs == 0 else values)


def deprecated_alias(parser: argparse.ArgumentParser, old: str, new_action: argparse.Action, *,
                     flag: bool = False):
    """Accept ``old`` as a hidden spelling of ``new_action`` (a flag when ``flag``), with a warning."""
    new = new_action.option_strings[0]
    if flag:
        return parser.add_argument(old, dest=new_action.dest, action=_Deprecated, new=new, nargs=0, const=True,
                                   help=argparse.SUPPRESS)
    return parser.add_argument(old, dest=new_action.dest, action=_Deprecated, new=new, help=argparse.SUPPRESS)


def write_json(path: str | None, doc) -> None:
    """Write ``doc`` as JSON to ``path`` (atomically; ``-`` prints it); nothing when ``path`` is None."""
    import json

    if path is None:
        return
    text = json.dumps(doc, indent=2) + "\n"
    if path == "-":
        sys.stdout.write(text)
        return
    from pace_twin.files import atomic_write_text

    atomic_write_text(path, text)


def dataset_kwargs(args) -> dict:
    """``{"dataset": Dataset}`` loaded from ``--data``, or ``{}`` (the built-in dataset)."""
    if getattr(args, "data", None) is None:
        return {}
    from pace_twin.data import load_dataset

    return {"dataset": load_dataset(args.data)}


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"pace-twin: {record.levelname.lower()}: {record.getMessage()}"


def configure_logging(verbose: int = 0) -> None:
    """Show the library's log records (logger ``pace_twin``) on stderr: warnings by default, INFO with
    ``-v``, DEBUG with ``-vv``. Other libraries' loggers are left as they are."""
    logger = logging.getLogger("pace_twin")
    logger.setLevel(logging.WARNING if verbose <= 0 else logging.INFO if verbose == 1 else logging.DEBUG)
    for handler in list(logger.handlers):
        if getattr(handler, "_pace_twin_cli", False):
            logger.removeHandler(handler)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Formatter())
    handler._pace_twin_cli = True  # type: ignore[attr-defined]  # marks the handler as ours
    logger.addHandler(handler)
