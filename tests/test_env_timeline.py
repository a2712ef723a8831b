"""Idle accounting of the collaboration POMDP on timelines worked out by hand (docs/methods.md section 3)."""

import itertools

import numpy as np
import pytest

from pace_twin.policies import ExplicitQuery
from pace_twin.tasks import (
    HUMAN_ACTIONS,
    JOINT_HUMAN_INDEX,
    Collaboration,
    DurationModel,
    EpisodeDurations,
    WaitLedger,
    encode_observation,
    optimal_decisions,
    sample_episode_durations,
)


def worked(**changes) -> EpisodeDurations:
    """docs/methods.md's worked timeline: moves 8 s, rail placing 22 s, J1 10 s, P1 11 s, E1 5 s, robot 3 s in."""
    base = dict(human=(22.0, 10.0, 18.0, 3.0, 40.0, 3.0), prepare=(11.0, 8.0, 9.0), homing=(5.0, 4.0, 4.0),
                robot_task=(8.0,) * 40, first_robot_action=0, robot_offset=3.0)
    base.update(changes)
    return EpisodeDurations(**base)


def run(durations, decisions):
    sim = Collaboration(durations, lam=3.0)
    return sim, [sim.decide(a) for a in decisions]


@pytest.mark.parametrize(
    "decisions, prepared, robot_wait, human_wait, cost",
    [
        ([1], 16.0, 6.0, 0.0, 6.0),  # robot early: assist at t = 5
        ([0, 1], 24.0, 0.0, 2.0, 6.0),  # assist at t = 13
        ([0, 0, 1], 32.0, 0.0, 10.0, 30.0),  # robot late: assist at t = 21
        ([0, 0, 0, 1], 40.0, 0.0, 18.0, 54.0),  # human finishes during a sorting move (22 in 21..29)
    ],
)
def test_worked_timeline_rows(decisions, prepared, robot_wait, human_wait, cost):
    sim, trs = run(worked(), decisions)
    assert [tr.start for tr in trs] == [5.0 + 8.0 * k for k in range(len(decisions))]
    assert sim.ledger.prepared[0] == prepared
    assert sim.waits()["A1"] == {"human_wait": human_wait, "robot_wait": robot_wait}
    assert -sum(tr.reward for tr in trs) == pytest.approx(cost)


def test_after_assisting_at_13_the_next_decision_is_39_with_the_human_5s_into_screw_placing():
    sim, trs = run(worked(), [0, 1])
    assert trs[-1].end == 39.0
    assert sim.ledger.started[0] == 24.0
    j, elapsed, end = sim.human_state()
    assert (j, elapsed, end) == (2, 5.0, 34.0 + 18.0)
    assert sim.last_robot_action == 1  # the move ending at 13 was action 1; homing keeps the history


def test_human_finishing_during_a_sorting_move_waits_for_the_rest_of_it():
    sim, trs = run(worked(), [0, 0, 0, 1])
    # 22 s into the 21..29 move: 7 s of waiting charged to that transition, then P1 = 11 s to the next
    assert trs[2].human_idle == pytest.approx(7.0) and trs[2].robot_idle == 0.0
    assert trs[3].human_idle == pytest.approx(11.0)
    j, elapsed, end = Collaboration(worked()).human_state(29.0)
    assert (j, elapsed, end) == (1, 7.0, None)  # waiting at the joint action, end unknown


def test_explicit_query_assists_at_the_first_decision_after_the_press():
    sim = Collaboration(worked())
    policy = ExplicitQuery()
    decisions = []
    while sim.l == 0:
        j, elapsed, _ = sim.human_state()
        a = policy.act(encode_observation(sim.last_robot_action, j, elapsed, 0.0, False), {})
        decisions.append(a)
        sim.decide(a)
    assert decisions == [0, 0, 0, 1]  # button at 22, decision points 5, 13, 21, 29: assists at 29
    assert sim.waits()["A1"] == {"human_wait": 18.0, "robot_wait": 0.0}


def test_first_decision_inside_a_running_robot_action():
    # robot 6.5 s into an 8 s move: first decision at 1.5 s; human's first action only 1 s long, so it
    # already waits 0.5 s at the joint action before the robot can decide; that idle goes to the first step
    d = worked(human=(1.0, 10.0, 18.0, 3.0, 40.0, 3.0), robot_offset=6.5)
    assert d.first_decision == 1.5
    sim = Collaboration(d)
    assert sim.t == 1.5 and sim.human_state() == (1, 0.5, None)
    assert sim.waits()["A1"]["human_wait"] == pytest.approx(0.5)
    tr = sim.decide(1)
    assert tr.human_idle == pytest.approx(0.5 + 11.0) and tr.robot_idle == 0.0
    assert tr.reward == pytest.approx(-3.0 * 11.5)


def test_human_reaching_the_next_joint_action_during_homing_waits_and_is_charged_to_that_step():
    # screw placing (2 s) ends before homing E1 (5 s) does: the human waits 3 s at A2 within the assist step
    d = worked(human=(22.0, 10.0, 2.0, 3.0, 40.0, 3.0))
    sim, trs = run(d, [0, 1])
    assert trs[-1].end == 39.0
    assert trs[-1].human_idle == pytest.approx(2.0 + 3.0)
    assert sim.waits()["A2"] == {"human_wait": 3.0, "robot_wait": 0.0}
    assert sim.human_state() == (3, 3.0, None)


