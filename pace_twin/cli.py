"""The ``pace-twin`` command: ``pace-twin data | tune | train | eval | twin | render | bench | live ...``.

Each area registers its own sub-commands in ``pace_twin/<area>/cli.py`` through
``add_commands(subparsers)``; those modules import their heavy dependencies inside the handlers so that
``--help`` stays instant.
"""

from __future__ import annotations

import argparse
import faulthandler
import importlib
import os
import signal
import sys

from pace_twin import __version__
from pace_twin.cli_options import configure_logging

#: Modules that contribute sub-commands, in the order they appear in ``--help``.
COMMAND_MODULES = (
    "pace_twin.data.cli",  # data generate | import | info | plot
    "pace_twin.estimators.cli",  # tune
    "pace_twin.policies.cli",  # train, eval
    "pace_twin.twin.cli",  # twin run | fit-durations
    "pace_twin.render.cli",  # render
    "pace_twin.bench.cli",  # bench
    "pace_twin.live.cli",  # live estimate | assist | send
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pace-twin",
        description="Digital-twin benchmark for human progress estimation and proactive robot assistance.",
    )
    parser.add_argument("--version", action="version", version=f"pace-twin {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log messages: -v what the library does (INFO), -vv details (DEBUG)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # an area not built into this checkout
            if exc.name != name:
                raise
            continue
        module.add_commands(subparsers)
    return parser


def _dump_threads_on_sigusr1() -> None:
    """``kill -USR1 <pid>`` prints every thread's traceback on stderr and the run goes on (POSIX; only when
    stderr is a real file: an embedding caller's, e.g. pytest's captured stream, has no descriptor)."""
    if not hasattr(signal, "SIGUSR1"):
        return
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # (io.UnsupportedOperation is both of the last two)
        return
    faulthandler.register(signal.SIGUSR1, file=fd, all_threads=True)


def main(argv: list[str] | None = None) -> int:
    # MuJoCo reads MUJOCO_GL once, when first imported (some command modules import it): headless EGL
    # unless the caller chose (pace_twin.view.gl.configure falls back to OSMesa if mujoco is not yet in).
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    _dump_threads_on_sigusr1()
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        result = args.func(args)
    except KeyboardInterrupt:  # Ctrl-C: what completed was reported by the command; no traceback
        print(f"pace-twin {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        message = user_error(exc)
        if message is None:  # a bug: keep its traceback
            raise
        print(f"pace-twin {args.command}: error: {message}", file=sys.stderr)
        return 2
    return int(result or 0)


def user_error(exc: BaseException) -> str | None:
    """The one-line message for an error the user caused, or None for a bug (which keeps its traceback).

    User errors: :class:`~pace_twin.exceptions.PaceTwinError` and the ``ValueError`` of a bad input, and
    an ``OSError`` on a path the user named (no such file, permission denied, not a folder, disk full).
    """
    if isinstance(exc, ValueError):
        return " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, OSError) and (exc.filename is not None or isinstance(exc, FileNotFoundError)):
        if exc.filename is None:
            return " ".join(str(exc).split())
        where = f"{exc.filename}" + (f" -> {exc.filename2}" if exc.filename2 else "")
        return f"{where}: {exc.strerror or type(exc).__name__}"
    return None


if __name__ == "__main__":
    raise SystemExit(main())
