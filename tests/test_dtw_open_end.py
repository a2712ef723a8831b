"""Open-end (Soft-)DTW: brute force on prefixes, online == offline, batch, long streams, bad input."""

import numpy as np
import pytest
from dtw_reference import accumulated_cost

from pace_twin.dtw import (
    OnlineOSDTW,
    WindowedPearson,
    batch_open_end_phases,
    distance_matrix,
    distance_row,
    open_end_phases,
)

METRICS = ["euclidean", "sqeuclidean", WindowedPearson(4)]


def _brute_force_argmin(dm, gamma):
    """Algorithm 1 from scratch on one prefix (no rebasing): argmin of the last row of R."""
    return int(np.argmin(accumulated_cost(dm, gamma)[-1, 1:]))


def _series(seed, m, n, d=3):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, n)
    ref = np.stack([np.sin(2 * np.pi * (k + 1) * t) for k in range(d)], axis=1)
    tq = np.clip(np.linspace(0, 1.1, m) ** 1.3, 0, 1)
    query = np.stack([np.sin(2 * np.pi * (k + 1) * tq) for k in range(d)], axis=1)
    return query + 0.05 * rng.normal(size=query.shape), ref


@pytest.mark.parametrize("gamma", [0.0, 0.05, 1.0])
@pytest.mark.parametrize("metric", METRICS, ids=str)
def test_open_end_argmin_equals_brute_force_on_every_prefix(gamma, metric):
    query, ref = _series(1, 22, 18)
    phases = open_end_phases(query, ref, gamma, metric)
    dm = np.array([distance_row(query[: i + 1], ref, metric) for i in range(len(query))])
    for i in range(len(query)):
        assert phases[i] * (len(ref) - 1) == _brute_force_argmin(dm[: i + 1], gamma)
    assert phases.shape == (22,) and phases.min() >= 0 and phases.max() <= 1


@pytest.mark.parametrize("gamma", [0.0, 0.3])
@pytest.mark.parametrize("metric", METRICS + [WindowedPearson(20)], ids=str)
def test_online_equals_open_end_phases(gamma, metric):
    query, ref = _series(2, 150, 60)
    expected = open_end_phases(query, ref, gamma, metric)
    est = OnlineOSDTW(ref, gamma, metric)
    got = np.array([est.update(s) for s in query])
    np.testing.assert_array_equal(got, expected)
    assert est.n_steps == 150 and est.phase == expected[-1]
    assert est.cost_row.shape == (60,) and est.cost_row.min() == 0.0
    est.reset()
    assert est.n_steps == 0
    np.testing.assert_array_equal(est.update_many(query[:70]), expected[:70])
    np.testing.assert_array_equal([est.update(s) for s in query[70:]], expected[70:])


@pytest.mark.parametrize("metric", ["euclidean", WindowedPearson(5)], ids=str)
def test_batch_equals_single_streams(metric):
    rng = np.random.default_rng(3)
    ref = np.cumsum(rng.normal(size=(50, 3)), axis=0)
    queries = [np.cumsum(rng.normal(size=(m, 3)), axis=0) for m in (1, 7, 80, 33, 120)]
    got = batch_open_end_phases(queries, ref, 0.2, metric)
    assert len(got) == len(queries)
    for q, g in zip(queries, got):
        np.testing.assert_array_equal(g, open_end_phases(q, ref, 0.2, metric))
    assert batch_open_end_phases([], ref, 0.2, metric) == []


def test_identical_query_tracks_the_reference():
    _, ref = _series(0, 10, 40)
    for metric in METRICS:
        phases = open_end_phases(ref, ref, 0.0, metric)
        np.testing.assert_allclose(phases[4:], np.linspace(0, 1, 40)[4:], atol=1 / 39 + 1e-12)


def test_stream_of_a_million_steps_stays_finite():
    rng = np.random.default_rng(4)
    ref = rng.normal(size=(8, 3))
    stream = rng.normal(size=(1_000_000, 3)) + np.array([0.0, 3.0, -1.0])
    for metric in ["euclidean", WindowedPearson(3)]:
        est = OnlineOSDTW(ref, 0.1, metric)
        phases = est.update_many(stream)
        row = est.cost_row
        assert np.isfinite(row).all() and row.min() == 0.0
        assert np.isfinite(phases).all() and phases.min() >= 0.0 and phases.max() <= 1.0
        assert 0.0 <= est.confidence <= 1.0


