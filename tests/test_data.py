"""pace_twin.data: types, the synthetic generator's statistics and determinism, duration fits."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import find_peaks

from pace_twin.data import (
    DEFAULT_SEED,
    Dataset,
    GeneratorConfig,
    Trajectory,
    builtin_dataset,
    fit_human_durations,
    generate_dataset,
    generate_trajectory,
    load_dataset,
    save_dataset,
)
from pace_twin.data.synthetic import TEST_SUBJECTS, TRAIN_SUBJECTS, SubjectStyle
from pace_twin.tasks import HUMAN_ONLY_ACTIONS, DurationModel
from pace_twin.tasks import workcell as wc

TARGET_MEAN_S = {"rail_placing": 22.0, "screw_placing": 18.0, "screwing": 40.0}
TARGET_AMPLITUDE_M = {"rail_placing": 0.4, "screw_placing": 0.6, "screwing": 0.5}


def height_peaks(z: np.ndarray) -> int:
    """Peaks of the hand's height: above 60 % of its range and standing out by 0.15 m from the grasps
    before them (the signal is padded with its minimum at the end: a tall subject's rest pose, where the
    action ends, is up to 0.3 m above the table, only about 0.1 m below the last rail's peak)."""
    lo, hi = z.min(), z.max()
    return len(find_peaks(np.append(z, lo), height=lo + 0.6 * (hi - lo), prominence=0.15)[0])


#: The generator's knobs with the ideal sensor: the hand's geometry without Xsens-like noise, drift and
#: dropped frames (the default drift, 1 cm per axis, is a sizeable share of the key's lever, 4-10 cm, and
#: of the reach tolerances below, so geometric checks look at the motion itself).
IDEAL_SENSOR = {"noise_std": 0.0, "drift_std": 0.0, "dropout_probability": 0.0}


def after_transient(traj: Trajectory) -> np.ndarray:
    return traj.positions[traj.phase > traj.meta["transient_end_phase"], 2]


@pytest.fixture(scope="module")
def ds() -> Dataset:
    return builtin_dataset()


@pytest.fixture(scope="module")
def clean() -> Dataset:
    """The built-in dataset's motions recorded by the ideal sensor."""
    return generate_dataset(**IDEAL_SENSOR)


def test_builtin_is_cached_and_is_the_default(ds):
    assert builtin_dataset() is ds
    assert load_dataset(None) is ds
    assert ds.meta["generator"]["seed"] == DEFAULT_SEED
    assert ds.actions == HUMAN_ONLY_ACTIONS
    assert ds.dt == 0.1


def test_split_counts_and_subjects(ds):
    for action in ds.actions:
        counts = {name: len(ds.split(action, name)) for name in ("reference", "train", "validation", "training", "test")}
        assert counts == {"reference": 1, "train": 15, "validation": 5, "training": 20, "test": 24}
        training = ds.split(action, "training")
        assert {t.subject for t in training} == set(TRAIN_SUBJECTS)
        assert all(sum(t.subject == s for t in training) == 4 for s in TRAIN_SUBJECTS)
        assert all(sum(t.subject == s for t in ds.split(action, "train")) == 3 for s in TRAIN_SUBJECTS)
        test = ds.split(action, "test")
        assert len({t.subject for t in test}) == 12
        assert len({t.subject for t in test} & set(TRAIN_SUBJECTS)) == 2
        ref = ds.reference(action)
        ids = [(t.subject, t.trial) for _, t in ds.trajectories(action)]
        assert len(set(ids)) == len(ids) == 45, "every demonstration is its own (subject, trial)"
        assert ref.subject in TRAIN_SUBJECTS
        assert all(t.action == action and t.dt == 0.1 for _, t in ds.trajectories(action))


def test_mean_durations_match_the_paper(ds):
    for action, target in TARGET_MEAN_S.items():
        for split in ("training", "test"):
            mean = np.mean([t.duration for t in ds.split(action, split)])
            assert abs(mean - target) < 0.1 * target, (action, split, mean)
        durations = [t.duration for t in ds.split(action, "training")]
        assert np.std(durations) > 0.03 * target, "subjects and trials differ in speed"


def test_reference_amplitudes_match_fig6(ds):
    for action, target in TARGET_AMPLITUDE_M.items():
        z = ds.reference(action).positions[:, 2]
        assert abs(np.ptp(z) - target) < 0.2 * target, (action, np.ptp(z))


def test_four_rail_peaks_three_screw_peaks(ds):
    for _, traj in ds.trajectories("rail_placing"):
        assert height_peaks(traj.positions[:, 2]) == 4 + traj.meta["blunders"], traj
    assert ds.reference("rail_placing").meta["blunders"] == 0
    for _, traj in ds.trajectories("screw_placing"):
        assert height_peaks(after_transient(traj)) == 3, traj
    # the transient is unstructured: the hand moves about on the chair side before the first screw
    ref = ds.reference("screw_placing")
    transient = ref.positions[ref.phase < ref.meta["transient_end_phase"]]
    assert np.ptp(transient[:, 0]) > 0.1


def test_blunder_knob_gives_a_fifth_peak_and_holds_the_phase():
    forced = generate_dataset(seed=11, actions=("rail_placing",), blunder_probability=1.0)
    never = generate_dataset(seed=11, actions=("rail_placing",), blunder_probability=0.0)
    for split, traj in forced.trajectories():
        expected = 4 if split == "reference" else 5
        assert traj.meta["blunders"] == expected - 4
        assert height_peaks(traj.positions[:, 2]) == expected, traj
        if expected == 5:
            # recovering the fallen rail is not on the script: the phase stands still for seconds
            flat = np.diff(traj.phase) == 0
            longest = max(len(run) for run in "".join("1" if f else "0" for f in flat).split("0"))
            assert longest * traj.dt > 3.0
    assert all(t.meta["blunders"] == 0 for _, t in never.trajectories())
    assert all(height_peaks(t.positions[:, 2]) == 4 for _, t in never.trajectories())


def test_exact_phase_is_monotone_from_0_to_1(ds):
    for _, traj in ds.trajectories():
        assert traj.phase is not None
        assert traj.phase[0] == 0.0 and traj.phase[-1] == 1.0
        assert np.all(np.diff(traj.phase) >= 0)
    # progress is not linear in time: speed varies within a trial
    gaps = [np.abs(t.phase - np.linspace(0, 1, len(t))).max() for t in ds.split("screwing", "train")]
    assert np.mean(gaps) > 0.015


def test_hand_reaches_the_workcell_targets(clean):
    ds = clean
    def closest(traj, point):
        return np.linalg.norm(traj.positions - point, axis=1).min()

    tol = 0.06  # the wrist's grip offset (scaled by hand length) + trial jitter
    for _, traj in ds.trajectories("rail_placing"):
        for k in range(4):
            seated_top = wc.RAIL_SLOTS[k] + [0, 0, wc.RAIL_LENGTH]
            assert closest(traj, seated_top) < tol, (traj, k)
            assert closest(traj, wc.RAIL_STARTS[k] + [0, wc.RAIL_LENGTH / 2 - 0.04, 0.03]) < tol
    for _, traj in ds.trajectories("screw_placing"):
        for k in range(3):
            assert closest(traj, wc.SCREW_HOLES[k] + [0, 0, 0.03]) < tol
            assert closest(traj, wc.SCREW_STARTS[k] + [0, 0, 0.03]) < tol
    cfg = GeneratorConfig()
    for _, traj in ds.trajectories("screwing"):
        for k in range(2):  # the hand circles the screw's axis at the key's lever radius
            radial = np.linalg.norm(traj.positions[:, :2] - wc.SCREW_HOLES[k, :2], axis=1)
            assert radial.min() < cfg.key_lever_range[1] + tol
    # while not holding anything, the hand rests where its body and stance put it
    for _, traj in ds.trajectories("rail_placing"):
        assert np.linalg.norm(traj.positions[-1] - SubjectStyle.draw(DEFAULT_SEED, traj.subject, cfg).rest) < tol


def test_key_position_varies_by_subject_more_than_by_trial(ds):
    turning = {}
    for traj in ds.split("screwing", "training"):
        near = np.linalg.norm(traj.positions[:, :2] - wc.SCREW_HOLES[0, :2], axis=1) < 0.2
        turning.setdefault(traj.subject, []).append(traj.positions[near].mean(axis=0))
    means = {s: np.mean(v, axis=0) for s, v in turning.items()}
    between = np.std(np.array(list(means.values())), axis=0).max()
    within = np.mean([np.std(np.array(v), axis=0).max() for v in turning.values()])
    assert between > 2 * within, (between, within)


def test_screwing_oscillates_once_per_turn(clean):
    ds = clean
    for _, traj in ds.trajectories("screwing"):
        for k in range(2):
            # the hand's angle around screw k's axis: one clockwise sweep and swing back per key turn
            rel = traj.positions[:, :2] - wc.SCREW_HOLES[k, :2]
            near = np.linalg.norm(rel, axis=1) < 0.16
            angle = np.unwrap(np.arctan2(rel[near, 1], rel[near, 0]))
            assert len(find_peaks(-angle, prominence=0.8)[0]) == traj.meta["turns"][k], (traj, k)
        lo, hi = GeneratorConfig().turns_bounds()  # the subject's wrist rotation, one more or less per trial
        assert all(lo <= n <= hi for n in traj.meta["turns"])


def test_same_seed_same_bytes_and_order_independence(tmp_path):
    a = generate_dataset(seed=5, actions=("screw_placing",))
    b = generate_dataset(seed=5, actions=("screw_placing",))
    save_dataset(a, tmp_path / "a")
    save_dataset(b, tmp_path / "b")
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file())
    assert len(files) == 91  # 45 trajectories, their 45 clean versions, the manifest
    for rel in files:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel
    # a trajectory does not depend on what else was generated, or in which order
    single = generate_trajectory("screw_placing", 3, 2, seed=5)
    inside = next(t for t in a.split("screw_placing", "train") if (t.subject, t.trial) == (3, 2))
    assert np.array_equal(single.positions, inside.positions) and np.array_equal(single.phase, inside.phase)
    other = generate_trajectory("screw_placing", 3, 2, seed=6)
    assert not np.array_equal(other.positions[:10], single.positions[:10])


