"""The twin's scene, chair, hand replay and robot skills (issue 6, sections 1, 2, 3, 4)."""

import importlib.util

import mujoco
import numpy as np
import pytest
from pace_twin.assets import asset_path

from pace_twin.tasks import workcell as wc
from pace_twin.twin.hand import ReplayPath, rail_placing_logic
from pace_twin.twin.robot import HOME_Q
from pace_twin.twin.scene import (
    CAMERAS,
    CUBES_PER_COLOUR,
    MAGAZINE,
    TIMESTEP,
    TRAY_CUBES,
    TRAY_SLOTS,
    build_scene,
    seat_poses,
)
from pace_twin.twin.skills import SkillExecutor, SkillLibrary


@pytest.fixture(scope="module")
def scene():
    return build_scene()


@pytest.fixture(scope="module")
def library(scene):
    return SkillLibrary(scene.robot)


def _geom_centre(model, data, name):
    return data.geom_xpos[model.geom(name).id]


def test_scene_compiles_with_placements_from_the_workcell(scene):
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert m.opt.timestep == TIMESTEP
    for box in (*wc.TABLES, wc.PEDESTAL):
        np.testing.assert_allclose(_geom_centre(m, d, box.name), box.centre, atol=1e-9)
        np.testing.assert_allclose(2 * m.geom(box.name).size, box.size, atol=1e-9)
    for colour, centre in wc.BINS.items():
        np.testing.assert_allclose(d.xpos[scene.body[f"bin_{colour}"]], centre, atol=1e-9)
    np.testing.assert_allclose(d.site_xpos[m.site("button").id], wc.BUTTON, atol=1e-9)
    np.testing.assert_allclose(d.xpos[scene.body["right_side"]], wc.RIGHT_SIDE_ORIGIN, atol=1e-9)
    np.testing.assert_allclose(d.xpos[scene.body["left_side"]], wc.LEFT_SIDE_START, atol=1e-9)
    for k in range(4):
        np.testing.assert_allclose(d.xpos[scene.body[f"rail_{k}"]], wc.RAIL_STARTS[k], atol=1e-9)
    for k in range(3):
        np.testing.assert_allclose(d.xpos[scene.body[f"screw_{k}"]], wc.SCREW_STARTS[k], atol=1e-9)
    for k in range(2):
        np.testing.assert_allclose(d.xpos[scene.body[f"allen_key_{k}"]], wc.ALLEN_KEY_STARTS[k], atol=1e-9)
    np.testing.assert_allclose(d.xpos[scene.body["panda/link0"]], wc.ROBOT_BASE, atol=1e-9)
    np.testing.assert_allclose(d.mocap_pos[scene.hand_mocap], wc.HUMAN_REST, atol=1e-9)
    assert scene.camera_names == CAMERAS
    # cubes: CUBES_PER_COLOUR per colour, with their colour; eight in the tray, the rest in the magazine
    colours = [c for _, c in scene.cubes]
    assert sorted(colours) == sorted(wc.CUBE_COLOURS * CUBES_PER_COLOUR)
    for k, (name, _) in enumerate(scene.cubes):
        start = TRAY_SLOTS[k] if k < TRAY_CUBES else MAGAZINE[k - TRAY_CUBES]
        np.testing.assert_allclose(d.xpos[scene.body[name]], start, atol=1e-9)
    assert not any(name.startswith("cube_") for name in scene.eq)  # cubes are held by friction alone
    for name, colour in scene.cubes:
        np.testing.assert_allclose(m.geom(name).rgba, wc.CUBE_RGBA[colour])
        np.testing.assert_allclose(2 * m.geom(name).size, [wc.CUBE_SIZE] * 3)
    # low-poly visual meshes, so that software rendering stays fast
    assert m.nmeshface < 20_000


