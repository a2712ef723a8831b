"""The online row kernels equal the frozen pre-issue-18 copy (tests/dtw_legacy.py) to 1e-12, on the three
stream shapes the speed benchmark uses: a random walk, a warped copy of the reference, a stationary hand;
the offline value equals the plain recursion (tests/dtw_reference.py) to 1e-12 on the same shapes. The
windowed Pearson's distances now restart every diagonal of the window grid (the frozen copy restarted only
j - i = 0 (mod w)): they are compared with the direct formula, and its rows and phases with the frozen
copy's (still within 1e-12 and identical on these streams)."""

import dtw_legacy
import numpy as np
import pytest
from dtw_reference import accumulated_cost

from pace_twin.dtw import (
    OnlineOSDTW,
    WindowedPearson,
    _kernels,
    batch_open_end_phases,
    open_end_phases,
    soft_dtw,
    soft_dtw_alignment,
)
from pace_twin.dtw.distances import _padded_window, reference_pack


def _walk(rng, m, d=3, scale=0.05):
    return np.cumsum(rng.normal(scale=scale, size=(m, d)), axis=0)


def stream_shapes(seed, n, m):
    """(name, reference (n, 3), query (m, 3)) for the three shapes."""
    rng = np.random.default_rng(seed)
    ref = _walk(rng, n)
    t = np.linspace(0.0, 1.0, m) ** 1.4 * min(1.0, 2.0 * m / n)  # twice the reference's speed, warped
    warped = np.stack([np.interp(t * (n - 1), np.arange(n), ref[:, k]) for k in range(3)], axis=1)
    warped += 0.003 * rng.normal(size=warped.shape)
    still = ref[n // 3] + 0.002 * rng.normal(size=(m, 3))
    return [("random-walk", ref, _walk(rng, m)), ("warped-copy", ref, warped), ("stationary", ref, still)]


SHAPES = ["random-walk", "warped-copy", "stationary"]
METRICS = ["euclidean", "sqeuclidean", WindowedPearson(3), WindowedPearson(20)]


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("gamma", [0.0, 0.01, 0.1, 1.0])
@pytest.mark.parametrize("metric", METRICS, ids=str)
def test_rows_and_phases_equal_the_previous_kernels(shape, gamma, metric):
    for n, m in [(37, 80), (400, 300)]:
        _, ref, query = next(s for s in stream_shapes(n + m, n, m) if s[0] == shape)
        pack, code, w = reference_pack(ref, metric)
        rows = np.empty((m, n))
        legacy = dtw_legacy.legacy_stream(query, pack, code, w, gamma, rows)
        est = OnlineOSDTW(ref, gamma, metric)
        for i, x in enumerate(query):
            phase = est.update(x)
            scale = max(1.0, float(np.abs(rows[i]).max()))
            np.testing.assert_allclose(est.cost_row, rows[i], rtol=1e-12, atol=1e-12 * scale, err_msg=f"step {i}")
            assert phase == legacy[i] / (n - 1), f"step {i}"
        expected = legacy / (n - 1)
        np.testing.assert_array_equal(open_end_phases(query, ref, gamma, metric), expected)
        est.reset()
        np.testing.assert_array_equal(est.update_many(query), expected)
        for got in batch_open_end_phases([query, query[: m // 2]], ref, gamma, metric):
            np.testing.assert_array_equal(got, expected[: got.shape[0]])


@pytest.mark.parametrize("gamma", [0.0, 0.1, 1.0])
def test_rows_equal_the_previous_kernels_at_chunk_edges(gamma):
    """Reference lengths around the row pipeline's chunks (``_kernels.ROW_CHUNK``) and odd lengths (the
    chains advance two cells per round): rows to 1e-12, phases exactly."""
    chunk = _kernels.ROW_CHUNK
    for n in [2, 3, chunk - 1, chunk, chunk + 1, chunk + 2, 2 * chunk, 2 * chunk + 1, 2 * chunk + 3]:
        for _, ref, query in stream_shapes(n, n, 40):
            pack, code, w = reference_pack(ref, "sqeuclidean")
            rows = np.empty((40, n))
            legacy = dtw_legacy.legacy_stream(query, pack, code, w, gamma, rows)
            est = OnlineOSDTW(ref, gamma)
            for i, x in enumerate(query):
                phase = est.update(x)
                scale = max(1.0, float(np.abs(rows[i]).max()))
                np.testing.assert_allclose(est.cost_row, rows[i], rtol=1e-12, atol=1e-12 * scale, err_msg=f"n {n}")
                assert phase == legacy[i] / (n - 1), f"n {n} step {i}"


def test_row_argmin_is_the_first_minimum_on_ties():
    """``dtw_row`` returns the first index of the row minimum (unique or tied), rebased or not."""
    rng = np.random.default_rng(5)
    work = np.empty(5 * 60)
    for _ in range(200):
        dist = rng.integers(-3, 4, size=60).astype(np.float64)  # integer partial sums: exact ties
        for rebase in (True, False):
            row = np.empty(60)
            j = _kernels.dtw_row(dist, row, True, 0.1, rebase, 0, work)
            cum = np.cumsum(dist)
            assert j == int(np.argmin(cum))
            np.testing.assert_array_equal(row, cum - cum.min() if rebase else cum)


def test_any_sample_type_takes_the_same_path():
    """A sample that is not a writeable C-contiguous float64 vector (a list, a strided view, a read-only
    array, integers) is converted first and gives the phases of the plain float64 stream; so does a block
    of such samples in ``update_many``."""
    _, ref, query = stream_shapes(3, 50, 60)[1]
    expected = OnlineOSDTW(ref, 0.1).update_many(query)
    strided = np.asfortranarray(query)  # its rows are strided views
    read_only = query.copy()
    read_only.flags.writeable = False
    for convert in (list, lambda x: x, lambda x: x.astype(np.float64, order="C")[::1]):
        est = OnlineOSDTW(ref, 0.1)
        got = [est.update(convert(x)) for x in strided]
        np.testing.assert_array_equal(got, expected)
    est = OnlineOSDTW(ref, 0.1)
    np.testing.assert_array_equal([est.update(x) for x in read_only], expected)
    for block in (read_only, strided, query.tolist()):
        np.testing.assert_array_equal(OnlineOSDTW(ref, 0.1).update_many(block), expected)
    whole = np.round(query * 100)
    est_int, est_float = OnlineOSDTW(ref * 100, 0.1), OnlineOSDTW(ref * 100, 0.1)
    np.testing.assert_array_equal([est_int.update(x.astype(np.int64)) for x in whole],
                                  [est_float.update(x) for x in whole])


@pytest.mark.parametrize("w", [2, 3, 5, 20, 50])
def test_windowed_pearson_distances_no_farther_from_the_direct_formula(w):
    """The streamed distances restart every diagonal of the window grid at least every w steps, the frozen
    kernels only those with j - i = 0 (mod w), so they are no longer bit-identical: on each stream, the
    largest distance from the direct formula (``wp_direct_row``) is at most the frozen kernels' (over all the
    streams of a window, and on each where either exceeds 1e-13: below it, on streams too short for the two
    schedules to part, both are at the rounding of the direct formula itself; distances lie in [0, 6]). The
    long-stream bounds are in ``tests/test_dtw_distances.py``. Every residue
    of the exact recompute (streams longer than 2 w), references shorter than the window, as long as it, one
    longer, multiples of it and not."""
    all_old = all_new = 0.0
    for n, m in [(7, 40), (20, 60), (21, 60), (60, 130), (401, 110)]:
        for name, ref, query in stream_shapes(w + n, n, m):
            pack, code, _ = reference_pack(ref, WindowedPearson(w))
            old_state = _kernels._new_state(3, n, code, w)
            new_state = _kernels._new_state(3, n, code, w)
            old, new = np.empty(n), np.empty(n)
            worst_old = worst_new = 0.0
            for i in range(m):
                dtw_legacy.distance_step(query[i], i, pack, code, w, *old_state, old)
                _kernels.distance_step(query[i], i, pack, code, w, *new_state, new)
                direct = _kernels.wp_direct_row(_padded_window(query[: i + 1], w), ref, w)
                worst_old = max(worst_old, float(np.abs(old - direct).max()))
                worst_new = max(worst_new, float(np.abs(new - direct).max()))
            assert worst_new <= max(worst_old, 1e-13), (name, n, worst_new, worst_old)
            all_old, all_new = max(all_old, worst_old), max(all_new, worst_new)
    assert all_new <= all_old


@pytest.mark.parametrize("metric", [_kernels.EUCLIDEAN, _kernels.SQEUCLIDEAN])
@pytest.mark.parametrize("d", [1, 2, 3, 4])
def test_euclidean_distances_are_bit_identical(metric, d):
    rng = np.random.default_rng(d)
    ref = rng.normal(size=(50, d)) * 10.0 ** rng.integers(-3, 4, size=(50, 1))
    pack = np.ascontiguousarray(ref.T)[None]
    empty = _kernels._new_state(d, 50, metric, 0)
    old, new = np.empty(50), np.empty(50)
    for i, x in enumerate(rng.normal(size=(30, d)) * 100.0):
        dtw_legacy.distance_step(x, i, pack, metric, 0, *empty, old)
        _kernels.distance_step(x, i, pack, metric, 0, *empty, new)
        np.testing.assert_array_equal(new, old)


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("scale", [1.0, 20.0])  # hand-sized steps (0.05) and steps of 1
def test_offline_value_equals_the_plain_recursion(shape, scale):
    """The offline sweep (vectorised soft minimum, two exponentials and one logarithm per cell) against the
    plain accumulated-cost recursion, to 1e-12, on the three stream shapes, gamma 0 to 1; the value
    returned by the alignment (the sweep that stores the predecessor weights) is the same number."""
    _, ref, query = next(s for s in stream_shapes(11, 37, 80) if s[0] == shape)
    x, y = query * scale, ref * scale
    dm = ((x[:, None, :] - y[None, :, :]) ** 2).sum(axis=-1)
    for gamma in [0.0, 0.01, 0.1, 1.0]:
        expected = accumulated_cost(dm, gamma)[-1, -1]
        value = soft_dtw(x, y, gamma)
        assert value == pytest.approx(expected, rel=1e-12, abs=1e-12), gamma
        assert soft_dtw_alignment(x, y, gamma)[1] == pytest.approx(value, rel=1e-12, abs=1e-12), gamma
