"""PaceTwin-v0 and the twin's episodes (issue 6, sections 3, 5)."""

import json

import gymnasium as gym
import numpy as np
import pytest

import pace_twin.envs  # noqa: F401  (registers the environments)
from pace_twin.envs.spaces import observation_space
from pace_twin.policies import evaluate, make, twin_runner
from pace_twin.policies.twin import TwinRunner
from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS
from pace_twin.tasks.durations import DurationModel

TWIN = "pace_twin/PaceTwin-v0"


@pytest.fixture(scope="module")
def env(short):
    e = gym.make(TWIN, disable_env_checker=True, phase=False, demonstrations=short)
    yield e
    e.close()


def _episode(env, policy, seed):
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    timeline, decisions, total, steps = info["timeline"], [], 0.0, 0
    assert observation_space().contains(obs)
    terminated = truncated = False
    while not (terminated or truncated):
        a = policy.act(obs, info)
        decisions.append(a)
        obs, reward, terminated, truncated, info = env.step(a)
        assert observation_space().contains(obs)
        total -= reward
        steps += 1
    return timeline, decisions, total, info


def test_waits_are_the_times_between_the_physical_events(env):
    """The waits are measured between events detected in physics, not copied from a timeline: the human's
    wait of a joint action runs from its hand reaching the hand-over point to the joint start, the robot's
    from its arrival with the part; the rewards add up to the cost. (Before issue 12 this test asserted
    that the twin reproduced the abstract POMDP's timeline to 1e-6 s: the physics no longer does.)"""
    for name in ("explicit", "oracle"):
        _, decisions, cost, info = _episode(env, make(name), seed=4)
        assert cost == pytest.approx(info["cost"], abs=1e-6)
        twin = env.unwrapped.twin
        events = {e: t for t, e in twin.log.events}
        for jid, w in info["waits"].items():
            start = events[f"joint action {jid} starts"]
            assert w["human_wait"] == pytest.approx(start - events[f"human reached {jid}"], abs=1e-9)
            assert w["robot_wait"] == pytest.approx(start - events[f"robot prepared {jid}"], abs=1e-9)
        if name == "explicit":  # it assists once the human is there: the robot never waits
            assert all(w["robot_wait"] == 0.0 for w in info["waits"].values())
            assert all(w["human_wait"] > 0.0 for w in info["waits"].values())
    assert {"waits", "time", "human_action", "human_action_end", "decision_count", "phase"} <= set(info)


def test_same_seed_same_episode(short):
    first = twin_runner("explicit", seed=7, demonstrations=short)
    other = twin_runner("explicit", seed=8, demonstrations=short)  # a reset in between must not matter
    a = first.run()
    b = twin_runner("explicit", seed=7, demonstrations=short).run()
    for key in ("actions", "waits", "cost", "cubes_sorted", "timeline", "events", "grasps"):
        assert a[key] == b[key], key
    assert other.twin.timeline.to_dict() != a["timeline"]


def test_runner_status_and_summary(short):
    runner = twin_runner(make("explicit"), seed=2, demonstrations=short)
    assert runner.camera_names == ("overview", "shoulder", "assembly")
    runner.advance(3.0)
    status = runner.status()
    assert status["time"] == pytest.approx(3.0, abs=1e-9)
    assert status["human_action"] == "rail_placing"
    assert status["phase_estimate"] is None  # explicit has no phase in its observation: no estimator runs
    assert 0.0 < status["phase_true"] < 1.0
    assert set(status) == {"time", "policy", "human_action", "phase_estimate", "phase_true",
                           "predicted_completion_s", "robot_state", "last_decision", "waits", "cubes_sorted"}
    summary = runner.run()
    assert runner.done and summary["joint_actions_done"] == 3
    assert summary["cubes_sorted"] >= 1 and summary["cubes_missed"] == 0
    assert all(g["held"] for g in summary["grasps"])
    assert summary["ik_residuals"]["max_position_m"] < 2e-3
    kinds = {(a["actor"], a["action"].split("_")[0]) for a in summary["actions"]}
    assert {("robot", "sort"), ("robot", "prepare"), ("robot", "homing"), ("joint", "co"),
            ("human", "rail")} <= kinds
    for a in summary["actions"]:
        assert a["end"] - a["start"] == pytest.approx(a["duration"])
    json.dumps(summary)  # the CLI writes it as JSON


