"""The hand's placing logic (pace_twin.twin.hand.PlacingLogic): a grasp engages only with the hand at the
part, a part is seated only within tolerance of its seat, nothing is seated by force at the action's end."""

import math

import mujoco
import numpy as np
import pytest

from pace_twin.tasks import workcell as wc
from pace_twin.twin.hand import ANGLE_TOLERANCE, GRASP_RADIUS, SEAT_TOLERANCE, screw_placing_logic
from pace_twin.twin.scene import build_scene


@pytest.fixture(scope="module")
def scene():
    return build_scene(robot=False)


@pytest.fixture
def data(scene):
    d = mujoco.MjData(scene.model)
    scene.reset(d)
    scene.attach(d, "left_side", "seat")  # screw placing comes after the side is seated
    mujoco.mj_forward(scene.model, d)
    return d


def _hold(scene, data, logic, hand, seconds=0.05):
    """The hand at ``hand`` for ``seconds``, the logic updated every 10 ms as the twin does."""
    for k in range(int(round(seconds / scene.model.opt.timestep))):
        data.mocap_pos[scene.hand_mocap] = hand
        if k % 5 == 0:
            logic.update(scene, data, np.asarray(hand, dtype=float))
        mujoco.mj_step(scene.model, data)


def test_the_grasp_engages_only_with_the_hand_at_the_part(scene, data):
    logic = screw_placing_logic()
    grasp = logic.grasp_points[0]
    away = grasp + np.array([0.0, -(GRASP_RADIUS + 0.02), 0.0])  # short of the part
    _hold(scene, data, logic, away)
    assert logic.carried is None and scene.holder(data, "screw_0") == "rest"
    _hold(scene, data, logic, grasp + [0.0, -0.02, 0.0])
    assert logic.carried == "screw_0" and scene.holder(data, "screw_0") == "human"
    assert logic.events == [("pick", "screw_0", -1)]


def test_the_grasp_point_moves_with_the_part(scene, data):
    logic = screw_placing_logic()
    _hold(scene, data, logic, wc.HUMAN_REST)  # the logic learns where the parts lie
    moved = scene.pose(data, "screw_2")
    moved[:3] += [0.0, 0.15, 0.0]  # the screw was pushed 15 cm along the table
    scene.attach(data, "screw_2", "rest", relpose=moved)
    for _ in range(100):
        mujoco.mj_step(scene.model, data)
    # (the soft rest weld lets a part sag by up to ~13 deg: the grasp point, 3 cm from its origin, swings)
    np.testing.assert_allclose(logic.grasp_point(scene, data, "screw_2"), logic.grasp_points[2] + [0, 0.15, 0], atol=1e-2)
    logic.placed.update({"screw_0": 0, "screw_1": 1})  # only screw 2 waits
    _hold(scene, data, logic, logic.grasp_points[2])  # where it was: nothing there
    assert logic.carried is None
    _hold(scene, data, logic, logic.grasp_point(scene, data, "screw_2"))
    assert logic.carried == "screw_2"


def _carry(scene, data, logic, k=0, seconds=1.0):
    _hold(scene, data, logic, logic.grasp_points[k])
    assert logic.carried == f"screw_{k}"
    _hold(scene, data, logic, logic.grasp_points[k] + [0.0, 0.0, 0.2], seconds)  # lifted, turned upright


def test_a_part_is_seated_only_within_tolerance_of_its_seat(scene, data):
    logic = screw_placing_logic()
    _carry(scene, data, logic)
    seat = logic.seat_points[0]
    _hold(scene, data, logic, seat + [0.0, 0.0, SEAT_TOLERANCE + 0.03], 0.3)  # above the hole
    assert logic.carried == "screw_0" and not logic.placed
    error, angle = logic.seat_error(scene, data, "screw_0", 0)
    assert SEAT_TOLERANCE < error < SEAT_TOLERANCE + 0.04 and angle < math.radians(1)
    _hold(scene, data, logic, seat + [0.0, 0.0, 0.01], 0.3)
    assert logic.placed == {"screw_0": 0} and scene.holder(data, "screw_0") == "seat"
    assert logic.events[-1] == ("seat", "screw_0", 0)


def test_a_part_at_its_seat_but_turned_away_is_not_seated(scene, data):
    logic = screw_placing_logic()
    turned = logic.carry_relpose.copy()
    turned[3:] = [math.cos(math.radians(15)), math.sin(math.radians(15)), 0.0, 0.0]  # 30 deg about x
    logic.carry_relpose = turned
    _carry(scene, data, logic)
    seat = logic.seat_points[0]
    _hold(scene, data, logic, seat, 0.3)
    error, angle = logic.seat_error(scene, data, "screw_0", 0)
    assert error < SEAT_TOLERANCE and angle > ANGLE_TOLERANCE + math.radians(5)  # 30 deg less the weld's sag
    assert not logic.placed and logic.carried == "screw_0"


def test_nothing_is_force_seated_at_the_actions_end(scene, data):
    logic = screw_placing_logic()
    _carry(scene, data, logic)  # screw 0 in the hand, screws 1 and 2 never picked up
    in_hand = scene.pose(data, "screw_0")
    assert logic.finish(scene, data) == 3
    assert logic.unseated == ["screw_0", "screw_1", "screw_2"] and not logic.placed
    assert [e for e in logic.events if e[0] == "unseated"] == [("unseated", f"screw_{k}", -1) for k in range(3)]
    for k in range(3):
        assert scene.holder(data, f"screw_{k}") == "rest"
    for _ in range(200):
        mujoco.mj_step(scene.model, data)
    np.testing.assert_allclose(scene.pose(data, "screw_0")[:3], in_hand[:3], atol=2e-3)  # let go where it was
    np.testing.assert_allclose(scene.pose(data, "screw_1")[:3], wc.SCREW_STARTS[1], atol=2e-3)


#: m/s: no real hand's wrist in this task moves faster. EN ISO 13855:2010 takes 2.0 m/s for an upper-limb
#: reach (as summarised by Leuze, "Basic principles of minimum distances"); the built-in demonstrations
#: reach at most 2.15 m/s (benchmarks/hand_jumps.py, seeds 0-4); 2.5 m/s leaves a margin over both.
HAND_SPEED_BOUND = 2.5


@pytest.mark.slow  # one whole twin episode (seed 0 went 10.9 m/s before the fix; every path change is in it)
def test_the_replayed_hand_never_jumps(monkeypatch):
    """Every physics step of an explicit-query episode, the mocap hand moves at most HAND_SPEED_BOUND: each
    path (the first replay, the reach to a joint action, following the side, moving on to the next replay)
    starts where the hand is. Before the fix the paths into a replay ended at the recorded first sample,
    1-3 cm off the replayed one: 5-13 m/s in one step."""
    from pace_twin.policies.twin import twin_runner
    from pace_twin.twin.human_side import HumanSide
    from pace_twin.twin.scene import TIMESTEP

    hands = []
    move_hand = HumanSide.move_hand

    def recording(self, target):  # each move is for one physics step; in between the hand stands still
        move_hand(self, target)
        hands.append(self.hand().copy())

    monkeypatch.setattr(HumanSide, "move_hand", recording)
    summary = twin_runner("explicit", 0).run()
    assert summary["joint_actions_done"] == 3  # every transition happened
    speeds = np.linalg.norm(np.diff(np.array(hands), axis=0), axis=1) / TIMESTEP
    assert speeds.max() <= HAND_SPEED_BOUND, f"{speeds.max():.2f} m/s at move {int(speeds.argmax())}"
