"""DTW numerics at the extremes of float64 and float32: state stays finite, oversized samples are refused.

Reproduction (issue 17, item 2): after 20 normal samples, ``update([1.35e154, 0, 0])`` squared to inf
and made every DTW estimator's cost row NaN for good.
"""

import numpy as np
import pytest

from pace_twin.dtw import MAX_ABS, OnlineOSDTW, WindowedPearson, open_end_phases, soft_dtw, soft_dtw_alignment
from pace_twin.estimators import make

F64, F32 = np.finfo(np.float64), np.finfo(np.float32)
#: Finite values a stream may carry: those beyond MAX_ABS (1e100) are refused, the others accepted.
REFUSED = [F64.max, -F64.max, 1.35e154, -1.35e154, 1.0000001e100]
ACCEPTED = [MAX_ABS, -MAX_ABS, float(F32.max), -float(F32.max), float(F32.tiny), float(F32.smallest_subnormal),
            F64.tiny, F64.smallest_subnormal, -F64.smallest_subnormal, 0.0]


def _series(seed, m, n, d=3):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, n)
    ref = np.stack([np.sin(2 * np.pi * (k + 1) * t) for k in range(d)], axis=1)
    query = ref[np.minimum(np.arange(m) * n // m, n - 1)] + 0.05 * rng.normal(size=(m, d))
    return query, ref


def _finite_state(est):
    assert np.isfinite(est.cost_row).all() and est.cost_row.min() == 0.0
    assert np.isfinite(est.distance_row).all()
    assert 0.0 <= est.phase <= 1.0 and 0.0 <= est.confidence <= 1.0


@pytest.mark.parametrize("gamma", [0.0, 1e-3, 1.0])
@pytest.mark.parametrize("metric", ["euclidean", "sqeuclidean", WindowedPearson(4)], ids=str)
def test_extreme_samples_keep_the_state_finite(gamma, metric):
    query, ref = _series(1, 60, 30)
    est = OnlineOSDTW(ref, gamma, metric)
    est.update_many(query[:20])
    for value in REFUSED:
        before = (est.n_steps, est.cost_row, est.distance_row)
        for pos in range(3):
            bad = np.zeros(3)
            bad[pos] = value
            with pytest.raises(ValueError, match=r"sample: expected \|values\| <= 1e\+100"):
                est.update(bad)
            with pytest.raises(ValueError, match=r"samples: expected \|values\| <= 1e\+100.*row 1"):
                est.update_many(np.vstack([query[20], bad]))
        assert est.n_steps == before[0]
        np.testing.assert_array_equal(est.cost_row, before[1])
        np.testing.assert_array_equal(est.distance_row, before[2])
    # the refused samples changed nothing: the stream continues as if they had never come
    np.testing.assert_array_equal(est.update_many(query[20:30]), open_end_phases(query[:30], ref, gamma, metric)[20:])
    for value in ACCEPTED:
        for pos in range(3):
            x = np.zeros(3)
            x[pos] = value
            assert 0.0 <= est.update(x) <= 1.0
            _finite_state(est)
        est.update_many(np.full((3, 3), value))
        _finite_state(est)
    phases = est.update_many(query[30:])  # and the estimator recovers on normal samples
    _finite_state(est)
    assert np.isfinite(phases).all()


def test_float32_input_at_its_extremes():
    query, ref = _series(2, 30, 20)
    est = OnlineOSDTW(ref.astype(np.float32), 0.1, "euclidean")
    est.update_many(query[:20].astype(np.float32))
    for value in (F32.max, -F32.max, F32.tiny, F32.smallest_subnormal):
        est.update(np.full(3, value, dtype=np.float32))
        _finite_state(est)


def test_offline_values_stay_finite_and_references_are_bounded():
    query, ref = _series(3, 40, 30)
    big = query.copy()
    big[5] = MAX_ABS
    for gamma in (0.0, 0.1):
        assert np.isfinite(soft_dtw(big, ref, gamma))
        e, value = soft_dtw_alignment(big, ref, gamma)
        assert np.isfinite(value) and np.isfinite(e).all()
    big[5] = 1.35e154
    with pytest.raises(ValueError, match=r"x: expected \|values\| <= 1e\+100.*row 5"):
        soft_dtw(big, ref, 0.1)
    with pytest.raises(ValueError, match=r"reference: expected \|values\| <= 1e\+100"):
        OnlineOSDTW(big, 0.1)


@pytest.mark.parametrize("name", ["oe-dtw-eu", "oe-dtw-wp", "os-dtw-eu", "os-dtw-wp", "os-dtw-multi"])
def test_estimators_refuse_the_huge_sample_and_carry_on(name):
    rng = np.random.default_rng(4)
    query, ref = _series(5, 60, 40)
    training = [_series(6 + k, 40 + 5 * k, 40)[0] + 0.01 * rng.normal(size=(40 + 5 * k, 3)) for k in range(4)]
    est = make(name, action="rail_placing")
    est.prepare(ref, training, 0.1)
    est.start()
    clean = [est.update(x) for x in query]
    est.start()
    got = [est.update(x) for x in query[:20]]
    conf = est.confidence
    with pytest.raises(ValueError, match=r"1e\+100"):
        est.update([1.35e154, 0.0, 0.0])
    assert est.confidence == conf
    got += [est.update(x) for x in query[20:]]
    assert got == clean
    for value in ACCEPTED:
        assert 0.0 <= est.update([value, -value, value]) <= 1.0
        assert 0.0 <= est.confidence <= 1.0


def test_any_vector_layout_gives_the_same_phases():
    query, ref = _series(7, 30, 20)
    est = OnlineOSDTW(ref, 0.1, "euclidean")
    want = open_end_phases(query, ref, 0.1, "euclidean")
    fortran = np.asfortranarray(query)
    got = []
    for i, x in enumerate(query):
        ro = x.copy()
        ro.setflags(write=False)
        sample = [x.tolist(), ro, fortran[i], x.astype(np.float32), np.repeat(x, 2)[::2]][i % 5]
        got.append(est.update(sample))
    np.testing.assert_array_equal(got, want)
