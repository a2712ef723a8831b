"""IK to Cartesian TCP goals and ruckig joint trajectories (issue 6, sections 3 and 7)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pace_twin.tasks.workcell import BINS, CUBE_SPAWN_CENTRE, HANDOVER_POINT, SORTING_TABLE, TABLE_HEIGHT
from pace_twin.twin.motion import (
    DEFAULT_ACCELERATION_SCALING,
    DEFAULT_VELOCITY_SCALING,
    InverseKinematics,
    UnreachableGoalError,
    plan,
    top_down_rotation,
)
from pace_twin.twin.robot import HOME_Q, PANDA_LIMITS, load_panda


@pytest.fixture(scope="module")
def ik():
    return InverseKinematics()


@pytest.fixture(scope="module")
def panda():
    return load_panda()


def _fk(panda, q):
    """TCP pose from the simulation model itself (independent of the IK's own model)."""
    model, robot = panda
    data = mujoco.MjData(model)
    robot.set_q(data, q)
    mujoco.mj_kinematics(model, data)
    p, r = robot.tcp_pose(data)
    return p + np.array([0.0, 0.0, TABLE_HEIGHT]), r  # the IK works in the workcell frame (base on the pedestal)


def _angle(r1, r2):
    return np.degrees(np.arccos(np.clip((np.trace(r1.T @ r2) - 1) / 2, -1, 1)))


WORKCELL_GOALS = [
    (CUBE_SPAWN_CENTRE, 0.0),
    (CUBE_SPAWN_CENTRE + [0.08, -0.08, 0.0], 0.7),
    (CUBE_SPAWN_CENTRE + [-0.08, 0.08, 0.12], -0.5),
    (BINS["red"] + [0, 0, 0.15], 0.2),
    (BINS["yellow"] + [0, 0, 0.15], -1.0),
    (HANDOVER_POINT, 0.0),
]


@pytest.mark.parametrize("goal,yaw", WORKCELL_GOALS)
def test_ik_reaches_workcell_goals(ik, panda, goal, yaw):
    result = ik.solve(goal, top_down_rotation(yaw), q_init=HOME_Q)
    p, r = _fk(panda, result.q)
    assert np.linalg.norm(p - goal) < 2e-3
    assert _angle(r, top_down_rotation(yaw)) < 1.0
    assert np.all(result.q >= PANDA_LIMITS.q_min) and np.all(result.q <= PANDA_LIMITS.q_max)
    assert ik.clearance(result.q) >= ik.min_clearance - 1e-3


def test_ik_reaches_poses_of_random_configurations(panda):
    ik = InverseKinematics(obstacles=())  # any pose the arm can take, tables aside
    rng = np.random.default_rng(3)
    lo, hi = PANDA_LIMITS.q_min, PANDA_LIMITS.q_max
    reached = 0
    while reached < 25:
        q = rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))
        if ik.clearance(q) < 0.01:
            continue  # the hand would be inside the robot's own base: not a pose to reach
        reached += 1
        p_goal, r_goal = ik.tcp_pose(q)
        result = ik.solve(p_goal, r_goal, q_init=HOME_Q)
        p, r = _fk(panda, result.q)
        assert np.linalg.norm(p - p_goal) < 2e-3 and _angle(r, r_goal) < 1.0
    # a quaternion works as well as a matrix
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, r_goal.reshape(-1))
    p, r = _fk(panda, ik.solve(p_goal, quat).q)
    assert np.linalg.norm(p - p_goal) < 2e-3 and _angle(r, r_goal) < 1.0


def test_ik_is_deterministic(ik):
    goal = BINS["blue"] + [0, 0, 0.2]
    a = ik.solve(goal, top_down_rotation(0.4), q_init=HOME_Q)
    ik.solve(BINS["green"] + [0, 0, 0.2], top_down_rotation())
    b = ik.solve(goal, top_down_rotation(0.4), q_init=HOME_Q)
    np.testing.assert_array_equal(a.q, b.q)


def test_unreachable_goal_raises_a_clear_error_fast(ik):
    # beyond the arm's reach: rejected at once
    with pytest.raises(UnreachableGoalError, match=r"\[1.6, 0.0, 1.0\].*unreachable.*from the shoulder") as info:
        ik.solve([1.6, 0.0, 1.0], top_down_rotation())
    assert isinstance(info.value, ValueError)
    assert info.value.position_error > 0.4 and info.value.iterations == 0
    # within reach but at an orientation the arm cannot take there: a bounded search, then the residual
    behind_and_up = [-0.3, 0.0, 1.75]
    with pytest.raises(UnreachableGoalError, match=r"unreachable.*residual.*mm.*deg after \d+ iterations") as info:
        ik.solve(behind_and_up, top_down_rotation(), q_init=HOME_Q)
    assert info.value.position_error > 2e-3 or info.value.orientation_error > np.radians(1)
    assert info.value.iterations <= ik.max_iterations * (2 + ik.restarts)