def test_training_subject_speeds_are_stratified():
    cfg = GeneratorConfig()
    for seed in range(8):
        speeds = [SubjectStyle.draw(seed, s, cfg).speed for s in TRAIN_SUBJECTS]
        assert abs(np.mean(speeds) - 1.0) < 0.05
    # shared test subjects keep their training style
    assert set(TEST_SUBJECTS) & set(TRAIN_SUBJECTS) == {2, 3}


def test_knobs_are_checked():
    with pytest.raises(ValueError, match="unknown knob"):
        generate_dataset(seed=1, blunder_rate=0.2)
    with pytest.raises(ValueError, match="blunder_probability"):
        GeneratorConfig(blunder_probability=1.5)
    with pytest.raises(ValueError, match="seed"):
        generate_dataset(seed=-1)
    with pytest.raises(ValueError, match="unknown action"):
        generate_trajectory("sawing", 1, 1)


def test_noise_knob_adds_sensor_noise():
    clean = generate_trajectory("rail_placing", 1, 1, config=GeneratorConfig(noise_std=0.0, drift_std=0.0))
    noisy = generate_trajectory("rail_placing", 1, 1, config=GeneratorConfig(noise_std=0.01, drift_std=0.0))
    jitter = np.diff(noisy.positions - clean.positions, axis=0).std()
    assert 0.01 < jitter < 0.02  # white noise of 0.01 m: differences have std 0.014 m


