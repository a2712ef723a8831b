"""Speed of the alignment core `pace_twin.dtw`, side by side with tslearn and dtaidistance (issue 2 s.4).

    .venv/bin/python benchmarks/dtw_speed.py            # full: 400x400x3 and 1000x1000x3, n = 400, 4000
    .venv/bin/python benchmarks/dtw_speed.py --quick    # 400 only, shorter streams (a smoke run)
    .venv/bin/python benchmarks/dtw_speed.py --parts online    # one part (offline, online, batch)

Offline: random walks with steps of 0.05 and 1 (two data scales), gamma 0.01, 0.1, 1. Online: the three
stream shapes of ``stream_shape`` (random walk, warped copy of the reference, stationary hand), gamma 0
and each ``--gamma`` (``--gamma 0.01,0.1,1`` for all three), side by side with ``plain_update``, a plain
numba kernel (the yardstick).

Every comparison runs in the same process on the same data, alternating the contenders and keeping the
best of ``--repeat`` runs (the shared machines are noisy; best-of is the least noisy statistic; ``--clock
cpu`` times the single-threaded totals in CPU time, which leaves out other sessions' turns, but not a
sibling thread slowing the same core); the offline part goes on alternating until each contender ran
``--min-time`` seconds (default 0.25: a 400 x 400 call takes about 1 ms, and 5 of them sample 5 ms). Prints a
Markdown report (machine, versions, parameters, tables); ``--out`` also writes it as JSON.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import platform
import time

import numpy as np
from numba import njit
from tqdm import tqdm

import pace_twin
from pace_twin.dtw import (
    OnlineOSDTW,
    WindowedPearson,
    batch_open_end_phases,
    open_end_phases,
    soft_dtw,
    soft_dtw_alignment,
)


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _walk(rng, m, d=3, scale=0.05):
    """A smooth random-walk trajectory (m, d), metres-like magnitudes."""
    return np.cumsum(rng.normal(scale=scale, size=(m, d)), axis=0)


#: Clock of the single-threaded totals (offline, update_many): wall time, or with ``--clock cpu`` this
#: process's CPU time (on a shared machine it leaves out the time other sessions held the core). Per-call
#: latencies (a CPU-time read costs a system call) and the multi-threaded batch always use wall time.
CLOCK = time.perf_counter


def _best(fns, repeat, clock=None, min_time=0.0):
    """Best-of time of each callable (``clock``, default ``CLOCK``), run alternately (one warm-up call each):
    ``repeat`` rounds, and more until every callable has run for ``min_time`` seconds in all (at most 10 000
    rounds). A best of 5 calls of 1 ms samples 5 ms of a shared machine, which one busy moment of the other
    sessions (the second core, or the same core's sibling thread) can cover; ``min_time`` samples longer."""
    clock = clock or CLOCK
    for f in fns:
        f()
    best = [np.inf] * len(fns)
    spent = [0.0] * len(fns)
    rounds = 0
    while rounds < repeat or (min(spent) < min_time and rounds < 10_000):
        for k, f in enumerate(fns):
            t0 = clock()
            f()
            elapsed = clock() - t0
            best[k] = min(best[k], elapsed)
            spent[k] += elapsed
        rounds += 1
    return best


def offline(sizes, scales, gammas, repeat, progress, min_time=0.0):
    from dtaidistance import dtw_ndim
    from tslearn.metrics import soft_dtw as ts_soft_dtw
    from tslearn.metrics import soft_dtw_alignment as ts_soft_dtw_alignment

    rows = []
    rng = np.random.default_rng(0)
    for size, scale in [(size, scale) for size in sizes for scale in scales]:
        x, y = _walk(rng, size, scale=scale), _walk(rng, size, scale=scale)
        cells = size * size
        rep = repeat if size <= 500 else max(2, repeat // 3)
        for gamma in gammas:
            ours_v, ts_v = _best([lambda: soft_dtw(x, y, gamma), lambda: ts_soft_dtw(x, y, gamma=gamma)], rep,
                                 min_time=min_time)
            ours_a, ts_a = _best(
                [lambda: soft_dtw_alignment(x, y, gamma), lambda: ts_soft_dtw_alignment(x, y, gamma=gamma)], rep,
                min_time=min_time)
            assert np.isclose(soft_dtw(x, y, gamma), ts_soft_dtw(x, y, gamma=gamma), rtol=1e-9)
            for what, ours, ref, other in (("value", ours_v, ts_v, "tslearn soft_dtw"),
                                           ("alignment", ours_a, ts_a, "tslearn soft_dtw_alignment")):
                rows.append({"task": f"soft-DTW {what}", "size": f"{size}x{size}x3", "step": scale, "gamma": gamma,
                             "ours_ns_per_cell": ours * 1e9 / cells, "other": other,
                             "other_ns_per_cell": ref * 1e9 / cells, "speedup": ref / ours})
            progress.update()
        ours_h, dtai_h = _best([lambda: soft_dtw(x, y, 0.0), lambda: dtw_ndim.distance_fast(x, y)], rep,
                               min_time=min_time)
        # dtaidistance returns the square root of the summed squared Euclidean costs
        assert np.isclose(soft_dtw(x, y, 0.0), dtw_ndim.distance_fast(x, y) ** 2, rtol=1e-9)
        rows.append({"task": "hard DTW value", "size": f"{size}x{size}x3", "step": scale, "gamma": 0.0,
                     "ours_ns_per_cell": ours_h * 1e9 / cells, "other": "dtaidistance dtw_ndim.distance_fast (C)",
                     "other_ns_per_cell": dtai_h * 1e9 / cells, "speedup": dtai_h / ours_h})
        progress.update()
    return rows


def _metric_name(metric):
    return metric if isinstance(metric, str) else f"WP w={metric.window}"


SHAPES = ("random-walk", "warped-copy", "stationary")


def stream_shape(shape, rng, ref, steps):
    """A stream (steps, 3) against ``ref`` (n, 3): "random-walk" (unrelated to the reference),
    "warped-copy" (the reference followed at twice its speed on a warped time axis, over and over, with
    3 mm noise) or "stationary" (a hand held still near a third of the reference, 2 mm noise)."""
    n = ref.shape[0]
    if shape == "random-walk":
        return _walk(rng, steps)
    if shape == "warped-copy":
        cycle = max(2, n // 2)
        u = (np.arange(steps) % cycle) / (cycle - 1)
        idx = (u ** 1.4) * (n - 1)
        out = np.stack([np.interp(idx, np.arange(n), ref[:, k]) for k in range(ref.shape[1])], axis=1)
        return out + 0.003 * rng.normal(size=out.shape)
    if shape == "stationary":
        return ref[n // 3] + 0.002 * rng.normal(size=(steps, ref.shape[1]))
    raise ValueError(f"shape: expected one of {SHAPES}, got {shape!r}")


@njit(cache=True, error_model="numpy")
def plain_update(x, ref, dist, row, gamma, first):
    """The yardstick: a plain numba Euclidean open-end (Soft-)DTW step, written as the recursion reads:
    distances, then r[j] = d[j] + softmin(diag, up, left) with three exp and one log per cell (hard
    minimum for gamma = 0), argmin, rebase."""
    n, d = ref.shape
    for j in range(n):
        s = 0.0
        for k in range(d):
            t = x[k] - ref[j, k]
            s += t * t
        dist[j] = math.sqrt(s)
    if first:
        acc = 0.0
        for j in range(n):
            acc += dist[j]
            row[j] = acc
    else:
        diag = row[0]
        row[0] = dist[0] + diag
        left = row[0]
        for j in range(1, n):
            up = row[j]
            m = min(min(diag, up), left)
            if gamma > 0.0:
                m -= gamma * math.log(math.exp(-(diag - m) / gamma) + math.exp(-(up - m) / gamma)
                                      + math.exp(-(left - m) / gamma))
            left = dist[j] + m
            row[j] = left
            diag = up
    best = 0
    for j in range(1, n):
        if row[j] < row[best]:
            best = j
    bv = row[best]
    for j in range(n):
        row[j] -= bv
    return best


def _latencies(update, stream):
    """Per-call wall latencies (steps,) and the mean per call on ``CLOCK`` over a second pass without the
    per-call clock reads (with ``--clock cpu``: CPU time, which leaves out other sessions' turns)."""
    lat = np.empty(stream.shape[0])
    rows = list(stream)
    for i, s in enumerate(rows):
        t0 = time.perf_counter()
        update(i, s)
        lat[i] = time.perf_counter() - t0
    t0 = CLOCK()
    for i, s in enumerate(rows):
        update(i, s)
    return lat, (CLOCK() - t0) / len(rows)


def online(ns, metrics, gammas, steps, rounds, progress):
    """Per-step latency of OnlineOSDTW.update (Python call included) on the three stream shapes, side by
    side with the plain numba yardstick (Euclidean, same gamma, also called from Python per sample);
    every contender streams ``steps`` samples, alternating, ``rounds`` times; the round with the lowest
    median is kept (its median and p99). Also ``update_many`` over the whole stream (ns per cell)."""
    rows = []
    rng = np.random.default_rng(1)
    for n in ns:
        ref = _walk(rng, n)
        for shape in SHAPES:
            stream = stream_shape(shape, rng, ref, steps)
            for gamma in gammas:
                ests = [OnlineOSDTW(ref, gamma, metric) for metric in metrics]
                dist, row = np.empty(n), np.empty(n)
                for est in ests:
                    est.update_many(stream[:50])  # warm-up (and compile)
                plain_update(stream[0], ref, dist, row, gamma, True)
                contenders = [(lambda i, s, e=e: e.update(s)) for e in ests]
                contenders.append(lambda i, s: plain_update(s, ref, dist, row, gamma, i == 0))
                best = [None] * len(contenders)
                mean = [np.inf] * len(contenders)
                for _ in range(rounds):
                    for k, f in enumerate(contenders):
                        for est in ests:
                            est.reset()
                        lat, per_call = _latencies(f, stream)
                        if best[k] is None or np.median(lat) < np.median(best[k]):
                            best[k] = lat
                        mean[k] = min(mean[k], per_call)
                many = []
                for est in ests:
                    t = np.inf
                    for _ in range(rounds):
                        est.reset()
                        t0 = CLOCK()
                        est.update_many(stream)
                        t = min(t, CLOCK() - t0)
                    many.append(t)
                plain_med = float(np.median(best[-1]) * 1e6)
                for metric, lat, per_call, t_many in zip(metrics, best, mean, many):
                    med = float(np.median(lat) * 1e6)
                    rows.append({"shape": shape, "n": n, "d": 3, "metric": _metric_name(metric), "gamma": gamma,
                                 "steps": steps, "median_us": med, "ns_per_cell": med * 1e3 / n,
                                 "p99_us": float(np.percentile(lat, 99) * 1e6), "plain_median_us": plain_med,
                                 "ratio_to_plain": med / plain_med, "mean_us": per_call * 1e6,
                                 "plain_mean_us": mean[-1] * 1e6, "mean_ratio_to_plain": per_call / mean[-1],
                                 "update_many_ns_per_cell": t_many * 1e9 / (steps * n)})
                progress.update()
    return rows


def batch(n, m, n_streams, metrics, gammas, repeat, progress):
    import numba

    rows = []
    rng = np.random.default_rng(2)
    ref = _walk(rng, n)
    queries = [_walk(rng, m) for _ in range(n_streams)]
    threads = numba.get_num_threads()
    for gamma in gammas:
        for metric in metrics:
            def single():
                return [open_end_phases(q, ref, gamma, metric) for q in queries]

            def many():
                return batch_open_end_phases(queries, ref, gamma, metric)

            t_single, t_batch = _best([single, many], repeat, time.perf_counter)
            assert all(np.array_equal(a, b) for a, b in zip(single(), many()))
            total = n_streams * m
            rows.append({"metric": _metric_name(metric), "n": n, "m": m, "streams": n_streams, "gamma": gamma,
                         "threads": threads, "single_steps_per_s": total / t_single,
                         "batch_steps_per_s": total / t_batch, "ratio": t_single / t_batch,
                         "batch_ns_per_cell_per_core": t_batch * threads * 1e9 / (total * n)})
            progress.update()
    return rows


def report(res) -> str:
    out = [f"- command: `{res['command']}`", f"- machine: {res['cpu']}, nproc = {res['nproc']}, "
           f"load average at start {res['loadavg']}; date {res['date']}; clock of the totals: "
           f"{res['parameters']['clock']}; offline: best of >= {res['parameters']['repeat']} rounds and >= "
           f"{res['parameters']['offline_min_time_s']:g} s per contender",
           f"- versions: pace-twin {res['versions']['pace_twin']}, numpy {res['versions']['numpy']}, numba "
           f"{res['versions']['numba']}, tslearn {res['versions']['tslearn']}, dtaidistance "
           f"{res['versions']['dtaidistance']}", "",
           "| task | size | walk step | gamma | ours ns/cell | other | other ns/cell | speed-up |",
           "|---|---|---|---|---|---|---|---|"]
    for r in res["offline"]:
        out.append(f"| {r['task']} | {r['size']} | {r['step']} | {r['gamma']} | {r['ours_ns_per_cell']:.1f} | {r['other']} | "
                   f"{r['other_ns_per_cell']:.1f} | {r['speedup']:.1f}x |")
    out += ["", "| stream | n | metric | gamma | update median us | ns/cell | p99 us | plain numba EU us | "
            "ratio to plain | update mean us (clock) | plain mean us | mean ratio | update_many ns/cell |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["online"]:
        out.append(f"| {r['shape']} | {r['n']} | {r['metric']} | {r['gamma']} | {r['median_us']:.2f} | "
                   f"{r['ns_per_cell']:.1f} | {r['p99_us']:.2f} | {r['plain_median_us']:.2f} | "
                   f"{r['ratio_to_plain']:.2f} | {r['mean_us']:.2f} | {r['plain_mean_us']:.2f} | "
                   f"{r['mean_ratio_to_plain']:.2f} | {r['update_many_ns_per_cell']:.2f} |")
    out += ["", "| metric | gamma | n | m | streams | threads | single-stream steps/s | batch steps/s | ratio | "
            "batch ns/cell/core |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["batch"]:
        out.append(f"| {r['metric']} | {r['gamma']} | {r['n']} | {r['m']} | {r['streams']} | {r['threads']} | "
                   f"{r['single_steps_per_s']:.3g} | {r['batch_steps_per_s']:.3g} | {r['ratio']:.2f}x | "
                   f"{r['batch_ns_per_cell_per_core']:.2f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="400 only, short streams")
    ap.add_argument("--repeat", type=int, default=7, help="best-of repeats for the offline and batch timings")
    ap.add_argument("--gamma", default="0.1", help="comma-separated gammas (> 0) of the online and batch runs, "
                    "each also run with gamma = 0 (e.g. 0.01,0.1,1)")
    ap.add_argument("--parts", default="offline,online,batch", help="comma-separated: offline, online, batch")
    ap.add_argument("--offline-gammas", default=None, help="comma-separated gammas of the offline part "
                    "(default 0.01,0.1,1; --quick: 1)")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="clock of the offline, update mean and update_many totals (cpu: this process's CPU time)")
    ap.add_argument("--min-time", type=float, default=0.25,
                    help="offline part: keep alternating until each contender ran this many seconds in all "
                         "(default 0.25; 0: exactly --repeat rounds)")
    ap.add_argument("--out", help="also write the results as JSON here")
    args = ap.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    import dtaidistance
    import numba
    import tslearn

    parts = set(args.parts.split(","))
    sizes = [400] if args.quick else [400, 1000]
    scales = [0.05, 1.0]
    ns = [400] if args.quick else [400, 4000]
    gammas = [float(g) for g in (args.offline_gammas or ("1" if args.quick else "0.01,0.1,1")).split(",")]
    metrics = ["euclidean", WindowedPearson(5), WindowedPearson(20), WindowedPearson(50)]
    try:
        online_gammas = [0.0] + [float(g) for g in args.gamma.split(",")]
    except ValueError:
        online_gammas = []
    if len(online_gammas) < 2 or not all(g > 0 for g in online_gammas[1:]):
        ap.error(f"--gamma: expected comma-separated numbers > 0, got {args.gamma!r}")
    steps = 500 if args.quick else 3000
    repeat = 3 if args.quick else args.repeat
    total = (len(sizes) * len(scales) * (len(gammas) + 1) * ("offline" in parts)
             + len(ns) * len(SHAPES) * len(online_gammas) * ("online" in parts)
             + 2 * len(online_gammas) * ("batch" in parts))
    argv_text = " ".join(argv if argv is not None else __import__("sys").argv[1:])
    res = {"command": f"python benchmarks/dtw_speed.py {argv_text}".strip(),
           "cpu": _cpu_model(), "nproc": os.cpu_count(), "loadavg": " ".join(f"{v:.1f}" for v in os.getloadavg()),
           "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
           "versions": {"pace_twin": pace_twin.__version__, "numpy": np.__version__, "numba": numba.__version__,
                        "tslearn": tslearn.__version__, "dtaidistance": dtaidistance.__version__},
           "parameters": {"sizes": sizes, "walk_steps": scales, "gammas": gammas, "online_n": ns,
                          "online_steps": steps, "online_gammas": online_gammas, "repeat": repeat,
                          "clock": args.clock, "offline_min_time_s": args.min_time},
           "offline": [], "online": [], "batch": []}
    with tqdm(total=total, desc="dtw_speed", leave=False) as progress:
        if "offline" in parts:
            res["offline"] = offline(sizes, scales, gammas, repeat, progress, args.min_time)
        if "online" in parts:
            res["online"] = online(ns, metrics, online_gammas, steps, 2 if args.quick else 3, progress)
        if "batch" in parts:
            res["batch"] = batch(400, 400, 64, ["euclidean", WindowedPearson(20)], online_gammas,
                                 max(2, repeat // 2), progress)
    text = report(res)
    print(text)
    if args.out:
        from pace_twin.files import atomic_write_text

        atomic_write_text(args.out, json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
