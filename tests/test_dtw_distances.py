"""Distances: the sliding windowed Pearson against the direct formula, invariances, bad input."""

import numpy as np
import pytest
from numba import njit

from pace_twin.dtw import (
    OnlineOSDTW,
    WindowedPearson,
    _kernels,
    distance_matrix,
    distance_row,
    open_end_phases,
    pair_distance,
)
from pace_twin.dtw.distances import reference_pack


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


@pytest.mark.parametrize("w", [2, 3, 4, 5, 20])
def test_every_diagonal_restarts_exactly_within_w_steps(w):
    """A perturbation of every sliding co-moment is gone, bit for bit, w steps later and not before (n >= 2 w):
    each diagonal of the window grid is recomputed exactly (or restarts from 0 at column 0) at least once
    every w steps, so no rounding outlives w - 1 slide steps, however long the stream. Windows of at most
    ``WP_DIRECT_MAX`` samples slide nothing: gone the next step. Every residue of the step at which the
    perturbation lands; references shorter than the window and longer."""
    life = 1 if w <= _kernels.WP_DIRECT_MAX else w
    rng = np.random.default_rng(w)
    for n in (7, 37, 60):
        ref = np.cumsum(rng.normal(scale=0.05, size=(n, 3)), axis=0)
        query = np.cumsum(rng.normal(scale=0.05, size=(3 * w + 1, 3)), axis=0)
        pack, code, _ = reference_pack(ref, WindowedPearson(w))
        for i0 in range(w, 2 * w):
            clean, dirty = _kernels._new_state(3, n, code, w), _kernels._new_state(3, n, code, w)
            a, b = np.empty(n), np.empty(n)
            for i in range(i0 + life + 1):
                _kernels.distance_step(query[i], i, pack, code, w, *clean, a)
                _kernels.distance_step(query[i], i, pack, code, w, *dirty, b)
                if i == i0:  # the co-moments the next step slides
                    dirty[2][i % 2] += rng.normal(size=(3, n))
                elif i == i0 + life - 1 and life > 1 and n >= 2 * w:
                    assert not np.array_equal(b, a), (n, i0)
            np.testing.assert_array_equal(b, a, err_msg=f"n {n} perturbed at step {i0}")


@njit(error_model="numpy")
def _worst_wp_error(query, ref, pack, w, stride):
    """max |streamed distance - direct formula| over the steps i = 0 (mod stride) and the last 2 w steps."""
    m, d = query.shape
    n = ref.shape[0]
    hist, qstat, comom = _kernels._new_state(d, n, _kernels.WINDOWED_PEARSON, w)
    dist = np.empty(n)
    window = np.empty((w, d))
    worst = 0.0
    for i in range(m):
        _kernels.distance_step(query[i], i, pack, _kernels.WINDOWED_PEARSON, w, hist, qstat, comom, dist)
        if i % stride == 0 or i >= m - 2 * w:
            for t in range(w):
                window[t] = query[max(i - w + 1 + t, 0)]
            worst = max(worst, np.abs(dist - _kernels.wp_direct_row(window, ref, w)).max())
    return worst


def long_streams(n, m, seed):
    """(reference (n, 3), [random walk, warped copy, stationary hand] (m, 3) each), as benchmarks/dtw_speed.py
    builds them: the copy follows the reference at twice its speed on a warped time axis, over and over."""
    rng = np.random.default_rng(seed)
    ref = np.cumsum(rng.normal(scale=0.05, size=(n, 3)), axis=0)
    walk = np.cumsum(rng.normal(scale=0.05, size=(m, 3)), axis=0)
    cycle = max(2, n // 2)
    idx = ((np.arange(m) % cycle) / (cycle - 1)) ** 1.4 * (n - 1)
    copy = np.stack([np.interp(idx, np.arange(n), ref[:, k]) for k in range(3)], axis=1)
    copy += 0.003 * rng.normal(size=copy.shape)
    still = ref[n // 3] + 0.002 * rng.normal(size=(m, 3))
    return ref, [walk, copy, still]


#: max |streamed - direct| over these 20 000-sample streams (n = 400; distances lie in [0, 6]). Windows of at
#: most ``WP_DIRECT_MAX`` (3) samples compute every co-moment directly: 1.8e-15 measured (w = 2 .. 12), bound
#: 1e-14, against the slide's 1.7e-8 / 1.7e-10 at w = 2 / 3 (benchmarks/RESULTS.md, "WP small windows: direct
#: co-moments"). Larger windows slide, with every diagonal restarted at least every w steps: about twice the
#: largest measured (2.2e-11, 4.5e-12, 1.1e-11, 4.0e-12, 9.9e-13 for w = 4, 5, 10, 20, 50), below what the
#: schedule that restarted only the diagonals j - i = 0 (mod w) gave (3.1e-11, 3.9e-11, 2.0e-11, 3.3e-12 for
#: w = 5 .. 50; "WP diagonal restarts"). The rest is the slide's conditioning, not drift: a co-moment of a
#: window whose spread shrinks a lot within w - 1 steps keeps the rounding of the larger one.
SLIDE_BOUND = {2: 1e-14, 3: 1e-14, 4: 5e-11, 5: 1e-11, 10: 2.5e-11, 20: 8e-12, 50: 2e-12}


@pytest.mark.parametrize("w", sorted(SLIDE_BOUND))
def test_streamed_windowed_pearson_over_20000_samples(w):
    """The streamed distances against the direct formula (``wp_direct_row``) over 20 000 samples of the
    three stream shapes, at every 7th step and the last 2 w (every residue of the restart schedule)."""
    ref, streams = long_streams(400, 20_000, seed=w)
    pack, _, _ = reference_pack(ref, WindowedPearson(w))
    for stream in streams:
        assert _worst_wp_error(stream, ref, pack, w, 7) <= SLIDE_BOUND[w]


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
