"""Speed and separation monitoring (pace_twin.twin.safety) on a two-body MjSpec model and on the twin."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pace_twin.twin.safety import ISO_13855_HUMAN_SPEED, SeparationMonitor, SeparationParams

R_ROBOT, R_HUMAN = 0.05, 0.04
DT = 0.002


def two_bodies(*, collide: bool = True) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A robot sphere sliding along x (``panda/link``) and a mocap human sphere (``human_hand``) at x = 1."""
    spec = mujoco.MjSpec()
    spec.option.timestep = DT
    link = spec.worldbody.add_body(name="panda/link", pos=[0, 0, 1])
    link.add_joint(name="panda/slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    robot = link.add_geom(name="link", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[R_ROBOT, 0, 0])
    hand = spec.worldbody.add_body(name="human_hand", mocap=True, pos=[1, 0, 1])
    human = hand.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[R_HUMAN, 0, 0])
    far = spec.worldbody.add_body(name="human_torso", mocap=True, pos=[3, 0, 1])
    far.add_geom(name="torso", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, -0.3, 0, 0, 0.3], size=[0.15, 0, 0])
    torso = far.geoms[0]
    for geom in (robot, human, torso):
        geom.contype = geom.conaffinity = 1
    if not collide:  # the robot keeps contact bits (it is a collision geom) that nothing answers
        robot.contype, robot.conaffinity = 2, 0
        human.contype = human.conaffinity = torso.contype = torso.conaffinity = 0
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def place(model, data, robot_x: float, human_x: float | None = None) -> None:
    data.qpos[0] = robot_x
    if human_x is not None:
        data.mocap_pos[0, 0] = human_x
    mujoco.mj_forward(model, data)


def test_default_selection_finds_the_panda_and_human_bodies():
    model, _ = two_bodies()
    monitor = SeparationMonitor(model)
    assert [model.geom(g).name for g in monitor.robot_geoms] == ["link"]
    assert [model.geom(g).name for g in monitor.human_geoms] == ["palm", "torso"]
    model.geom("palm").contype = model.geom("palm").conaffinity = 0  # visual: the colliding torso only
    assert [model.geom(g).name for g in SeparationMonitor(model).human_geoms] == ["torso"]
    model, _ = two_bodies(collide=False)  # nothing human collides: all the human bodies' geoms
    assert [model.geom(g).name for g in SeparationMonitor(model).human_geoms] == ["palm", "torso"]
    with pytest.raises(ValueError, match="no robot geoms"):
        SeparationMonitor(model, robot_geoms=[])


@pytest.mark.parametrize("robot_x", [-0.5, 0.2, 0.8, 0.9, 0.95])
def test_distance_matches_the_analytic_one(robot_x):
    model, data = two_bodies()
    place(model, data, robot_x)
    d, g_robot, g_human = SeparationMonitor(model).distance(data)
    assert d == pytest.approx(1.0 - robot_x - R_ROBOT - R_HUMAN, abs=1e-9)  # negative when they overlap
    assert (model.geom(g_robot).name, model.geom(g_human).name) == ("link", "palm")


def test_distance_to_a_capsule_matches_the_analytic_one():
    """The robot sphere against the human torso, a vertical capsule (segment z in [0.7, 1.3], radius 0.15)."""
    model, data = two_bodies()
    monitor = SeparationMonitor(model, human_geoms=[model.geom("torso").id])
    for robot_x, torso in ((0.0, (2.0, 0.0, 1.0)), (2.5, (3.0, 0.4, 2.0)), (1.0, (2.0, -0.3, 0.2))):
        data.mocap_pos[1] = torso
        place(model, data, robot_x)
        low, high = torso[2] - 0.3, torso[2] + 0.3
        nearest = np.array([torso[0], torso[1], np.clip(1.0, low, high)])
        expected = np.linalg.norm(np.array([robot_x, 0.0, 1.0]) - nearest) - R_ROBOT - 0.15
        assert monitor.distance(data, cutoff=5.0)[0] == pytest.approx(expected, abs=1e-9)


