"""Off-screen rendering of twin episodes: MP4 videos with a progress HUD, and contact sheets.

``render_episode(policy, seed, out, camera="overview", fps=30, size=(640, 480), compare=None,
seconds=None)`` runs a ``TwinRunner`` episode and writes ``out`` (MP4), ``out.png`` (contact sheet) and
``out.json`` (manifest). The OpenGL backend is chosen by :func:`configure` (EGL, OSMesa fallback) before
``mujoco`` is first imported, so this package imports ``mujoco`` only when a renderer is made: the
names below load on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

from pace_twin.render.gl import BACKENDS, PACKAGES, GLUnavailableError, configure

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
    "FrameRenderer": "renderer",
    "RenderSettings": "renderer",
    "camera_names": "renderer",
    "draw_hud": "hud",
    "hud_box": "hud",
    "ContactSheet": "video",
    "VideoWriter": "video",
    "best_codec": "video",
    "contact_sheet": "video",
    "write_png": "video",
    "RenderResult": "episode",
    "render_episode": "episode",
    "render_runners": "episode",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(f"pace_twin.render.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pace_twin.render' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