def test_confidence():
    query, ref = _series(5, 60, 50)
    sharp = OnlineOSDTW(ref, 0.001, "sqeuclidean")
    flat = OnlineOSDTW(ref, 0.001, "sqeuclidean", temperature=1e9)
    hard = OnlineOSDTW(ref, 0.0, WindowedPearson(5))
    assert sharp.confidence == 0.0 and hard.confidence == 0.0
    hard_conf, sharp_conf = [], []
    for s in query:
        for est in (sharp, flat, hard):
            est.update(s)
            assert 0.0 <= est.confidence <= 1.0
        hard_conf.append(hard.confidence)
        sharp_conf.append(sharp.confidence)
        assert flat.confidence < 0.01  # a huge temperature spreads it uniformly
    assert np.mean(sharp_conf) > 0.95  # softmax(-r / 0.001): the mass sits on one reference index
    # gamma = 0: the default temperature (mean distance of the step) gives an informative, unsaturated value
    assert 0.05 < np.mean(hard_conf) < 0.95


def _state(est):
    return (est.n_steps, est.phase, est.cost_row, est.distance_row, est.confidence)


@pytest.mark.parametrize("metric", ["euclidean", WindowedPearson(6)], ids=str)
def test_rejected_sample_leaves_state_unchanged(metric):
    query, ref = _series(6, 40, 30)
    est = OnlineOSDTW(ref, 0.2, metric)
    est.update_many(query[:20])
    before = _state(est)
    for bad in [np.array([np.nan, 0.0, 0.0]), np.array([0.0, np.inf, 0.0]), np.zeros(2), np.zeros((1, 3)),
                np.zeros(4), "abc"]:
        with pytest.raises(ValueError, match="sample"):
            est.update(bad)
    with pytest.raises(ValueError, match="samples"):
        est.update_many(np.vstack([query[20:25], [[np.nan, 0, 0]]]))
    after = _state(est)
    assert after[:2] == before[:2] and after[4] == before[4]
    np.testing.assert_array_equal(after[2], before[2])
    np.testing.assert_array_equal(after[3], before[3])
    # the hidden state (windows, co-moments) is untouched too: the stream continues exactly
    np.testing.assert_array_equal(est.update_many(query[20:]), open_end_phases(query, ref, 0.2, metric)[20:])


def test_open_end_bad_inputs():
    query, ref = _series(7, 10, 12)
    with pytest.raises(ValueError, match="reference: expected at least 2 samples"):
        open_end_phases(query, ref[:1], 0.1)
    with pytest.raises(ValueError, match="reference: expected at least 2 samples"):
        OnlineOSDTW(np.zeros((0, 3)), 0.1)
    with pytest.raises(ValueError, match="reference: expected finite"):
        OnlineOSDTW(np.where(ref > 0.5, np.nan, ref), 0.1)
    with pytest.raises(ValueError, match="query: expected dimension"):
        open_end_phases(query[:, :2], ref, 0.1)
    with pytest.raises(ValueError, match="query: expected finite"):
        open_end_phases(np.vstack([query, [[np.inf, 0, 0]]]), ref, 0.1)
    with pytest.raises(ValueError, match="gamma"):
        OnlineOSDTW(ref, -1.0)
    with pytest.raises(ValueError, match="gamma"):
        batch_open_end_phases([query], ref, None)
    with pytest.raises(ValueError, match="metric"):
        OnlineOSDTW(ref, 0.1, "pearson")
    with pytest.raises(ValueError, match="window"):
        OnlineOSDTW(ref, 0.1, WindowedPearson(1))
    with pytest.raises(ValueError, match=r"queries\[1\]: expected dimension"):
        batch_open_end_phases([query, query[:, :1]], ref, 0.1)
    with pytest.raises(ValueError, match="queries"):
        batch_open_end_phases(query, ref, 0.1)
    with pytest.raises(ValueError, match="temperature"):
        OnlineOSDTW(ref, 0.1, temperature=0.0)
    assert distance_matrix(query, ref).shape == (10, 12)
