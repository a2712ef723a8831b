"""Rendering: off-screen frames, HUD, MP4 and contact sheet, GL backend choice (issue 7 section 3)."""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from pace_twin.render import draw_hud, hud_box, render_runners

REPO = Path(__file__).resolve().parents[1]
SIZE = (160, 120)
FPS = 30
SECONDS = 3.0

POLICY, SEED = "explicit", 0
CAMERA = "shoulder"  # the Panda fills much of this view


class _Recorder:
    """The real ``TwinRunner``, noting the Panda's joint angles (7,) each time the HUD reads the status."""

    def __init__(self, policy: str, seed: int):
        from pace_twin.policies import twin_runner

        self._runner = twin_runner(policy, seed)
        model = self._runner.model
        self._arm = [model.joint(f"panda/joint{i}").qposadr[0] for i in range(1, 8)]
        self.arm_q: list[np.ndarray] = []

    def __getattr__(self, name: str):
        return getattr(self._runner, name)

    def status(self) -> dict:
        self.arm_q.append(self._runner.data.qpos[self._arm].copy())
        return self._runner.status()


def make_runner(policy: str = POLICY, seed: int = SEED) -> _Recorder:
    return _Recorder(policy, seed)


# ---------------------------------------------------------------------------------------------------


def _decode(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened(), f"OpenCV cannot open {path}"
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames


def _hashes(frames: list[np.ndarray]) -> list[str]:
    return [hashlib.sha256(f.tobytes()).hexdigest() for f in frames]


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A 3 s clip of a real twin episode from the camera behind the Panda: (result, frames, runner)."""
    out = tmp_path_factory.mktemp("render") / "clip.mp4"
    runner = make_runner()
    result = render_runners([runner], out, camera=CAMERA, fps=FPS, size=SIZE, seconds=SECONDS, seed=SEED, progress=False)
    return result, _decode(out), runner


def test_clip_decodes_with_seconds_times_fps_frames(clip):
    result, frames, _ = clip
    assert result.video.exists() and result.frames == round(SECONDS * FPS)
    assert len(frames) == round(SECONDS * FPS)
    assert frames[0].shape == (SIZE[1], SIZE[0], 3)
    cap = cv2.VideoCapture(str(result.video))
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(FPS)
    cap.release()
    assert not list(result.video.parent.glob(".clip*")), "temporary files were left behind"


def test_frames_follow_simulated_time_not_physics_steps(clip):
    # 90 frames at 30 fps: the twin was advanced to exactly 3 s (to within one 2 ms physics step), though
    # 1/30 s is not a whole number of physics steps (90 x advance(1/30) would reach 3.06 s).
    result, _, runner = clip
    assert runner.time == pytest.approx(SECONDS, abs=0.0021)
    assert result.sim_seconds == pytest.approx(SECONDS)


def test_frames_are_not_blank(clip):
    _, frames, _ = clip
    for frame in frames:
        assert frame.std() > 10, "a frame is (nearly) one colour"
        assert 20 < frame.mean() < 235


def test_consecutive_frames_differ_while_the_robot_moves(clip):
    _, frames, runner = clip
    arm_q = np.array(runner.arm_q[-len(frames) :])  # one per frame (the status read for its HUD)
    arm_step = np.abs(np.diff(arm_q, axis=0)).max(axis=1)  # rad between frames
    moving = np.flatnonzero(arm_step > 0.005)
    assert len(moving) >= 30, "the Panda should move during the first 3 s of the episode"
    x0, y0, x1, y1 = hud_box(*SIZE)
    for k in moving:
        a, b = frames[k].astype(int), frames[k + 1].astype(int)
        a[y0:y1, x0:x1] = b[y0:y1, x0:x1] = 0  # the HUD changes every frame too: look elsewhere
        assert (np.abs(a - b).max(axis=2) > 25).sum() >= 3, f"frames {k} and {k + 1} are the same picture"


def test_same_seed_gives_identical_frames(clip, tmp_path):
    _, frames, _ = clip
    again = render_runners([make_runner()], tmp_path / "again.mp4", camera=CAMERA, fps=FPS, size=SIZE, seconds=1.0, progress=False)
    assert _hashes(_decode(again.video)) == _hashes(frames[: again.frames])


def test_hud_pixels_are_where_the_hud_is_drawn(clip, tmp_path):
    # On a raw frame: draw_hud touches the HUD box and nothing else.
    _, frames, runner = clip
    frame = np.random.default_rng(0).integers(60, 200, size=(SIZE[1], SIZE[0], 3), dtype=np.uint8)
    drawn = draw_hud(frame.copy(), runner.status())
    x0, y0, x1, y1 = hud_box(*SIZE)
    inside = np.zeros(frame.shape[:2], bool)
    inside[y0:y1, x0:x1] = True
    changed = (drawn != frame).any(axis=2)
    assert changed[inside].mean() > 0.9 and not changed[~inside].any()
    # In the video: the HUD box differs from the same clip without HUD, the rest of the picture does not.
    plain = render_runners(
        [make_runner()], tmp_path / "plain.mp4", camera=CAMERA, fps=FPS, size=SIZE, seconds=0.5, hud=False, sheet=False,
        progress=False,
    )
    for with_hud, without in zip(frames, _decode(plain.video)):
        box = (slice(y0 + 2, y1 - 2), slice(x0 + 2, x1 - 2))
        assert np.abs(with_hud[box].astype(int) - without[box].astype(int)).mean() > 10
        far = (slice(y1 + 16, None), slice(None))  # well below the box, clear of codec blocks touching it
        assert np.abs(with_hud[far].astype(int) - without[far].astype(int)).mean() < 2.0


def test_contact_sheet_and_manifest_beside_the_video(clip):
    result, _, _ = clip
    sheet = cv2.imread(str(result.contact_sheet))
    assert sheet is not None and sheet.shape == (3 * SIZE[1], 4 * SIZE[0], 3)  # 12 frames, 4 columns
    manifest = json.loads(result.manifest.read_text())
    assert manifest["frames"] == result.frames and manifest["fps"] == FPS and manifest["seed"] == SEED
    assert manifest["policies"] == [POLICY] and manifest["summaries"][0]["policy"] == POLICY
    assert manifest["versions"]["mujoco"] and manifest["codec"] == "h264"


def test_compare_puts_two_episodes_side_by_side(tmp_path):
    runners = [make_runner("explicit"), make_runner("oracle")]
    size = (320, 240)  # large enough for the HUD text to be legible
    result = render_runners(runners, tmp_path / "cmp.mp4", fps=10, size=size, seconds=1.0, progress=False)
    frames = _decode(result.video)
    assert len(frames) == 10 and frames[0].shape == (size[1], 2 * size[0], 3)
    assert result.policies == ("explicit", "oracle")
    assert runners[0].time == runners[1].time == pytest.approx(1.0, abs=0.0021)
    x0, y0, x1, y1 = hud_box(*size)
    left, right = frames[-1][y0:y1, x0:x1], frames[-1][y0:y1, size[0] + x0 : size[0] + x1]
    changed = (np.abs(left.astype(int) - right.astype(int)).max(axis=2) > 40).sum()
    assert changed >= 20, "each panel shows its own policy's name in its HUD"


@pytest.mark.slow
def test_whole_episode_ends_with_a_frame_of_the_finished_episode(tmp_path):
    runner = make_runner()
    fps = 2
    result = render_runners([runner], tmp_path / "whole.mp4", fps=fps, size=SIZE, seconds=None, progress=False)
    assert runner.done
    end = runner.summary()["sim_time_s"]
    # frame k shows t = k / fps; the first frame at or after the end is the last one
    assert result.frames == math.ceil(end * fps - 1e-9) + 1
    assert len(_decode(result.video)) == result.frames
    sheet = cv2.imread(str(result.contact_sheet))
    assert sheet.shape == (3 * SIZE[1], 4 * SIZE[0], 3)


def test_contact_sheet_keeps_evenly_spaced_frames_in_bounded_memory():
    from pace_twin.render import ContactSheet

    sheet = ContactSheet(count=12, thumb_width=32)
    for k in range(1000):
        sheet.add(np.full((24, 32, 3), k % 256, np.uint8), k / 30)
        assert len(sheet._kept) <= 24
    times = [t for t, _ in sheet._kept]
    assert times[0] == 0.0 and np.ptp(np.diff(times)) < 1e-9  # one stride apart
    assert sheet.image(columns=4).shape == (3 * 24, 4 * 32, 3)


def test_a_failed_video_leaves_no_file_behind(tmp_path):
    from pace_twin.render import VideoWriter

    with pytest.raises(ValueError, match="frame: expected shape"):
        with VideoWriter(tmp_path / "v.mp4", 30, (64, 48)) as video:
            video.write(np.zeros((48, 64, 3), np.uint8))
            video.write(np.zeros((10, 10, 3), np.uint8))
    assert not list(tmp_path.iterdir())


def test_a_failed_render_leaves_the_previous_video_sheet_and_manifest_as_they_were(tmp_path, monkeypatch):
    import pace_twin.render.video as video

    old = {tmp_path / f"clip.{ext}": f"old {ext}".encode() for ext in ("mp4", "png", "json")}
    for path, data in old.items():
        path.write_bytes(data)

    def disk_full(path, image):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(video, "write_png", disk_full)  # the video is written by then
    with pytest.raises(OSError, match="No space left"):
        render_runners([make_runner()], tmp_path / "clip.mp4", size=SIZE, fps=10, seconds=0.3, progress=False)
    assert sorted(tmp_path.iterdir()) == sorted(old) and all(p.read_bytes() == d for p, d in old.items())
    monkeypatch.undo()
    result = render_runners([make_runner()], tmp_path / "clip.mp4", size=SIZE, fps=10, seconds=0.3, progress=False)
    assert sorted(tmp_path.iterdir()) == sorted(old) and not any(p.read_bytes() == d for p, d in old.items())
    assert result.video == tmp_path / "clip.mp4" and len(_decode(result.video)) == 3
    assert json.loads(result.manifest.read_text())["video"] == str(tmp_path / "clip.mp4")


def test_bad_arguments_are_rejected_with_the_argument_named(clip, tmp_path):
    _, _, runner = clip
    with pytest.raises(ValueError, match="camera='ceiling': expected one of overview, shoulder, assembly"):
        render_runners([runner], tmp_path / "x.mp4", camera="ceiling", size=SIZE, seconds=0.1, progress=False)
    with pytest.raises(ValueError, match="out="):
        render_runners([runner], tmp_path / "x.avi", size=SIZE, seconds=0.1, progress=False)
    with pytest.raises(ValueError, match="size="):
        render_runners([runner], tmp_path / "x.mp4", size=(161, 120), seconds=0.1, progress=False)
    with pytest.raises(ValueError, match="fps=0"):
        render_runners([runner], tmp_path / "x.mp4", fps=0, size=SIZE, seconds=0.1, progress=False)
    from pace_twin.render.cli import parse_size

    assert parse_size("640x480") == (640, 480)
    with pytest.raises(ValueError, match="--size"):
        parse_size("640by480")
    assert not list(tmp_path.iterdir())


def test_a_renderer_does_not_cross_a_fork(clip):
    from pace_twin.render import FrameRenderer, RenderSettings

    _, _, runner = clip
    with FrameRenderer(runner.model, RenderSettings(*SIZE)) as renderer:
        assert renderer.render(runner.data, "overview").shape == (SIZE[1], SIZE[0], 3)
        pid = os.fork()
        if pid == 0:  # child: must refuse to touch the parent's GL context
            try:
                renderer.render(runner.data, "overview")
            except RuntimeError:
                os._exit(0)
            os._exit(1)
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0


def _env(**changes: str | None) -> dict[str, str]:
    """A fresh environment as a user's shell has it: no display, and none of the variables that this
    test process's own mujoco import set (PYOPENGL_PLATFORM) or that configure() passes on."""
    dropped = ("DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM", "PACE_TWIN_GL_PROBED")
    env = {k: v for k, v in os.environ.items() if k not in dropped}
    for key, value in changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return env


def _run(args: list[str], **env_changes: str | None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args], env=_env(**env_changes), cwd=REPO, capture_output=True, text=True, timeout=120
    )


