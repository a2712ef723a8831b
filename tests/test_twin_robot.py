"""The generated Panda model and the robot adapter (issue 6, sections 1 and 7)."""

from __future__ import annotations

import importlib.util

import mujoco
import numpy as np
import pytest
from pace_twin.assets import asset_path

from pace_twin.tasks.workcell import ROBOT_BASE
from pace_twin.twin import _panda_facts as facts
from pace_twin.twin.robot import HOME_Q, PANDA_XML, RobotModel, attach_panda, load_panda, panda_spec


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    t = np.eye(4)
    if axis == "x":
        t[1:3, 1:3] = [[c, -s], [s, c]]
    else:
        t[:2, :2] = [[c, -s], [s, c]]
    return t


def _trans(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def dh_flange(q: np.ndarray) -> np.ndarray:
    """Flange pose (4, 4) in the base frame from the modified DH table, written out independently."""
    table = [(0, 0.333, 0), (0, 0, -np.pi / 2), (0, 0.316, np.pi / 2), (0.0825, 0, np.pi / 2),
             (-0.0825, 0.384, -np.pi / 2), (0, 0, np.pi / 2), (0.088, 0, np.pi / 2)]
    t = np.eye(4)
    for (a, d, alpha), qi in zip(table, q):
        t = t @ _rot("x", alpha) @ _trans(a, 0, 0) @ _rot("z", qi) @ _trans(0, 0, d)
    return t @ _trans(0, 0, 0.107)


@pytest.fixture(scope="module")
def panda():
    model, robot = load_panda()
    return model, robot


def test_model_compiles_with_the_datasheet_numbers(panda):
    model, robot = panda
    assert model.nq == 9 and model.nu == 8
    np.testing.assert_allclose(model.jnt_range[robot.joint_ids], np.c_[facts.Q_MIN, facts.Q_MAX])
    np.testing.assert_allclose(model.actuator_forcerange[robot.actuator_ids], np.c_[-facts.TAU_MAX, facts.TAU_MAX])
    masses = [model.body(f"link{i}").mass[0] for i in range(8)]
    np.testing.assert_allclose(masses, facts.LINK_MASSES)
    hand = sum(model.body(n).mass[0] for n in ("hand", "left_finger", "right_finger"))
    assert hand == pytest.approx(facts.HAND_MASS)
    assert np.all(model.body_inertia[1:] > 0)
    np.testing.assert_allclose(model.key("home").qpos[:7], HOME_Q)
    assert model.opt.timestep == pytest.approx(0.002)
    assert np.all(model.body_gravcomp[robot.body_ids] == 1)


def test_committed_model_is_what_the_script_generates(panda):
    spec = importlib.util.spec_from_file_location("make_panda", asset_path("panda", "make_panda.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    generated = mujoco.MjSpec.from_string(module.build_xml())
    generated.meshdir = str(asset_path("panda"))
    fresh, committed = generated.compile(), panda[0]
    for field in ("body_pos", "body_quat", "body_mass", "body_ipos", "body_inertia", "jnt_range", "geom_size",
                  "actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "key_qpos"):
        np.testing.assert_allclose(getattr(fresh, field), getattr(committed, field), rtol=1e-6, atol=1e-9, err_msg=field)
    # low-polygon visual meshes, as committed: what keeps software rendering fast
    triangles = 0
    for name, shapes in module.LINK_SHAPES.items():
        mesh = module.link_mesh(shapes)
        triangles += len(mesh.faces)
        assert committed.mesh_facenum[committed.mesh(name).id] == len(mesh.faces)
    assert triangles < 5000


def test_forward_kinematics_matches_the_dh_table(panda):
    model, robot = panda
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    flange = model.site("flange").id
    tcp_in_flange = _rot("z", -np.pi / 4) @ _trans(0, 0, 0.103)
    for _ in range(20):
        q = rng.uniform(facts.Q_MIN, facts.Q_MAX)
        robot.set_q(data, q)
        mujoco.mj_kinematics(model, data)
        expected = dh_flange(q)
        np.testing.assert_allclose(data.site_xpos[flange], expected[:3, 3], atol=1e-6)
        np.testing.assert_allclose(data.site_xmat[flange].reshape(3, 3), expected[:3, :3], atol=1e-6)
        p, r = robot.tcp_pose(data)
        np.testing.assert_allclose(p, (expected @ tcp_in_flange)[:3, 3], atol=1e-6)
        np.testing.assert_allclose(r, (expected @ tcp_in_flange)[:3, :3], atol=1e-6)


def test_gravity_is_compensated_and_the_arm_holds_home(panda):
    model, robot = panda
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    for _ in range(500):  # 1 s
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(robot.q(data), HOME_Q, atol=1e-4)
    # the actuators carry (almost) no load: gravity is compensated by the bodies' gravcomp
    assert np.abs(data.actuator_force[robot.actuator_ids]).max() < 0.5


def test_gripper_opens_and_closes_its_full_stroke(panda):
    model, robot = panda
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    for width in (0.0, 0.08, 0.03):
        robot.set_gripper(data, width)
        for _ in range(300):
            mujoco.mj_step(model, data)
        assert robot.gripper_width(data) == pytest.approx(width, abs=1e-3)
        fingers = data.qpos[model.jnt_qposadr[robot.finger_ids]]
        assert fingers[0] == pytest.approx(fingers[1], abs=2e-4)
    with pytest.raises(ValueError, match="gripper width"):
        robot.set_gripper(data, 0.1)


def test_attach_places_the_base_at_robot_base():
    scene = mujoco.MjSpec()
    scene.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
    robot = attach_panda(scene, prefix="panda/")
    assert robot.hand_body == "panda/hand"
    geoms = robot.geoms(scene)
    assert len(geoms) >= 15 and all(g.contype or g.conaffinity for g in geoms)
    model = scene.compile()
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    data = mujoco.MjData(model)
    robot.bind(model)
    assert robot.hand_body == "panda/hand"
    robot.set_q(data, HOME_Q)
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.xpos[model.body("panda/link0").id], ROBOT_BASE)
    p, _ = robot.tcp_pose(data)
    np.testing.assert_allclose(p - ROBOT_BASE, dh_flange(HOME_Q)[:3, 3] + [0, 0, -0.103], atol=1e-6)


def _menagerie_named_copy(tmp_path):
    """Our Panda renamed the way Menagerie's franka_emika_panda names things: gripper actuator
    ``actuator8`` with a 0..255 control range, no TCP site (the TCP is 0.103 m along ``hand``)."""
    text = PANDA_XML.read_text()
    text = text.replace('meshdir="."', f'meshdir="{asset_path("panda")}"')
    text = text.replace('name="gripper" class="panda" tendon="split"', 'name="actuator8" class="panda" tendon="split"')
    text = text.replace('ctrlrange="0 0.08"', 'ctrlrange="0 255"')
    lines = [line for line in text.splitlines() if '<site name="tcp"' not in line]
    assert len(lines) == len(text.splitlines()) - 1 and "actuator8" in text and "0 255" in text
    path = tmp_path / "other_panda.xml"
    path.write_text("\n".join(lines))
    return path


def test_adapter_maps_a_menagerie_named_model_by_path(tmp_path, panda):
    path = _menagerie_named_copy(tmp_path)
    scene = mujoco.MjSpec()
    attach_panda(scene, prefix="robot_", robot_xml=path, pos=(0.1, 0.2, 0.3))
    model = scene.compile()
    robot = RobotModel(model, prefix="robot_")
    assert robot.tcp_frame == ("robot_hand", "body")
    assert [model.actuator(a).name for a in robot.actuator_ids] == [f"robot_actuator{i}" for i in range(1, 8)]
    data = mujoco.MjData(model)

    ours, our_robot = panda
    our_data = mujoco.MjData(ours)
    q = np.array([0.3, -0.2, 0.4, -2.0, 0.5, 1.8, -0.3])
    robot.set_q(data, q)
    our_robot.set_q(our_data, q)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_kinematics(ours, our_data)
    p, r = robot.tcp_pose(data)
    p_ours, r_ours = our_robot.tcp_pose(our_data)
    np.testing.assert_allclose(p, p_ours + [0.1, 0.2, 0.3], atol=1e-9)
    np.testing.assert_allclose(r, r_ours, atol=1e-9)
    # the gripper command lands on actuator8, scaled to its control range
    robot.set_gripper(data, 0.04)
    assert data.ctrl[model.actuator("robot_actuator8").id] == pytest.approx(127.5)
    robot.command(data, q)
    np.testing.assert_allclose(data.ctrl[robot.actuator_ids], q)


def test_adapter_names_what_is_missing(tmp_path):
    spec = panda_spec()
    spec.actuator("actuator3").name = "elbow_motor"
    model = spec.compile()
    with pytest.raises(ValueError, match="arm actuator 3"):
        RobotModel(model)
    with pytest.raises(FileNotFoundError, match="no_such.xml"):
        load_panda(tmp_path / "no_such.xml")
