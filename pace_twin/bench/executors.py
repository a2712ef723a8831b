"""Executors: where cells run. A local pool of worker processes (default) or a Ray cluster.

Both run :func:`pace_twin.bench.cells.execute_cell` on plain cell dicts and yield ``(cell, record)``
pairs as cells finish. Workers are fresh interpreters (``spawn`` locally, Ray's own worker processes),
so no GL context, numba or torch state crosses a fork; each worker is pinned to one thread of numba,
OpenMP and BLAS, so a cell's numbers do not depend on how many workers run beside it.

Failures stay with the cell that caused them: a worker lost mid-cell (killed, out of memory, a plug-in
calling ``os._exit``) charges an attempt to that cell only, which is retried on a fresh worker (Ray:
``max_retries`` of that task); a cell running longer than ``cell_timeout`` seconds is reported as
timed out and its worker is killed and replaced (Ray: ``ray.cancel``). On SIGINT (KeyboardInterrupt in
the parent) every worker is stopped at once and the interrupt goes on to the caller; workers ignore
SIGINT themselves, so a Ctrl-C in the terminal reaches only the parent.
"""

from __future__ import annotations

import atexit
import collections
import multiprocessing
import os
import signal
import sys
import time
import traceback
import weakref
from collections.abc import Iterator, Sequence
from multiprocessing.connection import wait as wait_for
from typing import cast

from pace_twin.bench.cells import Cell, execute_cell
from pace_twin.exceptions import ConfigurationError

__all__ = ["Executor", "LocalExecutor", "RayExecutor", "make_executor", "WORKER_ENV", "DEFAULT_CELL_TIMEOUT_S"]

#: Environment every worker runs with: one thread per library, so results do not depend on the
#: number of workers (reductions keep their order) and workers do not oversubscribe the cores.
WORKER_ENV = {
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}

#: Default per-cell time limit, s: generous (the paper suite's longest cell, the full-episode video, takes
#: well under an hour on one core); a cell past it is reported and its worker replaced.
DEFAULT_CELL_TIMEOUT_S = 4 * 3600.0


def _check_timeout(cell_timeout) -> float | None:
    if cell_timeout is None:
        return None
    value = float(cell_timeout)
    if not value > 0 or value != value:
        raise ConfigurationError(f"--cell-timeout: expected a number of seconds > 0, got {cell_timeout!r}")
    return value


def _check_workers(workers) -> int:
    if isinstance(workers, bool) or int(workers) != workers or int(workers) < 1:
        raise ConfigurationError(f"--workers: expected an integer >= 1, got {workers!r}")
    return int(workers)


def _lost_record(cell: Cell, why: str) -> dict:
    return {"id": cell.id, "status": "error", "traceback": why, "artifacts": {}, "wall_s": 0.0}


def _timeout_record(cell: Cell, seconds: float) -> dict:
    return _lost_record(cell, f"TimeoutError: cell {cell.id} ran past the cell timeout of {seconds:g} s "
                              f"(--cell-timeout); its worker was stopped")


