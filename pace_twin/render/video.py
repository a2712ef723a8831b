"""MP4 writing (H.264 through PyAV, MPEG-4 Part 2 through OpenCV as the fallback), and contact sheets.

Videos are H.264 (``yuv420p``, the moov atom first) in MP4, which browsers and GitHub play, encoded by
PyAV's bundled FFmpeg (libx264, :data:`H264_OPTIONS`: constant quality, ``tune=zerolatency``: no look-ahead
and no B-frames, so frame k is encoded from frames 0..k only and a shorter render of an episode decodes to
exactly the first frames of a longer one). Where PyAV or its H.264 encoder is missing, OpenCV writes MPEG-4
Part 2 (``mp4v``, in every FFmpeg-enabled OpenCV build), which most browsers do not play, and a warning
says so. The frames written are the same either way. Videos and sheets are written to a temporary file
beside the target and renamed when complete, so a failed render leaves no half-written file behind.
"""

from __future__ import annotations

import contextlib
import logging
import os
import tempfile
from collections.abc import Sequence
from fractions import Fraction
from functools import lru_cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pace_twin.files import atomic_write_bytes

__all__ = ["ContactSheet", "VideoWriter", "best_codec", "codec_available", "contact_sheet", "write_png"]

log = logging.getLogger(__name__)

#: Codecs :class:`VideoWriter` writes, best first: ``h264`` (PyAV) and ``mp4v`` (OpenCV, the fallback).
CODECS: tuple[str, ...] = ("h264", "mp4v")
#: libx264's options: constant quality (rate factor 18, visually lossless for these renders), the
#: ``veryfast`` preset (as fast as OpenCV's mp4v, a third of its size: ``benchmarks/video_encode.py``) and
#: no look-ahead or B-frames (``zerolatency``), so each frame is encoded from the frames before it only.
H264_OPTIONS = {"crf": "18", "preset": "veryfast", "tune": "zerolatency"}