def test_ik_keeps_the_fingers_out_of_the_table(ik):
    # fingertips reach 9 mm below the TCP: a TCP 2 mm above the table top would put them in it
    low = [SORTING_TABLE.centre[0], 0.1, SORTING_TABLE.top + 0.002]
    with pytest.raises(UnreachableGoalError, match="obstacle"):
        ik.solve(low, top_down_rotation(), q_init=HOME_Q)
    ok = ik.solve([low[0], low[1], SORTING_TABLE.top + 0.02], top_down_rotation(), q_init=HOME_Q)
    assert ik.clearance(ok.q) >= ik.min_clearance - 1e-3


def test_ik_rejects_malformed_goals(ik):
    with pytest.raises(ValueError, match="IK position"):
        ik.solve([0.5, np.nan, 1.0], top_down_rotation())
    with pytest.raises(ValueError, match="IK orientation"):
        ik.solve([0.5, 0.0, 1.0], np.eye(2))


def _random_waypoints(rng, k):
    lo, hi = PANDA_LIMITS.q_min, PANDA_LIMITS.q_max
    return np.array([HOME_Q] + [rng.uniform(lo, hi) for _ in range(k - 1)])


@pytest.mark.parametrize("scaling", [1.0, DEFAULT_VELOCITY_SCALING, 0.1])
def test_trajectories_respect_velocity_acceleration_and_jerk_limits(scaling):
    rng = np.random.default_rng(int(scaling * 100))
    lim = PANDA_LIMITS
    for _ in range(3):
        waypoints = _random_waypoints(rng, 4)
        traj = plan(waypoints, velocity_scaling=scaling, acceleration_scaling=scaling)
        dt = 2e-4
        t = np.arange(0.0, traj.duration + dt, dt)
        q, qd, qdd = traj.sample_grid(t)
        tol = 1e-6
        assert np.all(np.abs(qd) <= lim.velocity * scaling * (1 + tol) + tol)
        assert np.all(np.abs(qdd) <= lim.acceleration * scaling * (1 + tol) + tol)
        jerk = np.diff(qdd, axis=0) / dt  # qdd is piecewise linear: its differences are the jerk
        assert np.all(np.abs(jerk) <= lim.jerk * scaling * (1 + 1e-4) + tol)
        assert np.all(q >= lim.q_min - tol) and np.all(q <= lim.q_max + tol)
        # consistency: q' = qd, passes through every waypoint at rest at its time
        np.testing.assert_allclose(np.diff(q, axis=0) / dt, (qd[1:] + qd[:-1]) / 2, atol=1e-3 * scaling + 1e-6)
        for wp, tw in zip(traj.waypoints, traj.times):
            qw, qdw, qddw = traj.sample(tw)
            np.testing.assert_allclose(qw, wp, atol=1e-9)
            np.testing.assert_allclose(qdw, 0.0, atol=1e-9)
        # the straight joint-space line between waypoints (phase synchronisation): no detours
        s0, s1 = traj.times[0], traj.times[1]
        seg = (t >= s0) & (t <= s1)
        direction = waypoints[1] - waypoints[0]
        frac = (q[seg] - waypoints[0]) @ direction / (direction @ direction)
        np.testing.assert_allclose(q[seg], waypoints[0] + np.outer(frac, direction), atol=1e-8)


def test_sampling_matches_ruckig_and_holds_outside_the_trajectory():
    traj = plan(_random_waypoints(np.random.default_rng(7), 3))
    times = np.linspace(0.0, traj.duration, 97)
    q, qd, qdd = traj.sample_grid(times)
    for i, t in enumerate(times):
        k = min(np.searchsorted(traj.times, t, side="right") - 1, len(traj.times) - 2)
        s, sd, sdd = (x[0] for x in traj._segments[k].at_time(t - traj.times[k]))  # ruckig's own evaluation
        delta = traj.waypoints[k + 1] - traj.waypoints[k]
        np.testing.assert_allclose(q[i], traj.waypoints[k] + s * delta, atol=1e-9)
        np.testing.assert_allclose(qd[i], sd * delta, atol=1e-9)
        np.testing.assert_allclose(qdd[i], sdd * delta, atol=1e-9)
    q_after, qd_after, _ = traj.sample(traj.duration + 5.0)
    np.testing.assert_allclose(q_after, traj.waypoints[-1])
    assert not np.any(qd_after)
    q_before, _, _ = traj.sample(-1.0)
    np.testing.assert_allclose(q_before, traj.waypoints[0])


def test_scaling_sets_the_pace_of_a_reach(ik):
    q_cube = ik.solve(CUBE_SPAWN_CENTRE + [0, 0, 0.1], top_down_rotation(), q_init=HOME_Q).q
    fast = plan(np.array([HOME_Q, q_cube]), velocity_scaling=1.0, acceleration_scaling=1.0)
    slow = plan(np.array([HOME_Q, q_cube]))
    assert fast.duration < 1.0  # a typical reach at full limits takes under a second
    assert slow.duration > 2 * fast.duration
    assert plan(HOME_Q).duration == 0.0


