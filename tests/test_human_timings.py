"""The matched human timings: ``tasks.timeline.draw_episode`` (the POMDP's draws from a seed) and the
time-warp of a demonstration (``Trajectory.warped``), which the twin uses to replay the POMDP's timings."""

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from pace_twin.data import builtin_dataset
from pace_twin.data.durations import default_durations
from pace_twin.data.trajectory import MIN_SAMPLES, sample_count, stretch
from pace_twin.envs.assembly import PaceAssemblyEnv
from pace_twin.tasks import HUMAN_ACTIONS, HUMAN_ONLY_ACTIONS, EpisodeDraw, draw_episode

# Recorded with the code before draw_episode existed (main at f40d671): PaceAssemblyEnv() (split train),
# reset(seed), then decisions from default_rng(seed).integers(2) to the end. Per seed: episode_seed,
# demonstrations, human[0], prepare[2], robot_task[-1], first_robot_action, robot_offset, the final cost.
# They hold for the robot duration model packaged then (a copy in DURATIONS_F40D671), which the test loads
# explicitly: a refactor-equivalence check of the draws and costs, independent of later refits of the
# packaged model.
DURATIONS_F40D671 = Path(__file__).parent / "data" / "duration_model_f40d671.json"
BEFORE = {
    0: (5874934615388537134, {"rail_placing": 12, "screw_placing": 5, "screwing": 6}, 24.48123522857757, 7.342,
        7.575168077370948, 2, 6.428094203209778, 44.81020747057308),
    3: (789974133212406139, {"rail_placing": 11, "screw_placing": 10, "screwing": 6}, 25.35092369950082, 7.342,
        7.089293604700564, 2, 6.724465052727073, 121.92691339682384),
    2026: (1650382356873837780, {"rail_placing": 6, "screw_placing": 10, "screwing": 3}, 21.96773248467857, 7.342,
           7.534804641987702, 2, 2.441597179910853, 76.18735733625306),
}


@pytest.fixture(scope="module")
def dataset():
    return builtin_dataset()


@pytest.fixture(scope="module")
def env():
    return PaceAssemblyEnv(phase=False)


@pytest.fixture(scope="module")
def env_f40d671(dataset):
    return PaceAssemblyEnv(phase=False, durations=default_durations(dataset, "train", DURATIONS_F40D671))


@pytest.mark.parametrize("seed", sorted(BEFORE))
def test_pace_assembly_draws_and_costs_are_unchanged(env_f40d671, seed):
    env = env_f40d671
    episode_seed, demos, human0, prepare2, last_move, first, offset, cost = BEFORE[seed]
    _, info = env.reset(seed=seed)
    t = info["timeline"]
    assert info["episode_seed"] == episode_seed and info["demonstrations"] == demos
    assert (t["human"][0], t["prepare"][2], t["robot_task"][-1]) == (human0, prepare2, last_move)
    assert (t["first_robot_action"], t["robot_offset"], len(t["robot_task"])) == (first, offset, 101)
    rng = np.random.default_rng(seed)
    while True:
        _, _, term, trunc, step_info = env.step(int(rng.integers(2)))
        if term or trunc:
            break
    assert step_info["cost"] == cost


# Every output of PaceAssembly-v0 (phase off, the f40d671 model): observations' bytes and the repr of rewards,
# flags and info (exact floats, key order) over 40 episodes, seeded and seedless, random decisions; recorded at
# main 0127a88, before issue 18's per-step and per-reset speed-ups, which must change no number.
TRACE_0127A88 = "62c7274223d1228905d1bb523a43bf85393d6b612f3fb22d8b630cd7e0c12701"


def test_pace_assembly_outputs_are_bit_identical_to_0127a88(env_f40d671):
    env = env_f40d671
    h = hashlib.sha256()
    rng = np.random.default_rng(18)
    for episode in range(40):
        obs, info = env.reset(seed=None if episode % 4 == 3 else episode)
        h.update(obs.tobytes())
        h.update(repr(info).encode())
        while True:
            obs, reward, term, trunc, info = env.step(int(rng.integers(2)))
            h.update(obs.tobytes())
            h.update(repr((reward, term, trunc, info)).encode())
            if term or trunc:
                break
    assert h.hexdigest() == TRACE_0127A88


def test_draw_episode_from_a_seed_is_what_reset_samples(env, dataset):
    model = default_durations(dataset, "train")
    assert model.to_dict() == env.durations.to_dict()
    for seed in (0, 1, 3, 41, 2**40 + 7):
        _, info = env.reset(seed=seed)
        draw = draw_episode(seed, model, env.n_demos, n_robot_moves=env.max_decisions + 1)
        assert isinstance(draw, EpisodeDraw)
        assert draw.episode_seed == info["episode_seed"] and draw.demonstrations == info["demonstrations"]
        assert draw.durations.to_dict() == info["timeline"]
        for action in HUMAN_ONLY_ACTIONS:
            index = next(a.index for a in HUMAN_ACTIONS if a.name == action)
            assert draw.human_duration(action) == info["timeline"]["human"][index]
        # the robot moves are drawn last: their count changes no human timing
        short = draw_episode(seed, model, env.n_demos, n_robot_moves=3)
        assert short.demonstrations == draw.demonstrations and short.durations.human == draw.durations.human
    # a seedless reset continues from the env's generator: the generator form reproduces it too
    env.reset(seed=5)
    state = env.np_random.bit_generator.state
    _, info = env.reset()
    g = np.random.Generator(np.random.PCG64())
    g.bit_generator.state = state
    assert draw_episode(g, model, env.n_demos, env.max_decisions + 1).durations.to_dict() == info["timeline"]


