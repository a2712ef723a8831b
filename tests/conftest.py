import os

# Tests run without a display or GPU: software EGL unless the caller chose otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest


@pytest.fixture(scope="session", autouse=True)
def _phase_cache_for_the_session(tmp_path_factory):
    """The phase-stream cache lives in the session's tmp folder, never the user's (module fixtures too)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PACE_TWIN_CACHE", str(tmp_path_factory.mktemp("pace-twin-cache")))
        yield


@pytest.fixture(autouse=True)
def _phase_cache_in_tmp(tmp_path, monkeypatch):
    """Every test gets its own empty phase-stream cache: PACE_TWIN_CACHE in its tmp_path."""
    monkeypatch.setenv("PACE_TWIN_CACHE", str(tmp_path / "pace-twin-cache"))
