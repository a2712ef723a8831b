"""MP4 video (issue 15, 5): H.264 through PyAV, mp4v through OpenCV only as a fallback that says so,
the same frames either way."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from pace_twin.render import video
from pace_twin.render.video import VideoWriter, best_codec

SIZE = (96, 64)  # (width, height)
FPS = 10


def _frames(n: int = 12) -> list[np.ndarray]:
    """A moving scene: a bright square sliding over a smooth gradient, RGB uint8 (64, 96, 3)."""
    y, x = np.mgrid[0 : SIZE[1], 0 : SIZE[0]]
    out = []
    for k in range(n):
        frame = np.stack([x * 2, y * 3, np.full_like(x, 60 + 8 * k)], axis=-1).astype(np.uint8)
        frame[20:40, 5 + 6 * k : 25 + 6 * k] = (250, 240, 30)
        out.append(frame)
    return out


def _decode(path):
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
        return stream.codec_context.name, float(stream.average_rate), frames


def _write(path, frames, codec=None):
    with VideoWriter(path, FPS, SIZE, codec=codec) as writer:
        for frame in frames:
            writer.write(frame)
    return writer.codec


def test_h264_by_default_and_the_frames_decode_back(tmp_path):
    frames = _frames()
    assert best_codec() == "h264"
    assert _write(tmp_path / "a.mp4", frames) == "h264"
    codec, rate, decoded = _decode(tmp_path / "a.mp4")
    assert (codec, rate, len(decoded)) == ("h264", FPS, len(frames))
    for original, back in zip(frames, decoded):
        assert np.abs(back.astype(int) - original).mean() < 3  # within the codec's (and yuv420p's) loss
    data = (tmp_path / "a.mp4").read_bytes()
    assert 0 < data.find(b"moov") < data.find(b"mdat")  # faststart: a browser can play before it has it all


def test_the_mp4v_fallback_writes_the_same_frames_and_says_so(tmp_path, monkeypatch, caplog):
    frames = _frames()
    _write(tmp_path / "h264.mp4", frames, codec="h264")
    monkeypatch.setattr(video, "_pyav_h264", lambda: "PyAV is not installed (test)")
    video.best_codec.cache_clear()
    video.codec_available.cache_clear()
    try:
        with caplog.at_level(logging.WARNING, logger="pace_twin.render.video"):
            assert _write(tmp_path / "mp4v.mp4", frames) == "mp4v"
    finally:
        video.best_codec.cache_clear()
        video.codec_available.cache_clear()
    assert "mp4v" in caplog.text and "browsers" in caplog.text and "pip install av" in caplog.text
    codec_a, _, a = _decode(tmp_path / "h264.mp4")
    codec_b, _, b = _decode(tmp_path / "mp4v.mp4")
    assert (codec_a, codec_b) == ("h264", "mpeg4") and len(a) == len(b) == len(frames)
    for original, x, y in zip(frames, a, b):
        assert np.abs(x.astype(int) - original).mean() < 3
        assert np.abs(y.astype(int) - original).mean() < 6  # MPEG-4 Part 2 loses more at the same size
        assert np.abs(x.astype(int) - y).mean() < 6


def test_bad_codec_and_odd_sizes_are_refused_and_leave_nothing(tmp_path):
    with pytest.raises(ValueError, match="codec='avc2'"):
        VideoWriter(tmp_path / "x.mp4", FPS, SIZE, codec="avc2")
    with pytest.raises(ValueError, match="even width and height"):
        VideoWriter(tmp_path / "x.mp4", FPS, (95, 64), codec="h264")
    with pytest.raises(RuntimeError, match="boom"):
        with VideoWriter(tmp_path / "x.mp4", FPS, SIZE) as writer:
            writer.write(_frames(1)[0])
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
