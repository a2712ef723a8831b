"""check_estimator: every built-in passes; deliberately broken estimators fail the right check."""

import re

import numpy as np
import pytest

import pace_twin.estimators as E
import pace_twin.estimators.check as C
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


class Many(Counter):
    """Counter with a correct update_many."""

    def update_many(self, samples):
        out = []
        for x in np.asarray(samples, dtype=float):
            self._check(x)
        for x in samples:
            out.append(self.update(x))
        return np.array(out)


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


@pytest.mark.parametrize("cls, check, expected", [
    (OutOfRange, C.check_outputs, "expected a finite phase in [0, 1]"),
    (NoReset, C.check_reset, "start() does not reset"),
    (AcceptsNaN, C.check_bad_samples, "NaN was accepted"),
    (WrongError, C.check_bad_samples, "raised RuntimeError (expected ValueError)"),
    (StateChangesOnBadSample, C.check_rejected_sample_keeps_state, "a bad sample altered the state"),
    (Nondeterministic, C.check_determinism, "the same stream gave different outputs"),
    (BadUpdateMany, C.check_update_many, "outputs differ from looping update"),
    (BadUpdateMany, C.check_update_many_rejects_bad_block, "a rejected block altered the state"),
    (FailsOnLongStreams, C.check_long_streams, "long stream"),
])
def test_each_check_alone_passes_the_sound_estimator_and_fails_the_broken_one(cls, check, expected):
    streams = C.check_streams()
    sound = Many() if "update_many" in check.__name__ else Counter()
    C.check_prepare(sound, streams)
    assert check(sound, streams) is not None
    broken = cls()
    assert C.check_interface(broken) == "interface: prepare, start, update"
    C.check_prepare(broken, streams)
    with pytest.raises(C.EstimatorCheckError, match=re.escape(expected)):
        check(broken, streams)


def test_a_check_that_crashes_is_marked_and_ends_the_dependent_checks():
    class Crashes(Counter):
        def update_many(self, samples):
            raise RuntimeError("boom")

    streams = C.check_streams()
    est = Crashes()
    C.check_prepare(est, streams)
    with pytest.raises(C.EstimatorCheckError, match="update_many raised") as info:
        C.check_update_many(est, streams)
    assert info.value.crashed
    report = E.check_estimator(Crashes(), raise_on_error=False)
    assert report.failed_checks == ["check_update_many"]
    assert "FAIL check_update_many: update_many raised RuntimeError('boom')" in str(report)
    assert [c.__name__ for c in C.CHECKS][:2] == ["check_interface", "check_prepare"]
