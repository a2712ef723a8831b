"""``check_estimator``: a conformance check for progress estimators (like Gymnasium's ``check_env``).

Run it on your own estimator before benchmarking it::

    from pace_twin.estimators import check_estimator
    report = check_estimator(MyEstimator(), raise_on_error=False)
    print(report)

It is made of small named checks, each callable on its own (like Gymnasium's ``utils/env_checker``), on
the :class:`CheckStreams` of :func:`check_streams` (a synthetic reference and warped streams, or data you
pass); each returns the name of what it verified and raises :class:`EstimatorCheckError` when it fails:

==========================================  =================================================================
:func:`check_interface`                     ``prepare``, ``start`` and ``update`` exist
:func:`check_prepare`                       ``prepare(reference, training, dt)`` runs (the later checks need it)
:func:`check_outputs`                       a valid stream gives finite floats in [0, 1]
:func:`check_determinism`                   the same stream gives the same outputs
:func:`check_reset`                         ``start()`` forgets the previous stream
:func:`check_long_streams`                  streams three times longer than the reference work
:func:`check_confidence`                    ``confidence`` (if present) is None or in [0, 1]
:func:`check_bad_samples`                   NaN, inf, wrong length, not numbers raise ValueError
:func:`check_rejected_sample_keeps_state`   ... and leave the state unchanged
:func:`check_update_many`                   ``update_many`` (if present) equals looping ``update``
:func:`check_update_many_rejects_bad_block` ... and rejects a block with NaN, state unchanged
==========================================  =================================================================

:func:`check_estimator` runs them in this order (a check that cannot apply is left out), then
:func:`measure_update_cost` when all passed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from pace_twin.exceptions import EstimatorError

__all__ = ["EstimatorCheckError", "CheckReport", "CheckStreams", "check_estimator", "synthetic_streams",
           "check_streams", "check_interface", "check_prepare", "check_outputs", "check_determinism", "check_reset",
           "check_long_streams", "check_confidence", "check_bad_samples", "check_rejected_sample_keeps_state",
           "check_update_many", "check_update_many_rejects_bad_block", "measure_update_cost", "CHECKS"]


class EstimatorCheckError(EstimatorError):
    """An estimator failed a check: from :func:`check_estimator` the message lists every failed check;
    from one check, what failed. ``crashed``: the estimator raised where it should not have (the checks
    that build on this one are then left out)."""

    def __init__(self, message: str, *, crashed: bool = False):
        super().__init__(message)
        self.crashed = crashed


@dataclass
class CheckReport:
    """Outcome of :func:`check_estimator`.

    ``failures``: one message per failed check, ``failed_checks`` the name of the check (function) that
    failed, in the same order; ``passed_checks``: what the passed checks verified;
    ``update_s``: mean seconds per ``update`` call; ``update_many_s``: mean seconds per sample through
    ``update_many`` (None without it); ``n_reference``: reference length the cost was measured with.
    """

    estimator: str
    failures: list[str] = field(default_factory=list)
    failed_checks: list[str] = field(default_factory=list)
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
        lines += [f"  FAIL {c}: {f}" for c, f in zip(self.failed_checks, self.failures)]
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


def synthetic_streams(seed: int = 0, n: int = 60, dim: int = 3
                      ) -> tuple[np.ndarray, list[np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
    """A smooth reference (n, dim), 4 training streams and 2 test streams (warped, noisy), and a long one.

    Returns ``(reference, training, stream_a, stream_b, long_stream)``; ``long_stream`` is the reference
    slowed down three times then held still for n samples.
    """
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n)
    cols = [0.3 * np.sin(2 * np.pi * s), 0.2 * np.cos(3 * np.pi * s), 0.4 * s ** 2]
    reference = 0.5 + np.stack([cols[k % 3] * (1 + 0.1 * (k // 3)) for k in range(dim)], axis=1)

    def stream(m: int, power: float) -> np.ndarray:
        return _warp(reference, m, power) + rng.normal(0.0, 0.005, (m, dim))

    training = [stream(int(n * f), p) for f, p in ((0.8, 1.2), (1.2, 0.85), (1.0, 1.1), (0.9, 0.9))]
    a = stream(int(n * 1.1), 1.15)
    b = stream(int(n * 0.85), 0.8)
    long = np.concatenate([_warp(reference, 3 * n, 1.0), np.repeat(reference[-1:], n, axis=0)])
    return reference, training, a, b, long


@dataclass(frozen=True)
class CheckStreams:
    """What the checks feed an estimator: ``reference`` (n, d), ``training`` [(m_k, d)], two test streams
    ``a`` (warped slower) and ``b`` (faster), ``long`` (the reference three times slower, then held still
    for n samples), all float64, and the sample period ``dt`` (s)."""

    reference: np.ndarray
    training: list[np.ndarray]
    a: np.ndarray
    b: np.ndarray
    long: np.ndarray
    dt: float = 0.1

    @property
    def dim(self) -> int:
        return int(self.reference.shape[1])


def check_streams(reference: ArrayLike | None = None, training: Iterable[ArrayLike] | None = None, *, dt: float = 0.1, seed: int = 0) -> CheckStreams:
    """The streams of the checks: :func:`synthetic_streams` of ``seed`` (n = 60, d = 3), or, given a
    ``reference`` (n, d) and ``training`` streams, warped copies of that reference as the test streams."""
    ref, train, a, b, long = synthetic_streams(seed)
    if reference is not None:
        ref = np.asarray(reference, dtype=np.float64)
        train = [np.asarray(t, dtype=np.float64) for t in (training or [])]
        a = _warp(ref, int(ref.shape[0] * 1.1), 1.15)
        b = _warp(ref, max(2, int(ref.shape[0] * 0.85)), 0.8)
        long = np.concatenate([_warp(ref, 3 * ref.shape[0], 1.0), np.repeat(ref[-1:], ref.shape[0], axis=0)])
    elif training is not None:
        train = [np.asarray(t, dtype=np.float64) for t in training]
    return CheckStreams(ref, train, a, b, long, float(dt))


def _run(est: Any, stream: np.ndarray) -> list[Any]:
    est.start()
    return [est.update(x) for x in stream]


def _values_ok(outputs: list[Any], what: str) -> str | None:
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


def _floats(outputs: list[Any]) -> np.ndarray:
    return np.array([float(v) for v in outputs])


def _valid_outputs(estimator: Any, streams: CheckStreams, outputs: np.ndarray | None) -> np.ndarray:
    """The outputs of stream ``a`` (as :func:`check_outputs` returns them), computed unless given."""
    return _floats(_run(estimator, streams.a)) if outputs is None else outputs


# -- the checks: each takes a prepared estimator (except the first two) and the streams, returns what it
#    verified, and raises EstimatorCheckError when that fails -----------------------------------------------

def check_interface(estimator: Any, streams: CheckStreams | None = None) -> str:
    """``prepare``, ``start`` and ``update`` are callable."""
    missing = [m for m in ("prepare", "start", "update") if not callable(getattr(estimator, m, None))]
    if missing:
        raise EstimatorCheckError(f"interface: missing method(s) {', '.join(missing)}", crashed=True)
    return "interface: prepare, start, update"


def check_prepare(estimator: Any, streams: CheckStreams) -> str:
    """``prepare(reference, training, dt)`` runs; it leaves ``estimator`` prepared for the later checks."""
    try:
        estimator.prepare(streams.reference, streams.training, streams.dt)
    except Exception as exc:  # noqa: BLE001 - the checker reports whatever went wrong
        raise EstimatorCheckError(f"prepare(reference {streams.reference.shape}, {len(streams.training)} training "
                                  f"streams, dt={streams.dt}) raised {exc!r}", crashed=True) from None
    return "prepare"


#: What :func:`check_outputs` verifies (it returns the outputs rather than this).
OUTPUTS_OK = "outputs are finite floats in [0, 1]"


def check_outputs(estimator: Any, streams: CheckStreams) -> np.ndarray:
    """A valid stream gives a finite float in [0, 1] per sample (:data:`OUTPUTS_OK`); returns those outputs,
    which the later checks compare with. ``crashed`` when ``update`` raised."""
    try:
        outputs = _run(estimator, streams.a)
    except Exception as exc:  # noqa: BLE001
        raise EstimatorCheckError(f"update on a valid stream raised {exc!r}", crashed=True) from None
    msg = _values_ok(outputs, "valid stream")
    if msg:
        raise EstimatorCheckError(msg)
    return _floats(outputs)



def check_determinism(estimator: Any, streams: CheckStreams, outputs: np.ndarray | None = None) -> str:
    """The same stream, after ``start()``, gives the same outputs (``outputs``: :func:`check_outputs`'s)."""
    outputs = _valid_outputs(estimator, streams, outputs)
    again = _floats(_run(estimator, streams.a))
    if not np.array_equal(again, outputs):
        raise EstimatorCheckError(f"determinism: the same stream gave different outputs (max difference "
                                  f"{np.max(np.abs(again - outputs)):.3g})")
    return "same stream gives same outputs"


def check_reset(estimator: Any, streams: CheckStreams, outputs: np.ndarray | None = None) -> str:
    """After another stream, ``start()`` and the first stream give the first stream's outputs again."""
    outputs = _valid_outputs(estimator, streams, outputs)
    _run(estimator, streams.b)
    after_b = _floats(_run(estimator, streams.a))
    if not np.array_equal(after_b, outputs):
        raise EstimatorCheckError(f"reset: after another stream and start(), the first stream gave different outputs "
                                  f"(max difference {np.max(np.abs(after_b - outputs)):.3g}): start() does not "
                                  "reset all state")
    return "start() resets"


def check_long_streams(estimator: Any, streams: CheckStreams) -> str:
    """A stream three times longer than the reference, then still, gives valid outputs throughout."""
    long, n = streams.long, len(streams.reference)
    try:
        msg = _values_ok(_run(estimator, long), f"stream of {len(long)} samples ({len(long) / n:.0f}x the reference)")
    except Exception as exc:  # noqa: BLE001
        msg = f"long stream ({len(long)} samples, {len(long) / n:.0f}x the reference) raised {exc!r}"
    if msg:
        raise EstimatorCheckError(msg)
    return "streams longer than the reference"


def check_confidence(estimator: Any, streams: CheckStreams) -> str:
    """``confidence`` (an attribute or property read after each update) is None or a float in [0, 1]."""
    estimator.start()
    try:
        for i, x in enumerate(streams.a):
            estimator.update(x)
            c = estimator.confidence
            if c is not None and not (np.ndim(c) == 0 and np.isfinite(float(c)) and 0.0 <= float(c) <= 1.0):
                raise EstimatorCheckError(f"confidence: {c!r} at step {i}, expected None or a float in [0, 1]")
    except EstimatorCheckError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise EstimatorCheckError(f"confidence: reading it raised {exc!r}") from None
    return "confidence is None or in [0, 1]"


def _bad_samples(dim: int) -> dict[str, Any]:
    return {
        "NaN": np.full(dim, np.nan),
        "inf": np.full(dim, np.inf),
        f"length {dim + 1}": np.zeros(dim + 1),
        f"length {dim - 1 if dim > 1 else 2}": np.zeros(dim - 1 if dim > 1 else 2),
        "a string": "not a sample",
    }


def _feed_bad_samples(estimator: Any, streams: CheckStreams) -> tuple[list[str], np.ndarray]:
    """Stream ``a`` with the bad samples in its middle: (what was wrong with how they were taken, the outputs
    of the good samples)."""
    a = streams.a
    k = len(a) // 2
    estimator.start()
    got = [float(estimator.update(x)) for x in a[:k]]
    wrong = []
    for label, sample in _bad_samples(streams.dim).items():
        try:
            estimator.update(sample)
        except ValueError:
            continue
        except Exception as exc:  # noqa: BLE001
            wrong.append(f"{label} raised {type(exc).__name__} (expected ValueError)")
            continue
        wrong.append(f"{label} was accepted")
    got += [float(estimator.update(x)) for x in a[k:]]
    return wrong, np.array(got)


def check_bad_samples(estimator: Any, streams: CheckStreams) -> str:
    """NaN, inf, too long, too short and non-numeric samples raise ValueError."""
    wrong, _ = _feed_bad_samples(estimator, streams)
    if wrong:
        raise EstimatorCheckError("bad samples: " + "; ".join(wrong))
    return "bad samples raise ValueError"


def check_rejected_sample_keeps_state(estimator: Any, streams: CheckStreams, outputs: np.ndarray | None = None) -> str:
    """The good samples around rejected ones give the outputs of the stream without them."""
    outputs = _valid_outputs(estimator, streams, outputs)
    _, got = _feed_bad_samples(estimator, streams)
    if not np.array_equal(got, outputs):
        raise EstimatorCheckError("state: after rejected samples the stream's outputs changed (a bad sample "
                                  "altered the state)")
    return "a rejected sample leaves the state unchanged"


def check_update_many(estimator: Any, streams: CheckStreams, outputs: np.ndarray | None = None) -> str:
    """``update_many`` on the whole stream and in blocks of 7 equals looping ``update`` (``crashed`` when it
    raised)."""
    outputs = _valid_outputs(estimator, streams, outputs)
    a, many = streams.a, estimator.update_many
    try:
        estimator.start()
        whole = np.asarray(many(a), dtype=np.float64)
        estimator.start()
        chunks = np.concatenate([np.asarray(many(a[i:i + 7]), dtype=np.float64) for i in range(0, len(a), 7)])
    except Exception as exc:  # noqa: BLE001
        raise EstimatorCheckError(f"update_many raised {exc!r}", crashed=True) from None
    if not (whole.shape == outputs.shape and np.array_equal(whole, outputs) and np.array_equal(chunks, outputs)):
        raise EstimatorCheckError("update_many: outputs differ from looping update")
    return "update_many equals looping update"


def check_update_many_rejects_bad_block(estimator: Any, streams: CheckStreams, outputs: np.ndarray | None = None) -> str:
    """A block containing NaN raises ValueError, and the stream goes on as if it had not been offered."""
    outputs = _valid_outputs(estimator, streams, outputs)
    a, many = streams.a, estimator.update_many
    estimator.start()
    first = list(np.asarray(many(a[:5]), dtype=np.float64))
    block = a[5:9].copy()
    block[2] = np.nan
    try:
        many(block)
    except ValueError:
        rest = list(np.asarray(many(a[5:]), dtype=np.float64))
        if not np.array_equal(np.array(first + rest), outputs):
            raise EstimatorCheckError("update_many: a rejected block altered the state") from None
        return "update_many rejects a bad block, state unchanged"
    except Exception as exc:  # noqa: BLE001
        raise EstimatorCheckError(f"update_many: a block containing NaN raised {type(exc).__name__} (expected "
                                  "ValueError)") from None
    raise EstimatorCheckError("update_many: a block containing NaN was accepted")


def measure_update_cost(estimator: Any, streams: CheckStreams) -> tuple[float, float | None]:
    """Mean seconds per ``update`` call, and per sample through ``update_many`` (None without it), on the
    reference replayed at its own speed (at least 2000 samples)."""
    stream = _warp(streams.reference, streams.reference.shape[0], 1.0)
    reps = max(1, 2000 // len(stream))
    t0 = time.perf_counter()
    for _ in range(reps):
        estimator.start()
        for x in stream:
            estimator.update(x)
    update_s = (time.perf_counter() - t0) / (reps * len(stream))
    many = getattr(estimator, "update_many", None)
    if not callable(many):
        return update_s, None
    t0 = time.perf_counter()
    for _ in range(reps):
        estimator.start()
        many(stream)
    return update_s, (time.perf_counter() - t0) / (reps * len(stream))


#: The checks in the order :func:`check_estimator` runs them.
CHECKS = (check_interface, check_prepare, check_outputs, check_determinism, check_reset, check_long_streams,
          check_confidence, check_bad_samples, check_rejected_sample_keeps_state, check_update_many,
          check_update_many_rejects_bad_block)


def check_estimator(estimator: Any, *, reference: ArrayLike | None = None,
                    training: Iterable[ArrayLike] | None = None, dt: float = 0.1, seed: int = 0,
                    raise_on_error: bool = True) -> CheckReport:
    """Run every check (:data:`CHECKS`) on ``estimator`` (an instance, or a name for
    :func:`~pace_twin.estimators.make`), then measure its per-step cost if all passed.

    ``reference`` (n, d) and ``training`` [(m_k, d)] default to :func:`synthetic_streams` (n = 60, d = 3);
    the test streams are then warped copies of the reference (:func:`check_streams`). A failed interface
    or prepare check, or an ``update`` that raises on a valid stream, ends the run; invalid outputs leave
    out the checks that compare with them; ``confidence`` and ``update_many`` are checked where present.
    Returns a :class:`CheckReport`; with ``raise_on_error`` a failed check raises
    :class:`EstimatorCheckError` listing every failure.
    """
    if isinstance(estimator, str):
        from pace_twin.estimators.registry import make

        estimator = make(estimator)
    name = getattr(estimator, "name", type(estimator).__name__)
    report = CheckReport(estimator=str(name))
    streams = check_streams(reference, training, dt=dt, seed=seed)
    report.n_reference = int(streams.reference.shape[0])

    results: dict[Callable[..., Any], Any] = {}  # what each passed check returned
    crashed: dict[Callable[..., Any], bool] = {}  # whether each failed check's estimator raised

    def run(check: Callable[..., Any], *args: Any) -> bool:
        """Run one check and record it in the report; False when it failed."""
        try:
            result = results[check] = check(estimator, streams, *args)
        except EstimatorCheckError as exc:
            report.failures.append(str(exc))
            report.failed_checks.append(check.__name__)
            crashed[check] = exc.crashed
            return False
        report.passed_checks.append(result if isinstance(result, str) else OUTPUTS_OK)
        return True

    def finish() -> CheckReport:
        if raise_on_error and report.failures:
            raise EstimatorCheckError(str(report))
        return report

    if not run(check_interface) or not run(check_prepare):
        return finish()
    outputs: np.ndarray | None = results[check_outputs] if run(check_outputs) else None
    if crashed.get(check_outputs):
        return finish()
    if outputs is not None:
        run(check_determinism, outputs)
        run(check_reset, outputs)
    run(check_long_streams)
    if hasattr(estimator, "confidence"):
        run(check_confidence)
    if outputs is not None:
        run(check_bad_samples)
        run(check_rejected_sample_keeps_state, outputs)
        if callable(getattr(estimator, "update_many", None)):
            if run(check_update_many, outputs) or not crashed.get(check_update_many):
                run(check_update_many_rejects_bad_block, outputs)
    if not report.failures:
        report.update_s, report.update_many_s = measure_update_cost(estimator, streams)
    return finish()
