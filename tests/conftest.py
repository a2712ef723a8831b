import os

# Tests run without a display or GPU: software EGL unless the caller chose otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")
