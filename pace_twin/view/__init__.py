"""Drawing a frame: the OpenGL backend, off-screen pictures of a MuJoCo model, and the progress HUD.

The half of rendering that the environments need (``render("rgb_array")``) and that knows nothing of
policies, episodes or video files: :func:`configure` chooses the OpenGL backend (EGL, OSMesa fallback)
before ``mujoco`` is first imported; :class:`FrameRenderer` (with :class:`RenderSettings`) draws a
model's named cameras off-screen; :func:`draw_hud` draws the progress panel over a frame (OpenCV only,
no GL). :mod:`pace_twin.render` builds videos and contact sheets of whole episodes on top of it.

This package imports ``mujoco`` and OpenCV only when a renderer or the HUD is first used: the names below
load on first use.
"""

from __future__ import annotations

from pace_twin.lazy import lazy_exports
from pace_twin.view.gl import BACKENDS, PACKAGES, GLUnavailableError, configure

__all__ = ["BACKENDS", "PACKAGES", "GLUnavailableError", "configure", "FrameRenderer", "RenderSettings",
           "camera_names", "MAX_SIZE", "draw_hud", "hud_box"]

_LAZY = {
    "FrameRenderer": "renderer",
    "RenderSettings": "renderer",
    "camera_names": "renderer",
    "MAX_SIZE": "renderer",
    "draw_hud": "hud",
    "hud_box": "hud",
}


__getattr__ = lazy_exports(__name__, _LAZY, globals())


def __dir__() -> list[str]:
    return sorted(__all__)
