import os
import sys
import tempfile
from pathlib import Path

# Tests run without a display or GPU: software EGL unless the caller chose otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")

# Tests read only the packaged parameter and duration files: a user's own (tune --write-defaults,
# twin fit-durations, $PACE_TWIN_PARAMS / $PACE_TWIN_DURATIONS) must not change their numbers.
os.environ["XDG_DATA_HOME"] = tempfile.mkdtemp(prefix="pace-twin-tests-data-")
os.environ.pop("PACE_TWIN_PARAMS", None)
os.environ.pop("PACE_TWIN_DURATIONS", None)
# ... and never the user's phase-stream cache (session fixtures included; each test module and each test
# then gets its own, below)
os.environ["PACE_TWIN_CACHE"] = tempfile.mkdtemp(prefix="pace-twin-tests-cache-")

import pytest  # noqa: E402

#: The hostile plug-ins of the reliability tests (importable by the workers of the shared Ray instance).
HOSTILE = Path(__file__).parent / "data" / "hostile"


def pytest_sessionstart(session):
    """With pytest-xdist workers (`make test`), compile the DTW kernels into numba's on-disk cache once,
    in the controller, before the workers start (xdist's own hook runs last).

    The test workers, the suites' cell workers and the CLI subprocesses then load the kernels from the
    cache instead of each compiling them at the same time (about 20 s of CPU a process on a fresh clone;
    under a second when the cache is warm). A run in one process skips this: it compiles what its tests
    use, when they use it. Calls only the public API, so it covers whatever kernels the API uses; it
    checks nothing (the tests do)."""
    if hasattr(session.config, "workerinput") or not getattr(session.config.option, "numprocesses", None):
        return  # an xdist worker (the controller warmed the cache), or no workers at all
    import numpy as np

    from pace_twin.dtw import (
        OnlineOSDTW,
        WindowedPearson,
        batch_open_end_phases,
        distance_matrix,
        open_end_phases,
        soft_dtw,
        soft_dtw_alignment,
    )

    rng = np.random.default_rng(0)
    ref, query = np.cumsum(rng.normal(size=(30, 3)), 0), np.cumsum(rng.normal(size=(20, 3)), 0)
    for metric in ("sqeuclidean", WindowedPearson(3)):
        est = OnlineOSDTW(ref, 0.1, metric)
        est.update(query[0])
        est.update_many(query)
        open_end_phases(query, ref, 0.1, metric)
        batch_open_end_phases([query, query[:5]], ref, 0.1, metric)
        soft_dtw(query, ref, 0.1, metric)
        soft_dtw_alignment(query, ref, 0.1, metric)
        distance_matrix(query, ref, metric)


#: The pytest-xdist group (``--dist loadgroup``) of the tests that use the ``ray_instance`` fixture: they run
#: on one worker, one after the other, on one local Ray instance.
RAY_GROUP = "ray"


def _uses_ray(item):
    return "ray_instance" in item.fixturenames


def _group(item):
    """The item's pytest-xdist group: its own ``xdist_group`` mark, else ``RAY_GROUP`` if it uses Ray, else
    its file."""
    mark = item.get_closest_marker("xdist_group")
    if mark is not None:
        return mark.args[0] if mark.args else mark.kwargs.get("name", "default")
    return RAY_GROUP if _uses_ray(item) else item.nodeid.split("::")[0]


def pytest_collection_modifyitems(config, items):
    """On pytest-xdist workers, every test gets its group (``_group``), and the groups with the most
    ``slow`` tests come first (stable otherwise); in a group, a file's tests stay together and the tests
    on Ray come last, one after the other, the files that also have tests without Ray first.

    `make test` hands out whole groups (``--dist loadgroup --no-loadscope-reorder``) in this order: each
    module fixture is built once (a file whose module fixture a Ray test reads is marked into
    ``RAY_GROUP`` whole), the shared Ray instance is started once, and the long end-to-end groups start
    first while the short files fill in at the end, instead of a long one starting last while the other
    worker runs out of work. One process keeps the files' order."""
    if not hasattr(config, "workerinput"):
        return
    slow, first, without_ray = {}, {}, set()
    for index, item in enumerate(items):
        group = _group(item)
        item.add_marker(pytest.mark.xdist_group(group))
        slow[group] = slow.get(group, 0) + (item.get_closest_marker("slow") is not None)
        first.setdefault(group, index)
        if not _uses_ray(item):
            without_ray.add((group, item.path))
    position = {id(item): index for index, item in enumerate(items)}

    def key(item):
        group = _group(item)
        return -slow[group], first[group], _uses_ray(item), (group, item.path) not in without_ray, position[id(item)]

    items.sort(key=key)


@pytest.fixture
def ray_instance(tmp_path_factory):
    """A local Ray instance (2 CPUs), kept for the next test if that one uses it too, else shut down
    (``pytest_runtest_teardown``): on pytest-xdist workers the tests of ``RAY_GROUP`` run one after the
    other, so a run starts one instance instead of one a test (about 5 s each, and as much CPU in Ray's
    own processes); in one process each test gets its own, as the files are not reordered.

    Its workers import this checkout's code and the test plug-ins (the folders on ``sys.path`` and the
    hostile plug-ins' one), run one thread per library (the executors' ``WORKER_ENV``) and keep phase
    streams in a cache of their own, empty when the instance starts, whichever test starts it."""
    ray = pytest.importorskip("ray")
    from pace_twin.bench.executors import WORKER_ENV

    if not ray.is_initialized():
        folders = [str(HOSTILE), *(p for p in sys.path if p and os.path.isdir(p))]
        env = {**WORKER_ENV, "PYTHONPATH": os.pathsep.join(folders),
               "PACE_TWIN_CACHE": str(tmp_path_factory.mktemp("ray-phase-cache"))}
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, object_store_memory=128 * 1024 * 1024,
                 runtime_env={"env_vars": env})
    return ray


def pytest_runtest_teardown(item, nextitem):
    """Shut the shared Ray instance down after a test on it, unless the next test uses it too."""
    ray = sys.modules.get("ray")
    if _uses_ray(item) and not (nextitem is not None and _uses_ray(nextitem)) and ray and ray.is_initialized():
        ray.shutdown()


@pytest.fixture(scope="module", autouse=True)
def _phase_cache_per_module(tmp_path_factory):
    """Every test module gets its own empty phase-stream cache for its module-scoped fixtures.

    Without it they shared the process's cache with the files run before them in the same process, so
    what such a fixture computed and what it read from the cache depended on which files its
    pytest-xdist worker happened to run first."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PACE_TWIN_CACHE", str(tmp_path_factory.mktemp("pace-twin-cache")))
        yield


@pytest.fixture(autouse=True)
def _phase_cache_in_tmp(tmp_path, monkeypatch):
    """Every test gets its own empty phase-stream cache: PACE_TWIN_CACHE in its tmp_path."""
    monkeypatch.setenv("PACE_TWIN_CACHE", str(tmp_path / "pace-twin-cache"))


@pytest.fixture(scope="session")
def short():
    """Shortened test demonstrations ``{action: Trajectory}`` (their first 8 s), to keep twin episodes quick."""
    from pace_twin.data import Trajectory, builtin_dataset
    from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS

    ds = builtin_dataset()
    out = {}
    for action in HUMAN_ONLY_ACTIONS:
        t = ds.split(action, "test")[0]
        out[action] = Trajectory(action, t.subject, t.trial, t.dt, t.positions[:81], None, source="test:first 8 s")
    return out
