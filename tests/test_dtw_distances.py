"""Distances: the sliding windowed Pearson against the direct formula, invariances, bad input."""

import numpy as np
import pytest

from pace_twin.dtw import OnlineOSDTW, WindowedPearson, distance_matrix, distance_row, open_end_phases, pair_distance


def _direct_wp(a_hist, b_hist, w):
    """Paper Eq. 1 straight from numpy.cov on the front-padded windows."""
    a = np.concatenate([np.repeat(a_hist[:1], max(0, w - len(a_hist)), axis=0), a_hist])[-w:]
    b = np.concatenate([np.repeat(b_hist[:1], max(0, w - len(b_hist)), axis=0), b_hist])[-w:]
    total = 0.0
    for k in range(a.shape[1]):
        c = np.cov(a[:, k], b[:, k])
        total += 1.0 - c[0, 1] / np.sqrt((c[0, 0] + 1e-12) * (c[1, 1] + 1e-12))
    return total


@pytest.mark.parametrize("w", [2, 5, 20])
def test_sliding_windowed_pearson_equals_direct_formula(w):
    rng = np.random.default_rng(w)
    x = np.cumsum(rng.normal(size=(60, 3)), axis=0) + 5.0
    y = np.cumsum(rng.normal(size=(45, 3)), axis=0) - 2.0
    wp = WindowedPearson(w)
    fast = distance_matrix(x, y, wp)
    direct = np.array([distance_row(x[: i + 1], y, wp) for i in range(len(x))])
    # the padding region (i < w - 1 or j < w - 1) and the rest
    np.testing.assert_allclose(fast[: w - 1], direct[: w - 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast[:, : w - 1], direct[:, : w - 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast[w - 1 :, w - 1 :], direct[w - 1 :, w - 1 :], rtol=0, atol=1e-9)
    for i, j in [(0, 0), (1, w + 3), (w + 2, 0), (w + 7, w + 11), (59, 44)]:
        assert fast[i, j] == pytest.approx(_direct_wp(x[: i + 1], y[: j + 1], w), abs=1e-9)
        assert pair_distance(x[: i + 1], y[: j + 1], wp) == pytest.approx(fast[i, j], abs=1e-9)


def test_sliding_windowed_pearson_after_1e5_streamed_steps():
    rng = np.random.default_rng(11)
    w = 7
    ref = np.cumsum(rng.normal(size=(40, 3)), axis=0)
    stream = np.cumsum(rng.normal(size=(100_000, 3)), axis=0)  # drifts to |x| ~ 300
    est = OnlineOSDTW(ref, 0.1, WindowedPearson(w))
    for chunk in np.split(stream, 4):
        est.update_many(chunk)
        end = est.n_steps
        direct = distance_row(stream[end - w : end], ref, WindowedPearson(w))
        np.testing.assert_allclose(est.distance_row, direct, rtol=0, atol=1e-9)
    assert est.n_steps == 100_000
    # and one more step by the per-sample path
    est.update(stream[-1] + 0.5)
    hist = np.vstack([stream[-w + 1 :], stream[-1] + 0.5])
    np.testing.assert_allclose(est.distance_row, distance_row(hist, ref, WindowedPearson(w)), atol=1e-9)


def test_windowed_pearson_is_offset_and_gain_invariant():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=(50, 3)), axis=0)
    y = np.cumsum(rng.normal(size=(40, 3)), axis=0)
    wp = WindowedPearson(6)
    d0 = distance_matrix(x, y, wp)
    offset = np.array([100.0, -3.0, 0.7])
    np.testing.assert_allclose(distance_matrix(x + offset, y, wp), d0, atol=1e-9)
    np.testing.assert_allclose(distance_matrix(x, y - offset, wp), d0, atol=1e-9)
    np.testing.assert_allclose(distance_matrix(3.5 * x, y, wp), d0, atol=1e-9)
    np.testing.assert_allclose(distance_matrix(x, 0.2 * y + 1.0, wp), d0, atol=1e-9)
    np.testing.assert_array_equal(
        open_end_phases(2.0 * x + offset, y, 0.1, wp), open_end_phases(x, y, 0.1, wp)
    )
    # the Euclidean distance is not: a sanity check that the test can fail
    assert not np.allclose(distance_matrix(x + offset, y), distance_matrix(x, y))


def test_windowed_pearson_range_and_identity():
    rng = np.random.default_rng(4)
    x = rng.normal(size=(30, 2))
    wp = WindowedPearson(5)
    d = distance_matrix(x, x, wp)
    assert (d >= -1e-12).all() and (d <= 4 + 1e-12).all()
    np.testing.assert_allclose(np.diag(d)[4:], 0.0, atol=1e-9)  # identical windows (up to the 1e-12)
    np.testing.assert_allclose(distance_matrix(x, -x, wp)[np.arange(4, 30), np.arange(4, 30)], 4.0, atol=1e-9)


def test_euclidean_distances():
    rng = np.random.default_rng(5)
    x, y = rng.normal(size=(7, 3)), rng.normal(size=(9, 3))
    sq = ((x[:, None, :] - y[None, :, :]) ** 2).sum(-1)
    np.testing.assert_allclose(distance_matrix(x, y, "sqeuclidean"), sq, rtol=1e-12)
    np.testing.assert_allclose(distance_matrix(x, y, "euclidean"), np.sqrt(sq), rtol=1e-12)
    np.testing.assert_allclose(distance_row(x[3], y, "euclidean"), np.sqrt(sq[3]), rtol=1e-12)
    np.testing.assert_allclose(distance_row(x[:4], y, "sqeuclidean"), sq[3], rtol=1e-12)
    assert pair_distance(x[1], y[2], "euclidean") == pytest.approx(np.sqrt(sq[1, 2]), rel=1e-12)
    assert pair_distance(x[1], y[2], "sqeuclidean") == pytest.approx(sq[1, 2], rel=1e-12)


def test_distance_bad_inputs():
    x = np.zeros((5, 3))
    for bad in [1, 0, -3, 2.5, True, "5", None]:
        with pytest.raises(ValueError, match="window"):
            WindowedPearson(bad)
    with pytest.raises(ValueError, match="metric"):
        distance_matrix(x, x, "manhattan")
    with pytest.raises(ValueError, match="metric"):
        distance_matrix(x, x, 5)
    with pytest.raises(ValueError, match="y: expected dimension"):
        distance_matrix(x, np.zeros((5, 2)))
    with pytest.raises(ValueError, match="x: expected finite"):
        distance_matrix(np.full((5, 3), np.inf), x)
    with pytest.raises(ValueError, match="reference: expected at least 1 samples"):
        distance_row(x[0], np.zeros((0, 3)))
    with pytest.raises(ValueError, match="a, b"):
        pair_distance(np.zeros(3), np.zeros((2, 3)), "euclidean")
    with pytest.raises(ValueError, match="b: expected dimension"):
        pair_distance(np.zeros(3), np.zeros(2), "euclidean")