def test_trajectory_validation():
    good = np.zeros((12, 3))
    t = Trajectory("screwing", 1, 2, 0.1, good, np.linspace(0, 1, 12))
    assert t.duration == pytest.approx(1.1) and t.times.shape == (12,)
    assert not t.positions.flags.writeable
    with pytest.raises(ValueError, match="unknown action"):
        Trajectory("sanding", 1, 1, 0.1, good)
    with pytest.raises(ValueError, match=r"shape \(m, 3\)"):
        Trajectory("screwing", 1, 1, 0.1, np.zeros((12, 2)))
    with pytest.raises(ValueError, match="too short"):
        Trajectory("screwing", 1, 1, 0.1, np.zeros((3, 3)))
    bad = good.copy()
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match="NaN/inf at sample 7"):
        Trajectory("screwing", 1, 1, 0.1, bad)
    with pytest.raises(ValueError, match="phase"):
        Trajectory("screwing", 1, 1, 0.1, good, np.linspace(1, 0, 12))
    with pytest.raises(ValueError, match="dt"):
        Trajectory("screwing", 1, 1, 0.0, good)


def test_dataset_errors(ds):
    with pytest.raises(ValueError, match="unknown split"):
        ds.split("rail_placing", "holdout")
    with pytest.raises(ValueError, match="unknown action"):
        ds.reference("welding")
    partial = Dataset({"screwing": {"test": ds.split("screwing", "test")}})
    assert partial.actions == ("screwing",)
    with pytest.raises(ValueError, match="no demonstrations of action 'rail_placing'"):
        partial.split("rail_placing", "test")
    with pytest.raises(ValueError, match="no reference"):
        partial.reference("screwing")


