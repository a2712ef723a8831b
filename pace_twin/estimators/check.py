"""``check_estimator``: a conformance check for progress estimators (like Gymnasium's ``check_env``).

Run it on your own estimator before benchmarking it::

    from pace_twin.estimators import check_estimator
    report = check_estimator(MyEstimator(), raise_on_error=False)
    print(report)

It checks, on a synthetic reference and warped streams (or on data you pass): the interface exists;
outputs are finite floats in [0, 1]; the same stream gives the same outputs; ``start()`` really resets;
streams three times longer than the reference work; bad samples (NaN, inf, wrong length, not numbers)
raise ValueError and leave the state unchanged; ``update_many`` (if present) equals looping ``update``;
``confidence`` (if present) is None or in [0, 1]. It also measures the per-step cost.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["EstimatorCheckError", "CheckReport", "check_estimator", "synthetic_streams"]


class EstimatorCheckError(ValueError):
    """An estimator failed :func:`check_estimator`; the message lists every failed check."""


@dataclass
class CheckReport:
    """Outcome of :func:`check_estimator`.

    ``failures``: one message per failed check; ``passed_checks``: names of checks passed;
    ``update_s``: mean seconds per ``update`` call; ``update_many_s``: mean seconds per sample through
    ``update_many`` (None without it); ``n_reference``: reference length the cost was measured with.
    """

    estimator: str
    failures: list[str] = field(default_factory=list)
    passed_checks: list[str] = field(default_factory=list)
    update_s: float | None = None
    update_many_s: float | None = None
    n_reference: int = 0

    @property
    def passed(self) -> bool:
        return not self.failures

    def __str__(self) -> str:
        lines = [f"check_estimator({self.estimator}): {'PASSED' if self.passed else 'FAILED'}"]
        lines += [f"  ok   {c}" for c in self.passed_checks]
        lines += [f"  FAIL {f}" for f in self.failures]
        if self.update_s is not None:
            cost = f"  per-step cost (reference of {self.n_reference} samples): update {self.update_s * 1e6:.1f} us"
            if self.update_many_s is not None:
                cost += f", update_many {self.update_many_s * 1e6:.1f} us/sample"
            lines.append(cost)
        return "\n".join(lines)


def _warp(signal: np.ndarray, m: int, power: float) -> np.ndarray:
    """Resample ``signal`` (n, d) to m samples along the monotone warp s -> s**power."""
    n = signal.shape[0]
    s = np.linspace(0.0, 1.0, m) ** power * (n - 1)
    return np.stack([np.interp(s, np.arange(n), signal[:, k]) for k in range(signal.shape[1])], axis=1)


def synthetic_streams(seed: int = 0, n: int = 60, dim: int = 3):
    """A smooth reference (n, dim), 4 training streams and 2 test streams (warped, noisy), and a long one.

    Returns ``(reference, training, stream_a, stream_b, long_stream)``; ``long_stream`` is the reference
    slowed down three times then held still for n samples.
    """
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n)
    cols = [0.3 * np.sin(2 * np.pi * s), 0.2 * np.cos(3 * np.pi * s), 0.4 * s ** 2]
    reference = 0.5 + np.stack([cols[k % 3] * (1 + 0.1 * (k // 3)) for k in range(dim)], axis=1)

    def stream(m, power):
        return _warp(reference, m, power) + rng.normal(0.0, 0.005, (m, dim))

    training = [stream(int(n * f), p) for f, p in ((0.8, 1.2), (1.2, 0.85), (1.0, 1.1), (0.9, 0.9))]
    a = stream(int(n * 1.1), 1.15)
    b = stream(int(n * 0.85), 0.8)
    long = np.concatenate([_warp(reference, 3 * n, 1.0), np.repeat(reference[-1:], n, axis=0)])
    return reference, training, a, b, long


def _run(est, stream) -> list:
    est.start()
    return [est.update(x) for x in stream]


def _values_ok(outputs, what: str) -> str | None:
    for i, v in enumerate(outputs):
        try:
            f = float(v)
        except (TypeError, ValueError):
            return f"{what}: update returned {type(v).__name__} at step {i}, expected a float"
        if np.ndim(v) != 0:
            return f"{what}: update returned an array of shape {np.shape(v)} at step {i}, expected a float"
        if not np.isfinite(f) or f < 0.0 or f > 1.0:
            return f"{what}: update returned {f!r} at step {i}, expected a finite phase in [0, 1]"
    return None


def check_estimator(estimator, *, reference=None, training=None, dt: float = 0.1, seed: int = 0,
                    raise_on_error: bool = True) -> CheckReport:
    """Check that ``estimator`` (an instance, or a name for :func:`~pace_twin.estimators.make`) conforms.

    ``reference`` (n, d) and ``training`` [(m_k, d)] default to :func:`synthetic_streams` (n = 60, d = 3);
    the test streams are then warped copies of the reference. Returns a :class:`CheckReport`; with
    ``raise_on_error`` a failed check raises :class:`EstimatorCheckError` listing every failure.
    """
    if isinstance(estimator, str):
        from pace_twin.estimators.registry import make

        estimator = make(estimator)
    name = getattr(estimator, "name", type(estimator).__name__)
    report = CheckReport(estimator=str(name))
    fail = report.failures.append
    ok = report.passed_checks.append

    ref, train, a, b, long = synthetic_streams(seed)
    if reference is not None:
        ref = np.asarray(reference, dtype=np.float64)
        train = [np.asarray(t, dtype=np.float64) for t in (training or [])]
        a = _warp(ref, int(ref.shape[0] * 1.1), 1.15)
        b = _warp(ref, max(2, int(ref.shape[0] * 0.85)), 0.8)
        long = np.concatenate([_warp(ref, 3 * ref.shape[0], 1.0), np.repeat(ref[-1:], ref.shape[0], axis=0)])
    elif training is not None:
        train = [np.asarray(t, dtype=np.float64) for t in training]
    report.n_reference = int(ref.shape[0])
    dim = ref.shape[1]

    def finish() -> CheckReport:
        if raise_on_error and report.failures:
            raise EstimatorCheckError(str(report))
        return report

    missing = [m for m in ("prepare", "start", "update") if not callable(getattr(estimator, m, None))]
    if missing:
        fail(f"interface: missing method(s) {', '.join(missing)}")
        return finish()
    ok("interface: prepare, start, update")
    try:
        estimator.prepare(ref, train, dt)
    except Exception as exc:  # noqa: BLE001 - the checker reports whatever went wrong
        fail(f"prepare(reference {ref.shape}, {len(train)} training streams, dt={dt}) raised {exc!r}")
        return finish()
    ok("prepare")

    try:
        out_a = _run(estimator, a)
    except Exception as exc:  # noqa: BLE001
        fail(f"update on a valid stream raised {exc!r}")
        return finish()
    msg = _values_ok(out_a, "valid stream")
    if msg:
        fail(msg)
        out_a = None
    else:
        ok("outputs are finite floats in [0, 1]")
        out_a = np.array([float(v) for v in out_a])

    if out_a is not None:
        again = np.array([float(v) for v in _run(estimator, a)])
        if np.array_equal(again, out_a):
            ok("same stream gives same outputs")
        else:
            fail(f"determinism: the same stream gave different outputs (max difference "
                 f"{np.max(np.abs(again - out_a)):.3g})")
        _run(estimator, b)
        after_b = np.array([float(v) for v in _run(estimator, a)])
        if np.array_equal(after_b, out_a):
            ok("start() resets")
        else:
            fail(f"reset: after another stream and start(), the first stream gave different outputs (max "
                 f"difference {np.max(np.abs(after_b - out_a)):.3g}): start() does not reset all state")

    try:
        msg = _values_ok(_run(estimator, long), f"stream of {len(long)} samples ({len(long) / len(ref):.0f}x the reference)")
    except Exception as exc:  # noqa: BLE001
        msg = f"long stream ({len(long)} samples, {len(long) / len(ref):.0f}x the reference) raised {exc!r}"
    if msg:
        fail(msg)
    else:
        ok("streams longer than the reference")

    if hasattr(estimator, "confidence"):
        estimator.start()
        bad_conf = None
        try:
            for i, x in enumerate(a):
                estimator.update(x)
                c = estimator.confidence
                if c is not None and not (np.ndim(c) == 0 and np.isfinite(float(c)) and 0.0 <= float(c) <= 1.0):
                    bad_conf = f"confidence: {c!r} at step {i}, expected None or a float in [0, 1]"
                    break
        except Exception as exc:  # noqa: BLE001
            bad_conf = f"confidence: reading it raised {exc!r}"
        if bad_conf:
            fail(bad_conf)
        else:
            ok("confidence is None or in [0, 1]")

    bad_samples = {
        "NaN": np.full(dim, np.nan),
        "inf": np.full(dim, np.inf),
        f"length {dim + 1}": np.zeros(dim + 1),
        f"length {dim - 1 if dim > 1 else 2}": np.zeros(dim - 1 if dim > 1 else 2),
        "a string": "not a sample",
    }
    if out_a is not None:
        k = len(a) // 2
        estimator.start()
        got = [float(estimator.update(x)) for x in a[:k]]
        bad_found = []
        for label, sample in bad_samples.items():
            try:
                estimator.update(sample)
            except ValueError:
                continue
            except Exception as exc:  # noqa: BLE001
                bad_found.append(f"{label} raised {type(exc).__name__} (expected ValueError)")
                continue
            bad_found.append(f"{label} was accepted")
        got += [float(estimator.update(x)) for x in a[k:]]
        if bad_found:
            fail("bad samples: " + "; ".join(bad_found))
        else:
            ok("bad samples raise ValueError")
        if np.array_equal(np.array(got), out_a):
            ok("a rejected sample leaves the state unchanged")
        else:
            fail("state: after rejected samples the stream's outputs changed (a bad sample altered the state)")

    many = getattr(estimator, "update_many", None)
    if callable(many) and out_a is not None:
        try:
            estimator.start()
            whole = np.asarray(many(a), dtype=np.float64)
            estimator.start()
            chunks = np.concatenate([np.asarray(many(a[i:i + 7]), dtype=np.float64) for i in range(0, len(a), 7)])
        except Exception as exc:  # noqa: BLE001
            fail(f"update_many raised {exc!r}")
        else:
            if whole.shape == out_a.shape and np.array_equal(whole, out_a) and np.array_equal(chunks, out_a):
                ok("update_many equals looping update")
            else:
                fail("update_many: outputs differ from looping update")
            estimator.start()
            first = list(np.asarray(many(a[:5]), dtype=np.float64))
            block = a[5:9].copy()
            block[2] = np.nan
            try:
                many(block)
                fail("update_many: a block containing NaN was accepted")
            except ValueError:
                rest = list(np.asarray(many(a[5:]), dtype=np.float64))
                if np.array_equal(np.array(first + rest), out_a):
                    ok("update_many rejects a bad block, state unchanged")
                else:
                    fail("update_many: a rejected block altered the state")
            except Exception as exc:  # noqa: BLE001
                fail(f"update_many: a block containing NaN raised {type(exc).__name__} (expected ValueError)")

    if not report.failures:
        stream = _warp(ref, ref.shape[0], 1.0)
        reps = max(1, 2000 // len(stream))
        t0 = time.perf_counter()
        for _ in range(reps):
            estimator.start()
            for x in stream:
                estimator.update(x)
        report.update_s = (time.perf_counter() - t0) / (reps * len(stream))
        if callable(many):
            t0 = time.perf_counter()
            for _ in range(reps):
                estimator.start()
                many(stream)
            report.update_many_s = (time.perf_counter() - t0) / (reps * len(stream))
    return finish()
