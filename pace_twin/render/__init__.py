"""Off-screen rendering of twin episodes: MP4 videos with a progress HUD, and contact sheets.

Frames are drawn by :mod:`pace_twin.view` (the GL backend, :class:`FrameRenderer`, the HUD), whose
names this package re-exports; videos, contact sheets and whole episodes are this package's own.

``render_episode(policy, seed, out, camera="overview", fps=30, size=(640, 480), compare=None,
seconds=None)`` runs a ``TwinRunner`` episode and writes ``out`` (MP4), ``out.png`` (contact sheet) and
``out.json`` (manifest). The OpenGL backend is chosen by :func:`configure` (EGL, OSMesa fallback) before
``mujoco`` is first imported, so this package imports ``mujoco`` only when a renderer is made: the
names below load on first use.
"""

from __future__ import annotations

from pace_twin.lazy import lazy_exports
from pace_twin.view.gl import BACKENDS, PACKAGES, GLUnavailableError, configure

__all__ = [
    "BACKENDS",
    "PACKAGES",
    "ContactSheet",
    "FrameRenderer",
    "GLUnavailableError",
    "RenderResult",
    "RenderSettings",
    "VideoWriter",
    "best_codec",
    "camera_names",
    "configure",
    "contact_sheet",
    "draw_hud",
    "hud_box",
    "render_episode",
    "render_runners",
    "write_png",
]

_LAZY = {
    "FrameRenderer": "pace_twin.view.renderer",
    "RenderSettings": "pace_twin.view.renderer",
    "camera_names": "pace_twin.view.renderer",
    "draw_hud": "pace_twin.view.hud",
    "hud_box": "pace_twin.view.hud",
    "ContactSheet": "pace_twin.render.video",
    "VideoWriter": "pace_twin.render.video",
    "best_codec": "pace_twin.render.video",
    "contact_sheet": "pace_twin.render.video",
    "write_png": "pace_twin.render.video",
    "RenderResult": "pace_twin.render.episode",
    "render_episode": "pace_twin.render.episode",
    "render_runners": "pace_twin.render.episode",
}


__getattr__ = lazy_exports(__name__, _LAZY, globals())


def __dir__() -> list[str]:
    return sorted(__all__)