def test_chair_fragment_is_what_the_script_generates():
    spec = importlib.util.spec_from_file_location("make_chair", asset_path("ivar_chair", "make_chair.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert asset_path("ivar_chair", "chair.xml").read_text() == module.fragment_xml()
    side = module.side_mesh()
    assert side.bounds[1][0] == pytest.approx(wc.CHAIR.height) and side.bounds[1][1] == pytest.approx(wc.CHAIR.depth)


def test_magnet_seats_snap_parts_into_place(scene):
    m, d = scene.model, mujoco.MjData(scene.model)
    scene.reset(d)
    mujoco.mj_forward(m, d)
    for part in ("rail_2", "left_side"):
        scene.attach(d, part, "seat")
    for _ in range(400):
        mujoco.mj_step(m, d)
    seats = seat_poses()
    rail_seat = wc.RIGHT_SIDE_ORIGIN + seats["rail_2"][1][:3]
    np.testing.assert_allclose(d.xpos[scene.body["rail_2"]], rail_seat, atol=2e-3)
    assert rail_seat[2] == pytest.approx(wc.RAIL_SLOTS[2][2] + wc.RAIL_LENGTH / 2)
    np.testing.assert_allclose(d.xpos[scene.body["left_side"]], wc.LEFT_SIDE_SEAT, atol=2e-3)
    assert scene.holder(d, "rail_2") == "seat"
    assert scene.holder(d, "rail_0") == "rest"  # untouched parts stay where they lie
    np.testing.assert_allclose(d.xpos[scene.body["rail_0"]], wc.RAIL_STARTS[0], atol=2e-3)


def test_hand_follows_its_trajectory_within_1mm_and_places_the_rails(scene):
    from pace_twin.data import builtin_dataset

    traj = builtin_dataset().split("rail_placing", "test")[0]
    m, d = scene.model, mujoco.MjData(scene.model)
    scene.reset(d)
    path = ReplayPath(traj.positions, traj.dt, 0.0, TIMESTEP)
    logic = rail_placing_logic()
    hand = scene.body["human_hand"]
    n_samples = len(traj.positions)
    errors = []
    for n in range((n_samples - 1) * 50 + 1):
        p = path.position(n * TIMESTEP)
        d.mocap_pos[scene.hand_mocap] = p
        logic.update(scene, d, p)
        mujoco.mj_step(m, d)
        if n % 50 == 0:  # xpos after the step is the hand at the step's start: sample n // 50
            errors.append(np.linalg.norm(d.xpos[hand] - traj.positions[n // 50]))
    assert len(errors) == n_samples
    assert max(errors) < 1e-3
    # between samples the motion is smooth: no jump larger than the data's own speed allows
    fine = np.array([path.position(t) for t in np.arange(0, path.end, TIMESTEP)])
    step = np.linalg.norm(np.diff(fine, axis=0), axis=1).max()
    assert step < 3.0 * TIMESTEP  # < 3 m/s
    # the replayed hand carried all four rails into the four slots by itself
    assert logic.finish(scene, d) == 0
    assert sorted(logic.placed.values()) == [0, 1, 2, 3]
    for _ in range(200):
        mujoco.mj_step(m, d)
    tops = sorted(tuple(np.round(d.xpos[scene.body[f"rail_{k}"]][:2], 2)) for k in range(4))
    assert tops == sorted(tuple(np.round(s[:2], 2)) for s in wc.RAIL_SLOTS)


def test_only_a_demonstration_with_a_fall_schedules_one():
    logic = rail_placing_logic()
    assert logic.schedule_falls({}, 0.0) == 0  # recorded data: no events
    assert logic.schedule_falls({"events": [[1.0, "grasp", "rail_0"]]}, 0.0) == 0
    with pytest.raises(ValueError, match="fallen_position"):
        logic.schedule_falls({"events": [[1.0, "fall", "rail_0"]]}, 0.0)
    assert logic.schedule_falls({"events": [[1.0, "fall", "rail_0"]], "fallen_position": [0, 0, 1]}, 2.0) == 1
    assert [(t, part) for t, part, _ in logic.falls] == [(3.0, "rail_0")]


def _run_skill(scene, data, skill):
    ex = SkillExecutor(scene)
    ex.start(skill, data)
    for n in range(skill.steps):  # a grasp ends its segment once it holds: at most the planned steps
        ended = ex.step(data)
        mujoco.mj_step(scene.model, data)
        if ended:
            break
    assert ended
    return ex


@pytest.mark.parametrize("slot", [0, 4, 8])
def test_a_sorting_move_lands_its_cube_in_the_bin_of_its_colour(scene, library, slot):
    m, d = scene.model, mujoco.MjData(scene.model)
    scene.reset(d)
    cube, colour = scene.cubes[slot % len(scene.cubes)]
    others = [c for c, _ in scene.cubes if c != cube]
    free = [s for s in range(len(TRAY_SLOTS)) if s != slot]
    for c, s in zip(others, free):
        scene.set_pose(d, c, TRAY_SLOTS[s])
    scene.set_pose(d, cube, TRAY_SLOTS[slot])
    scene.robot.set_q(d, HOME_Q)
    mujoco.mj_forward(m, d)
    skill = library.sort(slot, colour, cube)
    assert 5.0 < skill.duration < 12.0  # about 8 s at the default scaling
    ex = _run_skill(scene, d, skill)
    assert ex.grasps[-1][1:] == (cube, True)
    for _ in range(250):  # let it settle
        mujoco.mj_step(m, d)
    pos = d.xpos[scene.body[cube]]
    centre = wc.BINS[colour]
    assert np.all(np.abs(pos[:2] - centre[:2]) < np.asarray(wc.BIN_SIZE[:2]) / 2 - wc.CUBE_SIZE / 2 + 1e-3)
    assert centre[2] < pos[2] < centre[2] + wc.BIN_SIZE[2]
    # every other cube is still in the tray
    for c, s in zip(others, free):
        np.testing.assert_allclose(d.xpos[scene.body[c]][:2], TRAY_SLOTS[s][:2], atol=5e-3)
    tcp, _ = scene.robot.tcp_pose(d)
    np.testing.assert_allclose(tcp, library.ik.tcp_pose(HOME_Q)[0], atol=5e-3)  # back home


def test_closing_on_an_empty_slot_holds_nothing(scene, library):
    m, d = scene.model, mujoco.MjData(scene.model)
    scene.reset(d)
    for (c, _), s in zip(scene.cubes, range(1, 9)):
        scene.set_pose(d, c, TRAY_SLOTS[s])
    scene.robot.set_q(d, HOME_Q)
    mujoco.mj_forward(m, d)
    cube = scene.cubes[0][0]  # its weld exists, but the cube is not in slot 0
    ex = _run_skill(scene, d, library.sort(0, "red", cube))
    assert ex.grasps[-1][1:] == (cube, False)
    np.testing.assert_allclose(d.xpos[scene.body[cube]][:2], TRAY_SLOTS[1][:2], atol=5e-3)


def test_ik_goals_of_the_workcell_are_met_within_2mm_and_1deg(library):
    for slot in range(len(TRAY_SLOTS)):
        library.slot_goals(slot)
    for colour in wc.BINS:
        library.bin_goal(colour)
    library.side_goals()
    library.key_goals(0)
    library.key_goals(1)
    assert len(library.residuals) >= 30
    for name, (pos, ori) in library.residuals.items():
        assert pos < 2e-3 and ori < np.radians(1.0), name
