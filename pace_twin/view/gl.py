"""Choose the OpenGL backend for off-screen rendering, before MuJoCo is first imported.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is imported, so the choice has to be made first.
:func:`configure` does it: headless EGL by default, OSMesa (pure software) as the fallback when EGL
cannot start, and a :class:`GLUnavailableError` naming the Debian packages to install when neither can.
Whether a backend starts is probed in a short subprocess (about 1 s, once per process; the result is
passed on to child processes through ``PACE_TWIN_GL_PROBED``), because a failed backend cannot be
swapped for another inside a process that has already imported ``mujoco``.

GL contexts never cross a fork: every :class:`~pace_twin.view.renderer.FrameRenderer` belongs to the
process that made it, and each worker process makes its own.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from typing import cast

log = logging.getLogger(__name__)

__all__ = ["BACKENDS", "PACKAGES", "GLUnavailableError", "configure", "probe"]

#: Off-screen backends this module selects between, in order of preference.
BACKENDS: tuple[str, ...] = ("egl", "osmesa")

#: Debian/Ubuntu packages that provide each backend's libraries.
PACKAGES: dict[str, str] = {"egl": "libegl1 libegl-mesa0 libgl1-mesa-dri", "osmesa": "libosmesa6"}

#: Values of MUJOCO_GL accepted (``glfw`` needs a display; it is used as given, without a fallback).
VALID_VALUES: tuple[str, ...] = (*BACKENDS, "glfw")

_PROBED_ENV = "PACE_TWIN_GL_PROBED"  # "<backend>" once a probe succeeded in this process or a parent

_PROBE_SCRIPT = """
import os, sys
os.environ["MUJOCO_GL"] = sys.argv[1]
import mujoco
model = mujoco.MjModel.from_xml_string(
    "<mujoco><worldbody><light pos='0 0 1'/><geom type='box' size='.1 .1 .1'/></worldbody></mujoco>")
data = mujoco.MjData(model)
mujoco.mj_forward(model, data)
renderer = mujoco.Renderer(model, 8, 8)
renderer.update_scene(data)
renderer.render()
renderer.close()
"""


class GLUnavailableError(RuntimeError):
    """No OpenGL backend can start in this environment; the message names the packages to install."""


def probe(backend: str, timeout: float = 60.0) -> tuple[bool, str]:
    """Try to render one tiny frame with ``backend`` in a fresh subprocess.

    Returns ``(ok, reason)``: ``reason`` is the last line the failed probe wrote ("" when it worked).
    """
    env = dict(os.environ, MUJOCO_GL=backend)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE_SCRIPT, backend],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        return False, f"the {backend} probe did not finish within {timeout:g} s"
    if proc.returncode == 0:
        return True, ""
    lines = [line.strip() for line in (proc.stderr or proc.stdout).splitlines() if line.strip()]
    return False, lines[-1] if lines else f"exit status {proc.returncode}"


def _install_hint(backends: tuple[str, ...]) -> str:
    if backends == ("glfw",):
        return "glfw needs a display: unset MUJOCO_GL for headless EGL, or set MUJOCO_GL=osmesa"
    packages = " ".join(PACKAGES[b] for b in backends)
    return f"install the system packages: sudo apt-get install {packages}"


def configure(backend: str | None = None) -> str:
    """Select the OpenGL backend and set ``MUJOCO_GL``; returns the backend in use.

    Args:
        backend: ``"egl"``, ``"osmesa"`` or ``"glfw"`` to insist on one (no fallback), or ``None``: the
            value of ``MUJOCO_GL`` when set to ``egl`` or unset means EGL with an OSMesa fallback
            (one line on stderr), ``osmesa``/``glfw`` are used as given.

    Raises:
        ValueError: ``backend`` or ``MUJOCO_GL`` is not one of :data:`VALID_VALUES`, or ``mujoco`` was
            already imported with a different backend.
        GLUnavailableError: no acceptable backend can start; the message gives each backend's error and
            the Debian packages to install.
    """
    source = "backend" if backend is not None else "MUJOCO_GL"
    raw = backend if backend is not None else os.environ.get("MUJOCO_GL", "")
    wanted = raw.strip().lower() or None
    if wanted is not None and wanted not in VALID_VALUES:
        raise ValueError(f"{source}={raw!r}: expected one of {', '.join(VALID_VALUES)}")

    if "mujoco" in sys.modules:  # too late to choose: MuJoCo read MUJOCO_GL when it was imported
        current = os.environ.get("MUJOCO_GL", "").strip().lower() or "glfw"
        if wanted is not None and wanted != current:
            raise ValueError(
                f"{source}={raw!r}: mujoco was already imported with MUJOCO_GL={current!r}; "
                "choose the backend (pace_twin.view.configure) before mujoco is first imported"
            )
        if current == "glfw" and not os.environ.get("DISPLAY"):
            raise GLUnavailableError(
                "mujoco was imported without MUJOCO_GL, so it uses glfw, which needs a display; set "
                "MUJOCO_GL=egl (or call pace_twin.view.configure()) before mujoco is first imported"
            )
        return current

    probed = os.environ.get(_PROBED_ENV)  # set by an earlier configure() here or in a parent process
    if probed and probed == os.environ.get("MUJOCO_GL") and wanted in (None, probed):
        return probed

    strict = backend is not None or wanted in ("osmesa", "glfw")
    candidates: tuple[str, ...] = (cast(str, wanted),) if strict else BACKENDS  # strict: a backend was named
    reasons: list[str] = []
    for i, candidate in enumerate(candidates):
        ok, reason = probe(candidate)
        if ok:
            if i > 0:
                log.warning("EGL could not start (%s); using OSMesa software rendering", reasons[0])
            os.environ["MUJOCO_GL"] = candidate
            os.environ[_PROBED_ENV] = candidate
            return candidate
        reasons.append(reason)
    failures = "; ".join(f"{c}: {r}" for c, r in zip(candidates, reasons))
    raise GLUnavailableError(
        f"no OpenGL backend for off-screen rendering could start ({failures}); {_install_hint(candidates)}"
    )
