"""One CLI vocabulary: every sub-command spells the shared options the same way and documents each option."""

from __future__ import annotations

import argparse

import pytest

from pace_twin.cli import build_parser, main

#: Old spellings kept as hidden, deprecated aliases (scripts may use them); nothing else may hide.
DEPRECATED = {("tune", "--dataset"), ("tune", "--quiet"), ("data info", "dataset"), ("data plot", "dataset")}

#: Sub-commands that run episodes or read demonstrations take --data; those that show progress take
#: --no-progress.
NEEDS_DATA = {"data info", "data plot", "tune", "train", "eval", "twin run", "twin fit-durations", "render", "bench",
              "live estimate", "live assist", "live twin", "live send"}
NEEDS_NO_PROGRESS = {"data generate", "tune", "train", "eval", "twin fit-durations", "render", "bench", "live twin"}


def _commands(parser: argparse.ArgumentParser, prefix: str = ""):
    """``(name, parser)`` of every runnable (leaf) sub-command."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prefix.strip(), parser
        return
    for name, sub in subs[0].choices.items():
        yield from _commands(sub, f"{prefix} {name}")


COMMANDS = dict(_commands(build_parser()))


def test_every_area_is_walked():
    assert {"data generate", "data import", "data info", "data plot", "tune", "train", "eval", "twin run",
            "twin fit-durations", "render", "bench"} <= set(COMMANDS)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_option_has_help_and_shared_options_are_spelled_alike(name):
    parser = COMMANDS[name]
    flags = {}
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        key = action.option_strings[0] if action.option_strings else action.dest
        if action.help == argparse.SUPPRESS:
            assert (name, key) in DEPRECATED, f"{name} {key}: hidden but not a deprecated alias"
            continue
        assert action.help and action.help.strip(), f"{name} {key}: no help text"
        for flag in action.option_strings:
            flags[flag] = action
    for text in (parser.description or "", parser.epilog or ""):
        assert "``" not in text and ":func:" not in text, f"{name}: raw RST in its description/epilog"
    for old in ("--dataset", "--quiet"):
        assert old not in flags, f"{name}: {old} is spelled --data / --no-progress"
    if "--seed" in flags:
        assert flags["--seed"].type is int and flags["--seed"].default == 0 and not flags["--seed"].required
    if "--seeds" in flags:
        assert flags["--seeds"].type is int and flags["--seeds"].metavar == "N"
    if "--workers" in flags:
        assert flags["--workers"].type is int
    if "--json" in flags:
        assert flags["--json"].metavar == "PATH" and flags["--json"].nargs != 0, f"{name}: --json takes a PATH"
        assert not flags["--json"].required
    if "--no-progress" in flags:
        assert isinstance(flags["--no-progress"], argparse._StoreTrueAction)
    if "--data" in flags:
        assert flags["--data"].metavar == "DIR" and flags["--data"].default is None
    if "--out" in flags:
        assert flags["--out"].nargs is None  # one path
    assert ("--data" in flags) == (name in NEEDS_DATA), f"{name}: --data"
    assert ("--no-progress" in flags) == (name in NEEDS_NO_PROGRESS), f"{name}: --no-progress"


def test_top_level_verbose_and_help_exit_cleanly(capsys):
    parser = build_parser()
    assert parser.parse_args(["-vv", "data", "info"]).verbose == 2
    with pytest.raises(SystemExit) as exc:
        main(["tune", "--help"])
    assert exc.value.code == 0
    assert "``" not in capsys.readouterr().out


def test_only_the_cli_prints():
    """The library reports through ``logging``; ``print`` belongs to the command-line modules."""
    import ast
    from pathlib import Path

    import pace_twin

    root = Path(pace_twin.__file__).parent
    printing = []
    for path in sorted(root.rglob("*.py")):
        if path.name in ("cli.py", "cli_options.py", "__main__.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
                printing.append(f"{path.relative_to(root)}:{node.lineno}")
    assert not printing, f"print() outside the CLI (use logging): {printing}"
