"""The human's kinematic upper body (pace_twin.twin.body): the two-link arm, the swivel rule, reach,
and its collision geometry in the scene. No episode is run."""

import math

import mujoco
import numpy as np
import pytest

from pace_twin.data import builtin_dataset
from pace_twin.data.anthropometry import ANSUR_II, STATURE_CORRELATION, Body
from pace_twin.tasks import workcell as wc
from pace_twin.twin.body import COMFORT, MAX_LEAN, SEGMENTS, BodyPose, HumanBody, add_human_body, collision_geoms
from pace_twin.twin.scene import ROBOT_PREFIX, build_scene

ROBOT_BIT, HUMAN_BIT = 2, 32


@pytest.fixture(scope="module")
def scene():
    return build_scene()


def _check_arm(body: HumanBody, pose: BodyPose, target=None):
    assert math.isclose(np.linalg.norm(pose.elbow - pose.shoulder), body.upper_arm, abs_tol=1e-9)
    assert math.isclose(np.linalg.norm(pose.hand - pose.elbow), body.forearm, abs_tol=1e-9)
    if target is not None:
        assert not pose.clamped
        np.testing.assert_allclose(pose.hand, target, rtol=0, atol=1e-9)


def test_the_arm_reaches_targets_within_reach_exactly_with_its_lengths_kept():
    rng = np.random.default_rng(0)
    for body in (HumanBody(), HumanBody(Body.given_stature("female", 1.55, left_handed=True), lean=0.1)):
        for _ in range(300):
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            d = rng.uniform(body.min_reach * 1.01, COMFORT * body.reach * 0.999)
            target = body.shoulder_at(body.lean) + d * direction
            pose = body.pose(target)
            _check_arm(body, pose, target)
            assert pose.lean == body.lean and not pose.step.any()  # within comfort: no lean, no step
            np.testing.assert_allclose(pose.shoulder, body.shoulder_at(body.lean), atol=1e-12)
        assert body.clamped == 0


def test_every_demonstrated_hand_position_is_reached_leaning_and_stepping_as_needed():
    ds = builtin_dataset()
    for action in ds.actions:
        for traj in ds.split(action, "test")[:4]:
            body = HumanBody.for_trajectory(traj)
            assert body.body.stature == traj.meta["subject"]["stature"]
            np.testing.assert_array_equal(body.stance, traj.meta["subject"]["stance"])
            for p in traj.positions:
                pose = body.pose(p)
                _check_arm(body, pose, p)
                assert body.lean <= pose.lean <= MAX_LEAN + 1e-12
                assert pose.hip[1] <= body.front + 1e-12  # the hips stay behind the table's edge
            assert body.clamped == 0


