"""Hostile plug-ins (cell functions and estimators) for the reliability tests: they die, hang or lie.

Importable by spawned workers once this folder is on ``sys.path`` (the tests prepend it).
"""

import os
import time


def ok(cell, scratch):
    """A well-behaved cell: returns its label."""
    return {"label": cell.label}


def die(cell, scratch):
    """Kills its own worker process, every time (a plug-in calling ``os._exit``)."""
    os._exit(3)


def hang(cell, scratch):
    """Never returns (a plug-in stuck in a loop)."""
    while True:
        time.sleep(1.0)


class _Base:
    def __init__(self, **params):
        self.params = params

    def prepare(self, reference, training, dt):
        self.n = len(reference)

    def start(self):
        self.k = 0


class PhaseFive(_Base):
    """Returns phase 5.0: outside [0, 1]."""

    def update(self, sample):
        return 5.0


class NaNAfterThree(_Base):
    """Returns NaN from the fourth sample of each stream on."""

    def update(self, sample):
        self.k += 1
        return 0.1 if self.k <= 3 else float("nan")


class DiesInPrepare(_Base):
    """Kills the worker process preparing it."""

    def prepare(self, reference, training, dt):
        os._exit(3)

    def update(self, sample):
        return 0.0


class HangsInPrepare(_Base):
    """Never finishes preparing."""

    def prepare(self, reference, training, dt):
        hang(None, None)

    def update(self, sample):
        return 0.0


def escapes(cell, scratch):
    """Returns an artifact whose path climbs out of the suite's output folder."""
    (scratch / "sub").mkdir()
    (scratch / "sub" / "x.txt").write_text("escaped")
    return {"label": cell.label}


def spawns(cell, scratch):
    """Starts a process of its own (allowed: workers are not daemons)."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    child = ctx.Process(target=time.sleep, args=(0.01,))
    child.start()
    child.join()
    return {"label": cell.label, "child_exit": child.exitcode}
