"""PaceAssembly-v0: API conformance, seeding, the online phase, info and options."""

import math

import gymnasium as gym
import numpy as np
import pytest

import pace_twin.envs  # noqa: F401
from pace_twin.envs import ASSEMBLY_ENV_ID
from pace_twin.envs._phase import sample_count, stretch
from pace_twin.envs.assembly import PaceAssemblyEnv
from pace_twin.envs.spaces import observation_space
from pace_twin.tasks import HUMAN_ACTIONS, Decision, DurationModel, decision, encode_observation
from pace_twin.tasks.observation import ELAPSED_INDEX, OBS_SIZE, PHASE_INDEX


@pytest.fixture(scope="module")
def env():
    return PaceAssemblyEnv()


def play(env, seed, actions=None, rng_seed=0):
    """Reset on ``seed`` and step with ``actions`` (or random ones) to the end; returns the trace."""
    obs, info = env.reset(seed=seed)
    trace = [(obs.copy(), None, dict(info))]
    rng = np.random.default_rng(rng_seed)
    k = 0
    while True:
        a = actions[k] if actions is not None else int(rng.integers(2))
        obs, r, term, trunc, info = env.step(a)
        trace.append((obs.copy(), r, info))
        k += 1
        if term or trunc:
            return trace


def test_registered_and_passes_the_gymnasium_and_sb3_checkers(env):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    made = gym.make(ASSEMBLY_ENV_ID)
    assert isinstance(made.unwrapped, PaceAssemblyEnv)
    gym_check(PaceAssemblyEnv(), skip_render_check=True)
    sb3_check(PaceAssemblyEnv(), warn=True)
    sb3_check(PaceAssemblyEnv(phase=False), warn=True)
    assert env.observation_space == observation_space() and env.observation_space.shape == (OBS_SIZE,)


def test_same_seed_same_episode_whatever_came_before(env):
    fresh = PaceAssemblyEnv()
    _, info_a = fresh.reset(seed=123)
    env.reset(seed=1)
    for _ in range(3):
        env.step(0)
    env.reset()
    env.reset(seed=99)
    _, info_b = env.reset(seed=123)
    assert info_a["timeline"] == info_b["timeline"] and info_a["demonstrations"] == info_b["demonstrations"]
    ta, tb = play(fresh, 7), play(env, 7)
    assert len(ta) == len(tb)
    for (oa, ra, ia), (ob, rb, ib) in zip(ta, tb):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb and ia["waits"] == ib["waits"]
    # different seeds give different worlds; seedless resets continue deterministically from a seed
    assert fresh.reset(seed=124)[1]["timeline"] != info_a["timeline"]
    fresh.reset(seed=5)
    env.reset(seed=5)
    assert fresh.reset()[1]["timeline"] == env.reset()[1]["timeline"]


def test_every_policy_faces_the_same_world_with_or_without_phase(env):
    no_phase = PaceAssemblyEnv(phase=False)
    _, a = env.reset(seed=11)
    obs, b = no_phase.reset(seed=11)
    assert a["timeline"] == b["timeline"] and a["demonstrations"] == b["demonstrations"]
    for o, _, _ in play(no_phase, 11):
        assert o[PHASE_INDEX] == 0.0


def test_the_phase_is_the_estimator_run_online_over_the_samples_revealed_so_far(env):
    from pace_twin.estimators import make

    ds = env.dataset
    obs, info = env.reset(seed=3)
    timeline, demos = info["timeline"], info["demonstrations"]
    online, fed = {}, {}
    rng = np.random.default_rng(0)
    checked = 0
    while True:
        j = info["human_action"]
        action = HUMAN_ACTIONS[j]
        if not action.is_joint:
            name = action.name
            if name not in online:
                est = make("os-dtw-wp", action=name)
                ref = ds.reference(name)
                est.prepare(ref.positions, [t.positions for t in ds.split(name, "training")], ref.dt)
                est.start()
                online[name], fed[name] = est, 0
            demo = ds.split(name, "train")[demos[name]]
            stream = stretch(demo.positions, sample_count(timeline["human"][j], demo.dt))
            revealed = min(len(stream), int(math.floor(info["elapsed"] / demo.dt + 1e-9)) + 1)
            phases = online[name].update_many(stream[fed[name]:revealed])  # what this decision reveals
            fed[name] = revealed
            assert obs[PHASE_INDEX] == pytest.approx(float(np.clip(phases[-1], 0, 1)), abs=1e-6)
            assert obs[ELAPSED_INDEX] == pytest.approx(info["elapsed"], rel=1e-6)
            checked += 1
        else:
            assert obs[PHASE_INDEX] == 1.0 and info["human_action_end"] is None
        obs, _, term, trunc, info = env.step(int(rng.random() < 0.3))
        if term or trunc:
            break
    assert checked >= 3


