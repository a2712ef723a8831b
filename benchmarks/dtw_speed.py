"""Speed of the alignment core `pace_twin.dtw`, side by side with tslearn and dtaidistance (issue 2 s.4).

    .venv/bin/python benchmarks/dtw_speed.py            # full: 400x400x3 and 2000x2000x3, n = 400, 4000
    .venv/bin/python benchmarks/dtw_speed.py --quick    # 400 only, shorter streams (a smoke run)

Every comparison runs in the same process on the same data, alternating the contenders and keeping the
best of ``--repeat`` runs (the shared machines are noisy; best-of is the least noisy statistic). Prints a
Markdown report (machine, versions, parameters, tables); ``--out`` also writes it as JSON.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import time

import numpy as np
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


def _best(fns, repeat):
    """Best-of-``repeat`` wall time of each callable, run alternately (one warm-up call each)."""
    for f in fns:
        f()
    best = [np.inf] * len(fns)
    for _ in range(repeat):
        for k, f in enumerate(fns):
            t0 = time.perf_counter()
            f()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def offline(sizes, gammas, repeat, progress):
    from dtaidistance import dtw_ndim
    from tslearn.metrics import soft_dtw as ts_soft_dtw
    from tslearn.metrics import soft_dtw_alignment as ts_soft_dtw_alignment

    rows = []
    rng = np.random.default_rng(0)
    for size in sizes:
        x, y = _walk(rng, size), _walk(rng, size)
        cells = size * size
        rep = repeat if size <= 500 else max(2, repeat // 3)
        for gamma in gammas:
            ours_v, ts_v = _best([lambda: soft_dtw(x, y, gamma), lambda: ts_soft_dtw(x, y, gamma=gamma)], rep)
            ours_a, ts_a = _best(
                [lambda: soft_dtw_alignment(x, y, gamma), lambda: ts_soft_dtw_alignment(x, y, gamma=gamma)], rep
            )
            assert np.isclose(soft_dtw(x, y, gamma), ts_soft_dtw(x, y, gamma=gamma), rtol=1e-9)
            for what, ours, ref, other in (("value", ours_v, ts_v, "tslearn soft_dtw"),
                                           ("alignment", ours_a, ts_a, "tslearn soft_dtw_alignment")):
                rows.append({"task": f"soft-DTW {what}", "size": f"{size}x{size}x3", "gamma": gamma,
                             "ours_ns_per_cell": ours * 1e9 / cells, "other": other,
                             "other_ns_per_cell": ref * 1e9 / cells, "speedup": ref / ours})
            progress.update()
        ours_h, dtai_h = _best([lambda: soft_dtw(x, y, 0.0), lambda: dtw_ndim.distance_fast(x, y)], rep)
        # dtaidistance returns the square root of the summed squared Euclidean costs
        assert np.isclose(soft_dtw(x, y, 0.0), dtw_ndim.distance_fast(x, y) ** 2, rtol=1e-9)
        rows.append({"task": "hard DTW value", "size": f"{size}x{size}x3", "gamma": 0.0,
                     "ours_ns_per_cell": ours_h * 1e9 / cells, "other": "dtaidistance dtw_ndim.distance_fast (C)",
                     "other_ns_per_cell": dtai_h * 1e9 / cells, "speedup": dtai_h / ours_h})
        progress.update()
    return rows


def _metric_name(metric):
    return metric if isinstance(metric, str) else f"WP w={metric.window}"


def online(ns, metrics, gamma, steps, prefix_samples, rounds, progress):
    """Per-step latency of OnlineOSDTW.update (Python call included): every metric streams ``steps``
    samples, metrics alternating, ``rounds`` times; the round with the lowest median is kept (its median
    and p99). Baseline: Algorithm 1 recomputed on the whole prefix, at ``prefix_samples`` spread steps."""
    rows = []
    rng = np.random.default_rng(1)
    for n in ns:
        ref = _walk(rng, n)
        stream = _walk(rng, steps)
        ests = [OnlineOSDTW(ref, gamma, metric) for metric in metrics]
        for est in ests:
            est.update_many(stream[:50])  # warm-up (and compile)
        best = [None] * len(metrics)
        for _ in range(rounds):
            for k, est in enumerate(ests):
                est.reset()
                lat = np.empty(steps)
                for i, s in enumerate(stream):
                    t0 = time.perf_counter()
                    est.update(s)
                    lat[i] = time.perf_counter() - t0
                if best[k] is None or np.median(lat) < np.median(best[k]):
                    best[k] = lat
        for metric, lat in zip(metrics, best):
            idx = np.unique(np.linspace(1, steps, prefix_samples).astype(int))
            base = []
            for i in idx:
                t0 = time.perf_counter()
                open_end_phases(stream[:i], ref, gamma, metric)
                base.append(time.perf_counter() - t0)
            rows.append({"n": n, "d": 3, "metric": _metric_name(metric), "gamma": gamma, "steps": steps,
                         "median_us": float(np.median(lat) * 1e6), "p99_us": float(np.percentile(lat, 99) * 1e6),
                         "prefix_median_us": float(np.median(base) * 1e6),
                         "prefix_p99_us": float(np.percentile(base, 99) * 1e6)})
            progress.update()
    return rows


def batch(n, m, n_streams, metrics, gamma, repeat, progress):
    import numba

    rows = []
    rng = np.random.default_rng(2)
    ref = _walk(rng, n)
    queries = [_walk(rng, m) for _ in range(n_streams)]
    for metric in metrics:
        def single():
            return [open_end_phases(q, ref, gamma, metric) for q in queries]

        def many():
            return batch_open_end_phases(queries, ref, gamma, metric)

        t_single, t_batch = _best([single, many], repeat)
        assert all(np.array_equal(a, b) for a, b in zip(single(), many()))
        total = n_streams * m
        rows.append({"metric": _metric_name(metric), "n": n, "m": m, "streams": n_streams, "gamma": gamma,
                     "threads": numba.get_num_threads(), "single_steps_per_s": total / t_single,
                     "batch_steps_per_s": total / t_batch, "ratio": t_single / t_batch})
        progress.update()
    return rows


def report(res) -> str:
    out = [f"- command: `{res['command']}`", f"- machine: {res['cpu']}, nproc = {res['nproc']}, "
           f"load average at start {res['loadavg']}; date {res['date']}",
           f"- versions: pace-twin {res['versions']['pace_twin']}, numpy {res['versions']['numpy']}, numba "
           f"{res['versions']['numba']}, tslearn {res['versions']['tslearn']}, dtaidistance "
           f"{res['versions']['dtaidistance']}", "",
           "| task | size | gamma | ours ns/cell | other | other ns/cell | speed-up |", "|---|---|---|---|---|---|---|"]
    for r in res["offline"]:
        out.append(f"| {r['task']} | {r['size']} | {r['gamma']} | {r['ours_ns_per_cell']:.1f} | {r['other']} | "
                   f"{r['other_ns_per_cell']:.1f} | {r['speedup']:.1f}x |")
    out += ["", "| n | d | metric | gamma | update median us | p99 us | prefix-recompute median us | p99 us |",
            "|---|---|---|---|---|---|---|---|"]
    for r in res["online"]:
        out.append(f"| {r['n']} | {r['d']} | {r['metric']} | {r['gamma']} | {r['median_us']:.2f} | "
                   f"{r['p99_us']:.2f} | {r['prefix_median_us']:.0f} | {r['prefix_p99_us']:.0f} |")
    out += ["", "| metric | n | m | streams | threads | single-stream steps/s | batch steps/s | ratio |",
            "|---|---|---|---|---|---|---|---|"]
    for r in res["batch"]:
        out.append(f"| {r['metric']} | {r['n']} | {r['m']} | {r['streams']} | {r['threads']} | "
                   f"{r['single_steps_per_s']:.3g} | {r['batch_steps_per_s']:.3g} | {r['ratio']:.2f}x |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="400 only, short streams")
    ap.add_argument("--repeat", type=int, default=7, help="best-of repeats for the offline and batch timings")
    ap.add_argument("--gamma", type=float, default=0.1, help="gamma of the online and batch runs")
    ap.add_argument("--out", help="also write the results as JSON here")
    args = ap.parse_args(argv)
    import dtaidistance
    import numba
    import tslearn

    sizes = [400] if args.quick else [400, 2000]
    ns = [400] if args.quick else [400, 4000]
    gammas = [1.0] if args.quick else [0.1, 1.0]
    metrics = ["euclidean", WindowedPearson(5), WindowedPearson(20), WindowedPearson(50)]
    steps = 500 if args.quick else 3000
    repeat = 3 if args.quick else args.repeat
    total = len(sizes) * (len(gammas) + 1) + len(ns) * len(metrics) + 2
    res = {"command": "python benchmarks/dtw_speed.py" + (" --quick" if args.quick else ""),
           "cpu": _cpu_model(), "nproc": os.cpu_count(), "loadavg": " ".join(f"{v:.1f}" for v in os.getloadavg()),
           "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
           "versions": {"pace_twin": pace_twin.__version__, "numpy": np.__version__, "numba": numba.__version__,
                        "tslearn": tslearn.__version__, "dtaidistance": dtaidistance.__version__},
           "parameters": {"sizes": sizes, "gammas": gammas, "online_n": ns, "online_steps": steps,
                          "online_gamma": args.gamma, "repeat": repeat}}
    with tqdm(total=total, desc="dtw_speed", leave=False) as progress:
        res["offline"] = offline(sizes, gammas, repeat, progress)
        res["online"] = online(ns, metrics, args.gamma, steps, 20 if args.quick else 40, 2 if args.quick else 3,
                               progress)
        res["batch"] = batch(400, 400, 64, ["euclidean", WindowedPearson(20)], args.gamma,
                             max(2, repeat // 2), progress)
    text = report(res)
    print(text)
    if args.out:
        from pace_twin.files import atomic_write_text

        atomic_write_text(args.out, json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
