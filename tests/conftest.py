import os
import tempfile

# Tests run without a display or GPU: software EGL unless the caller chose otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")

# Tests read only the packaged parameter and duration files: a user's own (tune --write-defaults,
# twin fit-durations, $PACE_TWIN_PARAMS / $PACE_TWIN_DURATIONS) must not change their numbers.
os.environ["XDG_DATA_HOME"] = tempfile.mkdtemp(prefix="pace-twin-tests-data-")
os.environ.pop("PACE_TWIN_PARAMS", None)
os.environ.pop("PACE_TWIN_DURATIONS", None)