def test_info_carries_waits_and_the_return_is_minus_the_cost(env):
    trace = play(env, 21)
    final = trace[-1][2]
    assert set(final["waits"]) == {"A1", "A2", "A3"}
    total = sum(w["robot_wait"] + 3.0 * w["human_wait"] for w in final["waits"].values())
    assert -sum(r for _, r, _ in trace[1:]) == pytest.approx(total)
    assert final["cost"] == pytest.approx(total)
    assert final["decision_count"] == len(trace) - 1
    for obs, _, info in trace[:-1]:
        j = info["human_action"]
        assert obs[4 + j] == 1.0
        if info["human_action_end"] is not None:  # a human-only action: its true end lies ahead
            assert info["human_action_end"] > info["time"]
            assert 0 <= info["phase_true"] <= 1


def test_options_and_bad_input():
    custom = PaceAssemblyEnv(phase=False, durations=DurationModel.from_task(), lam=1.0, split="test")
    _, info = custom.reset(seed=0)
    assert len(info["timeline"]["human"]) == 6
    for kwargs, field in [({"split": "nope"}, "split"), ({"lam": -1.0}, "lam"), ({"max_decisions": 0}, "max_decisions")]:
        with pytest.raises(ValueError, match=field):
            PaceAssemblyEnv(phase=False, **kwargs)
    never = PaceAssemblyEnv(phase=False, max_decisions=5)
    trace = play(never, 0, actions=[0] * 5)
    assert len(trace) == 6 and trace[-1][2]["decision_count"] == 5  # truncated, not terminated


def test_encode_observation_and_stretch():
    obs = encode_observation(2, 4, 12.5, 0.4, True)
    assert obs.dtype == np.float32 and obs[2] == 1 and obs[4 + 4] == 1 and obs[ELAPSED_INDEX] == 12.5
    assert obs[PHASE_INDEX] == pytest.approx(0.4) and obs.sum() == pytest.approx(2 + 12.5 + 0.4)
    assert encode_observation(2, 4, 12.5, 0.4, False)[PHASE_INDEX] == 0.0
    with pytest.raises(ValueError, match="human_action"):
        encode_observation(0, 6, 1.0, 0.0, True)
    x = np.column_stack([np.arange(11.0), np.zeros(11), np.ones(11)])
    y = stretch(x, 21)  # twice as slow: same path, half-sample steps
    assert y.shape == (21, 3) and y[0, 0] == 0 and y[-1, 0] == 10 and y[1, 0] == pytest.approx(0.5)
    np.testing.assert_allclose(stretch(x, 11), x)
    assert sample_count(22.04, 0.1) == 221


def test_stretch_is_np_linspace_interpolation_to_the_bit():
    g = np.random.default_rng(5)
    for m in [1, 2, 3, *g.integers(4, 700, 40).tolist()]:
        x = g.normal(size=(m, 3)).cumsum(axis=0)
        for n in [0, 1, 2, 3, m, 2 * m - 1, *g.integers(4, 1200, 8).tolist()]:
            src = np.linspace(0.0, m - 1.0, n)
            lo = np.minimum(np.floor(src).astype(np.int64), m - 2)
            w = (src - lo)[:, None]
            assert stretch(x, n).tobytes() == (x[lo] * (1.0 - w) + x[lo + 1] * w).tobytes()


def test_decision_accepts_integral_zero_or_one_only():
    assert Decision.CONTINUE == 0 and Decision.ASSIST == 1
    for value, expected in [(0, Decision.CONTINUE), (np.int64(1), Decision.ASSIST), (1.0, Decision.ASSIST),
                            (np.array([0]), Decision.CONTINUE)]:
        assert decision(value) is expected
    for bad in (0.5, 2, -1, "1", None, np.array([0, 1])):
        with pytest.raises(ValueError, match="action"):
            decision(bad)


def test_without_info_the_same_episodes_and_what_training_makes(env):
    """``info=False`` (what PPO training makes, without gym.make's wrappers) gives the same observations,
    rewards and flags, truncation at max_decisions included, and an empty info; render still works."""
    from pace_twin.policies.ppo import training_env

    lean = training_env(estimator=env.estimator)
    assert isinstance(lean, PaceAssemblyEnv) and not lean.with_info and lean.max_decisions == env.max_decisions
    for seed in (0, 7, 11):
        rng = np.random.default_rng(seed)
        o1, _ = env.reset(seed=seed)
        o2, info = lean.reset(seed=seed)
        np.testing.assert_array_equal(o1, o2)
        assert info == {}
        steps, done = 0, False
        while not done:
            a = 0 if seed == 11 else int(rng.integers(2))  # seed 11: never assists, truncated
            full, short = env.step(a), lean.step(a)
            np.testing.assert_array_equal(full[0], short[0])
            assert full[1:4] == short[1:4] and short[4] == {}
            done, steps = full[2] or full[3], steps + 1
    assert full[3] and not full[2] and steps == lean.max_decisions
    with pytest.raises(RuntimeError, match="the episode is over"):
        lean.step(0)
    shown = PaceAssemblyEnv(render_mode="ansi", info=False)
    shown.reset(seed=3)
    shown.step(0)
    full = PaceAssemblyEnv(render_mode="ansi")
    full.reset(seed=3)
    full.step(0)
    assert shown.render() == full.render()