def test_the_elbow_hangs_low_and_turns_outwards_by_the_swivel_angle():
    for left in (False, True):
        b = Body.given_stature("male", left_handed=left)
        low = HumanBody(b, swivel=0.0)
        turned = HumanBody(b)  # the default swivel, 20 deg outwards
        s = low.shoulder_at(low.lean)
        target = s + np.array([0.05 * b.side, 0.35, -0.25])  # forward and down, in front of the shoulder
        p0, p1 = low.pose(target), turned.pose(target)
        _check_arm(low, p0, target)
        _check_arm(turned, p1, target)
        # swivel 0: the lowest point of the elbow circle (sampled), below the shoulder-wrist line
        u = (target - s) / np.linalg.norm(target - s)
        centre = s + u * np.dot(p0.elbow - s, u)
        radius = np.linalg.norm(p0.elbow - centre)
        e1 = np.cross(u, [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        angles = np.linspace(0, 2 * np.pi, 3601)
        circle = centre + radius * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2)
        assert p0.elbow[2] <= circle[:, 2].min() + 1e-6
        # the swivel turns it outwards (towards the working hand's side) by 20 deg about the axis
        assert (p1.elbow[0] - p0.elbow[0]) * b.side > 0.02
        cos = np.dot(p0.elbow - centre, p1.elbow - centre) / radius ** 2
        assert math.isclose(math.degrees(math.acos(cos)), 20.0, abs_tol=1e-6)


def test_a_left_handed_subject_is_the_mirror_image():
    right = HumanBody(Body.given_stature("female", 1.70), stance=(0.0, -1.5, 0.0))
    left = HumanBody(Body.given_stature("female", 1.70, left_handed=True), stance=(0.0, -1.5, 0.0))
    mirror = np.array([-1.0, 1.0, 1.0])
    for target in ([0.2, -1.1, 0.9], [0.45, -0.9, 0.8], [-0.1, -1.2, 1.3]):
        pr, pl = right.pose(np.array(target)), left.pose(np.array(target) * mirror)
        for field in ("shoulder", "elbow", "hand", "hip", "neck"):
            np.testing.assert_allclose(getattr(pl, field), getattr(pr, field) * mirror, atol=1e-12)


def test_targets_out_of_reach_are_clamped_onto_the_reach_and_counted():
    body = HumanBody()
    above = body.shoulder_at(body.lean) + np.array([0.0, 0.0, 1.5])  # far over the head: no lean helps
    pose = body.pose(above)
    assert pose.clamped and body.clamped == 1
    _check_arm(body, pose)
    assert math.isclose(np.linalg.norm(pose.hand - pose.shoulder), body.reach, abs_tol=1e-9)
    # on the line from the shoulder to the target, as close to it as the arm gets
    u = (above - pose.shoulder) / np.linalg.norm(above - pose.shoulder)
    np.testing.assert_allclose((pose.hand - pose.shoulder) / body.reach, u, atol=1e-9)
    assert math.isclose(body.max_clamp_m, np.linalg.norm(above - pose.hand), abs_tol=1e-9)
    near = body.pose(body.shoulder_at(body.lean) + np.array([0.0, 0.01, 0.0]))  # nearer than a bent elbow allows
    assert near.clamped and body.clamped == 2
    assert math.isclose(np.linalg.norm(near.hand - near.shoulder), body.min_reach, abs_tol=1e-9)
    _check_arm(body, near)
    body.pose(body.shoulder_at(body.lean) + [0.0, 0.3, -0.2])
    assert body.clamped == 2


def test_a_far_target_makes_the_subject_lean_then_step():
    body = HumanBody()
    s = body.shoulder_at(body.lean)
    leaning = body.pose(s + np.array([0.0, 0.62, -0.25]))  # over the table: leaning suffices
    assert body.lean < leaning.lean <= MAX_LEAN and not leaning.step.any() and not leaning.clamped
    assert math.isclose(np.linalg.norm(leaning.hand - leaning.shoulder), COMFORT * body.reach, abs_tol=1e-9)
    sideways = body.pose(s + np.array([0.9, 0.0, -0.2]))  # along the table: a step
    assert sideways.step[0] > 0.2 and not sideways.clamped
    _check_arm(body, sideways, s + np.array([0.9, 0.0, -0.2]))


def test_subjects_from_metadata_and_bad_input():
    body = HumanBody.for_subject({"sex": "female", "hand": "left", "stature": 1.60, "stance": [0.1, -1.4, 0.0]})
    assert body.side == -1.0 and body.body.sex == "female" and body.body.stature == 1.60
    assert HumanBody.for_subject(None).body == Body.given_stature("male")
    with pytest.raises(ValueError, match="field 'subject' lacks 'stance'"):
        HumanBody.for_subject({"sex": "male", "hand": "right", "stature": 1.8})
    with pytest.raises(ValueError, match="field 'subject.hand' must be 'left' or 'right'"):
        HumanBody.for_subject({"sex": "male", "hand": "both", "stature": 1.8, "stance": [0, 0, 0]})
    with pytest.raises(ValueError, match="field 'subject': Body: sex must be one of"):
        HumanBody.for_subject({"sex": "x", "hand": "right", "stature": 1.8, "stance": [0, 0, 0]})
    with pytest.raises(ValueError, match="field 'stance' must be 3 finite numbers"):
        HumanBody(stance=[0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="field 'lean' must be an angle in"):
        HumanBody(lean=1.5)


def test_expected_body_given_stature_follows_the_correlation_model():
    mean = Body.given_stature("female")
    assert all(getattr(mean, k) == ANSUR_II["female"][k][0] for k in ANSUR_II["female"])
    mu, sd = ANSUR_II["male"]["stature"]
    tall = Body.given_stature("male", mu + 2 * sd)
    m, s = ANSUR_II["male"]["upper_arm"]
    assert math.isclose(tall.upper_arm, m + 2 * STATURE_CORRELATION["upper_arm"] * s, rel_tol=1e-12)
    with pytest.raises(ValueError, match="stature must be a finite height"):
        Body.given_stature("male", 17.5)


def _human_geoms(model):
    return {name: model.geom(f"human_{name}").id for name in SEGMENTS}


def test_the_scene_has_the_body_colliding_with_the_robot_only(scene):
    m = scene.model
    geoms = _human_geoms(m)
    assert m.body("human_hand").mocapid[0] == scene.hand_mocap  # the hand is the tracked hand, still
    for name, g in geoms.items():
        assert m.body_mocapid[m.geom_bodyid[g]] >= 0
        if name == "legs":
            assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
        else:
            assert (m.geom_contype[g], m.geom_conaffinity[g]) == (HUMAN_BIT, ROBOT_BIT)
    human = set(geoms.values())
    assert set(collision_geoms(m)) == human - {geoms["legs"]}
    robot = {g for g in range(m.ngeom) if m.geom(g).name.startswith(ROBOT_PREFIX)
             or m.body(m.geom_bodyid[g]).name.startswith(ROBOT_PREFIX)}
    n_robot = 0
    for h in human - {geoms["legs"]}:
        for g in range(m.ngeom):
            if g in human:
                continue
            touch = bool(m.geom_contype[h] & m.geom_conaffinity[g]) or bool(m.geom_contype[g] & m.geom_conaffinity[h])
            colliding_robot = g in robot and bool(m.geom_contype[g] or m.geom_conaffinity[g])
            assert touch == colliding_robot, (m.geom(h).name, m.geom(g).name)
            n_robot += touch
    assert n_robot >= 6 * 15  # every human geom against the Panda's collision geoms
    for a in human:  # and never each other
        for b in human:
            assert not (m.geom_contype[a] & m.geom_conaffinity[b])


def test_apply_places_the_capsules_on_the_segments(scene):
    m = scene.model
    d = mujoco.MjData(m)
    body = HumanBody.for_subject({"sex": "female", "hand": "right", "stature": 1.58, "stance": [-0.3, -1.45, 0.0]})
    body.bind(m)
    pose = body.pose([0.25, -0.95, 0.85])
    body.apply(d, pose)
    mujoco.mj_kinematics(m, d)
    ids = _human_geoms(m)
    for name, (p0, p1) in body.segments(pose).items():
        g = ids[name]
        if name == "head":
            np.testing.assert_allclose(d.geom_xpos[g], p0, atol=1e-9)
            continue
        half = m.geom_size[g, 1]
        axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
        ends = sorted([d.geom_xpos[g] - half * axis, d.geom_xpos[g] + half * axis], key=lambda e: np.linalg.norm(e - p0))
        np.testing.assert_allclose(ends[0], p0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(ends[1], p1, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(d.mocap_pos[scene.hand_mocap], pose.hand, atol=0)
    with pytest.raises(RuntimeError, match="call bind"):
        HumanBody().apply(d, pose)


def test_bind_sizes_the_geoms_as_compiling_for_that_subject_would():
    def compiled(body):
        spec = mujoco.MjSpec()
        spec.worldbody.add_body(name="human_hand", mocap=True, pos=list(wc.HUMAN_REST))
        add_human_body(spec, robot_bit=ROBOT_BIT, human_bit=HUMAN_BIT, body=body)
        return spec.compile()

    small = HumanBody(Body.given_stature("female", 1.52))
    reference, model = compiled(small), compiled(HumanBody())
    small.bind(model)
    for name in SEGMENTS:
        a, b = reference.geom(f"human_{name}").id, model.geom(f"human_{name}").id
        for field in ("geom_size", "geom_rbound", "geom_aabb", "geom_pos", "geom_quat"):
            np.testing.assert_allclose(getattr(model, field)[b], getattr(reference, field)[a], atol=1e-12,
                                       err_msg=f"{name} {field}")
    with pytest.raises(ValueError, match="no human body"):
        collision_geoms(mujoco.MjSpec().compile())
    with pytest.raises(ValueError, match="needs the mocap body 'human_hand'"):
        add_human_body(mujoco.MjSpec(), robot_bit=ROBOT_BIT, human_bit=HUMAN_BIT)


def test_the_robot_touches_the_body_and_the_tables_do_not(scene):
    m = scene.model
    d = mujoco.MjData(m)
    body = HumanBody().bind(m)
    ids = _human_geoms(m)
    # the hand on the assembly table's top and into it: no contact with the table
    body.apply(d, body.pose([-0.1, -1.05, wc.TABLE_HEIGHT + 0.01]))
    mujoco.mj_forward(m, d)
    human = set(ids.values())
    touching = {(c.geom1, c.geom2) for c in d.contact[:d.ncon]}
    assert not any(a in human or b in human for a, b in touching)
    # the forearm moved onto a link of the Panda: a contact
    link = m.body(f"{ROBOT_PREFIX}link4").id
    d.mocap_pos[m.body("human_forearm").mocapid[0]] = d.xpos[link]
    mujoco.mj_forward(m, d)
    pairs = [(c.geom1, c.geom2) for c in d.contact[:d.ncon]]
    hits = [p for p in pairs if ids["forearm"] in p]
    assert hits and all(m.body(m.geom_bodyid[g]).name.startswith(ROBOT_PREFIX) for p in hits for g in p
                        if g != ids["forearm"])
