"""Wall time of `make test` and `make bench`, set-up done, side by side in one run.

    .venv/bin/python benchmarks/suite_times.py [--target test bench] [--variant NAME=MAKEVARS ...]
                                               [--cold] [--json OUT]

Each target runs the recipe that `make TARGET` runs after its set-up step (read from `make -n`, so the
commands are the Makefile's own, with this interpreter as ``PY``), once per variant, in the order given;
a variant is a name and make variables, e.g. ``serial=TEST_WORKERS=0`` (one process, as `make test` ran
before pytest-xdist) beside ``xdist=`` (the Makefile's defaults). ``--cold`` gives every run an empty
numba cache folder (``NUMBA_CACHE_DIR``), as on a fresh clone; without it the cache is whatever is warm.
Prints, per run: wall seconds, CPU seconds of its processes, pytest's summary line (passed, failed,
...) and the 1-minute load average before and after (other processes on a shared machine slow every
run: compare runs of one invocation, not across invocations). The set-up step itself (scripts/setup.sh) is not timed: on a
prepared checkout it costs seconds, on a fresh one minutes of installing.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import resource
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SETUP = "scripts/setup.sh"


def recipe(target: str, make_vars: list[str]) -> list[str]:
    """The shell lines `make TARGET` runs after its set-up, with this interpreter as PY."""
    out = subprocess.run(["make", "-n", "--no-print-directory", "-C", str(ROOT), f"PY={sys.executable}",
                          *make_vars, target], capture_output=True, text=True, check=True).stdout
    return [line for line in out.splitlines() if line.strip() and SETUP not in line]


def summary_line(text: str) -> str:
    """pytest's last summary line (``608 passed, 1 skipped in 180.2s``), or the last line of the output."""
    lines = [line.strip("= ") for line in text.splitlines() if line.strip()]
    found = [line for line in lines if re.search(r"\d+ (passed|failed|error)", line)]
    return (found or lines or [""])[-1]


def run(target: str, name: str, make_vars: list[str], cold: bool) -> dict:
    lines = recipe(target, make_vars)
    env = dict(os.environ)
    with tempfile.TemporaryDirectory(prefix="suite-times-") as tmp:
        if cold:
            env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba")
        if target == "bench":  # the suite writes results/quick: keep a checkout's own results untouched
            lines = [line.replace("results/quick", str(Path(tmp) / "quick")) for line in lines]
        load_before = os.getloadavg()[0]
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(" && ".join(lines), shell=True, cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU seconds of the run's processes that were waited for (not a Ray instance's own processes): on a
    # quiet machine with C cores the wall time is at least cpu_s / C
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    record = {"target": target, "variant": name, "make_vars": make_vars, "commands": lines, "cold": cold,
              "wall_s": round(wall, 1), "cpu_s": round(cpu, 1), "returncode": proc.returncode, "summary": summary_line(proc.stdout),
              "load_before": round(load_before, 2), "load_after": round(os.getloadavg()[0], 2)}
    print(f"make {target} [{name}{' ' + ' '.join(make_vars) if make_vars else ''}]{' cold' if cold else ''}: "
          f"{record['wall_s']:.1f} s ({record['cpu_s']:.0f} CPU s), rc {proc.returncode}, {record['summary']}, load {record['load_before']:.2f}"
          f" -> {record['load_after']:.2f}", flush=True)
    if proc.returncode:
        print(proc.stdout[-3000:] + proc.stderr[-3000:], file=sys.stderr)
    return record


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", nargs="+", choices=("test", "bench"), default=["test", "bench"])
    parser.add_argument("--variant", nargs="+", default=["default="], metavar="NAME=MAKEVARS",
                        help="name=space-separated make variables, e.g. 'serial=TEST_WORKERS=0' (default: "
                             "the Makefile's own settings)")
    parser.add_argument("--cold", action="store_true", help="an empty numba cache for every run (fresh clone)")
    parser.add_argument("--json", help="write the records here too")
    args = parser.parse_args()
    # the runs get the default Ctrl-C even when this script was started in the background (where SIGINT
    # is ignored, and an ignored signal stays ignored across exec: the tests that interrupt a suite would fail)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    variants = []
    for spec in args.variant:
        name, _, make_vars = spec.partition("=")
        if not name:
            parser.error(f"--variant {spec!r}: expected NAME=MAKEVARS")
        variants.append((name, shlex.split(make_vars)))
    print(f"{platform.node()}: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC",
          flush=True)
    # the variants are `make test` settings: `make bench` runs once, as the Makefile has it
    runs = [(t, name, make_vars) for t in args.target for name, make_vars in (variants if t == "test" else [("-", [])])]
    records = [run(target, name, make_vars, args.cold) for target, name, make_vars in runs]
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": platform.platform(), "cpus": os.cpu_count(),
                                               "python": platform.python_version(), "runs": records}, indent=1))
    return max(r["returncode"] for r in records)


if __name__ == "__main__":
    sys.exit(main())
