"""The kernels' own exponential and logarithm (``_kernels.exp_neg``, ``log_small``, the online row's
logarithm in ``_log_row``) over their whole input ranges, compiled as the kernels use them, against NumPy:
the bounds their docstrings state (``scripts/fit_kernel_polynomials.py`` fits them)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from pace_twin.dtw import _kernels

#: the bounds the docstrings state: the fits' own (exp 3.0e-16, log 1.9e-16) plus the evaluation's
#: rounding (measured 5.0e-16 and 6.6e-16 against NumPy, whose reference is itself within an ulp)
EXP_BOUND = 6e-16
LOG_BOUND = 8e-16


@njit(fastmath={"contract", "arcp"})  # as the kernels use them; not cached: a cache would not see an edit of _kernels
def _exps(z):
    out = np.empty(z.shape[0])
    for i in range(z.shape[0]):
        out[i] = _kernels.exp_neg(z[i])
    return out


@njit(fastmath={"contract", "arcp"})  # as the kernels use them; not cached: a cache would not see an edit of _kernels
def _logs_small(y):
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        out[i] = _kernels.log_small(y[i])
    return out


def _rel(got, want):
    return float(np.max(np.abs(got - want) / np.abs(want)))


def _dense(lo, hi, rng, k=2_000_001):
    """A dense grid of [lo, hi], random points and the reduction's break points ± an ulp."""
    return np.concatenate([np.linspace(lo, hi, k), rng.uniform(lo, hi, 500_000)])


def test_exp_neg_over_its_range():
    rng = np.random.default_rng(0)
    z = _dense(0.0, _kernels.EXP_CLAMP, rng)
    breaks = (np.arange(88) + 0.5) * np.log(2.0)  # where the reduction's k steps
    z = np.concatenate([z, breaks, np.nextafter(breaks, 0), np.nextafter(breaks, 99), [0.0, 5e-324, 1e-300, 1e-8]])
    z = z[z <= _kernels.EXP_CLAMP]
    assert _rel(_exps(z), np.exp(-z)) <= EXP_BOUND
    # near 0 the error vanishes like z**2 (the first two coefficients are exact): no bias for factors ~ 1
    small = np.geomspace(1e-12, 1e-3, 10_001)
    assert _rel(_exps(small), np.exp(-small)) <= 1.2e-16
    assert _exps(np.array([0.0]))[0] == 1.0


def test_exp_neg_clamps_above_its_range():
    z = np.array([60.0, np.nextafter(60.0, 99), 61.0, 1e9, 1e300, np.inf])
    np.testing.assert_array_equal(_exps(z), np.full(z.shape, _exps(np.array([60.0]))[0]))
    assert _exps(np.array([60.0]))[0] == pytest.approx(np.exp(-60.0), rel=EXP_BOUND)


def test_log_small_over_its_range():
    rng = np.random.default_rng(1)
    y = _dense(1.0, np.nextafter(4.0, 0), rng)
    y = np.concatenate([y, [np.sqrt(2), np.nextafter(np.sqrt(2), 9), 2.0, np.nextafter(2.0, 0), 2 * np.sqrt(2)]])
    want = np.log(y)
    ok = want > 0
    assert _rel(_logs_small(y[ok]), want[ok]) <= LOG_BOUND
    assert _logs_small(np.array([1.0]))[0] == 0.0


@pytest.mark.parametrize("top", [2.0, 2.0 * 4000, 2.0 ** 40])
def test_online_row_log_over_its_range(top):
    """``_log_row`` with cum = mins = 0 and gamma = -1 gives log(acc) for acc in [1, 2 n] (n up to any
    reference length); relative error to the same bound, acc = 1 exactly 0."""
    rng = np.random.default_rng(2)
    acc = np.concatenate([np.geomspace(1.0, top, 1_000_001), rng.uniform(1.0, top, 200_000),
                          2.0 ** np.arange(int(np.log2(top)) + 1) * np.sqrt(2)])
    acc = acc[(acc >= 1.0) & (acc <= top)]
    n = acc.shape[0]
    zeros, row = np.zeros(n), np.empty(n)
    _kernels._log_row(acc, zeros, zeros, row, -1.0)
    want = np.log(acc)
    ok = acc > 1.0
    assert _rel(row[ok], want[ok]) <= LOG_BOUND
    assert np.all(row[~ok] == 0.0)


def test_the_fit_script_gives_the_kernels_coefficients():
    """``scripts/fit_kernel_polynomials.py`` (the kernels' defaults) reproduces the committed coefficients
    (to 1e-6 relative: the exchange's last bits may depend on the linear-algebra library)."""
    path = Path(__file__).resolve().parents[1] / "scripts" / "fit_kernel_polynomials.py"
    spec = importlib.util.spec_from_file_location("fit_kernel_polynomials", path)
    fit = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fit)
    exp_coef, exp_err = fit.fit_exp(10)
    log_coef, log_err = fit.fit_log(6)
    np.testing.assert_allclose(exp_coef, _kernels._EXP_C, rtol=1e-6)
    np.testing.assert_allclose(log_coef, _kernels._LOG_C, rtol=1e-6)
    assert exp_err < 3.1e-16 and log_err < 2e-16


def test_a_numba_without_the_private_no_runtime_option_compiles_with_its_runtime(monkeypatch):
    """``online_update`` asks numba for ``_nrt=False``; a numba that rejects the option must still compile it."""
    seen = []

    def njit_without_nrt(*args, **options):
        seen.append("_nrt" in options)
        if "_nrt" in options:
            raise KeyError("Unrecognized options: {'_nrt'}. Known options are dict_keys([...])")
        return njit(*args, **options)

    monkeypatch.setattr(_kernels, "njit", njit_without_nrt)

    def twice(x):
        return 2 * x

    compiled = _kernels._without_runtime("int64(int64)")(twice)
    assert compiled(21) == 42
    assert seen == [True, False]


def test_the_no_runtime_wrapper_keeps_other_key_errors(monkeypatch):
    def broken(_signature, **_options):
        def apply(_func):
            raise KeyError("something else")
        return apply

    monkeypatch.setattr(_kernels, "njit", broken)
    with pytest.raises(KeyError, match="something else"):
        _kernels._without_runtime("int64(int64)")(lambda x: x)
