"""Accuracy on synthetic self-warps, ground-truth phases, and the evaluation helpers of the suites."""

import numpy as np
import pytest

import pace_twin.estimators as E
from pace_twin.data import Dataset, Trajectory

N = 150  # reference samples (15 s at 10 Hz)
DT = 0.1


def _reference() -> np.ndarray:
    s = np.linspace(0.0, 1.0, N)
    bumps = sum(h * np.exp(-0.5 * ((s - c) / w) ** 2)
                for c, w, h in [(0.15, 0.04, 0.4), (0.4, 0.06, 0.3), (0.62, 0.03, 0.45), (0.85, 0.05, 0.35)])
    return np.stack([0.3 * np.sin(3 * np.pi * s) + 0.1 * s, 0.2 * np.cos(5 * np.pi * s ** 1.2), bumps], axis=1)


def _self_warp(ref, rng, ratio, a, gain=None, offset=None):
    """The reference stretched to ratio * N samples along the smooth monotone warp w(f) = f + a sin(pi f)(1 - f)
    (|a| < 0.3 keeps w' > 0), plus noise; returns (positions, exact phase w(f))."""
    m = int(round(N * ratio))
    f = np.linspace(0.0, 1.0, m)
    w = f + a * np.sin(np.pi * f) * (1.0 - f)
    q = np.stack([np.interp(w * (N - 1), np.arange(N), ref[:, k]) for k in range(3)], axis=1)
    q = q + rng.normal(0.0, 0.005, q.shape)
    if gain is not None:
        q = q * gain + offset
    return q, w


@pytest.fixture(scope="module")
def warps():
    rng = np.random.default_rng(7)
    ref = _reference()
    training = [_self_warp(ref, rng, r, a)[0] for r, a in [(0.9, 0.2), (1.1, -0.2), (1.2, 0.25), (0.85, -0.1)]]
    tests = [_self_warp(ref, rng, r, a) for r, a in [(0.8, 0.25), (1.25, -0.25), (1.0, 0.28), (0.9, -0.28)]]
    return ref, training, tests


def _mse(name, ref, training, tests, **params):
    est = E.make(name, **params)
    est.prepare(ref, training, DT)
    return np.mean([np.mean((ph - w) ** 2) for ph, (_, w) in zip(E.estimate_phases(est, [q for q, _ in tests]), tests)])


def test_os_dtw_eu_on_self_warps(warps):
    ref, training, tests = warps
    nominal = _mse("nominal", ref, training, tests)
    assert nominal > 0.005  # the warps are strong enough that time alone is clearly off
    assert _mse("os-dtw-eu", ref, training, tests, gamma=0.01) <= 0.2 * nominal


def test_os_dtw_wp_with_per_channel_offset_and_gain(warps):
    ref, training, tests = warps
    gain, offset = np.array([1.6, 0.6, 1.3]), np.array([0.3, -0.2, 0.15])
    shifted = [(q * gain + offset, w) for q, w in tests]
    nominal = _mse("nominal", ref, training, shifted)
    wp = _mse("os-dtw-wp", ref, training, shifted, gamma=0.1, window=10)
    eu = _mse("os-dtw-eu", ref, training, shifted, gamma=0.01)
    assert wp <= 0.2 * nominal
    assert wp < eu


def test_multi_reference_follows_the_closest_medoid(warps):
    ref, training, tests = warps
    est = E.make("os-dtw-multi", gamma=0.01, k=3, temperature=0.01)
    est.prepare(ref, training, DT)
    assert len(est.medoids) == 3
    assert est.weights is None
    phases = E.estimate_phases(est, [q for q, _ in tests])
    w = est.weights
    assert w.shape == (3,) and np.isclose(w.sum(), 1.0) and np.all(w >= 0)
    multi = np.mean([np.mean((ph - t) ** 2) for ph, (_, t) in zip(phases, tests)])
    assert multi <= 0.2 * _mse("nominal", ref, training, tests)
    # its costs are the true best accumulated soft-DTW costs per sample (the rows are rebased inside)
    from pace_twin.dtw import soft_dtw

    q = tests[0][0][:40]
    est.start()
    est.update_many(q)
    medoid = est.medoids[0]
    best = min(soft_dtw(q, medoid[: j + 1], 0.01, "euclidean") for j in range(len(medoid)))
    assert est.costs[0] * len(q) == pytest.approx(best, rel=1e-9)
    # fed one of its medoids, it puts (nearly) all weight on that medoid
    est.start()
    est.update_many(est.medoids[1])
    assert np.argmax(est.weights) == 1


