"""Subjects with bodies (pace_twin.data.anthropometry), the Xsens-like sensor model (pace_twin.data.sensor)
and what the generator makes of them."""

from __future__ import annotations

import numpy as np
import pytest

from pace_twin.data import GeneratorConfig, generate_dataset, generate_trajectory
from pace_twin.data.anthropometry import ANSUR_II, DIMENSIONS, LEFT_HANDED_SHARE, Body
from pace_twin.data.sensor import SensorModel
from pace_twin.data.synthetic import DEFAULT_SEED, SubjectStyle

N = 10_000


@pytest.mark.parametrize("sex", sorted(ANSUR_II))
def test_anthropometry_matches_ansur_ii(sex):
    rng = np.random.default_rng(0)
    bodies = [Body.draw(rng, sex=sex) for _ in range(N)]
    for name in DIMENSIONS:
        values = np.array([getattr(b, name) for b in bodies])
        mean, sd = ANSUR_II[sex][name]
        # the sample mean within 4 standard errors, the SD within 4 of its standard errors (sd / sqrt(2n))
        assert abs(values.mean() - mean) < 4 * sd / np.sqrt(N), (sex, name, values.mean(), mean)
        assert abs(values.std(ddof=1) - sd) < 4 * sd / np.sqrt(2 * N), (sex, name, values.std(), sd)
    left = np.mean([b.left_handed for b in bodies])
    assert abs(left - LEFT_HANDED_SHARE) < 4 * np.sqrt(LEFT_HANDED_SHARE * (1 - LEFT_HANDED_SHARE) / N)
    # taller people have higher shoulders and longer arms
    stature = np.array([b.stature for b in bodies])
    assert np.corrcoef(stature, [b.acromial_height for b in bodies])[0, 1] > 0.8
    assert np.corrcoef(stature, [b.upper_arm + b.forearm for b in bodies])[0, 1] > 0.5


def test_sexes_are_drawn_at_even_odds_and_checked():
    rng = np.random.default_rng(1)
    share = np.mean([Body.draw(rng).sex == "male" for _ in range(N)])
    assert abs(share - 0.5) < 4 * 0.5 / np.sqrt(N)
    with pytest.raises(ValueError, match="sex"):
        Body.draw(rng, sex="other")


def test_working_shoulder_follows_handedness_stance_and_lean():
    body = Body.draw(np.random.default_rng(2), sex="female")
    right = body if not body.left_handed else body.mirrored()
    stance = np.array([-0.2, -1.5, 0.0])
    upright = right.shoulder(stance, 0.0)
    assert upright[0] - stance[0] == pytest.approx(right.shoulder_breadth / 2)
    assert upright[2] == pytest.approx(right.acromial_height)
    assert right.mirrored().shoulder(stance, 0.0)[0] == pytest.approx(stance[0] - right.shoulder_breadth / 2)
    leaning = right.shoulder(stance, 0.3)
    assert leaning[1] > upright[1] and leaning[2] < upright[2]


def test_rest_pose_varies_more_between_subjects_than_within():
    """Between-subject spread of the hand's rest position (the end of every placing trial) is larger than
    the within-subject spread over trials, and at the scale people show (centimetres to a decimetre)."""
    ds = generate_dataset(noise_std=0.0, drift_std=0.0, dropout_probability=0.0,
                          actions=("rail_placing", "screw_placing"))
    ends: dict[int, list[np.ndarray]] = {}
    for action in ds.actions:
        for _, traj in ds.trajectories(action):
            ends.setdefault(traj.subject, []).append(traj.positions[-1])
    means = np.array([np.mean(v, axis=0) for v in ends.values()])
    between = np.linalg.norm(means.std(axis=0))
    within = np.mean([np.linalg.norm(np.std(v, axis=0)) for v in ends.values() if len(v) > 1])
    assert between > 3 * within, (between, within)
    assert 0.03 < between < 0.25, between


def test_style_changes_keep_the_trials_random_draws():
    """Moving a subject or switching the working hand changes where the hand goes, not the trial's timing
    or its exact phase."""
    cfg = GeneratorConfig()
    style = SubjectStyle.draw(DEFAULT_SEED, 7, cfg)
    base = generate_trajectory("screwing", 7, 1, config=cfg)
    for other in (style.moved(dx=0.2), style.mirrored()):
        traj = generate_trajectory("screwing", 7, 1, config=cfg, style=other)
        assert np.array_equal(traj.phase, base.phase)
        assert np.abs(traj.positions - base.positions).max() > 0.05
    assert generate_trajectory("screwing", 7, 1, config=cfg, style=style).positions.tobytes() == \
        base.positions.tobytes()


def test_ideal_sensor_changes_nothing_and_errors_have_their_size():
    rng = np.random.default_rng(3)
    clean = rng.normal(size=(4000, 3))
    assert np.array_equal(SensorModel.ideal().apply(clean, 0.1, np.random.default_rng(4)), clean)
    noisy = SensorModel(noise_std=0.01, drift_std=0.0, dropout_probability=0.0).apply(clean, 0.1, rng)
    assert np.std(noisy - clean) == pytest.approx(0.01, rel=0.05)
    drift = SensorModel(noise_std=0.0, drift_std=0.02, dropout_probability=0.0).drift(rng, np.arange(100000) * 0.1)
    assert np.std(drift) == pytest.approx(0.02, rel=0.3)
    lossy = SensorModel(noise_std=0.0, drift_std=0.0, dropout_probability=0.1, dropout_mean_frames=2.0)
    held = lossy.apply(clean, 0.1, rng)
    repeated = np.all(held[1:] == held[:-1], axis=1)
    assert 0.1 < repeated.mean() < 0.25  # about p * mean gap / (1 + p * mean gap) = 0.17
    assert np.array_equal(held[0], clean[0])
    with pytest.raises(ValueError, match="dropout_probability"):
        SensorModel(dropout_probability=1.0)
