"""Executors: where cells run. A local process pool (default) or a Ray cluster.

Both run :func:`pace_twin.bench.cells.execute_cell` on plain cell dicts and yield ``(cell, record)``
pairs as cells finish. Workers are fresh interpreters (``spawn`` locally, Ray's own worker processes),
so no GL context, numba or torch state crosses a fork; each worker is pinned to one thread of numba,
OpenMP and BLAS, so a cell's numbers do not depend on how many workers run beside it. A worker lost
mid-run (killed, out of memory) is retried: Ray through ``max_retries``, the local pool by rebuilding
itself and resubmitting the cells it lost.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import traceback
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from pace_twin.bench.cells import Cell, execute_cell

__all__ = ["Executor", "LocalExecutor", "RayExecutor", "make_executor", "WORKER_ENV"]

#: Environment every worker runs with: one thread per library, so results do not depend on the
#: number of workers (reductions keep their order) and workers do not oversubscribe the cores.
WORKER_ENV = {
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}


def _init_worker(env: dict[str, str]) -> None:
    os.environ.update(env)


def _lost_record(cell: Cell, why: str) -> dict:
    return {"id": cell.id, "status": "error", "traceback": why, "artifacts": {}, "wall_s": 0.0}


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


class LocalExecutor(Executor):
    """A ``ProcessPoolExecutor`` of ``workers`` spawned interpreters.

    Args:
        workers: number of worker processes (>= 1).
        max_retries: how many times a cell whose worker died is resubmitted to a rebuilt pool.
        start_method: ``"spawn"`` (default) or ``"forkserver"``.
    """

    name = "local"

    def __init__(self, workers: int = 2, *, max_retries: int = 2, start_method: str = "spawn"):
        if int(workers) < 1:
            raise ValueError(f"--workers: expected an integer >= 1, got {workers!r}")
        if start_method not in ("spawn", "forkserver"):
            raise ValueError(f"start_method: expected 'spawn' or 'forkserver', got {start_method!r}")
        self.workers = int(workers)
        self.max_retries = int(max_retries)
        self.start_method = start_method
        self._pool: ProcessPoolExecutor | None = None

    def _new_pool(self) -> ProcessPoolExecutor:
        env = {k: os.environ.get(k, v) for k, v in WORKER_ENV.items()}
        return ProcessPoolExecutor(max_workers=self.workers,
                                   mp_context=multiprocessing.get_context(self.start_method),
                                   initializer=_init_worker, initargs=(env,))

    def run(self, cells: Sequence[Cell]) -> Iterator[tuple[Cell, dict]]:
        todo = list(cells)
        attempts = {c.id: 0 for c in todo}
        while todo:
            if self._pool is None:
                self._pool = self._new_pool()
            futures = {self._pool.submit(execute_cell, c.to_dict()): c for c in todo}
            todo = []
            broken = False
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=lambda f: futures[f].id):
                    cell = futures[fut]
                    try:
                        yield cell, fut.result()
                    except BrokenProcessPool:
                        broken = True
                        attempts[cell.id] += 1
                        if attempts[cell.id] > self.max_retries:
                            yield cell, _lost_record(cell, f"worker process lost {attempts[cell.id]} "
                                                     f"times (BrokenProcessPool)\n{traceback.format_exc()}")
                        else:
                            todo.append(cell)
            if broken:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None

    def describe(self) -> dict:
        return {"name": self.name, "workers": self.workers, "start_method": self.start_method,
                "max_retries": self.max_retries}

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class RayExecutor(Executor):
    """Ray tasks, one per cell, each retried up to ``max_retries`` times if its worker is lost.

    Args:
        workers: CPUs of the local Ray instance started when there is no ``address`` (and Ray is not
            already initialised in this process).
        address: ``"auto"`` or ``"HOST:PORT"`` of a running cluster (its nodes need pace-twin installed);
            None starts a local instance (``ray.init(num_cpus=workers, include_dashboard=False)``).
            ``close()`` disconnects, which stops a local instance; if Ray was already initialised in this
            process, that connection is used and left open.
        max_retries: Ray's task retries on worker loss.
    """

    name = "ray"

    def __init__(self, workers: int = 2, *, address: str | None = None, max_retries: int = 3):
        import ray

        if int(workers) < 1:
            raise ValueError(f"--workers: expected an integer >= 1, got {workers!r}")
        self.workers = int(workers)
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

        refs = {self._remote.remote(c.to_dict()): c for c in cells}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                cell = refs[ref]
                try:
                    yield cell, ray.get(ref)
                except Exception:  # the task failed past its retries (worker lost each time)
                    yield cell, _lost_record(cell, traceback.format_exc())

    def describe(self) -> dict:
        import ray

        info = {"name": self.name, "workers": self.workers, "address": self.address,
                "max_retries": self.max_retries, "ray": ray.__version__}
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


def make_executor(name: str = "local", *, workers: int | None = None, address: str | None = None) -> Executor:
    """``"local"`` or ``"ray"``; ``workers`` defaults to the number of CPUs (at least 1)."""
    workers = workers if workers is not None else max(1, os.cpu_count() or 1)
    if name == "local":
        if address:
            raise ValueError("--address: only used with --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(workers, address=address)
    raise ValueError(f"--executor: expected 'local' or 'ray', got {name!r}")