def test_truths():
    ref = _reference()
    rng = np.random.default_rng(0)
    q, w = _self_warp(ref, rng, 1.2, 0.2)
    np.testing.assert_allclose(E.phase_truth(q, ref, "linear"), np.linspace(0, 1, len(q)))
    # exact: the query's true progress mapped through the reference's own exact phase
    traj = Trajectory("screwing", 0, 0, DT, q, w)
    ref_phase = np.linspace(0, 1, N) ** 1.5
    reference = Trajectory("screwing", 0, 9, DT, ref, ref_phase)
    exact = E.phase_truth(traj, reference, "exact")
    np.testing.assert_allclose(ref_phase[np.round(exact * (N - 1)).astype(int)], w, atol=0.02)
    np.testing.assert_allclose(E.phase_truth(traj, ref, "exact"), w)  # reference without a phase: as is
    with pytest.raises(ValueError, match="no exact phase"):
        E.phase_truth(q, ref, "exact")
    with pytest.raises(ValueError, match="truth: expected one of"):
        E.phase_truth(q, ref, "oracle")
    # soft-DTW of the reference with itself is (close to) the diagonal; of a warp, close to the warp
    np.testing.assert_allclose(E.phase_truth(ref, ref, "soft-dtw", gamma=0.01), np.linspace(0, 1, N), atol=0.02)
    soft = E.phase_truth(q, ref, "soft-dtw", gamma=0.01)
    assert np.mean((soft - w) ** 2) < 1e-3


def _dataset(rng):
    ref = _reference()
    splits = {"reference": [Trajectory("rail_placing", 99, 0, DT, ref, np.linspace(0, 1, N))]}
    params = {"train": [(0.9, 0.2), (1.1, -0.2), (1.2, 0.25)], "validation": [(0.85, -0.1)],
              "test": [(0.8, 0.25), (1.25, -0.25), (1.0, 0.28)]}
    for split, ws in params.items():
        splits[split] = []
        for k, (r, a) in enumerate(ws):
            q, w = _self_warp(ref, rng, r, a)
            splits[split].append(Trajectory("rail_placing", k % 2, k, DT, q, (w - w[0]) / (w[-1] - w[0])))
    return Dataset({"rail_placing": splits})


def test_evaluation_helpers_are_deterministic_and_complete():
    ds = _dataset(np.random.default_rng(3))
    recs = E.evaluate_phase("os-dtw-eu", ds, "rail_placing", params={"gamma": 0.01})
    assert len(recs) == 3 and {"q1", "q2", "q3", "q4", "overall", "trajectory", "subject"} <= set(recs[0])
    assert recs == E.evaluate_phase("os-dtw-eu", ds, "rail_placing", params={"gamma": 0.01})
    nominal = E.mean_phase_mse(E.evaluate_phase("nominal", ds, "rail_placing"))
    assert E.mean_phase_mse(recs)["overall"] <= 0.2 * nominal["overall"]
    soft = E.evaluate_phase("os-dtw-eu", ds, "rail_placing", truth="soft-dtw", params={"gamma": 0.01})
    assert soft[0]["truth"] == "soft-dtw" and E.mean_phase_mse(soft)["overall"] <= 0.2 * nominal["overall"]
    table = E.evaluate_completion("os-dtw-eu", ds, "rail_placing", params={"gamma": 0.01})
    assert set(table["rows"]) == set(E.METHODS)
    for row in table["rows"].values():
        assert set(row) == {"q1", "q2", "q3", "q4", "overall"} and all(np.isfinite(v) for v in row.values())
    assert table["t_bar"] == pytest.approx(np.mean([t.duration for t in
                                                    [ds.reference("rail_placing"), *ds.split("rail_placing", "training")]]))
    assert table == E.evaluate_completion("os-dtw-eu", ds, "rail_placing", params={"gamma": 0.01})
    # with good phases, nominal beats time-only late in the action
    assert table["rows"]["nominal"]["q4"] < table["rows"]["time-only"]["q4"]