def test_the_pace_policies_run_unchanged_in_the_twin(short):
    names = ["explicit", "oracle"] + [n for n in ("no-phase", "pace-eu", "pace") if _trained(n)]
    result = evaluate(names, seeds=[0], split="test", env_id=TWIN, env_kwargs={"demonstrations": short},
                      progress=False)
    assert {r["policy"] for r in result.records} == set(names)
    for r in result.records:
        assert not r["truncated"] and r["cost"] >= 0


def _trained(name):
    from pace_twin.policies.ppo import TRAINED_DIR

    return (TRAINED_DIR / name / "model.zip").exists()


def test_phase_is_estimated_from_the_hand_in_physics(short):
    env = gym.make(TWIN, disable_env_checker=True, phase=True, estimator="os-dtw-eu", demonstrations=short)
    obs, info = env.reset(seed=1)
    assert 0.0 <= info["phase"] <= 1.0
    phases = [info["phase"]]
    while True:
        obs, _, terminated, truncated, info = env.step(0 if info["human_action"] in (0, 2, 4) else 1)
        phases.append(info["phase"])
        if terminated or truncated:
            break
    assert any(0.0 < p < 1.0 for p in phases)
    env.close()


def test_bad_input_is_refused(env):
    with pytest.raises(ValueError, match="split"):
        gym.make(TWIN, disable_env_checker=True, split="nope")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(2)


def test_fit_durations_writes_a_model_the_abstract_env_loads(short, tmp_path):
    from pace_twin.twin.cli import fit_durations

    class SortALot:  # sorts 8 moves, then assists when asked: every colour gets measured
        name, env_kwargs = "sort-a-lot", {"phase": False}

        def reset(self, seed=None):
            pass

        def act(self, observation, info):
            return int(info["decision_count"] >= 8 and info["human_action"] in (1, 3, 5))

    model, samples = fit_durations(seeds=1, policy=SortALot(), progress=False, demonstrations=short)
    assert sum(len(samples[f"sort_{c}"]) for c in ("red", "green", "blue", "yellow")) >= 9
    out = tmp_path / "duration_model.json"
    model.save(out)
    loaded = DurationModel.load(out)
    runner = twin_runner("explicit", seed=0, demonstrations=short)
    assert loaded.prepare[0][0] == pytest.approx(np.mean(samples["prepare_A1"]), abs=1e-4)  # measured in physics
    assert loaded.prepare[0][0] == pytest.approx(runner.twin.timeline.prepare[0], rel=0.2)  # near the plan
    # homing is a planned motion that the separation monitor can only slow down (the human is near)
    assert runner.twin.timeline.homing[1] - 1e-3 <= loaded.homing[1][0] < 2 * runner.twin.timeline.homing[1]
    assert all(5.0 < m < 12.0 for m, _ in loaded.robot_task)
    env = gym.make("pace_twin/PaceAssembly-v0", disable_env_checker=True, durations=loaded, phase=False)
    obs, info = env.reset(seed=0)
    assert np.isfinite(obs).all()