def test_fit_human_durations(ds):
    fits = fit_human_durations(ds)
    for action in ds.actions:
        durations = [t.duration for t in ds.split(action, "training")] + [ds.reference(action).duration]
        assert fits[action] == pytest.approx((np.mean(durations), np.std(durations, ddof=1)))
        assert abs(fits[action][0] - TARGET_MEAN_S[action]) < 0.1 * TARGET_MEAN_S[action]
    no_ref = fit_human_durations(ds, "test", include_reference=False)
    assert no_ref["screwing"][0] == pytest.approx(np.mean([t.duration for t in ds.split("screwing", "test")]))
    model = DurationModel.from_task().with_human(fits, source="builtin dataset")
    assert model.human == fits


def test_events_put_the_hand_at_the_parts(clean):
    ds = clean

    def hand(traj, t):
        return traj.positions[int(round(t / traj.dt))]

    tol = 0.06
    forced = generate_dataset(seed=2, actions=("rail_placing",), blunder_probability=1.0, **IDEAL_SENSOR)
    for _, traj in list(ds.trajectories("rail_placing")) + list(forced.trajectories()):
        events = traj.meta["events"]
        assert [e[0] for e in events] == sorted(e[0] for e in events)
        assert 0 <= events[0][0] and events[-1][0] <= traj.duration
        fell = False
        for t, event, part in events:
            k = int(part[-1])
            if event == "grasp" and not fell:
                target = wc.RAIL_STARTS[k] + [0, wc.RAIL_LENGTH / 2 - 0.04, 0.03]
            elif event == "grasp":
                target, fell = np.array(traj.meta["fallen_position"]) + [0, 0, 0.03], False
            elif event == "release":
                target = wc.RAIL_SLOTS[k] + [0, 0, wc.RAIL_LENGTH]
            else:
                assert event == "fall" and traj.meta["blunders"] == 1
                fell = True
                continue
            assert np.linalg.norm(hand(traj, t) - target) < tol, (traj, t, event, part)
        assert sum(e[1] == "release" for e in events) == 4 + traj.meta["blunders"]
    for _, traj in ds.trajectories("screw_placing"):
        for t, event, part in traj.meta["events"]:
            if event == "release":  # the screw sits in its hole
                assert np.linalg.norm(hand(traj, t) - wc.SCREW_HOLES[int(part[-1])] - [0, 0, 0.03]) < tol
        end = next(t for t, e, _ in traj.meta["events"] if e == "adjust_end")
        assert traj.phase[int(round(end / traj.dt))] == pytest.approx(traj.meta["transient_end_phase"], abs=0.01)
    for _, traj in ds.trajectories("screwing"):
        events = traj.meta["events"]
        for k in range(2):
            assert sum(e == ["turn", f"screw_{k}"] for _, *e in events) == traj.meta["turns"][k]
        assert events[0][1:] == ("grasp", "key") and events[-1][1:] == ("release", "key")