def test_distance_beyond_the_cutoff_is_a_lower_bound():
    model, data = two_bodies()
    place(model, data, 0.0, human_x=5.0)  # the torso (capsule at x = 3) is nearest: 2.8 m
    monitor = SeparationMonitor(model, params=SeparationParams(distmax_m=0.5))
    d, _, g_human = monitor.distance(data)
    assert 0.5 <= d <= 2.8 and model.geom(g_human).name == "torso"
    assert monitor.distance(data, cutoff=3.0)[0] == pytest.approx(2.8, abs=1e-9)
    monitor.update(data, DT)
    assert monitor.stats()["min_separation_m"] == 0.5  # capped at distmax_m


def test_rate_is_one_scaled_and_zero_at_the_right_distances():
    """A robot approaching a still human at a nominal 1 m/s, slowed by the rate as an executor would be."""
    model, data = two_bodies()
    params = SeparationParams()
    monitor = SeparationMonitor(model, params=params)
    speed, x = 1.0, -1.0
    d_min = params.human_uncertainty_m + params.robot_uncertainty_m + params.intrusion_m
    s_p = d_min + speed * (params.reaction_time_s + params.stopping_time_s / 2)
    place(model, data, x)
    monitor.update(data, DT)
    rate, seen = 1.0, {"clear": 0, "scaled": 0}
    for _ in range(2000):
        x += rate * speed * DT
        place(model, data, x)
        rate = monitor.update(data, DT)
        d = 1.0 - x - R_ROBOT - R_HUMAN
        reading = monitor.last
        assert reading.distance_m == pytest.approx(d, abs=1e-9)
        assert reading.robot_speed_mps == pytest.approx(speed, rel=1e-6)  # nominal, not the slowed speed
        assert reading.protective_m == pytest.approx(s_p, abs=1e-9) and reading.minimum_m == pytest.approx(d_min)
        expected = min(1.0, (d - d_min) / (s_p - d_min))
        assert rate == pytest.approx(expected, abs=1e-6)
        seen["clear" if rate == 1.0 else "scaled"] += 1
    assert seen["clear"] > 0 and seen["scaled"] > 0
    assert monitor.stats()["protective_stops"] == 0  # time-scaling alone never lets it reach d_min
    assert monitor.stats()["time_below_protective_s"] == pytest.approx(seen["scaled"] * DT)


def test_protective_stop_is_counted_once_and_resumes_with_hysteresis():
    """A robot moving at 0.5 m/s (advanced by the rate, as an executor would) and a person placed at given
    separations from it: the stop interrupts the motion (counted once), holds inside the band and resumes."""
    model, data = two_bodies(collide=False)
    params = SeparationParams(human_speed_mps=0.0, resume_margin_m=0.05)
    monitor = SeparationMonitor(model, params=params)
    d_min = params.protective_distance(0.0, 0.0)
    gap, speed = R_ROBOT + R_HUMAN, 0.5
    x, rate, rates = 0.0, 1.0, []

    def step(d):
        nonlocal x, rate
        x += rate * speed * DT
        place(model, data, x, human_x=x + d + gap)
        rate = monitor.update(data, DT)
        return rate

    for d in (0.5, 0.2, d_min - 0.01, d_min + 0.01, d_min - 0.005, d_min + 0.04, d_min + 0.06, 0.5):
        rates.append(step(d))
    assert rates[:2] == [1.0, 1.0]
    assert rates[2:6] == [0.0, 0.0, 0.0, 0.0]  # stopped, and held inside the hysteresis band
    assert rates[6] > 0.0 and rates[7] == 1.0  # resumed beyond d_min + resume_margin_m
    stats = monitor.stats()
    assert stats["protective_stops"] == 1
    assert stats["time_held_s"] == pytest.approx(4 * DT)
    assert stats["min_separation_m"] == pytest.approx(d_min - 0.01, abs=1e-9)
    assert step(0.5) == 1.0 and step(d_min - 0.02) == 0.0  # moving again, then a second stop
    assert monitor.stats()["protective_stops"] == 2
    monitor.reset()
    assert monitor.stats() == {"min_separation_m": params.distmax_m, "time_below_protective_s": 0.0,
                               "protective_stops": 0, "time_held_s": 0.0, "robot_human_contacts": 0}


