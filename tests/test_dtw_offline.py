"""Offline Soft-DTW value and alignment against tslearn and dtaidistance (issue 2, section 3)."""

import numpy as np
import pytest
from dtw_reference import accumulated_cost

from pace_twin.dtw import WindowedPearson, alignment_phase, distance_matrix, soft_dtw, soft_dtw_alignment

dtw_ndim = pytest.importorskip("dtaidistance.dtw_ndim")


@pytest.fixture(scope="module")
def tslearn_metrics():
    """tslearn, imported by the tests that use it (it imports torch: 1.7 s in every worker at collection)."""
    return pytest.importorskip("tslearn.metrics")



GAMMAS = [0.01, 0.1, 1.0, 10.0]


def _pair(seed, m=23, n=31, d=3):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(m, d)), rng.normal(size=(n, d))


@pytest.mark.parametrize("gamma", GAMMAS)
@pytest.mark.parametrize("seed", [0, 1])
def test_soft_dtw_matches_tslearn(gamma, seed, tslearn_metrics):
    x, y = _pair(seed)
    assert soft_dtw(x, y, gamma) == pytest.approx(tslearn_metrics.soft_dtw(x, y, gamma=gamma), rel=1e-9)
    assert soft_dtw(y, x, gamma) == pytest.approx(tslearn_metrics.soft_dtw(y, x, gamma=gamma), rel=1e-9)


@pytest.mark.parametrize("gamma", GAMMAS)
def test_soft_dtw_alignment_matches_tslearn(gamma, tslearn_metrics):
    x, y = _pair(2, m=17, n=26, d=2)
    e, value = soft_dtw_alignment(x, y, gamma)
    a_ref, v_ref = tslearn_metrics.soft_dtw_alignment(x, y, gamma=gamma)
    assert e.shape == (17, 26)
    assert value == pytest.approx(v_ref, rel=1e-9)
    np.testing.assert_allclose(e, a_ref, rtol=1e-9, atol=1e-11)
    assert value == pytest.approx(soft_dtw(x, y, gamma), rel=1e-12)


def test_alignment_is_the_gradient_of_the_value():
    # E = dR/dD: perturbing one distance changes the value by E[i, j] * eps (any metric: D is what matters)
    x, y = _pair(3, m=9, n=12)
    wp = WindowedPearson(4)
    e, _ = soft_dtw_alignment(x, y, 0.5, wp)
    d = distance_matrix(x, y, wp)
    i, j, eps = 4, 7, 1e-6
    up = np.array(d)
    up[i, j] += eps

    def value_of(dm):
        return accumulated_cost(dm, 0.5)[-1, -1]

    grad = (value_of(up) - value_of(d)) / eps
    assert grad == pytest.approx(e[i, j], rel=1e-4, abs=1e-8)




@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hard_dtw_matches_dtaidistance(seed):
    x, y = _pair(seed, m=40, n=28)
    # dtaidistance returns the square root of the summed squared Euclidean costs
    assert soft_dtw(x, y, 0.0) == pytest.approx(dtw_ndim.distance(x, y) ** 2, rel=1e-9)
    e, value = soft_dtw_alignment(x, y, 0.0)
    assert value == pytest.approx(dtw_ndim.distance(x, y) ** 2, rel=1e-9)
    path = dtw_ndim.warping_path(x, y)
    expected = np.zeros_like(e)
    for i, j in path:
        expected[i, j] = 1.0
    np.testing.assert_array_equal(e, expected)
    assert value == pytest.approx(float((distance_matrix(x, y) * e).sum()), rel=1e-12)


def test_euclidean_metric_value_is_the_path_sum():
    x, y = _pair(4, m=15, n=19)
    e, value = soft_dtw_alignment(x, y, 0.0, "euclidean")
    assert value == pytest.approx(float((distance_matrix(x, y, "euclidean") * e).sum()), rel=1e-12)
    assert soft_dtw(x, y, 0.0, "euclidean") == pytest.approx(value, rel=1e-12)


def test_alignment_phase_of_identical_series_is_linear():
    rng = np.random.default_rng(5)
    x = np.cumsum(rng.normal(size=(30, 3)), axis=0)
    e, value = soft_dtw_alignment(x, x, 0.0)
    assert value == 0.0
    np.testing.assert_allclose(alignment_phase(e), np.linspace(0, 1, 30), atol=1e-12)
    # soft alignment with a small gamma stays close to the diagonal
    es, _ = soft_dtw_alignment(x, x, 0.01)
    np.testing.assert_allclose(alignment_phase(es), np.linspace(0, 1, 30), atol=1e-3)


def test_alignment_phase_of_a_stretched_query():
    # the query dwells twice as long on every reference sample: phase = floor(i / 2) / (n - 1)
    ref = np.arange(10.0)[:, None] ** 2
    query = np.repeat(ref, 2, axis=0)
    e, _ = soft_dtw_alignment(query, ref, 0.0)
    np.testing.assert_allclose(alignment_phase(e), np.repeat(np.arange(10) / 9, 2))


def test_boundaries_give_finite_values():
    # single-sample series (all boundaries) give a finite value, never NaN
    assert soft_dtw(np.ones((1, 2)), np.zeros((1, 2)), 5.0) == pytest.approx(2.0)
    e, v = soft_dtw_alignment(np.ones((1, 2)), np.zeros((3, 2)), 5.0)
    assert np.isfinite(e).all() and np.isfinite(v)


def test_offline_bad_inputs():
    x, y = _pair(6)
    with pytest.raises(ValueError, match="gamma"):
        soft_dtw(x, y, -0.1)
    with pytest.raises(ValueError, match="gamma"):
        soft_dtw(x, y, float("nan"))
    with pytest.raises(ValueError, match="gamma"):
        soft_dtw_alignment(x, y, "1")
    with pytest.raises(ValueError, match="metric"):
        soft_dtw(x, y, 1.0, "cosine")
    with pytest.raises(ValueError, match="y: expected dimension"):
        soft_dtw(x, y[:, :2], 1.0)
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="x: expected finite"):
        soft_dtw(bad, y, 1.0)
    # one reduction checks NaN, inf and magnitude; each still gets its own message, for x and y alike
    for value, message in ((np.inf, "expected finite values"), (-np.inf, "expected finite values"),
                           (np.nan, "expected finite values"), (-2e100, r"expected \|values\| <= 1e\+100 .* row 3 is")):
        bad = x.copy()
        bad[3, 1] = value
        for fn in (soft_dtw, soft_dtw_alignment):
            with pytest.raises(ValueError, match=f"^x: {message}"):
                fn(bad, y, 0.5)
            with pytest.raises(ValueError, match=f"^y: {message}"):
                fn(x, bad[:, ::-1].copy(), 0.5)
    with pytest.raises(ValueError, match="y: expected at least 1 samples"):
        soft_dtw_alignment(x, np.empty((0, 3)), 1.0)
    with pytest.raises(ValueError, match="E"):
        alignment_phase(np.ones((4, 1)))
    with pytest.raises(ValueError, match="E"):
        alignment_phase(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="E"):
        alignment_phase(-np.ones((4, 3)))
