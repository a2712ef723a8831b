"""Render twin episodes to MP4 with the progress HUD, a contact sheet and a JSON manifest beside them.

Frames are taken on the video's own time base: frame ``k`` shows simulated time ``t0 + k / fps``; between
frames the twin is advanced to the next frame's time (``runner.advance``), never frame-per-physics-step,
so the video plays at real speed whatever the physics step.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from pace_twin.provenance import library_versions
from pace_twin.view.gl import configure

__all__ = ["RenderResult", "render_episode", "render_runners"]


class Runner(Protocol):
    """What rendering needs of a twin episode (``pace_twin.twin.TwinRunner`` has it)."""

    model: Any
    data: Any
    camera_names: Sequence[str]

    @property
    def time(self) -> float: ...

    @property
    def done(self) -> bool: ...

    def advance(self, seconds: float) -> Any: ...

    def status(self) -> dict: ...


@dataclass(frozen=True)
class RenderResult:
    """What :func:`render_episode` wrote, and how.

    Attributes:
        video: the MP4 file. contact_sheet: the PNG grid beside it. manifest: the JSON beside it.
        frames: frames written. fps: frames per second of video (= per second of simulated time).
        size: video size ``(width, height)`` in pixels (twice the width when comparing).
        codec: ``"h264"`` (PyAV) or ``"mp4v"`` (the OpenCV fallback).
        backend: the OpenGL backend (``"egl"``/``"osmesa"``).
        camera, policies, seed: what was rendered. sim_seconds: simulated time covered (frames / fps).
        wall_seconds: time the rendering took. settings: the render settings used.
    """

    video: Path
    contact_sheet: Path | None
    manifest: Path
    frames: int
    fps: float
    size: tuple[int, int]
    codec: str
    backend: str
    camera: str
    policies: tuple[str, ...]
    seed: int | None
    sim_seconds: float
    wall_seconds: float
    settings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        out = asdict(self)
        for key in ("video", "contact_sheet", "manifest"):
            out[key] = None if out[key] is None else str(out[key])
        return out


def _check_size(size: Any) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ValueError(f"size={size!r}: expected (width, height) in pixels, e.g. (640, 480)") from None
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise ValueError(f"size={size!r}: expected even width and height of at least 16 pixels")
    return width, height


def render_runners(
    runners: Sequence[Runner],
    out: str | os.PathLike,
    *,
    camera: str = "overview",
    fps: float = 30.0,
    size: tuple[int, int] = (640, 480),
    seconds: float | None = None,
    settings: Any = None,
    hud: bool = True,
    sheet: bool = True,
    seed: int | None = None,
    progress: bool = True,
    extra: dict | None = None,
) -> RenderResult:
    """Render already-made twin episodes (one, or several side by side) into the MP4 file ``out``.

    Args:
        runners: one runner, or two (or more) shown side by side, left to right, each in a
            ``size`` panel with its own HUD. Each is advanced in step with the video clock.
        out: the ``.mp4`` path; ``<out stem>.png`` (contact sheet) and ``<out stem>.json`` (manifest:
            parameters, versions, each runner's ``summary()`` when it has one) are written beside it.
        camera: the camera of each runner's model to render from.
        fps: frames per second of video, and of simulated time.
        size: ``(width, height)`` of each panel in pixels (even numbers).
        seconds: simulated seconds to render (``round(seconds * fps)`` frames), or ``None`` for the whole
            episode. Rendering stops early once every runner is done (a final frame shows the end);
            a runner that finishes before the others keeps showing its last state.
        settings: a :class:`~pace_twin.view.renderer.RenderSettings` (its size is replaced by ``size``).
        hud: draw the progress HUD from ``runner.status()``.
        sheet: write the contact sheet PNG.
        seed: the episodes' seed, recorded in the manifest.
        progress: show a tqdm progress bar on stderr.
        extra: more fields for the manifest.
    """
    if not runners:
        raise ValueError("runners: expected at least one twin runner to render")
    width, height = _check_size(size)
    try:
        rate = float(fps)
    except (TypeError, ValueError):
        rate = float("nan")
    if not 1 <= rate <= 240:
        raise ValueError(f"fps={fps!r}: expected a number of frames per second in [1, 240]")
    fps = rate
    if seconds is not None and not (seconds > 0):
        raise ValueError(f"seconds={seconds!r}: expected a positive number of simulated seconds (or None)")
    for runner in runners:
        if camera not in runner.camera_names:
            raise ValueError(f"camera={camera!r}: expected one of {', '.join(runner.camera_names)}")
    out = Path(out)
    if out.suffix.lower() != ".mp4":
        raise ValueError(f"out={str(out)!r}: expected a file name ending in .mp4")

    backend = configure()
    from tqdm import tqdm

    from pace_twin.files import atomic_write_text, staged_folder
    from pace_twin.render.video import ContactSheet, VideoWriter, write_png
    from pace_twin.view.hud import draw_hud
    from pace_twin.view.renderer import FrameRenderer, RenderSettings

    settings = replace(settings or RenderSettings(), width=width, height=height)
    n_frames = None if seconds is None else max(1, round(seconds * fps))
    video_size = (width * len(runners), height)
    starts = [float(r.time) for r in runners]
    thumbs = ContactSheet(count=12 if len(runners) == 1 else 8, thumb_width=min(320 * len(runners), video_size[0]))
    canvas = np.empty((height, video_size[0], 3), np.uint8)
    policies = tuple(str(r.status().get("policy", "")) for r in runners)
    sheet_path = out.with_suffix(".png")
    manifest_path = out.with_suffix(".json")

    started = time.perf_counter()
    # the three files are staged and move in together, the manifest (which names the others) last
    with staged_folder(out.parent, last=(manifest_path.name,)) as stage:
        renderers = [FrameRenderer(r.model, settings) for r in runners]
        try:
            with VideoWriter(stage / out.name, fps, video_size) as video, tqdm(
                total=n_frames, unit="frame", desc=f"render {out.name}", disable=not progress, leave=False
            ) as bar:
                k = 0
                while n_frames is None or k < n_frames:
                    all_done = all(r.done for r in runners)
                    for i, (runner, renderer) in enumerate(zip(runners, renderers)):
                        panel = canvas[:, i * width : (i + 1) * width]
                        panel[:] = renderer.render(runner.data, camera)
                        if hud:
                            draw_hud(panel, runner.status())
                        if i:
                            panel[:, :2] = 16  # a thin dark divider between compared episodes
                    video.write(canvas)
                    if sheet:
                        thumbs.add(canvas, k / fps)
                    bar.update(1)
                    k += 1
                    if all_done:
                        break
                    for runner, start in zip(runners, starts):
                        if not runner.done:
                            step = start + k / fps - float(runner.time)
                            if step > 0:
                                runner.advance(step)
                codec = video.codec
        finally:
            for renderer in renderers:
                renderer.close()
        if sheet:
            write_png(stage / sheet_path.name, thumbs.image(columns=4 if len(runners) == 1 else 2))
        result = RenderResult(
            video=out,
            contact_sheet=sheet_path if sheet else None,
            manifest=manifest_path,
            frames=k,
            fps=float(fps),
            size=video_size,
            codec=codec,
            backend=backend,
            camera=camera,
            policies=policies,
            seed=seed,
            sim_seconds=k / fps,
            wall_seconds=time.perf_counter() - started,
            settings=asdict(settings),
        )
        manifest = {
            **result.to_dict(),
            "versions": library_versions(("pace-twin", "mujoco", "opencv-python-headless", "av")),
            "summaries": [r.summary() if hasattr(r, "summary") else None for r in runners],
            **(extra or {}),
        }
        atomic_write_text(stage / manifest_path.name, json.dumps(manifest, indent=2, default=str) + "\n")
    return result


def render_episode(
    policy: Any,
    seed: int,
    out: str | os.PathLike,
    camera: str = "overview",
    fps: float = 30.0,
    size: tuple[int, int] = (640, 480),
    compare: Any = None,
    seconds: float | None = None,
    *,
    settings: Any = None,
    hud: bool = True,
    sheet: bool = True,
    progress: bool = True,
    backend: str | None = None,
    **runner_kwargs: Any,
) -> RenderResult:
    """Run one twin episode of ``policy`` on ``seed`` and render it to ``out`` (MP4) with the HUD.

    Args:
        policy: a policy name (``pace``, ``explicit``, ...) or ``Policy`` object (:func:`pace_twin.policies.twin_runner`).
        seed: the episode seed; ``compare`` runs on the same seed.
        out: the ``.mp4`` path; the contact sheet ``.png`` and manifest ``.json`` go beside it.
        camera: ``overview``, ``shoulder`` or ``assembly`` (any camera of the twin scene).
        fps: frames per second (of video and of simulated time).
        size: ``(width, height)`` in pixels of one episode's picture.
        compare: a second policy: both episodes side by side in one video (``2 * width`` wide).
        seconds: simulated seconds to render, or ``None`` for the whole episode.
        settings: ``RenderSettings`` (shadows, reflections, ...); its size is replaced by ``size``.
        hud, sheet, progress: draw the HUD, write the contact sheet, show a progress bar.
        backend: insist on an OpenGL backend (``"egl"``/``"osmesa"``); default EGL, OSMesa fallback.
        runner_kwargs: passed on to :func:`~pace_twin.policies.twin_runner` (``dataset``, ``split``, ``estimator``, ...).

    Returns:
        a :class:`RenderResult`.
    """
    configure(backend)  # before pace_twin.twin imports mujoco
    from pace_twin.policies.twin import twin_runner

    _check_size(size)
    runners = [twin_runner(policy, seed, **runner_kwargs)]
    if compare is not None:
        runners.append(twin_runner(compare, seed, **runner_kwargs))
    return render_runners(
        runners,
        out,
        camera=camera,
        fps=fps,
        size=size,
        seconds=seconds,
        settings=settings,
        hud=hud,
        sheet=sheet,
        seed=seed,
        progress=progress,
        extra={"runner_kwargs": {k: repr(v) for k, v in runner_kwargs.items()}},
    )