def test_episode_return_is_minus_the_total_cost_and_it_ends_after_the_last_joint_action():
    d = worked()
    sim, trs = run(d, [0, 1, 0, 0, 1, 0, 0, 0, 0, 1])
    assert trs[-1].terminated and sim.done and all(not t.terminated for t in trs[:-1])
    waits = sim.waits()
    total = sum(w["robot_wait"] + 3.0 * w["human_wait"] for w in waits.values())
    assert -sum(tr.reward for tr in trs) == pytest.approx(total)
    assert trs[-1].end == sim.ledger.started[2] + d.human[5]
    with pytest.raises(ValueError, match="episode is over"):
        sim.decide(0)


def test_bad_inputs_are_rejected_with_the_field_named():
    with pytest.raises(ValueError, match="robot_offset"):
        worked(robot_offset=8.0)
    with pytest.raises(ValueError, match="human"):
        worked(human=(22.0, 10.0))
    with pytest.raises(ValueError, match="action"):
        Collaboration(worked()).decide(2)
    with pytest.raises(ValueError, match="lam"):
        WaitLedger(lam=0.0)


def _brute_force(d, max_moves=6):
    best = np.inf
    for ns in itertools.product(range(max_moves + 1), repeat=3):
        decisions = [a for n in ns for a in [0] * n + [1]]
        _, trs = run(d, decisions)
        best = min(best, -sum(t.reward for t in trs))
    return best


@pytest.mark.parametrize("seed", range(6))
def test_oracle_is_the_exact_optimum(seed):
    d = sample_episode_durations(DurationModel.from_task(), np.random.default_rng(seed), n_robot_moves=60)
    plan, cost = optimal_decisions(d)
    sim, trs = run(d, plan)
    assert sim.done
    assert -sum(t.reward for t in trs) == pytest.approx(cost, abs=1e-9)
    assert cost <= _brute_force(d) + 1e-9


def test_oracle_on_the_worked_timeline():
    plan, cost = optimal_decisions(worked())
    assert cost == pytest.approx(_brute_force(worked()))
    _, trs = run(worked(), plan)
    assert -sum(t.reward for t in trs) == pytest.approx(cost)


def test_sampling_follows_the_paper():
    model = DurationModel.from_task()
    a = sample_episode_durations(model, np.random.default_rng(7), 30)
    b = sample_episode_durations(model, np.random.default_rng(7), 30)
    assert a == b
    c = sample_episode_durations(model, np.random.default_rng(7), 50)
    assert c.human == a.human and c.robot_task[:30] == a.robot_task  # more moves change nothing else
    rng = np.random.default_rng(0)
    draws = [sample_episode_durations(model, rng, 2) for _ in range(4000)]
    firsts = np.bincount([d.first_robot_action for d in draws], minlength=4) / len(draws)
    means = np.array([g[0] for g in model.robot_task])
    np.testing.assert_allclose(firsts, means / means.sum(), atol=0.025)
    offsets = np.array([d.robot_offset / d.robot_task[0] for d in draws])
    assert 0 <= offsets.min() and offsets.max() < 1 and abs(offsets.mean() - 0.5) < 0.02


def _sample_one_draw_each(model, rng, n_robot_moves):
    """sample_episode_durations as it was before issue 18: one ``DurationModel.sample`` call per duration."""
    means = np.array([g[0] for g in model.robot_task])
    stds = np.array([g[1] for g in model.robot_task])
    first = min(int(np.searchsorted(np.cumsum(means / means.sum()), rng.random(), side="right")), len(means) - 1)
    first_duration = model.sample(model.robot_task[first], rng)
    offset = float(rng.uniform(0.0, first_duration))
    human = [model.sample(model.joint[JOINT_HUMAN_INDEX.index(a.index)] if a.is_joint else model.human[a.name], rng)
             for a in HUMAN_ACTIONS]
    prepare = [model.sample(g, rng) for g in model.prepare]
    homing = [model.sample(g, rng) for g in model.homing]
    k = (first + np.arange(1, max(1, n_robot_moves))) % len(means)
    more = np.maximum(0.5, rng.normal(means[k], stds[k]))[: max(0, n_robot_moves - 1)]
    return EpisodeDurations(tuple(human), tuple(prepare), tuple(homing), (first_duration, *more.tolist()), first,
                            min(offset, first_duration * (1 - 1e-12)))


def test_one_vector_draw_gives_the_numbers_of_one_draw_each():
    g = np.random.default_rng(2026)
    for trial in range(40):
        doc = DurationModel.from_task().to_dict()
        if trial:  # random models, some spreads 0, some means near the 0.5 s floor
            for key in ("joint", "prepare", "homing", "robot_task"):
                doc[key] = [[float(g.uniform(0.3, 20)), float(g.uniform(0, 3)) * (g.random() > 0.2)] for _ in doc[key]]
            doc["human"] = {a: [float(g.uniform(0.3, 40)), float(g.uniform(0, 5))] for a in doc["human"]}
        model = DurationModel.from_dict(doc)
        for n in (0, 1, 2, 7, 101):
            seed = int(g.integers(2**62))
            fast, slow = np.random.default_rng(seed), np.random.default_rng(seed)
            a, b = sample_episode_durations(model, fast, n), _sample_one_draw_each(model, slow, n)
            assert a == b and all(type(x) is float for x in a.human + a.prepare + a.homing + a.robot_task)
            assert fast.bit_generator.state == slow.bit_generator.state  # the same draws consumed
