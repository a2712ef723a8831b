"""Gymnasium conventions (issue 15, 1): lazy registration, specs, metadata, render modes, RecordVideo."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import pace_twin
from pace_twin.envs import ASSEMBLY_ENV_ID, TWIN_ENV_ID
from pace_twin.envs.registration import DECISION_PERIOD_S, MAX_DECISIONS, RENDER_FPS

SIZE = (96, 72)  # (width, height) of the twin's rendered frames: small, so the tests stay quick


def _checked(env) -> list[str]:
    """Gymnasium's env_checker on ``env`` (render modes included); the warnings it gave."""
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    return [str(w.message) for w in caught]


def test_import_pace_twin_registers_both_ids_lazily_without_mujoco():
    code = (
        "import sys\n"
        "import gymnasium as gym, pace_twin, pace_twin.view\n"
        "gym.register_envs(pace_twin)\n"
        "specs = [gym.spec(i) for i in ('pace_twin/PaceAssembly-v0', 'pace_twin/PaceTwin-v0')]\n"
        "heavy = [m for m in ('mujoco', 'pace_twin.envs.assembly', 'pace_twin.envs.twin_env', 'pace_twin.twin.runner',"
        " 'pace_twin.estimators', 'torch') if m in sys.modules]\n"
        "print([(s.entry_point, s.max_episode_steps) for s in specs], heavy)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == (
        "[('pace_twin.envs.assembly:PaceAssemblyEnv', 100), ('pace_twin.envs.twin_env:PaceTwinEnv', 100)] []")


def test_specs_and_metadata():
    gym.register_envs(pace_twin)
    for env_id in (ASSEMBLY_ENV_ID, TWIN_ENV_ID):
        assert gym.spec(env_id).max_episode_steps == MAX_DECISIONS
    from pace_twin.envs.assembly import PaceAssemblyEnv
    from pace_twin.envs.twin_env import PaceTwinEnv

    assert PaceAssemblyEnv.metadata == {"render_modes": ["ansi", "rgb_array"], "render_fps": RENDER_FPS}
    assert PaceTwinEnv.metadata == {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}
    with pytest.raises(ValueError, match="render_mode"):
        PaceAssemblyEnv(render_mode="human")


def test_render_fps_is_the_inverse_of_the_decision_period():
    """Between two decisions of a policy that keeps sorting, the robot does one sorting move: the mean
    time between decisions is the decision period that ``render_fps`` inverts."""
    env = gym.make(ASSEMBLY_ENV_ID, phase=False)
    gaps = []
    for seed in range(5):
        _, info = env.reset(seed=seed)
        for _ in range(8):
            before = info["time"]
            _, _, terminated, truncated, info = env.step(0)
            gaps.append(info["time"] - before)
            if terminated or truncated:
                break
    assert np.mean(gaps) == pytest.approx(DECISION_PERIOD_S, rel=0.05)
    assert RENDER_FPS == pytest.approx(1 / DECISION_PERIOD_S)


def test_assembly_renders_ansi_and_rgb_array_and_passes_the_env_checker():
    env = gym.make(ASSEMBLY_ENV_ID, render_mode="ansi")
    assert _checked(env.unwrapped) == []  # checks each declared render mode
    env.reset(seed=3)
    first = env.render()
    env.step(1)
    text = env.render()
    assert isinstance(text, str) and text != first
    assert "rail_placing" in first and "decision 1" in text and "cost" in text
    env = gym.make(ASSEMBLY_ENV_ID, render_mode="rgb_array")
    env.reset(seed=3)
    hud = env.render()
    assert hud.dtype == np.uint8 and hud.ndim == 3 and hud.shape[0] % 2 == 0 == hud.shape[1] % 2
    env.step(1)
    assert not np.array_equal(env.render(), hud)  # the time, the phase bars and the decision changed


def test_sb3_make_vec_env_builds_both_quietly(short):
    """``make_vec_env`` asks for ``render_mode="rgb_array"``: both environments have it, so no warning."""
    from stable_baselines3.common.env_util import make_vec_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for env_id, kwargs in ((ASSEMBLY_ENV_ID, {}), (TWIN_ENV_ID, {"phase": False, "demonstrations": short,
                                                                     "width": SIZE[0], "height": SIZE[1]})):
            venv = make_vec_env(env_id, n_envs=1, env_kwargs=kwargs)
            venv.reset()
            assert venv.render().shape[2] == 3
            venv.close()


def test_twin_renders_rgb_array_and_passes_the_env_checker(short):
    env = gym.make(TWIN_ENV_ID, render_mode="rgb_array", width=SIZE[0], height=SIZE[1], phase=False,
                   demonstrations=short)
    assert _checked(env.unwrapped) == []
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (SIZE[1], SIZE[0], 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.step(1)
    assert not np.array_equal(env.render(), frame)  # the robot moved between two decisions
    env.close()
    with pytest.raises(ValueError, match="camera"):
        gym.make(TWIN_ENV_ID, render_mode="rgb_array", camera="nope", demonstrations=short)


def test_record_video_records_a_twin_episode(short, tmp_path):
    """The Gymnasium user's lines: make with ``render_mode="rgb_array"``, wrap in RecordVideo, play."""
    import av
    from gymnasium.wrappers import RecordVideo

    env = gym.make(TWIN_ENV_ID, render_mode="rgb_array", width=SIZE[0], height=SIZE[1], phase=False,
                   demonstrations=short)
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda episode: True, disable_logger=True)
    env.reset(seed=1)
    first = env.unwrapped.render()
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(1)
        steps += 1
        done = terminated or truncated
    env.close()
    videos = sorted((tmp_path / "videos").glob("*.mp4"))
    assert [v.name for v in videos] == ["rl-video-episode-0.mp4"]
    with av.open(str(videos[0])) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
        assert float(stream.average_rate) == pytest.approx(RENDER_FPS, rel=0.05)  # MoviePy writes it to 0.01
    assert len(frames) == steps + 1  # the reset's frame and one per step
    assert frames[0].shape == first.shape
    assert np.abs(frames[0].astype(int) - first).mean() < 8  # the same picture, within the codec's loss


def test_without_an_opengl_backend_the_twin_is_made_and_render_says_why():
    """SB3's make_vec_env asks every environment for rgb_array: where no GL backend can start, the twin
    still runs, and only render() fails, with the renderer's one-line reason."""
    import os

    code = (
        "import gymnasium as gym, pace_twin, pace_twin.view\n"
        "env = gym.make('pace_twin/PaceTwin-v0', render_mode='rgb_array', phase=False)\n"
        "env.reset(seed=0)\n"
        "env.step(0)\n"
        "try:\n"
        "    env.render()\n"
        "except pace_twin.view.GLUnavailableError as exc:\n"
        "    print('render:', str(exc).splitlines()[0][:60])\n"
    )
    environ = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "PACE_TWIN_GL_PROBED")}
    environ["MUJOCO_GL"] = "glfw"  # needs a display, and there is none
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=environ)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("render: no OpenGL backend for off-screen rendering could start")
