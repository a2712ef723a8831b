import os
import tempfile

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


def pytest_collection_modifyitems(config, items):
    """On pytest-xdist workers, the test files with the most ``slow`` tests come first (stable otherwise).

    `make test` hands out whole files (``--dist loadfile --no-loadscope-reorder``) in this order, so the
    long end-to-end files start first and the short ones fill in at the end (longest first), instead of a
    long file starting last while the other worker runs out of work. One process keeps the files' order."""
    if not hasattr(config, "workerinput"):
        return

    def path(item):
        return item.nodeid.split("::")[0]

    slow = {path(item): 0 for item in items}
    for item in items:
        slow[path(item)] += item.get_closest_marker("slow") is not None
    items.sort(key=lambda item: -slow[path(item)])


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
