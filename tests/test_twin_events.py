"""The event-driven twin (issue 12, sections 1, 7, 8): events from physics, grasps, faults, determinism."""

import json

import mujoco
import numpy as np
import pytest

from pace_twin.policies import make
from pace_twin.policies.twin import TwinRunner, twin_options
from pace_twin.tasks import workcell as wc
from pace_twin.twin.faults import Faults, parse_faults
from pace_twin.twin.runner import Twin
from pace_twin.twin.scene import TIMESTEP


class Scripted:
    """Assists for A1 and A2 once the human is there (explicit-like), for A3 at the first decision of
    screwing (early, so the robot waits); ``on_assist(l)`` is called with the joint action assisted."""

    name, env_kwargs = "scripted", {"phase": False}

    def __init__(self, on_assist=None):
        self.on_assist = on_assist
        self.l = 0

    def reset(self, seed=None):
        self.l = 0

    def act(self, observation, info):
        j = info["human_action"]
        assist = j in (1, 3) if self.l < 2 else j in (4, 5)
        if assist:
            if self.on_assist:
                self.on_assist(self.l)
            self.l += 1
        return int(assist)


def _runner(policy, seed, **kwargs):
    return TwinRunner(policy, seed, **twin_options(policy), **kwargs)


def _run_until(runner, predicate, limit=300.0):
    while not runner.done and not predicate(runner) and runner.time < limit:
        runner.advance(1.0)
    return runner


def _event_times(summary, prefix):
    return {e["event"]: e["time"] for e in summary["events"] if e["event"].startswith(prefix)}


@pytest.mark.slow
def test_moving_the_handover_point_20cm_further_from_the_human_changes_both_waits(short):
    """The point moves 20 cm further from the human (who stands at y = -1.5 m, facing +y): the human's hand
    reaches further, the robot's arm takes another path. In A2 the policy makes the human wait, in A3 the
    robot: both waits change (by more than ten physics steps; their direction is not asserted, since the
    arm's joint-space path to the new point need not be shorter: on this seed it is 0.25 s longer)."""
    from pace_twin.data import builtin_dataset

    screwing = builtin_dataset().split("screwing", "test")[0]  # 15 s of it: the robot comes early enough
    demos = {**short, "screwing": type(screwing)("screwing", screwing.subject, screwing.trial, screwing.dt,
                                                 screwing.positions[:151], None, source="test:first 15 s")}
    near = _runner(Scripted(), 3, demonstrations=demos).run()
    point = wc.HANDOVER_POINT + [0.0, 0.20, 0.0]
    far = _runner(Scripted(), 3, demonstrations=demos, handover_point=point).run()
    assert near["done"] and far["done"] and far["handover_point"] == pytest.approx(point.tolist())
    a2, a3 = near["waits"], far["waits"]
    assert a2["A2"]["robot_wait"] == 0.0 and a2["A2"]["human_wait"] > 0.5  # the policy makes the human wait
    assert a2["A3"]["robot_wait"] > 0.5 and a2["A3"]["human_wait"] == 0.0  # ... and the robot at A3
    assert abs(a3["A2"]["human_wait"] - a2["A2"]["human_wait"]) > 10 * TIMESTEP
    assert abs(a3["A3"]["robot_wait"] - a2["A3"]["robot_wait"]) > 10 * TIMESTEP
    # the human's part ended at the same time: its hand arrives later at the farther point
    ends = [next(a["end"] for a in s["actions"] if a["action"] == "screw_placing") for s in (near, far)]
    assert ends[0] == pytest.approx(ends[1], abs=1e-9)
    reached = [_event_times(s, "human reached A2")["human reached A2"] for s in (near, far)]
    assert reached[1] > reached[0] + 0.1