def test_draw_episode_rejects_bad_input(dataset):
    model = default_durations(dataset, "train")
    with pytest.raises(ValueError, match="n_demos lacks action"):
        draw_episode(0, model, {"rail_placing": 3}, 5)
    with pytest.raises(ValueError, match=r"n_demos\['screwing'\] must be an integer >= 1"):
        draw_episode(0, model, {"rail_placing": 3, "screw_placing": 3, "screwing": 0}, 5)
    draw = draw_episode(0, model, dict.fromkeys(HUMAN_ONLY_ACTIONS, 2), 5)
    with pytest.raises(ValueError, match="human_duration: action must be one of"):
        draw.human_duration("co_transport")
    with pytest.raises(Exception):
        draw_episode(-1, model, dict.fromkeys(HUMAN_ONLY_ACTIONS, 2), 5)  # Gymnasium's own seed check


def test_warped_is_the_pomdps_stretched_demonstration(dataset):
    for action in HUMAN_ONLY_ACTIONS:
        traj = dataset.split(action, "test")[0]
        for duration in (0.6 * traj.duration, traj.duration + 0.04, 1.7 * traj.duration):
            w = traj.warped(duration)
            n = sample_count(duration, traj.dt)
            assert len(w) == n and w.dt == traj.dt and abs(w.duration - duration) <= traj.dt / 2 + 1e-12
            np.testing.assert_array_equal(w.positions, stretch(traj.positions, n))  # what the POMDP's estimator sees
            np.testing.assert_array_equal(w.positions[[0, -1]], traj.positions[[0, -1]])
            assert traj.clean_positions is not None  # synthetic data carries its clean motion
            np.testing.assert_array_equal(w.clean_positions, stretch(traj.clean_positions, n))
            assert w.phase[0] == 0.0 and w.phase[-1] == 1.0 and (np.diff(w.phase) >= 0).all()
            np.testing.assert_allclose(w.phase, stretch(traj.phase[:, None], n)[:, 0], atol=1e-15)
            factor = w.duration / traj.duration
            for (t0, *rest0), (t1, *rest1) in zip(traj.meta["events"], w.meta["events"], strict=True):
                assert rest0 == rest1 and math.isclose(t1, t0 * factor, rel_tol=1e-12)
            assert w.meta["warped_from_s"] == traj.duration and w.meta["subject"] == traj.meta["subject"]
            assert (w.action, w.subject, w.trial, w.source) == (traj.action, traj.subject, traj.trial, traj.source)
        same = traj.warped(traj.duration)
        np.testing.assert_array_equal(same.positions, traj.positions)
        np.testing.assert_array_equal(same.phase, traj.phase)


def test_warped_midpoint_of_a_doubled_trajectory_is_the_original_sample(dataset):
    traj = dataset.split("screwing", "train")[1]
    w = traj.warped(2 * traj.duration)
    assert len(w) == 2 * len(traj) - 1
    np.testing.assert_allclose(w.positions[::2], traj.positions, atol=1e-15)
    np.testing.assert_allclose(w.positions[1::2], (traj.positions[:-1] + traj.positions[1:]) / 2, atol=1e-15)


@pytest.mark.parametrize("bad", [0.0, -3.0, float("nan"), float("inf"), True, "20"])
def test_warped_rejects_a_bad_duration_in_one_line(dataset, bad):
    traj = dataset.split("rail_placing", "test")[0]
    with pytest.raises(ValueError, match=r"field 'duration' must be a finite number of seconds > 0") as err:
        traj.warped(bad)
    assert "\n" not in str(err.value) and traj.name in str(err.value)


def test_warped_rejects_a_duration_too_short_for_the_estimators(dataset):
    traj = dataset.split("rail_placing", "test")[0]
    with pytest.raises(ValueError, match=rf"at least {MIN_SAMPLES} samples"):
        traj.warped((MIN_SAMPLES - 2) * traj.dt)
    assert len(traj.warped((MIN_SAMPLES - 1) * traj.dt)) == MIN_SAMPLES


def test_episode_trajectories_are_what_the_pomdp_replays(env, dataset):
    draw = draw_episode(7, env.durations, env.n_demos, env.max_decisions + 1)
    warped = dataset.episode_trajectories(draw, "train")
    raw = dataset.episode_trajectories(draw, "train", unstretched=True)
    _, info = env.reset(seed=7)
    for action in HUMAN_ONLY_ACTIONS:
        demo = dataset.split(action, "train")[info["demonstrations"][action]]
        assert raw[action] is demo
        n = sample_count(draw.human_duration(action), demo.dt)
        np.testing.assert_array_equal(warped[action].positions, stretch(demo.positions, n))
    with pytest.raises(ValueError, match="was the draw made for this split"):
        dataset.episode_trajectories(draw._replace(demonstrations={"screwing": 99}), "train")