def _python(code: str, **env_changes: str | None) -> subprocess.CompletedProcess:
    return _run(["-c", code], **env_changes)


_CONFIGURE = "from pace_twin.render import configure; print(configure())"


def test_invalid_mujoco_gl_value_is_a_clear_error():
    proc = _python(_CONFIGURE, MUJOCO_GL="vulkan")
    assert proc.returncode != 0
    assert "ValueError: MUJOCO_GL='vulkan': expected one of egl, osmesa" in proc.stderr


def test_egl_failure_falls_back_to_osmesa_with_one_line():
    # No EGL vendor library: EGL cannot start, OSMesa still can.
    proc = _python(_CONFIGURE, MUJOCO_GL=None, __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent/egl_vendor.json")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "osmesa"
    notes = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(notes) == 1 and "EGL could not start" in notes[0] and "OSMesa" in notes[0]


def test_no_backend_at_all_names_the_packages_to_install():
    # PyOpenGL forced onto a platform neither EGL nor OSMesa can use: nothing can start.
    proc = _python(_CONFIGURE, MUJOCO_GL=None, PYOPENGL_PLATFORM="glx")
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("pace_twin.view.gl.GLUnavailableError")
    for package in ("libegl1", "libegl-mesa0", "libgl1-mesa-dri", "libosmesa6"):
        assert package in last


def test_a_forced_backend_that_cannot_start_is_a_one_line_cli_error(tmp_path):
    proc = _run(
        ["-m", "pace_twin", "render", "--policy", "explicit", "--seed", "0", "--gl", "egl", "--out", str(tmp_path / "v.mp4")],
        __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent/egl_vendor.json",
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pace-twin render: error: no OpenGL backend")
    assert "sudo apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri" in lines[0]
    assert not list(tmp_path.iterdir())


def test_cli_renders_a_comparison_without_a_display(tmp_path):
    out = tmp_path / "cmp.mp4"
    proc = _run(
        ["-m", "pace_twin", "render", "--policy", "explicit", "--compare", "oracle", "--seed", "1", "--seconds", "0.5",
         "--fps", "10", "--size", "160x120", "--camera", "overview", "--out", str(out)],
        MUJOCO_GL=None,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["frames"] == 5 and result["size"] == [320, 120] and result["backend"] == "egl"
    assert len(_decode(out)) == 5 and out.with_suffix(".png").exists() and out.with_suffix(".json").exists()
    bad = _run(["-m", "pace_twin", "render", "--policy", "explicit", "--seed", "1", "--size", "160", "--out", str(tmp_path / "b.mp4")])
    assert bad.returncode == 2 and bad.stderr.strip() == (
        "pace-twin render: error: --size '160': expected WIDTHxHEIGHT in pixels, e.g. 640x480"
    )


def test_importing_the_package_and_its_cli_leaves_the_gl_choice_open():
    proc = _python(
        "import sys, argparse\n"
        "import pace_twin.render, pace_twin.render.cli\n"
        "pace_twin.render.cli.add_commands(argparse.ArgumentParser().add_subparsers())\n"
        "print('mujoco' in sys.modules)\n"
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"
