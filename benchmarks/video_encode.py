"""MP4 encoding of twin frames: H.264 through PyAV (as written, and x264's defaults) against OpenCV's mp4v.

Usage: ``.venv/bin/python benchmarks/video_encode.py [--seconds 10] [--size 640x480] [--rounds 3]``

Renders ``--seconds`` of one twin episode (``explicit``, seed 0, overview camera, HUD, 30 frames per second)
into memory, then encodes the same frames with each writer in ``--rounds`` interleaved rounds; reports the
median milliseconds per frame, the file size, and how close the decoded frames are to the rendered ones
(PSNR, dB, and the mean absolute error per channel, of 255).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pace_twin.render import configure  # noqa: E402

BACKEND = configure()

import av  # noqa: E402
import numpy as np  # noqa: E402

from pace_twin.policies import twin_runner  # noqa: E402
from pace_twin.render import (  # noqa: E402
    FrameRenderer,
    RenderSettings,
    draw_hud,
    video,  # noqa: E402
)

FPS = 30


def frames_of_episode(seconds: float, size: tuple[int, int]) -> list[np.ndarray]:
    runner = twin_runner("explicit", 0)
    out = []
    with FrameRenderer(runner.model, RenderSettings(width=size[0], height=size[1])) as renderer:
        for k in range(round(seconds * FPS)):
            out.append(draw_hud(renderer.render(runner.data, "overview"), runner.status()))
            runner.advance(1 / FPS)
    return out


def encode(path: Path, frames, codec: str, options: dict | None) -> float:
    saved = video.H264_OPTIONS
    if options is not None:
        video.H264_OPTIONS = options
    try:
        t0 = time.perf_counter()
        with video.VideoWriter(path, FPS, (frames[0].shape[1], frames[0].shape[0]), codec=codec) as writer:
            for frame in frames:
                writer.write(frame)
        return time.perf_counter() - t0
    finally:
        video.H264_OPTIONS = saved


def fidelity(path: Path, frames) -> tuple[float, float]:
    with av.open(str(path)) as container:
        decoded = [f.to_ndarray(format="rgb24") for f in container.decode(container.streams.video[0])]
    assert len(decoded) == len(frames), (path, len(decoded), len(frames))
    err = np.stack([d.astype(np.float64) - f for d, f in zip(decoded, frames)])
    mse = float(np.mean(err**2))
    return 10 * np.log10(255**2 / mse), float(np.mean(np.abs(err)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    frames = frames_of_episode(args.seconds, size)
    writers = {
        "h264 as written (crf 18, veryfast, zerolatency)": ("h264", None),
        "h264, x264's defaults (crf 18, medium, look-ahead, B-frames)": ("h264", {"crf": "18"}),
        "mp4v (OpenCV fallback)": ("mp4v", None),
    }
    times: dict[str, list[float]] = {k: [] for k in writers}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            for name, (codec, options) in writers.items():
                times[name].append(encode(Path(tmp) / f"{hash(name)}.mp4", frames, codec, options))
        print(f"# video_encode: {len(frames)} frames {size[0]}x{size[1]} of a twin episode, {args.rounds} rounds; "
              f"{platform.node()} ({os.cpu_count()} cores), PyAV {av.__version__}, GL {BACKEND}, "
              f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC")
        print("| writer | ms / frame (median) | file size, KiB | PSNR, dB | mean abs error (of 255) |")
        print("| --- | --- | --- | --- | --- |")
        for name in writers:
            path = Path(tmp) / f"{hash(name)}.mp4"
            psnr, mae = fidelity(path, frames)
            ms = 1000 * statistics.median(times[name]) / len(frames)
            print(f"| {name} | {ms:.2f} | {path.stat().st_size / 1024:.0f} | {psnr:.1f} | {mae:.2f} |")


if __name__ == "__main__":
    main()
