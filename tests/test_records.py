"""The typed records (pace_twin.tasks.records) name exactly the keys the environments, evaluation and the
twin produce."""

import gymnasium as gym

import pace_twin.envs  # noqa: F401  (registers the environments)
from pace_twin.policies import ExplicitQuery, make, run_episode, run_twin_episode
from pace_twin.tasks import ActionKind, ActionRecord, EpisodeRecord, JointWaits, StepInfo, TwinEpisodeSummary
from pace_twin.tasks.chair_assembly import JOINT_IDS


def _check_info(info, extra):
    assert StepInfo.__required_keys__ <= set(info), StepInfo.__required_keys__ - set(info)
    assert set(info) - StepInfo.__required_keys__ == set(extra)
    assert set(extra) <= StepInfo.__optional_keys__
    assert set(info["waits"]) == set(JOINT_IDS)
    assert all(set(w) == set(JointWaits.__annotations__) for w in info["waits"].values())


def test_the_assembly_env_info_is_a_step_info():
    env = gym.make("pace_twin/PaceAssembly-v0", disable_env_checker=True, phase=False)
    _, info = env.reset(seed=0)
    _check_info(info, {"timeline", "demonstrations", "episode_seed"})
    _, _, _, _, info = env.step(1)
    _check_info(info, {"robot_idle", "human_idle"})
    env.close()


def test_an_evaluation_record_is_an_episode_record():
    assert set(EpisodeRecord.__annotations__) - {"policy", "seed", "cost", "decisions", "time", "truncated"} \
        == set(JOINT_IDS)
    env = gym.make("pace_twin/PaceAssembly-v0", disable_env_checker=True, phase=False)
    record = run_episode(env, ExplicitQuery(), 3)
    env.close()
    assert list(record) == list(EpisodeRecord.__annotations__)
    assert all(list(record[j]) == list(JointWaits.__annotations__) for j in JOINT_IDS)


def test_the_twin_env_info_is_a_step_info():
    env = gym.make("pace_twin/PaceTwin-v0", disable_env_checker=True, phase=False, max_decisions=2)
    _, info = env.reset(seed=0)
    _check_info(info, {"timeline", "demonstrations", "episode_seed", "cubes_sorted", "robot_state", "end_reason"})
    _, _, _, _, info = env.step(1)
    _check_info(info, {"robot_idle", "human_idle", "cubes_sorted", "robot_state", "end_reason"})
    env.close()


def test_the_twin_summary_and_its_actions_are_typed_records():
    summary = run_twin_episode(make("explicit"), 0, max_decisions=2)
    assert set(summary) == set(TwinEpisodeSummary.__annotations__)
    assert summary["actions"]
    for action in summary["actions"]:
        assert ActionRecord.__required_keys__ <= set(action) <= set(ActionRecord.__annotations__), action
        assert action["actor"] in ("human", "robot", "joint")
        assert ActionKind(action["kind"]).actor == action["actor"], action  # the explicit kind, not the name
