"""Off-screen frames of a MuJoCo model from its named cameras: a thin ``mujoco.Renderer`` wrapper.

The costly effects of software rendering (Mesa llvmpipe) are switchable: shadows (one extra depth pass
per light, at ``shadow_size`` squared texels), reflections (the scene drawn a second time mirrored in
reflective planes), the skybox, and multisampling. ``benchmarks/render_speed.py`` measures each.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pace_twin.view.gl import BACKENDS, PACKAGES, GLUnavailableError, configure

if TYPE_CHECKING:
    import mujoco

__all__ = ["FrameRenderer", "RenderSettings", "camera_names", "MAX_SIZE"]

#: Largest picture side, pixels (an off-screen buffer beyond this fails in OpenGL or exhausts memory).
MAX_SIZE = 4096


@dataclass(frozen=True)
class RenderSettings:
    """What a frame looks like and costs.

    Attributes:
        width, height: frame size in pixels.
        shadows: cast shadows (``mjRND_SHADOW``) from the lights the model lets cast them; when none
            does, from its first light (one extra depth pass per casting light).
        reflections: mirror the scene in reflective materials (``mjRND_REFLECTION``; nothing to do
            in a model without a reflective material).
        skybox: draw the skybox texture, if the model has one (``mjRND_SKYBOX``).
        shadow_size: shadow-map side in texels (``model.vis.quality.shadowsize``).
        multisamples: anti-aliasing samples of the off-screen buffer (``model.vis.quality.offsamples``).
    """

    width: int = 640
    height: int = 480
    shadows: bool = False
    reflections: bool = False
    skybox: bool = False
    shadow_size: int = 1024
    multisamples: int = 0

    def __post_init__(self) -> None:
        for name in ("width", "height", "shadow_size"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise ValueError(f"RenderSettings.{name}={value!r}: expected a positive integer")
        if not (16 <= self.width <= MAX_SIZE and 16 <= self.height <= MAX_SIZE):
            raise ValueError(f"RenderSettings size {self.width}x{self.height}: expected 16 to {MAX_SIZE} pixels "
                             "a side")
        if not isinstance(self.multisamples, (int, np.integer)) or self.multisamples < 0:
            raise ValueError(f"RenderSettings.multisamples={self.multisamples!r}: expected an integer >= 0")


def _mujoco() -> Any:
    configure()  # choose MUJOCO_GL before the first import of mujoco
    import mujoco

    return mujoco


def camera_names(model: "mujoco.MjModel") -> tuple[str, ...]:
    """Names of the model's cameras, in model order."""
    mujoco = _mujoco()
    return tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) or str(i) for i in range(model.ncam))


class FrameRenderer:
    """Renders RGB frames ``(height, width, 3) uint8`` of one model from its cameras.

    Owns one GL context, made in the process that creates the renderer: a renderer used after a fork
    raises ``RuntimeError`` (make one per worker process instead). Creating it adjusts the model's
    visual settings only (off-screen buffer size, shadow-map size, multisampling, a shadow-casting
    light when ``shadows`` asks for one), never its physics.
    Use as a context manager or call :meth:`close`.
    """

    def __init__(self, model: "mujoco.MjModel", settings: RenderSettings | None = None) -> None:
        mujoco = _mujoco()
        self.settings = settings = settings or RenderSettings()
        self._model = model
        self._pid = os.getpid()
        self._cameras = camera_names(model)
        vis = model.vis
        vis.global_.offwidth = max(int(vis.global_.offwidth), settings.width)
        vis.global_.offheight = max(int(vis.global_.offheight), settings.height)
        vis.quality.shadowsize = settings.shadow_size
        vis.quality.offsamples = settings.multisamples
        if settings.shadows and model.nlight and not model.light_castshadow.any():
            model.light_castshadow[0] = 1
        try:
            self._renderer = mujoco.Renderer(model, settings.height, settings.width)
        except (ImportError, RuntimeError, OSError, mujoco.FatalError) as exc:
            backend = os.environ.get("MUJOCO_GL", "")
            packages = PACKAGES.get(backend, " ".join(PACKAGES.values()))
            raise GLUnavailableError(
                f"no OpenGL backend for off-screen rendering could start (MUJOCO_GL={backend!r}: {exc}); "
                f"install the system packages: sudo apt-get install {packages}, or set MUJOCO_GL to another "
                f"of {', '.join(BACKENDS)} before mujoco is first imported"
            ) from exc
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = settings.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = settings.reflections
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = settings.skybox

    @property
    def cameras(self) -> tuple[str, ...]:
        """Names of the cameras this renderer can render from."""
        return self._cameras

    def render(self, data: "mujoco.MjData", camera: str) -> np.ndarray:
        """The frame seen from ``camera`` (a camera name of the model) for ``data``: ``(H, W, 3) uint8``."""
        if self._renderer is None:
            raise RuntimeError("FrameRenderer.render called after close()")
        if os.getpid() != self._pid:
            raise RuntimeError(
                "FrameRenderer used in a forked process: GL contexts do not cross a fork; "
                "create a FrameRenderer inside each worker process"
            )
        if camera not in self._cameras:
            raise ValueError(f"camera={camera!r}: expected one of {', '.join(self._cameras) or '(no cameras)'}")
        self._renderer.update_scene(data, camera=camera)
        return self._renderer.render()

    def close(self) -> None:
        """Free the GL context (only in the process that made it)."""
        if self._renderer is not None and os.getpid() == self._pid:
            self._renderer.close()
        self._renderer = None

    def __enter__(self) -> "FrameRenderer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