def test_a_rail_that_falls_in_the_demonstration_falls_in_the_twin_and_is_placed_again():
    from pace_twin.data import generate_trajectory
    from pace_twin.tasks import workcell as wc

    traj = generate_trajectory("rail_placing", subject=8, trial=1, blunder=True)
    events = [tuple(e) for e in traj.meta["events"]]
    fall_t, _, rail = next(e for e in events if e[1] == "fall")
    regrasp_t = next(t for t, kind, part in events if kind == "grasp" and part == rail and t > fall_t)
    runner = twin_runner("explicit", seed=0, demonstrations={"rail_placing": traj})
    scene, data = runner.twin.scene, runner.data
    slot = wc.RAIL_SLOTS[int(rail[-1])] + [0.0, 0.0, wc.RAIL_LENGTH / 2]  # where it stood, seated
    runner.advance(fall_t - 0.1)
    assert scene.holder(data, rail) == "seat"
    np.testing.assert_allclose(data.xpos[scene.body[rail]], slot, atol=3e-3)
    check = fall_t + 0.45  # it has fallen; the hand has not reached it yet
    assert check < regrasp_t - 0.2
    runner.advance(check - runner.time)
    assert scene.holder(data, rail) == "rest" and not data.eq_active[scene.eq[f"{rail}_seat"]]
    position = data.xpos[scene.body[rail]]
    assert np.linalg.norm(position - slot) > 0.1
    np.testing.assert_allclose(position, traj.meta["fallen_position"], atol=5e-3)  # lying where the data says
    long_axis = data.xmat[scene.body[rail]].reshape(3, 3)[:, 2]
    assert abs(long_axis[2]) < 0.05  # flat on the side frame
    runner.advance(traj.duration - runner.time + 0.05)  # rail placing is over
    assert runner.status()["human_action"] != "rail_placing"
    for k in range(4):
        assert scene.holder(data, f"rail_{k}") == "seat"
    tops = sorted(tuple(np.round(data.xpos[scene.body[f"rail_{k}"]][:2], 2)) for k in range(4))
    assert tops == sorted(tuple(np.round(s[:2], 2)) for s in wc.RAIL_SLOTS)
    logged = [e for _, e in runner.twin.log.events]
    assert [e for e in logged if e.startswith(rail)] == [
        f"{rail} falls out of its seat", f"{rail} picked up again", f"{rail} seated again in slot {rail[-1]}"]
    assert not any("not seated" in e for e in logged)  # the hand placed it again itself


@pytest.mark.slow
def test_a_full_episode_headless_from_the_command_line(tmp_path):
    from pace_twin.cli import main

    out = tmp_path / "run.json"
    assert main(["twin", "run", "--policy", "explicit", "--seed", "0", "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    for key in ("sim_time_s", "wall_time_s", "cubes_sorted", "joint_actions_done", "waits", "cost", "actions",
                "ik_residuals"):
        assert key in s
    assert s["done"] and s["joint_actions_done"] == 3
    assert s["cubes_sorted"] >= 5 and s["cubes_missed"] == 0
    humans = [a for a in s["actions"] if a["actor"] == "human"]
    assert [a["action"] for a in humans] == list(HUMAN_ONLY_ACTIONS)
    assert not any("not seated" in e["event"] for e in s["events"])  # the hand placed them
    assert s["end_reason"] == "assembly done" and s["safety"]["robot_human_contacts"] == 0
    assert s["sensor"]["model"] == "xsens-mvn" and s["robot_durations"]["sort"]["std_s"] > 0


def test_the_command_line_and_the_twin_package_import_without_mujoco():
    """``pace-twin --help`` stays fast and ``pace-twin render`` can still pick MUJOCO_GL: building the
    parser (twin sub-commands included) and importing ``pace_twin.twin`` leave mujoco unimported, and a
    re-exported name still loads on first use."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import pace_twin.cli, pace_twin.twin, pace_twin.twin.cli\n"
        "parser = pace_twin.cli.build_parser()\n"
        "parser.parse_args(['twin', 'run', '--policy', 'explicit', '--json', 'x.json'])\n"
        "before = 'mujoco' in sys.modules\n"
        "from pace_twin.twin import CAMERAS\n"
        "print(before, 'mujoco' in sys.modules, sorted(CAMERAS) == sorted(pace_twin.twin.scene.CAMERAS))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["False", "True", "True"]


def test_the_twin_resolves_no_policy_names():
    with pytest.raises(TypeError, match="policy object"):
        TwinRunner("explicit", seed=0)
    from pace_twin.policies.twin import twin_options

    assert twin_options(make("explicit")) == {"estimator": None, "estimator_params": None, "phase": False,
                                              "press_button": True}
    assert twin_options(make("oracle"), estimator="os-dtw-eu")["estimator"] == "os-dtw-eu"