def test_a_forced_grasp_failure_adds_the_retry_to_the_robots_action(short):
    """The key's first grasp is forced to slip: the lift check fails, the robot re-plans and grasps again,
    and the preparation of A2 lasts that much longer."""

    class SlipOnce:  # the slip stream: the first draw after arming slips, every other one holds
        armed = False

        def random(self):
            slip, self.armed = self.armed, False
            return 0.0 if slip else 1.0

    prepared = []
    for force in (False, True):
        stream = SlipOnce()
        policy = Scripted(on_assist=lambda l: setattr(stream, "armed", force and l == 1))
        runner = _runner(policy, 5, demonstrations=short, faults={"grasp_slip": 1.0})
        runner.twin.robot.rng_slip = stream
        _run_until(runner, lambda r: any(a["action"] == "prepare_A2" for a in r.twin.log.actions))
        prepared.append(next(a for a in runner.twin.log.actions if a["action"] == "prepare_A2"))
        events = [e for _, e in runner.twin.log.events]
        assert ("grasp of allen_key_0 failed (attempt 1, slipped)" in events) == force
    clean, retried = prepared
    assert clean["retries"] == 0 and retried["retries"] == 1
    assert retried["start"] == pytest.approx(clean["start"], abs=1e-9)
    # the retry (approach, close, lift again) costs its real time: about two seconds of motion
    assert 1.0 < retried["duration"] - clean["duration"] < 4.0


def test_an_unreachable_part_ends_the_episode_cleanly_with_its_reason(short):
    """part_offset 0.4 m puts the side (seed 0) beyond the arm's reach on the warehouse table: the robot
    reports it at its preparation and the episode ends, through the gymnasium env as in the summary."""
    import gymnasium as gym

    env = gym.make("pace_twin/PaceTwin-v0", disable_env_checker=True, phase=False, demonstrations=short,
                   faults={"part_offset": 0.4})
    obs, info = env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(1)
    assert terminated and not truncated
    assert info["end_reason"].startswith("left_side unreachable at")
    assert info["time"] < 60.0
    env.close()


def test_a_lost_part_ends_the_episode_cleanly_after_bounded_retries(short):
    runner = _runner(make("explicit"), 1, demonstrations=short, faults={"grasp_slip": 1.0})
    summary = runner.run()
    assert summary["done"] and summary["end_reason"] == "left_side lost: left_side not grasped in 3 attempts"
    attempts = [e for e in summary["events"] if e["event"].startswith("grasp of left_side failed")]
    assert len(attempts) == 3
    assert summary["joint_actions_done"] == 0 and summary["cubes_missed"] >= 1  # slipping cubes are lost too
    json.dumps(summary)


def test_a_watchdog_ends_an_episode_that_runs_too_long(short):
    runner = _runner(make("explicit"), 0, demonstrations=short, max_sim_time_s=12.0)
    summary = runner.run()
    assert summary["done"] and summary["end_reason"].startswith("watchdog")
    assert summary["sim_time_s"] == pytest.approx(12.0, abs=0.01)  # episode time, from the human's start


def test_no_contact_over_seeds_and_a_scripted_intrusion_makes_a_protective_stop(short):
    """Over a few seeds no robot geom touches the human's; then the hand, moved into the robot's path
    during a sorting move, makes the separation monitor stop the robot (a protective stop, reported), and
    that move takes longer by the time it stood."""
    for seed in (0, 1):
        summary = _runner(make("explicit"), seed, demonstrations=short).run()
        assert summary["done"] and summary["safety"]["robot_human_contacts"] == 0, seed

    def sorting_move(intrude):
        runner = _runner(make("explicit"), 2, demonstrations=short, max_decisions=1)
        twin = runner.twin
        runner.advance(1.0)  # into the first sorting move after reset (the robot is on its way)
        before = twin.monitor.stats()
        move = twin.human.move_hand
        if intrude:  # the hand, and the body with it, held next to where the TCP is
            target = twin.robot.tcp(twin.data) + [0.0, 0.0, 0.10]
            twin.human.move_hand = lambda _: move(target)
        runner.advance(1.5)
        twin.human.move_hand = move
        during = twin.monitor.stats()
        runner.run()
        return runner.summary(), during["protective_stops"] - before["protective_stops"]

    (clean, clean_stops), (intruded, stops) = sorting_move(False), sorting_move(True)
    assert stops >= 1 and stops > clean_stops
    first = [next(a for a in s["actions"] if a["actor"] == "robot" and a["start"] < 1.0 < a["end"])
             for s in (clean, intruded)]
    assert first[1]["duration"] > first[0]["duration"] + 0.5  # the time it stood is robot time


