"""The twin's hand sensor (pace_twin.twin.sensor): framepos at 60 Hz, errors, latency, determinism."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pace_twin.data.sensor import XSENS_MVN, SensorModel
from pace_twin.twin.sensor import SENSOR_NAME, HandSensor, add_hand_sensor

DT = 0.002


def hand_model() -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec()
    spec.option.timestep = DT
    hand = spec.worldbody.add_body(name="human_hand", mocap=True, pos=[0.3, -0.5, 1.0])
    hand.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.04, 0, 0], pos=[0.02, 0, 0])  # off the frame origin
    add_hand_sensor(spec)
    model = spec.compile()
    return model, mujoco.MjData(model)


def path(t: float) -> np.ndarray:
    return np.array([0.3 + 0.2 * np.sin(t), -0.5 + 0.1 * t, 1.0 + 0.05 * np.cos(3 * t)])


def stream(sensor: HandSensor, model, data, seconds: float) -> list[np.ndarray]:
    """Step the hand along ``path`` for ``seconds``; returns the physical position at every physics step."""
    truth = []
    for n in range(int(round(seconds / DT))):
        t = n * DT
        data.mocap_pos[0] = path(t)
        mujoco.mj_forward(model, data)
        truth.append(data.mocap_pos[0].copy())
        sensor.sample(data, t)
    return truth


def test_ideal_sensor_reads_the_physics_position_at_the_sample_times():
    model, data = hand_model()
    sensor = HandSensor.ideal(model, np.random.default_rng(0))
    truth = stream(sensor, model, data, 2.0)
    assert len(sensor.times) == 120  # 60 Hz
    for t, pos in zip(sensor.times, sensor.positions):
        n = int(round(t / DT))
        np.testing.assert_array_equal(pos, truth[n])
        np.testing.assert_array_equal(sensor.reading(t), truth[n])
    for t in np.arange(0.0, 2.0, 0.1):  # the estimator's 10 Hz ticks see the newest frame
        k = max(i for i, s in enumerate(sensor.times) if s <= t + 1e-9)
        np.testing.assert_array_equal(sensor.reading(t), sensor.positions[k])
    assert sensor.describe()["model"] == "ideal" and not any(sensor.dropped)


def test_noise_and_drift_follow_the_error_model():
    model, data = hand_model()
    noise_only = SensorModel(noise_std=0.002, drift_std=0.0, dropout_probability=0.0)
    sensor = HandSensor(model, np.random.default_rng(1), noise_only, latency_s=0.0)
    stream(sensor, model, data, 60.0)
    err = np.array(sensor.positions) - np.array(sensor.true_positions)  # (3600, 3)
    assert np.abs(err.mean(axis=0)).max() < 4 * 0.002 / np.sqrt(len(err))
    assert err.std(axis=0) == pytest.approx([0.002] * 3, rel=0.05)  # 3600 samples: std's s.e. is 1.2 %
    drift_only = SensorModel(noise_std=0.0, drift_std=0.01, dropout_probability=0.0)
    sensor = HandSensor(model, np.random.default_rng(2), drift_only, latency_s=0.0)
    stream(sensor, model, data, 5.0)
    waves = drift_only.drift_waves(np.random.default_rng(2))  # the draws the sensor made at reset
    expected = drift_only.drift_at(waves, sensor.stamps)
    np.testing.assert_allclose(np.array(sensor.positions) - np.array(sensor.true_positions), expected, atol=1e-12)


def test_dropped_frames_repeat_the_last_received_one_at_the_model_rate():
    model, data = hand_model()
    lossy = SensorModel(noise_std=0.0, drift_std=0.0, dropout_probability=0.05, dropout_mean_frames=3.0)
    fractions = []
    for seed in range(20):
        sensor = HandSensor(model, np.random.default_rng(seed), lossy, latency_s=0.0)
        for k in range(3000):  # one call per frame: the hand moves between frames
            data.mocap_pos[0] = path(k / 60)
            mujoco.mj_forward(model, data)
            assert sensor.sample(data, k / 60)
        lost = np.array(sensor.dropped)
        assert not lost[0]
        for k in np.flatnonzero(lost):
            np.testing.assert_array_equal(sensor.positions[k], sensor.positions[k - 1])
        fractions.append(lost.mean())
    reference = np.mean([lossy.dropped(np.random.default_rng(100 + s), 3000).mean() for s in range(20)])
    assert np.mean(fractions) == pytest.approx(reference, abs=0.015)  # about 14 % lost; s.e. of each mean ~0.4 %


@pytest.mark.parametrize("frames", [0, 1, 2, 5])
def test_latency_shifts_the_stream_by_whole_frames(frames):
    model, data = hand_model()
    sensor = HandSensor(model, np.random.default_rng(4), SensorModel.ideal(), latency_s=frames / 60)
    stream(sensor, model, data, 1.0)
    for k, t in enumerate(sensor.times):
        assert 0 <= t - k / 60 < DT
        seen = sensor.reading(t)
        if k < frames:
            assert seen is None or frames == 0
        else:
            np.testing.assert_array_equal(seen, sensor.positions[k - frames])


def test_same_seed_same_stream_and_describe():
    model, data = hand_model()
    a = HandSensor(model, np.random.default_rng(5))
    b = HandSensor(model, np.random.default_rng(5))
    c = HandSensor(model, np.random.default_rng(6))
    for s in (a, b, c):
        stream(s, model, data, 3.0)
    np.testing.assert_array_equal(np.array(a.positions), np.array(b.positions))
    assert not np.array_equal(np.array(a.positions), np.array(c.positions))
    a.reset(np.random.default_rng(5))
    stream(a, model, data, 3.0)
    np.testing.assert_array_equal(np.array(a.positions), np.array(b.positions))
    d = a.describe()
    assert d["model"] == "xsens-mvn" and d["rate_hz"] == 60.0 and d["estimator_rate_hz"] == 10.0
    assert d["noise_std_m"] == XSENS_MVN.noise_std and d["latency_s"] == pytest.approx(1 / 30)
    assert all(k.endswith(("_m", "_s", "_hz", "_probability", "_frames")) for k in d if k not in ("model", "kind", "body"))


def test_the_twin_scene_carries_the_sensor_on_the_mocap_hand():
    from pace_twin.twin.scene import build_scene

    scene = build_scene(robot=False)
    data = mujoco.MjData(scene.model)
    data.mocap_pos[scene.hand_mocap] = [0.1, -0.6, 1.05]
    mujoco.mj_forward(scene.model, data)
    sensor = HandSensor.ideal(scene.model, np.random.default_rng(0))
    assert sensor.body == "human_hand" and sensor.sensor_name == SENSOR_NAME
    assert sensor.sample(data, 0.0)
    np.testing.assert_array_equal(sensor.reading(0.0), [0.1, -0.6, 1.05])
    with pytest.raises(ValueError, match="no sensor"):
        HandSensor(scene.model, np.random.default_rng(0), sensor_name="nope")
