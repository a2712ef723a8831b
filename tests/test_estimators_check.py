"""check_estimator: every built-in passes; deliberately broken estimators fail the right check."""

import numpy as np
import pytest

import pace_twin.estimators as E
from pace_twin.estimators.check import synthetic_streams

BUILTINS = ["nominal", "oe-dtw-eu", "oe-dtw-wp", "os-dtw-eu", "os-dtw-wp", "os-dtw-multi"]


@pytest.mark.parametrize("name", BUILTINS)
def test_builtins_pass(name):
    report = E.check_estimator(name)
    assert report.passed, str(report)
    assert report.update_s > 0 and report.update_many_s > 0
    assert "PASSED" in str(report) and "per-step cost" in str(report)


class Counter:
    """A correct minimal estimator (phase by sample count) to break in the subclasses below."""

    name = "counter"

    def prepare(self, reference, training, dt):
        self.n = len(reference)

    def start(self):
        self.i = 0

    def _check(self, sample):
        x = np.asarray(sample, dtype=float)
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            raise ValueError("sample: expected a finite (3,) vector")
        return x

    def update(self, sample):
        self._check(sample)
        self.i += 1
        return min(1.0, (self.i - 1) / (self.n - 1))


class OutOfRange(Counter):
    def update(self, sample):
        return 1.0 + super().update(sample)


class NoReset(Counter):
    def start(self):
        if not hasattr(self, "i"):
            self.i = 0


class AcceptsNaN(Counter):
    def _check(self, sample):
        return np.asarray(sample, dtype=float)


class StateChangesOnBadSample(Counter):
    def update(self, sample):
        self.i += 1
        self._check(sample)
        return min(1.0, (self.i - 1) / (self.n - 1))


class WrongError(Counter):
    def _check(self, sample):
        x = np.asarray(sample, dtype=float)
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            raise RuntimeError("bad sample")
        return x


class Nondeterministic(Counter):
    def start(self):
        super().start()
        self.rng = np.random.default_rng()

    def update(self, sample):
        return float(np.clip(super().update(sample) + self.rng.normal(0, 0.01), 0, 1))


class BadUpdateMany(Counter):
    def update_many(self, samples):
        return np.array([self.update(x) for x in samples]) * 0.5


class FailsOnLongStreams(Counter):
    def update(self, sample):
        tau = super().update(sample)
        if self.i > 2 * self.n:
            raise IndexError("ran past the reference")
        return tau


@pytest.mark.parametrize("cls, expected", [
    (OutOfRange, "expected a finite phase in [0, 1]"),
    (NoReset, "start() does not reset"),
    (AcceptsNaN, "NaN was accepted"),
    (StateChangesOnBadSample, "a bad sample altered the state"),
    (WrongError, "raised RuntimeError (expected ValueError)"),
    (Nondeterministic, "the same stream gave different outputs"),
    (BadUpdateMany, "update_many: outputs differ from looping update"),
    (FailsOnLongStreams, "long stream"),
])
def test_broken_estimators_fail(cls, expected):
    assert E.check_estimator(Counter()).passed  # the unbroken one passes
    report = E.check_estimator(cls(), raise_on_error=False)
    assert not report.passed
    assert any(expected in f for f in report.failures), report.failures
    with pytest.raises(E.EstimatorCheckError, match="FAILED"):
        E.check_estimator(cls())


def test_missing_methods_fail():
    class NoUpdate:
        def prepare(self, reference, training, dt):
            pass

        def start(self):
            pass

    report = E.check_estimator(NoUpdate(), raise_on_error=False)
    assert report.failures == ["interface: missing method(s) update"]


def test_base_class_rejects_bad_input_and_keeps_state():
    ref, train, a, _, _ = synthetic_streams(0)
    est = E.make("os-dtw-wp", gamma=0.5, window=5)
    with pytest.raises(RuntimeError, match="prepare"):
        est.start()
    with pytest.raises(ValueError, match=r"training\[0\]: expected 3 columns"):
        est.prepare(ref, [np.zeros((10, 2))], 0.1)
    with pytest.raises(ValueError, match="dt"):
        est.prepare(ref, train, 0.0)
    est.prepare(ref, train, 0.1)
    est.start()
    clean = est.update_many(a)
    est.start()
    first = est.update_many(a[:10])
    conf = est.confidence
    for bad in (np.array([np.nan, 0, 0]), np.zeros(4), [[1.0, 2.0, 3.0]], "x"):
        with pytest.raises(ValueError, match="sample"):
            est.update(bad)
    assert est.confidence == conf
    rest = [est.update(x) for x in a[10:]]
    np.testing.assert_array_equal(np.concatenate([first, rest]), clean)


def test_check_on_user_data():
    ref, train, *_ = synthetic_streams(3, n=40)
    report = E.check_estimator("os-dtw-eu", reference=ref, training=train)
    assert report.passed and report.n_reference == 40