def test_same_seed_same_episode_with_faults(short):
    kwargs = {"demonstrations": short, "faults": {"grasp_slip": 0.3, "hand_late": 0.5}}
    first = _runner(make("explicit"), 11, **kwargs)
    a = first.run()
    _runner(make("explicit"), 12, **kwargs)  # another episode in between must not matter
    second = _runner(make("explicit"), 11, **kwargs)
    b = second.run()
    for key in ("actions", "waits", "cost", "events", "grasps", "feeder_drops", "timeline", "retries"):
        assert a[key] == b[key], key
    np.testing.assert_array_equal(first.data.qpos, second.data.qpos)


def test_enabling_a_fault_changes_no_other_draw(short):
    """Each purpose draws from its own stream: the tray, the picks, the feeder's magazine, the
    demonstrations and the robot's head start stay as they were when a fault is switched on."""
    plans = []
    for faults in (None, {"grasp_slip": 0.5}, {"hand_late": 2.0}, {"part_offset": 0.02}):
        twin = Twin(phase=False, demonstrations=short, faults=faults, max_decisions=5)
        twin.reset(4)
        plans.append((twin.timeline.to_dict(), dict(twin.feeder.occupancy), list(twin.feeder.queue),
                      twin._nominal_slots))
    assert all(p == plans[0] for p in plans[1:])


@pytest.mark.slow
def test_the_keys_weld_changes_no_event_time(short):
    """The robot's weld on a grasped key engages only once the grasp holds; carried by friction alone
    (elliptic cones, the pads' friction) every event of the episode happens within 0.1 s of the welded run.
    (The side keeps its weld: by friction alone it turns about 50 deg in the grip, so its seating fails.)"""
    runs = [_runner(make("explicit"), 0, demonstrations=short, part_welds=welds).run()
            for welds in (("left_side", "allen_key_0", "allen_key_1"), ("left_side",))]
    welded, friction = ([(e["time"], e["event"]) for e in r["events"]] for r in runs)
    assert [e for _, e in welded] == [e for _, e in friction]
    assert max(abs(t0 - t1) for (t0, _), (t1, _) in zip(welded, friction)) <= 0.1
    assert runs[0]["done"] and runs[0]["joint_actions_done"] == 3


def test_a_sorted_cube_is_replaced_by_the_feeder(short):
    """Taking a cube makes the feeder drop the next one into the free tray slot, where it comes to rest;
    the sorted cube rests in its bin first (the event that ends its move)."""

    class Sort:
        name, env_kwargs = "sort", {"phase": False}

        def reset(self, seed=None):
            pass

        def act(self, observation, info):
            return 0

    runner = _runner(Sort(), 2, demonstrations=short, max_decisions=3)
    summary = runner.run()
    sorts = [a for a in summary["actions"] if a["kind"] == "sort"]
    assert len(sorts) == 4 and all(a["landed"] for a in sorts)  # the move running at reset, then 3 decisions
    for a in sorts:
        assert f"{a['cube']} at rest in the {a['action'][5:]} bin" in [e["event"] for e in summary["events"]]
    assert len(summary["feeder_drops"]) >= 3
    twin = runner.twin
    for t, cube, slot in twin.feeder.drops:
        if t < twin.data.time - 1.0 and twin.feeder.occupancy.get(slot) == cube:
            assert twin.feeder.in_place(twin.data, slot) == cube  # fell into its slot and lies at rest


def test_the_executor_time_scales_a_skill_by_its_rate():
    from pace_twin.twin.scene import build_scene
    from pace_twin.twin.skills import Skill, SkillExecutor, SkillLibrary

    scene = build_scene()
    library = SkillLibrary(scene.robot)
    library.bin_goal("red")
    segment = library.move_to("home", "bin_red")
    steps = {}
    for rate in (1.0, 0.5):
        data = mujoco.MjData(scene.model)
        scene.reset(data)
        scene.robot.set_q(data, library.goal("home"))
        ex = SkillExecutor(scene)
        ex.start(Skill("move", [segment], library.goal("bin_red")), data)
        n = 0
        while not ex.step(data, rate):
            mujoco.mj_step(scene.model, data)
            n += 1
            if n == 100 and rate == 0.5:  # a protective stop for 0.5 s: the arm holds where it is
                q = scene.robot.q(data).copy()
                held = []
                for k in range(250):
                    ex.step(data, 0.0)
                    mujoco.mj_step(scene.model, data)
                    if k in (149, 249):
                        held.append(scene.robot.q(data).copy())
                assert np.abs(held[1] - q).max() < 0.03  # it stops where it was
                assert np.abs(held[1] - held[0]).max() < 2e-3  # and stands still
        steps[rate] = n
        np.testing.assert_allclose(scene.robot.q(data), library.goal("bin_red"), atol=0.02)
    assert steps[0.5] == pytest.approx(2 * steps[1.0], abs=2)