def test_plan_rejects_bad_input():
    with pytest.raises(ValueError, match=r"waypoints\[1\]: joint4"):
        plan(np.array([HOME_Q, HOME_Q + [0, 0, 0, 3.5, 0, 0, 0]]))
    with pytest.raises(ValueError, match="velocity_scaling"):
        plan(np.array([HOME_Q, HOME_Q]), velocity_scaling=0.0)
    with pytest.raises(ValueError, match=r"\(k, 7\)"):
        plan(np.zeros((2, 6)))


def test_position_actuators_track_a_planned_trajectory(ik, panda):
    model, robot = panda
    data = mujoco.MjData(model)
    q_cube = ik.solve(CUBE_SPAWN_CENTRE, top_down_rotation(0.3), q_init=HOME_Q).q
    q_bin = ik.solve(BINS["yellow"] + [0, 0, 0.15], top_down_rotation(-0.5), q_init=q_cube).q
    traj = plan(np.array([HOME_Q, q_cube, q_bin, HOME_Q]), velocity_scaling=1.0, acceleration_scaling=1.0)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    step = model.opt.timestep
    assert step == pytest.approx(0.002)
    n = int(np.ceil(traj.duration / step)) + 100
    q_ref, qd_ref, _ = traj.sample_grid(step * np.arange(1, n + 1))
    errors = np.empty(n)
    for k in range(n):
        robot.command(data, q_ref[k], qd_ref[k])
        mujoco.mj_step(model, data)
        errors[k] = np.abs(robot.q(data) - q_ref[k]).max()
    # at full speed the arm stays within 10 mrad of the plan and settles on the goal
    assert errors.max() < 0.01
    assert errors[-1] < 1e-3
    assert np.all(np.abs(data.actuator_force[robot.actuator_ids]) <= PANDA_LIMITS.torque + 1e-9)
    assert DEFAULT_ACCELERATION_SCALING <= 1.0


def test_a_planned_pick_lifts_a_cube_by_friction(ik):
    """Fingers close on a 4 cm cube on the sorting table with the 70 N grasp force and carry it up."""
    from pace_twin.tasks.workcell import PEDESTAL
    from pace_twin.twin.robot import attach_panda

    spec = mujoco.MjSpec()
    for box in (SORTING_TABLE, PEDESTAL):
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(box.centre), size=list(box.half_size))
    cube = spec.worldbody.add_body(name="cube", pos=list(CUBE_SPAWN_CENTRE))
    cube.add_freejoint()
    cube.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02] * 3, mass=0.05)
    robot = attach_panda(spec)
    model = spec.compile()
    robot.bind(model)
    data = mujoco.MjData(model)
    robot.set_q(data, HOME_Q)
    data.qpos[model.jnt_qposadr[robot.finger_ids]] = 0.04
    q_above = ik.solve(CUBE_SPAWN_CENTRE + [0, 0, 0.12], top_down_rotation(), q_init=HOME_Q).q
    q_grasp = ik.solve(CUBE_SPAWN_CENTRE, top_down_rotation(), q_init=q_above).q

    def follow(traj, width, extra_s=0.0):
        robot.set_gripper(data, width)
        n = int(np.ceil((traj.duration + extra_s) / model.opt.timestep))
        q_ref, qd_ref, _ = traj.sample_grid(model.opt.timestep * np.arange(1, n + 1))
        for k in range(n):
            robot.command(data, q_ref[k], qd_ref[k])
            mujoco.mj_step(model, data)

    follow(plan(np.array([HOME_Q, q_above, q_grasp]), velocity_scaling=1.0, acceleration_scaling=1.0), 0.08)
    follow(plan(q_grasp), 0.0, extra_s=0.4)  # close on the cube
    assert robot.gripper_width(data) == pytest.approx(0.04, abs=3e-3)
    follow(plan(np.array([q_grasp, q_above]), velocity_scaling=1.0, acceleration_scaling=1.0), 0.0, extra_s=0.5)
    tcp, _ = robot.tcp_pose(data)
    np.testing.assert_allclose(data.body("cube").xpos, tcp, atol=5e-3)
    assert data.body("cube").xpos[2] > CUBE_SPAWN_CENTRE[2] + 0.1


def test_ik_drives_a_user_panda_without_a_tcp_site(tmp_path, panda):
    """A Menagerie-style model (no TCP site: the TCP is 0.103 m along the hand body) by path."""
    from pace_twin.assets import asset_path

    from pace_twin.twin.robot import PANDA_XML

    text = PANDA_XML.read_text().replace('meshdir="."', f'meshdir="{asset_path("panda")}"')
    lines = [line for line in text.splitlines() if '<site name="tcp"' not in line]
    path = tmp_path / "panda_without_tcp.xml"
    path.write_text("\n".join(lines))
    ik = InverseKinematics(path)
    assert ik.robot.tcp_frame == ("panda/hand", "body")
    goal = BINS["green"] + [0, 0, 0.2]
    result = ik.solve(goal, top_down_rotation(0.3), q_init=HOME_Q)
    p, r = _fk(panda, result.q)  # the TCP site of our own model at the same joint positions
    assert np.linalg.norm(p - goal) < 2e-3 and _angle(r, top_down_rotation(0.3)) < 1.0