def test_a_robot_at_rest_is_held_without_a_protective_stop():
    """A person walking past a robot standing still comes inside d_min: the robot is held (rate 0) until
    the person is beyond d_min + margin again, but no motion was interrupted: no protective stop."""
    model, data = two_bodies(collide=False)
    params = SeparationParams(human_speed_mps=ISO_13855_HUMAN_SPEED)
    monitor = SeparationMonitor(model, params=params)
    d_min = params.protective_distance(0.0, ISO_13855_HUMAN_SPEED)  # 0.70 m
    gap = R_ROBOT + R_HUMAN
    rates = []
    for d in (1.0, 0.8, d_min - 0.1, 0.3, d_min - 0.1, d_min + 0.03, d_min + 0.06, 1.0):
        place(model, data, 0.0, human_x=d + gap)
        rates.append(monitor.update(data, DT))
    assert rates[:2] == [1.0, 1.0] and rates[2:6] == [0.0] * 4 and rates[6:] == [1.0, 1.0]
    stats = monitor.stats()
    assert stats["protective_stops"] == 0
    assert stats["time_held_s"] == pytest.approx(4 * DT)
    assert stats["min_separation_m"] == pytest.approx(0.3, abs=1e-9)


def test_a_moving_robot_is_stopped_but_one_slowed_to_a_halt_is_held():
    """Counted: the robot moving at 0.3 m/s away from a person who steps inside d_min. Not counted: the
    robot approaching a still person, slowed by the time-scaling until it has come to rest short of d_min,
    when the person then steps inside d_min."""
    model, data = two_bodies(collide=False)
    params = SeparationParams(human_speed_mps=0.0)
    d_min = params.protective_distance(0.0, 0.0)
    gap = R_ROBOT + R_HUMAN
    monitor = SeparationMonitor(model, params=params)
    x, rate = 0.0, 1.0
    for human_x in (1.0, 1.0, 1.0, x + gap + d_min / 2):  # it moves, then the person is at d_min / 2
        x += -0.3 * rate * DT
        place(model, data, x, human_x=human_x)
        rate = monitor.update(data, DT)
    assert rate == 0.0 and monitor.last.stopped and monitor.last.robot_motion_mps == pytest.approx(0.3)
    assert monitor.stats()["protective_stops"] == 1 and monitor.stats()["time_held_s"] == pytest.approx(DT)
    monitor.reset()  # the same, with the rate not applied (a joint action): the same rates, nothing counted
    x = 0.0
    for human_x in (1.0, 1.0, 1.0, x + gap + d_min / 2):
        x += -0.3 * DT
        place(model, data, x, human_x=human_x)
        rate = monitor.update(data, DT, applied=False)
    assert rate == 0.0 and monitor.last.stopped
    assert monitor.stats()["protective_stops"] == 0 and monitor.stats()["time_held_s"] == 0.0

    monitor = SeparationMonitor(model, params=params)
    x, rate, human_x = -1.0, 1.0, 1.0
    for _ in range(3000):  # towards the person at a nominal 1 m/s, slowed by the rate
        x += rate * 1.0 * DT
        place(model, data, x, human_x=human_x)
        rate = monitor.update(data, DT)
    assert 0.0 < rate < 0.01 and monitor.last.robot_motion_mps < params.standstill_mps  # come to rest
    for step in range(5):  # the person steps 2 cm closer
        human_x -= 0.004
        x += rate * 1.0 * DT
        place(model, data, x, human_x=human_x)
        rate = monitor.update(data, DT)
    assert rate == 0.0 and monitor.last.stopped and monitor.last.distance_m < d_min
    assert monitor.stats()["protective_stops"] == 0 and monitor.stats()["time_held_s"] > 0