@pytest.mark.parametrize("text, message", [
    ("grasp_slip=1.5", "grasp_slip must be a probability in [0, 1], got 1.5"),
    ("slip=0.1", "unknown key 'slip'"),
    ("hand_late", "expected KEY=VALUE"),
    ("part_offset=far", "part_offset must be a distance in metres"),
])
def test_bad_faults_are_one_line_errors_naming_the_key(text, message, capsys):
    from pace_twin.cli import main

    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_faults(text)
    assert main(["twin", "run", "--policy", "explicit", "--faults", text]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--faults" in err[0] and message in err[0]


def test_faults_parse_and_validate():
    assert parse_faults("grasp_slip=0.2, hand_late=1.5") == Faults(grasp_slip=0.2, hand_late=1.5)
    assert parse_faults("") == Faults() and not Faults().any
    assert Faults.of({"part_offset": 0.01}).part_offset == 0.01
    with pytest.raises(ValueError, match="unknown key 'nope'"):
        Faults.of({"nope": 1})
    with pytest.raises(ValueError, match="hand_late"):
        Faults(hand_late=-1)


@pytest.mark.slow
def test_the_twin_agrees_with_the_pomdp_on_matched_seeds():
    """Faults off, the ideal sensor, the explicit query, seeds 0..7: the twin draws the POMDP's human
    timings on each seed (the same demonstrations, warped to the same durations); the POMDP gets the robot
    durations measured in these very episodes (``duration_model_from``). Compared per joint action: the
    time from the end of the human's part to the joint action's start (in the twin its wait plus the hand's
    travel to the hand-over point, which the POMDP does not model: there the human waits from the end of
    its part). Tolerance: the paired 95 % t-interval of the per-seed differences must contain 0; it is as
    wide as the robot's timing differences per seed make it (the POMDP draws its robot durations from
    Gaussians, the twin's come from physics, its separation monitor included), about +-3 s with 8 seeds.
    The robot never waits under the explicit query, in either."""
    from pace_twin.data import builtin_dataset
    from pace_twin.data.durations import fit_human_durations
    from pace_twin.envs.assembly import PaceAssemblyEnv
    from pace_twin.policies.twin import run_twin_episode
    from pace_twin.stats import t_interval
    from pace_twin.twin.cli import duration_model_from

    seeds = range(8)
    twins = [run_twin_episode("explicit", s, sensor="ideal") for s in seeds]
    model, _ = duration_model_from(twins, "the twin episodes of this test")
    model = model.with_human(fit_human_durations(builtin_dataset(), split="test"), source="split test")
    env = PaceAssemblyEnv(phase=False, split="test", durations=model)
    diffs = {j: [] for j in ("A1", "A2", "A3")}
    for seed, twin in zip(seeds, twins):
        policy = make("explicit")
        obs, info = env.reset(seed=seed)
        policy.reset(seed)
        human = info["timeline"]["human"]
        assert human[::2] == pytest.approx(twin["timeline"]["human"][::2], abs=0.051)  # matched (warp: dt / 2)
        terminated = truncated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        events = {e["event"]: e["time"] for e in twin["events"]}
        parts = [a for a in twin["actions"] if a["actor"] == "human"]
        for jid, part in zip(diffs, parts):
            assert twin["waits"][jid]["robot_wait"] == info["waits"][jid]["robot_wait"] == 0.0
            twin_span = events[f"joint action {jid} starts"] - part["end"]
            diffs[jid].append(twin_span - info["waits"][jid]["human_wait"])
    for jid, d in diffs.items():
        interval = t_interval(d)
        print(jid, interval)
        assert interval.lo <= 0.0 <= interval.hi, (jid, interval)