@contextlib.contextmanager
def _quiet_stderr():
    """Silence FFmpeg's C-level messages while probing an encoder that may not exist."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _pyav_h264() -> str:
    """Why PyAV cannot encode H.264 (libx264) here, or "" when it can."""
    try:
        import av
    except ImportError as exc:
        return f"PyAV is not installed ({exc})"
    try:
        av.codec.Codec("libx264", "w")
    except Exception as exc:  # av.codec.codec.UnknownCodecError, or FFmpeg built without libx264
        return f"PyAV {av.__version__} has no libx264 encoder ({exc})"
    return ""


@lru_cache(maxsize=None)
def codec_available(codec: str) -> bool:
    """Whether ``codec`` can be written here: ``h264`` with PyAV, ``mp4v`` (or another fourcc) with OpenCV
    (probed once by writing one tiny frame)."""
    if codec == "h264":
        return not _pyav_h264()
    with tempfile.TemporaryDirectory(prefix="pace-twin-codec-") as tmp:
        path = os.path.join(tmp, "probe.mp4")
        with _quiet_stderr():
            writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*codec), 30.0, (32, 32))  # type: ignore[attr-defined]
            ok = writer.isOpened()
            if ok:
                writer.write(np.zeros((32, 32, 3), np.uint8))
            writer.release()
        return ok and os.path.getsize(path) > 0


@lru_cache(maxsize=None)
def best_codec() -> str:
    """``"h264"`` when PyAV encodes it, else ``"mp4v"`` (OpenCV), with a warning that browsers may not play it."""
    if codec_available("h264"):
        return "h264"
    if codec_available("mp4v"):
        log.warning("%s: writing MPEG-4 Part 2 (mp4v) with OpenCV instead of H.264, which most browsers and "
                    "GitHub do not play; pip install av for H.264", _pyav_h264())
        return "mp4v"
    raise RuntimeError(
        f"no MP4 encoder: {_pyav_h264()}, and this OpenCV build cannot write mp4v either; pip install av "
        "(its wheels include FFmpeg with libx264)"
    )


class VideoWriter:
    """Write RGB frames ``(H, W, 3) uint8`` to an MP4 file, atomically.

    ``with VideoWriter(path, fps, (width, height)) as video: video.write(frame)``. Frames go to a
    temporary file in the target's folder, renamed to ``path`` when the ``with`` block ends without
    error; on error the temporary file is removed and ``path`` is left untouched. ``codec`` is
    ``"h264"`` (PyAV; even width and height), ``"mp4v"`` (OpenCV) or None for :func:`best_codec`.
    """

    def __init__(self, path: str | os.PathLike, fps: float, size: tuple[int, int], codec: str | None = None):
        self.path = Path(path)
        if self.path.suffix.lower() != ".mp4":
            raise ValueError(f"out={str(path)!r}: expected a file name ending in .mp4")
        if not (fps > 0):
            raise ValueError(f"fps={fps!r}: expected a positive number of frames per second")
        width, height = size
        if width < 1 or height < 1:
            raise ValueError(f"size={size!r}: expected (width, height) in positive pixels")
        if codec is not None and codec not in CODECS:
            raise ValueError(f"codec={codec!r}: expected one of {', '.join(CODECS)} (or None for the best available)")
        self.codec = codec or best_codec()
        if self.codec == "h264" and (width % 2 or height % 2):
            raise ValueError(f"size={size!r}: H.264 (yuv420p) needs an even width and height")
        self.fps = float(fps)
        self.size = (int(width), int(height))
        self.frames = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=".mp4", dir=self.path.parent)
        os.close(fd)
        self._tmp = Path(tmp)
        try:
            self._open()
        except BaseException:
            self._tmp.unlink(missing_ok=True)
            raise

    def _open(self) -> None:
        if self.codec == "h264":
            import av

            self._container = av.open(str(self._tmp), mode="w", format="mp4", options={"movflags": "+faststart"})
            stream = self._container.add_stream("libx264", rate=Fraction(self.fps).limit_denominator(1001))
            stream.width, stream.height = self.size
            stream.pix_fmt = "yuv420p"
            stream.options = dict(H264_OPTIONS)
            self._stream = stream
            self._writer: Any = self._container
            return
        self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*self.codec),  # type: ignore[attr-defined]
                                       self.fps, self.size)
        if not self._writer.isOpened():
            raise RuntimeError(f"OpenCV could not open an MP4 writer with codec {self.codec!r} for {self.path}")

    def write(self, frame: np.ndarray) -> None:
        """Append one RGB frame of exactly ``size``."""
        if frame.shape != (self.size[1], self.size[0], 3) or frame.dtype != np.uint8:
            raise ValueError(
                f"frame: expected shape {(self.size[1], self.size[0], 3)} uint8, got {frame.shape} {frame.dtype}"
            )
        if self.codec == "h264":
            import av

            picture = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
            for packet in self._stream.encode(picture):
                self._container.mux(packet)
        else:
            self._writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self, keep: bool = True) -> None:
        """Finish the file and rename it into place (``keep``), or discard it."""
        if self._writer is None:
            return
        try:
            if self.codec == "h264":
                if keep:
                    for packet in self._stream.encode(None):  # flush the encoder's delayed frames
                        self._container.mux(packet)
                self._container.close()
            else:
                self._writer.release()
        except BaseException:
            keep = False
            raise
        finally:
            self._writer = None
            if keep:
                os.chmod(self._tmp, 0o644)  # mkstemp made it 0600
                os.replace(self._tmp, self.path)
            else:
                self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(keep=exc_type is None)


class ContactSheet:
    """Collects evenly spaced thumbnails from a stream of frames whose length may be unknown.

    Keeps every ``stride``-th frame (a copy scaled to ``thumb_width``); when more than twice ``count``
    are kept, every other one is dropped and the stride doubles, so memory stays bounded.
    """

    def __init__(self, count: int = 12, thumb_width: int = 320) -> None:
        if count < 1:
            raise ValueError(f"count={count!r}: expected at least 1 frame on the contact sheet")
        self.count = count
        self.thumb_width = thumb_width
        self._stride = 1
        self._seen = 0
        self._kept: list[tuple[float, np.ndarray]] = []

    def add(self, frame: np.ndarray, time_s: float) -> None:
        """Offer one RGB frame shown at simulated time ``time_s`` (s)."""
        if self._seen % self._stride == 0:
            height, width = frame.shape[:2]
            tw = min(self.thumb_width, width)
            thumb = cv2.resize(frame, (tw, max(1, round(height * tw / width))), interpolation=cv2.INTER_AREA)
            self._kept.append((time_s, thumb))
            if len(self._kept) > 2 * self.count:
                self._kept = self._kept[::2]
                self._stride *= 2
        self._seen += 1

    def image(self, columns: int = 4) -> np.ndarray:
        """The grid ``(rows * h, columns * w, 3) uint8`` of up to ``count`` evenly spaced thumbnails."""
        if not self._kept:
            raise ValueError("contact sheet: no frames were added")
        picks = np.unique(np.linspace(0, len(self._kept) - 1, min(self.count, len(self._kept))).round().astype(int))
        return contact_sheet([self._kept[i][1] for i in picks], [self._kept[i][0] for i in picks], columns)


def contact_sheet(frames: Sequence[np.ndarray], times: Sequence[float] | None = None, columns: int = 4) -> np.ndarray:
    """A grid of equally sized RGB frames, each labelled with its time (s) when ``times`` is given."""
    if not frames:
        raise ValueError("frames: expected at least one frame for a contact sheet")
    height, width = frames[0].shape[:2]
    columns = max(1, min(columns, len(frames)))
    rows = -(-len(frames) // columns)
    sheet = np.full((rows * height, columns * width, 3), 32, np.uint8)
    for k, frame in enumerate(frames):
        r, c = divmod(k, columns)
        tile = sheet[r * height : (r + 1) * height, c * width : (c + 1) * width]
        tile[:] = frame
        if times is not None:
            scale = max(0.3, height / 400)
            org = (4, height - round(6 * scale))
            cv2.putText(tile, f"{times[k]:.1f} s", org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(tile, f"{times[k]:.1f} s", org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return sheet


def write_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write an RGB image as PNG to ``path`` through a temporary file and a rename."""
    path = Path(path)
    ok, encoded = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError(f"OpenCV could not encode the PNG for {path}")
    atomic_write_bytes(path, encoded.tobytes())
    return path