class Executor:
    """Common interface: ``run(cells)`` yields ``(cell, record)`` in completion order; ``close()``."""

    name = "executor"
    workers = 1

    def run(self, cells: Sequence[Cell]) -> Iterator[tuple[Cell, dict]]:
        raise NotImplementedError

    def describe(self) -> dict:
        """What the manifest records about this executor."""
        return {"name": self.name, "workers": self.workers}

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _worker_main(conn, env: dict[str, str]) -> None:
    """A local worker: run the cells sent over ``conn`` one at a time, send back each record."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    os.environ.update(env)
    while True:
        try:
            cell_dict = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        if cell_dict is None:
            return
        record = execute_cell(cell_dict)
        try:
            conn.send(record)
        except OSError:  # BrokenPipeError: the parent is gone (interrupted), nobody is left to report to
            return


class _Worker:
    """One worker process and the pipe to it; ``cell`` is the cell it holds (None when idle)."""

    def __init__(self, context, env: dict[str, str]):
        self.conn, child = context.Pipe()
        # not a daemon, so a cell may start processes of its own (as in a ProcessPoolExecutor's workers);
        # workers still alive when the interpreter exits are stopped by _stop_live_workers
        self.process = context.Process(target=_worker_main, args=(child, env), daemon=False,
                                       name="pace-twin-cell-worker")
        self.process.start()
        child.close()
        _LIVE.add(self)
        self.cell: Cell | None = None
        self.started = 0.0

    def give(self, cell: Cell) -> None:
        self.conn.send(cell.to_dict())
        self.cell, self.started = cell, time.monotonic()

    def stop(self, *, kill: bool = False) -> None:
        """End the process: politely when idle, at once (SIGTERM, then SIGKILL) when ``kill``."""
        if not kill and self.process.is_alive():
            try:
                self.conn.send(None)
            except OSError:
                kill = True
            self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout=2)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(timeout=2)
        self.conn.close()
        _LIVE.discard(self)


#: Workers started and not yet stopped (weakly held).
_LIVE: "weakref.WeakSet[_Worker]" = weakref.WeakSet()


@atexit.register  # registered after multiprocessing's own exit hook, so it runs before that joins children
def _stop_live_workers() -> None:
    for worker in list(_LIVE):
        worker.stop(kill=True)


class LocalExecutor(Executor):
    """``workers`` spawned worker processes, each running one cell at a time.

    Args:
        workers: number of worker processes (>= 1).
        max_retries: how many times a cell whose worker died is run again on a fresh worker.
        cell_timeout: seconds a cell may run before it is reported as timed out and its worker replaced
            (None: no limit).
        start_method: ``"spawn"`` (default) or ``"forkserver"``.
    """

    name = "local"

    def __init__(self, workers: int = 2, *, max_retries: int = 2, cell_timeout: float | None = DEFAULT_CELL_TIMEOUT_S,
                 start_method: str = "spawn"):
        if start_method not in ("spawn", "forkserver"):
            raise ConfigurationError(f"start_method: expected 'spawn' or 'forkserver', got {start_method!r}")
        self.workers = _check_workers(workers)
        self.max_retries = int(max_retries)
        self.cell_timeout = _check_timeout(cell_timeout)
        self.start_method = start_method
        self._context = multiprocessing.get_context(start_method)
        self._idle: list[_Worker] = []

    def _new_worker(self) -> _Worker:
        env = {k: os.environ.get(k, v) for k, v in WORKER_ENV.items()}
        return _Worker(self._context, env)

    def run(self, cells: Sequence[Cell]) -> Iterator[tuple[Cell, dict]]:
        todo = collections.deque(cells)
        attempts = {c.id: 0 for c in todo}
        busy: list[_Worker] = []
        try:
            while todo or busy:
                while todo and len(busy) < self.workers:
                    reused = bool(self._idle)
                    worker = self._idle.pop() if reused else self._new_worker()
                    try:
                        worker.give(todo[0])
                    except OSError:
                        worker.stop(kill=True)
                        if reused:  # an idle worker lost since its last cell: take a fresh one
                            continue
                        raise
                    todo.popleft()
                    busy.append(worker)
                timeout = None
                if self.cell_timeout is not None:
                    now = time.monotonic()
                    timeout = max(0.0, min(w.started + self.cell_timeout for w in busy) - now)
                wait_for([w.conn for w in busy] + [w.process.sentinel for w in busy], timeout=timeout)
                for worker in list(busy):
                    cell = cast(Cell, worker.cell)  # a busy worker runs a cell
                    record = None
                    if worker.conn.poll():
                        try:
                            record = worker.conn.recv()
                        except (EOFError, OSError):  # died while sending
                            record = None
                        else:
                            worker.cell = None
                            busy.remove(worker)
                            self._idle.append(worker)
                            yield cell, record
                            continue
                    if not worker.process.is_alive():  # lost with the cell: charge that cell only
                        busy.remove(worker)
                        worker.stop(kill=True)
                        attempts[cell.id] += 1
                        if attempts[cell.id] > self.max_retries:
                            yield cell, _lost_record(
                                cell, f"WorkerLost: the worker running cell {cell.id} died "
                                      f"{attempts[cell.id]} times (exit code {worker.process.exitcode})")
                        else:
                            todo.appendleft(cell)
                    elif self.cell_timeout is not None and time.monotonic() - worker.started > self.cell_timeout:
                        busy.remove(worker)
                        worker.stop(kill=True)
                        yield cell, _timeout_record(cell, self.cell_timeout)
        except BaseException:  # KeyboardInterrupt, or the consumer gave up: stop the running cells now
            for worker in busy:
                worker.stop(kill=True)
            raise

    def describe(self) -> dict:
        return {"name": self.name, "workers": self.workers, "start_method": self.start_method,
                "max_retries": self.max_retries, "cell_timeout_s": self.cell_timeout}

    def close(self) -> None:
        while self._idle:
            self._idle.pop().stop()


class RayExecutor(Executor):
    """Ray tasks, one per cell, each retried up to ``max_retries`` times if its own worker is lost.

    At most as many tasks as the cluster has CPUs are in flight, so a task's time since submission is its
    running time: past ``cell_timeout`` s it is cancelled (``ray.cancel(force=True)``, which kills its
    worker) and reported. A KeyboardInterrupt cancels every task in flight.

    Args:
        workers: CPUs of the local Ray instance started when there is no ``address`` (and Ray is not
            already initialised in this process).
        address: ``"auto"`` or ``"HOST:PORT"`` of a running cluster (its nodes need pace-twin installed);
            None starts a local instance (``ray.init(num_cpus=workers, include_dashboard=False)``).
            ``close()`` disconnects, which stops a local instance; if Ray was already initialised in this
            process, that connection is used and left open.
        max_retries: Ray's task retries on worker loss.
        cell_timeout: seconds a cell may run (None: no limit).
    """

    name = "ray"

    def __init__(self, workers: int = 2, *, address: str | None = None, max_retries: int = 3,
                 cell_timeout: float | None = DEFAULT_CELL_TIMEOUT_S):
        import ray

        self.workers = _check_workers(workers)
        self.cell_timeout = _check_timeout(cell_timeout)
        self.address = address
        self.max_retries = int(max_retries)
        self._started = False
        if not ray.is_initialized():
            env = dict(WORKER_ENV)
            for key in ("MUJOCO_GL", "PACE_TWIN_GL_PROBED", "PACE_TWIN_PARAMS"):  # GL choice, estimator params
                if key in os.environ:
                    env[key] = os.environ[key]
            if address:
                # The cluster's nodes need pace-twin (and any plug-in) installed, as for any Ray job.
                ray.init(address=address, runtime_env={"env_vars": env}, log_to_driver=False)
            else:
                # Local workers import the same code as this driver (`module:attr` plug-ins included).
                env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p and os.path.isdir(p))
                ray.init(num_cpus=self.workers, include_dashboard=False, object_store_memory=256 * 1024 * 1024,
                         runtime_env={"env_vars": env}, log_to_driver=False)
            self._started = True  # close() disconnects (and stops a local instance this started)
        self._remote = ray.remote(num_cpus=1, max_retries=self.max_retries,
                                  retry_exceptions=False)(execute_cell)

    def run(self, cells: Sequence[Cell]) -> Iterator[tuple[Cell, dict]]:
        import ray

        todo = collections.deque(cells)
        try:
            slots = max(1, int(ray.cluster_resources().get("CPU", self.workers)))
        except Exception:  # no resource view: as many as asked for
            slots = self.workers
        running: dict = {}  # ref -> (cell, submitted)
        try:
            while todo or running:
                while todo and len(running) < slots:
                    cell = todo.popleft()
                    running[self._remote.remote(cell.to_dict())] = (cell, time.monotonic())
                timeout = None
                if self.cell_timeout is not None:
                    first = min(t for _, t in running.values())
                    timeout = max(0.0, first + self.cell_timeout - time.monotonic())
                done, _ = ray.wait(list(running), num_returns=1, timeout=timeout)
                for ref in done:
                    cell, _ = running.pop(ref)
                    try:
                        record = ray.get(ref)
                    except Exception:  # the task failed past its retries (its worker lost each time)
                        record = _lost_record(cell, traceback.format_exc())
                    yield cell, record
                if self.cell_timeout is not None:
                    now = time.monotonic()
                    for ref, (cell, submitted) in list(running.items()):
                        if now - submitted > self.cell_timeout:
                            del running[ref]
                            ray.cancel(ref, force=True)
                            yield cell, _timeout_record(cell, self.cell_timeout)
        except BaseException:
            for ref in running:
                ray.cancel(ref, force=True)
            raise

    def describe(self) -> dict:
        import ray

        info = {"name": self.name, "workers": self.workers, "address": self.address,
                "max_retries": self.max_retries, "cell_timeout_s": self.cell_timeout, "ray": ray.__version__}
        try:
            info["cluster_cpus"] = ray.cluster_resources().get("CPU")
        except Exception:  # describing must never fail a run
            pass
        return info

    def close(self) -> None:
        if self._started:
            import ray

            ray.shutdown()
            self._started = False


def make_executor(name: str = "local", *, workers: int | None = None, address: str | None = None,
                  cell_timeout: float | None = DEFAULT_CELL_TIMEOUT_S) -> Executor:
    """``"local"`` or ``"ray"``; ``workers`` defaults to the number of CPUs (at least 1); ``cell_timeout``
    in seconds (None: no limit)."""
    workers = workers if workers is not None else max(1, os.cpu_count() or 1)
    if name == "local":
        if address:
            raise ConfigurationError("--address: only used with --executor ray")
        return LocalExecutor(workers, cell_timeout=cell_timeout)
    if name == "ray":
        return RayExecutor(workers, address=address, cell_timeout=cell_timeout)
    raise ConfigurationError(f"--executor: expected 'local' or 'ray', got {name!r}")