def test_metadata_is_frozen(ds):
    traj = ds.split("rail_placing", "train")[4]
    with pytest.raises(TypeError):
        traj.meta["events"][0][0] = 1.0  # metadata is frozen


def test_clean_positions_ride_along_and_change_no_recorded_number(tmp_path):
    """The synthetic motion before the sensor's errors is kept beside the recording; the recording, and so
    the dataset's fingerprint, is exactly what it was before (bc81e13359a82672 at main f40d671)."""
    from pace_twin.data import builtin_dataset
    from pace_twin.data.io import load_dataset

    assert builtin_dataset().fingerprint() == "bc81e13359a82672"
    traj = generate_trajectory("rail_placing", 2, 1, seed=0)
    error = traj.positions - traj.clean_positions
    assert traj.clean_positions.shape == traj.positions.shape and not traj.clean_positions.flags.writeable
    assert 0.001 < np.median(np.abs(error)) < 0.03  # noise 2 mm and drift 10 mm per axis
    ideal = generate_trajectory("rail_placing", 2, 1, seed=0, config=GeneratorConfig(**IDEAL_SENSOR))
    np.testing.assert_array_equal(ideal.positions, ideal.clean_positions)
    np.testing.assert_array_equal(ideal.positions, traj.clean_positions)  # the same motion, before the sensor
    ds = generate_dataset(seed=5, actions=("screwing",))
    loaded = load_dataset(save_dataset(ds, tmp_path / "d"))
    for (_, a), (_, b) in zip(ds.trajectories(), loaded.trajectories()):
        np.testing.assert_array_equal(a.clean_positions, b.clean_positions)
        np.testing.assert_array_equal(a.positions, b.positions)
    assert loaded.fingerprint() == ds.fingerprint()
    with pytest.raises(ValueError, match="clean_positions"):
        Trajectory("screwing", 0, 0, 0.1, traj.positions, clean_positions=traj.positions[:-1])


def test_perturbations_carry_the_clean_motion_along():
    from pace_twin.data.perturbations import perturb

    traj = generate_trajectory("screw_placing", 2, 1, seed=0)
    for axis, level in (("pauses", 0.25), ("tempo", 1.5), ("offset", 0.05), ("gain", 1.2)):
        out = perturb(traj, axis, level, seed=1)
        assert out.clean_positions.shape == out.positions.shape, axis
        bare = perturb(Trajectory(traj.action, traj.subject, traj.trial, traj.dt, traj.clean_positions, traj.phase),
                       axis, level, seed=1)  # the same perturbation of the motion itself
        np.testing.assert_allclose(out.clean_positions, bare.positions, atol=1e-6, err_msg=axis)
    for axis, level in (("noise", 0.01), ("drift", 0.05), ("dropped", 0.2)):
        out = perturb(traj, axis, level, seed=1)
        np.testing.assert_array_equal(out.clean_positions, traj.clean_positions)  # a sensor error, not motion
