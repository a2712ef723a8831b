"""Latency of the live path: datagram received -> phase / decision published (issue 16, section 3).

    .venv/bin/python benchmarks/live_latency.py [--seconds 10] [--twin-seconds 15] [--json out.json]

A ``pace-twin live send`` subprocess replays the built-in demonstration in real time over 127.0.0.1
(``--speed 1``) at 60 Hz and at 240 Hz; this process (pinned to one CPU when the machine has two or
more, the sender to another) receives it with :class:`pace_twin.live.receiver.UdpReceiver` and runs

- ``estimate``: :class:`pace_twin.live.pipeline.EstimatePipeline` (os-dtw-wp, ``--actions auto``), each
  record serialised and written as a JSON line (to /dev/null). Latency: from the arrival of the
  datagram that completes an estimator sample (its ``received_ns``, taken in the receiver thread right
  after ``recv``) to the line written; one estimator sample per 100 ms, i.e. per 6 (60 Hz) or 24
  (240 Hz) datagrams;
- ``assist``: :class:`pace_twin.live.assist.AssistLoop` (policy ``pace``), every message written;
  latency per estimator sample (observation updated and any decision published) and per decision;
- ``twin`` (60 Hz input): :class:`pace_twin.live.twin.LiveTwinRunner` rendering 640x480 off-screen at
  10 frames per second of stream time (:func:`pace_twin.render.episode.render_runners`). Real time is
  kept when the twin's lag behind the newest stream sample stays bounded and the receiver's queue drops
  nothing; reported: lag p50 / p99 / max after the first second (``lag_all``: all frames), wall time
  over stream time, the fraction of that wall time the twin was busy (physics, logic, rendering; the
  rest it waited for the stream), frames, drops. The lag is measured after each frame's advance, before its
  rendering, so it shows whether the twin keeps up, not the frame's age.

Percentiles leave out the first second (``all`` keeps it: the receiver holds the first samples for the
reorder window, 3 samples, i.e. 50 ms at 60 Hz); p99 of a 10 s run at 10 Hz rests on ~90 values: read it
as the worst one or two.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

#: Estimator samples left out of the steady-state percentiles: the first second (10 samples), where the
#: receiver holds the stream's first samples for the reorder window and the first calls warm up.
STEADY = 10


def _cpus():
    cpus = sorted(os.sched_getaffinity(0))
    return (cpus[0], cpus[1]) if len(cpus) > 1 else (cpus[0], None)


def _sender(port: int, rate: float, cpu) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "pace_twin", "live", "send", "demo", "--port", str(port), "--rate", str(rate),
           "--speed", "1"]
    if cpu is not None:
        cmd = ["taskset", "-c", str(cpu)] + cmd
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _stats(ms: list[float], skip: int = 0) -> dict:
    a = np.asarray(ms[skip:], dtype=float)
    if not a.size:
        return {"n": 0}
    return {"n": int(a.size), "p50_ms": round(float(np.percentile(a, 50)), 3),
            "p99_ms": round(float(np.percentile(a, 99)), 3), "max_ms": round(float(a.max()), 3)}


def _stream(rate: float, seconds: float, cpu_sender):
    """A started receiver and its sample iterator (stops ``seconds`` after the first sample)."""
    from pace_twin.live.receiver import StreamAssembler, UdpReceiver
    from pace_twin.live.sources import network_samples

    receiver = UdpReceiver(StreamAssembler(), port=0).start()

    def samples():  # the sender starts when the consumer asks for the first sample (it is built by then)
        proc = _sender(receiver.port, rate, cpu_sender)
        first = None
        try:
            for s in network_samples(receiver, timeout_s=10.0):
                first = first or time.monotonic()
                yield s
                if time.monotonic() - first >= seconds:
                    break
        finally:
            proc.terminate()
            proc.wait()

    return receiver, samples()


def bench_estimate(rate, seconds, cpu_sender, pipeline) -> dict:
    receiver, samples = _stream(rate, seconds, cpu_sender)
    lat = []
    with open(os.devnull, "w") as sink:
        for sample in samples:
            for record in pipeline.push(sample):
                sink.write(json.dumps(record.to_json()) + "\n")
                sink.flush()
                lat.append((time.perf_counter_ns() - record.received_ns) / 1e6)
    receiver.stop()
    return {**_stats(lat, STEADY), "all": _stats(lat), "counters": receiver.counters.to_dict()}


def bench_assist(rate, seconds, cpu_sender, loop) -> dict:
    receiver, samples = _stream(rate, seconds, cpu_sender)
    per_sample, decisions = [], []
    with open(os.devnull, "w") as sink:
        for sample in samples:
            n = loop.resampler.next_index
            messages = loop.push(sample)
            for m in messages:
                sink.write(json.dumps(m) + "\n")
                sink.flush()
            done = time.perf_counter_ns()
            if loop.resampler.next_index != n:  # an estimator sample went through the loop
                per_sample.append((done - sample.received_ns) / 1e6)
            decisions += [(done - sample.received_ns) / 1e6 for m in messages if m["type"] == "decision"]
    receiver.stop()
    return {"per_estimator_sample": _stats(per_sample, STEADY), "all": _stats(per_sample),
            "per_decision": _stats(decisions),
            "counters": receiver.counters.to_dict()}


def bench_twin(seconds, cpu_sender) -> dict:
    from pace_twin.live.twin import LiveTwinRunner
    from pace_twin.render.episode import render_runners

    receiver, samples = _stream(60.0, seconds + 1.0, cpu_sender)
    waited = [0.0]

    def timed_samples():  # time spent blocked on the stream = the twin's idle time
        while True:
            t = time.perf_counter()
            try:
                s = next(samples)
            except StopIteration:
                return
            waited[0] += time.perf_counter() - t
            yield s

    runner = LiveTwinRunner("pace", timed_samples(), seed=0)
    waited[0] = 0.0  # not the wait for the first sample (the sender's start-up)
    lags, wall0 = [], time.perf_counter()
    advance = runner.advance

    def timed(step):  # after each frame's advance: how far the twin is behind the newest sample received
        advance(step)
        lags.append(((receiver.newest.t - runner.t0) - runner.time) * 1000)

    runner.advance = timed
    with tempfile.TemporaryDirectory() as tmp:
        result = render_runners([runner], Path(tmp) / "live.mp4", fps=10, size=(640, 480), seconds=seconds,
                                progress=False, sheet=False)
    wall = time.perf_counter() - wall0
    samples.close()
    receiver.stop()
    return {"frames": result.frames, "stream_s": round(runner.time, 3), "wall_s": round(wall, 3),
            "wall_over_stream": round(wall / max(runner.time, 1e-9), 3),
            "busy_fraction": round(1.0 - waited[0] / wall, 3),
            "lag": _stats(lags, 10), "lag_all": _stats(lags),
            "counters": receiver.counters.to_dict()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="seconds of stream per estimate/assist run (default 10)")
    ap.add_argument("--twin-seconds", type=float, default=15.0, help="seconds of stream for the live twin (default 15; 0 skips)")
    ap.add_argument("--json", default=None, help="write the results as JSON")
    args = ap.parse_args()
    cpu_main, cpu_sender = _cpus()
    if cpu_sender is not None:
        os.sched_setaffinity(0, {cpu_main})
    from pace_twin.live.assist import AssistLoop
    from pace_twin.live.pipeline import EstimatePipeline

    out = {"machine": {"platform": platform.platform(), "python": platform.python_version(),
                       "cpus": os.cpu_count(), "receiver_cpu": cpu_main, "sender_cpu": cpu_sender},
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "seconds": args.seconds}
    for rate in (60.0, 240.0):
        pipeline = EstimatePipeline("os-dtw-wp", None)
        out[f"estimate_{rate:g}hz"] = r = bench_estimate(rate, args.seconds, cpu_sender, pipeline)
        print(f"estimate {rate:g} Hz: p50 {r.get('p50_ms')} ms, p99 {r.get('p99_ms')} ms, max {r.get('max_ms')} ms "
              f"(n={r['n']}, queue drops {r['counters']['queue_dropped']})", flush=True)
        loop = AssistLoop("pace", seed=0)
        out[f"assist_{rate:g}hz"] = r = bench_assist(rate, args.seconds, cpu_sender, loop)
        s, d = r["per_estimator_sample"], r["per_decision"]
        print(f"assist {rate:g} Hz: per sample p50 {s.get('p50_ms')} ms, p99 {s.get('p99_ms')} ms (n={s['n']}); "
              f"per decision max {d.get('max_ms')} ms (n={d['n']})", flush=True)
    if args.twin_seconds > 0:
        out["twin_60hz_render_10fps"] = r = bench_twin(args.twin_seconds, cpu_sender)
        print(f"live twin 60 Hz + 10 fps 640x480: {r['stream_s']} s of stream in {r['wall_s']} s "
              f"(x{r['wall_over_stream']}, busy {r['busy_fraction']:.0%}), lag p50 {r['lag'].get('p50_ms')} ms, p99 {r['lag'].get('p99_ms')} ms, "
              f"max {r['lag'].get('max_ms')} ms, queue drops {r['counters']['queue_dropped']}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
