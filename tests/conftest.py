import os
import tempfile

# Tests run without a display or GPU: software EGL unless the caller chose otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")

# Tests read only the packaged parameter and duration files: a user's own (tune --write-defaults,
# twin fit-durations, $PACE_TWIN_PARAMS / $PACE_TWIN_DURATIONS) must not change their numbers.
os.environ["XDG_DATA_HOME"] = tempfile.mkdtemp(prefix="pace-twin-tests-data-")
os.environ.pop("PACE_TWIN_PARAMS", None)
os.environ.pop("PACE_TWIN_DURATIONS", None)
# ... and never the user's phase-stream cache (module and session fixtures included; each test then gets
# its own, below)
os.environ["PACE_TWIN_CACHE"] = tempfile.mkdtemp(prefix="pace-twin-tests-cache-")

import pytest  # noqa: E402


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