def test_a_fluctuating_human_speed_makes_one_stop_and_one_resume():
    """A person standing 0.55 m from a robot that moves away at 0.2 m/s, trembling so that the measured
    approach speed alternates 1.4 m/s and 0 (d_min 0.62 m and 0.04 m). The stop latches the largest d_min
    of the last T_r: one stop, held while the trembling lasts, one resume T_r after it ends.
    (Resuming at the current d_min + margin, the robot would resume and stop again every other cycle.)"""
    model, data = two_bodies(collide=False)
    params = SeparationParams()  # the human's speed measured
    monitor = SeparationMonitor(model, params=params)
    tremble = 1.4 * DT
    x, rate, base = 0.0, 1.0, 0.55 + R_ROBOT + R_HUMAN
    low = params.protective_distance(0.0, 0.0) + params.resume_margin_m
    rates, latched = [], []
    for k in range(500):
        x += -0.2 * rate * DT
        trembling = 5 <= k < 200
        place(model, data, x, human_x=base - (tremble if trembling and k % 2 else 0.0))
        rate = monitor.update(data, DT)
        rates.append(rate)
        latched.append(monitor.last.resume_m)
        if trembling:  # around the threshold
            assert low < monitor.last.distance_m < params.protective_distance(0.0, 1.4)
    stopped = [k for k in range(1, 500) if rates[k] == 0.0 and rates[k - 1] > 0.0]
    resumed = [k for k in range(1, 500) if rates[k] > 0.0 and rates[k - 1] == 0.0]
    assert monitor.stats()["protective_stops"] == 1 and stopped == [5] and len(resumed) == 1
    last_fast = 199  # the last step with a measured approach
    assert resumed[0] == pytest.approx(last_fast + params.latch_s / DT, abs=1.5)  # the latch expired
    assert latched[100] == pytest.approx(params.protective_distance(0.0, 1.4) + params.resume_margin_m)


def test_measured_human_speed_and_the_iso_assumption():
    model, data = two_bodies(collide=False)
    measured = SeparationMonitor(model)
    assumed = SeparationMonitor(model, params=SeparationParams(human_speed_mps=ISO_13855_HUMAN_SPEED))
    for k in range(3):  # the hand approaches at 0.5 m/s, the robot stands
        place(model, data, 0.0, human_x=1.5 - 0.5 * DT * k)
        measured.update(data, DT)
        assumed.update(data, DT)
    assert measured.last.human_speed_mps == pytest.approx(0.5, rel=1e-6)
    assert assumed.last.human_speed_mps == ISO_13855_HUMAN_SPEED
    t = SeparationParams().reaction_time_s + SeparationParams().stopping_time_s
    assert assumed.last.minimum_m - measured.last.minimum_m == pytest.approx((1.6 - 0.5) * t)


def test_contacts_between_the_groups_are_counted_per_onset():
    model, data = two_bodies()
    monitor = SeparationMonitor(model)
    for x in (0.0, 0.95, 0.95, 0.96, 0.5, 0.95):  # touch, stay, leave, touch again
        place(model, data, x)
        monitor.update(data, DT)
    assert monitor.stats()["robot_human_contacts"] == 2
    model, data = two_bodies(collide=False)  # no contact bits: MuJoCo makes no contact
    monitor = SeparationMonitor(model)
    place(model, data, 0.95)
    monitor.update(data, DT)
    assert monitor.stats()["robot_human_contacts"] == 0 and monitor.stats()["min_separation_m"] < 0


def test_the_twin_keeps_the_gripper_out_of_the_hand_at_the_key_handovers(short):
    """A second monitor watching the twin (which is slowed by its own): the hand takes each key by its free
    end and the arm withdraws before the hand moves on, so no robot geom touches the human's. (Before issue
    12's event-driven driver this test showed the gripper 2 cm inside the hand at both key hand-overs.)"""
    from pace_twin.policies import twin_runner
    from pace_twin.twin.body import collision_geoms
    from pace_twin.twin.scene import TIMESTEP

    runner = twin_runner("explicit", seed=0, demonstrations=short)
    monitor = SeparationMonitor(runner.model)
    assert sorted(monitor.human_geoms) == sorted(collision_geoms(runner.model))  # the default: the human body
    while not runner.done:
        runner.advance(TIMESTEP)
        monitor.update(runner.data, TIMESTEP)
    stats = monitor.stats()
    assert runner.twin.end_reason == "assembly done"
    assert stats["robot_human_contacts"] == 0 and stats["min_separation_m"] > 0.0
    assert runner.summary()["safety"]["robot_human_contacts"] == 0  # nor did the twin's own monitor
