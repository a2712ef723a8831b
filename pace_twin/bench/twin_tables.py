"""The twin part's tables, computed from per-episode records alone (no physics: testable on synthetic ones).

A *twin record* is one episode of one policy in the twin (written by :func:`pace_twin.bench.twin.run_cell`):
``policy``, ``seed``, ``cost``, ``A1``..``A3`` (``{"human_wait", "robot_wait"}`` in s), ``truncated``,
``end_reason`` (None when the assembly was completed, else why the episode ended early), ``faults``
(the fault options the episode ran with, or None), ``safety`` (the driver's safety figures, or None where
the twin does not report them), ``robot_durations`` (``{kind: [s, ...]}``) and ``human_durations``
(``{human-only action: s}``). A *POMDP record* is the same seed and policy in ``PaceAssembly-v0``:
``policy``, ``seed``, ``cost``, ``A1``..``A3`` and ``human_durations`` (the durations it drew).

Every interval here is Student t at 95 % (:func:`pace_twin.stats.t_interval`), paired over the seeds both
samples share where two samples are compared (:func:`pace_twin.stats.paired_difference` with
``method="t"``); none is given from fewer than two values.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from pace_twin.bench.report import Table
from pace_twin.stats import Interval, paired_difference, t_interval
from pace_twin.tasks.chair_assembly import JOINT_IDS

__all__ = ["MEASURES", "REFERENCE", "SAFETY_KEYS", "measure", "waits_table", "safety_table", "durations_table",
           "ended_early_table", "paired_table", "twin_vs_pomdp_table", "faults_effect_table", "human_timings_matched", "NA"]

#: What the tables compare per episode: the human's and the robot's waits over A1-A3 (s) and the cost.
MEASURES = ("human_wait", "robot_wait", "cost")
_WORDS = {"human_wait": "human wait", "robot_wait": "robot wait", "cost": "cost"}
#: The policy the others are compared with, seed by seed (the paper compares PACE with PACE w/o phase).
REFERENCE = "no-phase"
#: The driver's per-episode safety figures (speed and separation monitoring).
SAFETY_KEYS = ("min_separation_m", "time_below_protective_s", "protective_stops", "robot_human_contacts")
#: Shown where a figure is not reported by the twin that ran.
NA = "n/a"


def measure(record: dict, name: str) -> float:
    """``name`` (one of :data:`MEASURES`) of one episode record: waits summed over the joint actions."""
    if name == "cost":
        return float(record["cost"])
    return float(sum(record[j][name] for j in JOINT_IDS))


def _half(iv: Interval) -> float:
    return iv.half_width if iv.n >= 2 else float("nan")


def _ordered(labels: Iterable[str], order: Sequence[str]) -> list[str]:
    labels = set(labels)
    return [lab for lab in order if lab in labels] + sorted(labels - set(order))


def _by_policy(records: Iterable[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in records:
        out.setdefault(r["policy"], []).append(r)
    return out


def waits_table(name: str, title: str, records: list[dict], order: Sequence[str]) -> Table:
    """Per policy: human wait, robot wait and cost (mean, t 95 % half-width), episodes ended early, episodes."""
    groups = _by_policy(records)
    rows = []
    for label in _ordered(groups, order):
        rs = groups[label]
        row: list = [label]
        for m in MEASURES:
            iv = t_interval([measure(r, m) for r in rs])
            row += [iv.mean, _half(iv)]
        rows.append([*row, sum(r.get("end_reason") is not None for r in rs), len(rs)])
    cols = ["policy", "human wait (s)", "±95%", "robot wait (s)", "±95%", "cost", "±95%", "ended early",
            "episodes"]
    table = Table(name, title, cols, rows, floatfmt=".2f")
    table.reading = _waits_reading(rows)
    return table


def _waits_reading(rows: list[list]) -> str:
    if not rows:
        return "No episodes."
    by = {r[0]: r for r in rows}
    fair = [r for r in rows if r[0] != "oracle"] or rows
    best = min(fair, key=lambda r: r[5])
    text = [f"lowest mean cost without hindsight: {best[0]} ({best[5]:.1f} ± {best[6]:.1f})"]
    if "oracle" in by:
        text.append(f"oracle (hindsight) {by['oracle'][5]:.1f}")
    if "pace" in by and REFERENCE in by:
        p, q = by["pace"], by[REFERENCE]
        apart = abs(p[5] - q[5]) > (0 if math.isnan(p[6] + q[6]) else p[6] + q[6])
        text.append(f"PACE {p[5]:.1f} ± {p[6]:.1f} vs PACE w/o phase {q[5]:.1f} ± {q[6]:.1f}: the unpaired "
                    f"intervals {'do not overlap' if apart else 'overlap'} (the paired table decides)")
    early = sum(r[7] for r in rows)
    text.append(f"{early} of {sum(r[8] for r in rows)} episodes ended early")
    return "; ".join(text) + "."


def _figure_values(rs: list[dict], key: str) -> list[float]:
    out = []
    for r in rs:
        value = (r.get("safety") or {}).get(key)
        if value is not None and math.isfinite(float(value)):
            out.append(float(value))
    return out


def safety_table(records: list[dict], order: Sequence[str]) -> Table:
    """Per policy: minimum separation (mean over episodes and lowest), time below the protective distance,
    protective stops per episode, robot-human contacts; :data:`NA` where the twin reports none."""
    groups = _by_policy(records)
    rows = []
    for label in _ordered(groups, order):
        rs = groups[label]
        sep = _figure_values(rs, "min_separation_m")
        below = _figure_values(rs, "time_below_protective_s")
        stops = _figure_values(rs, "protective_stops")
        contacts = _figure_values(rs, "robot_human_contacts")

        def mean_half(values):
            if not values:
                return [NA, NA]
            iv = t_interval(values)
            return [iv.mean, _half(iv)]

        rows.append([label, *mean_half(sep), min(sep) if sep else NA, *mean_half(below), *mean_half(stops),
                     int(sum(contacts)) if contacts else NA,
                     int(sum(c > 0 for c in contacts)) if contacts else NA,
                     sum(r.get("safety") is not None for r in rs)])
    cols = ["policy", "min separation (m)", "±95%", "lowest (m)", "time below protective (s)", "±95%",
            "protective stops", "±95%", "robot-human contacts", "episodes with contact", "episodes reported"]
    table = Table("twin_safety", "Speed and separation monitoring in the twin (per episode; mean, t 95 % "
                  "half-width)", cols, rows, floatfmt=".3g", headline=False)
    reported = [r for r in rows if r[-1]]
    if not reported:
        table.reading = ("This twin reports no safety figures (no `safety` in its episode summary): every "
                         "entry is n/a.")
    else:
        touched = [f"{r[0]} ({r[8]} in {r[9]} episodes)" for r in reported if isinstance(r[8], int) and r[8] > 0]
        measured = [r for r in reported if not isinstance(r[3], str)]
        closest: list | None = min(measured, key=lambda r: r[3]) if measured else None
        counted = [r for r in reported if not isinstance(r[6], str)]
        most: list | None = max(counted, key=lambda r: r[6]) if counted else None
        parts = ["robot-human contacts: " + (", ".join(touched) if touched else "none")]
        if closest is not None:
            parts.append(f"closest approach {closest[3]:.3f} m ({closest[0]})")
        if most is not None:
            parts.append(f"most protective stops per episode: {most[0]} ({most[6]:.2f})")
        table.reading = "; ".join(parts) + "."
    return table


def _task_means() -> dict[str, float]:
    """The duration model's means (s) under the kinds of :func:`pace_twin.bench.twin.robot_durations`."""
    from pace_twin.tasks import JOINT_ACTIONS, DurationModel

    task = DurationModel.from_task()
    out = {"sort": float(np.mean([g[0] for g in task.robot_task]))}
    for j, joint in enumerate(JOINT_ACTIONS):
        for kind in ("prepare", "joint", "homing"):
            out[f"{kind} {joint.id}"] = float(getattr(task, kind)[j][0])
    return out


def durations_table(records: list[dict], order: Sequence[str]) -> Table:
    """Per policy and kind of robot action: mean, standard deviation and count of the measured durations,
    beside the task model's mean."""
    expected = _task_means()
    kinds = list(expected)
    groups = _by_policy(records)
    rows = []
    for label in _ordered(groups, order):
        pooled: dict[str, list[float]] = {}
        for r in groups[label]:
            for kind, values in r["robot_durations"].items():
                pooled.setdefault(kind, []).extend(float(v) for v in values)
        for kind in sorted(pooled, key=lambda k: (kinds.index(k) if k in kinds else len(kinds), k)):
            v = pooled[kind]
            std = float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")
            rows.append([label, kind, round(float(np.mean(v)), 6), round(std, 6) if len(v) > 1 else std, len(v),
                         expected.get(kind, float("nan"))])  # rounded: no 1e-15 spread from float sums
    table = Table("twin_robot_durations", "Robot action durations measured in the twin, per policy",
                  ["policy", "robot action", "mean (s)", "std (s)", "n", "task model mean (s)"], rows,
                  floatfmt=".3g", headline=False)
    table.reading = _durations_reading(rows)
    return table


def _durations_reading(rows: list[list]) -> str:
    if not rows:
        return "No robot action completed."
    spread: dict[str, list[float]] = {}
    means: dict[str, list[tuple[float, int]]] = {}
    for _, kind, mean, std, n, _ in rows:
        if n > 1:
            spread.setdefault(kind, []).append(std)
        means.setdefault(kind, []).append((mean, n))
    fixed = [k for k, s in spread.items() if max(s) < 1e-6]
    varied = {k: max(s) for k, s in spread.items() if max(s) >= 1e-6}
    text = []
    if varied:
        text.append("spread (largest std over policies): " + ", ".join(f"{k} {s:.2f} s" for k, s in varied.items()))
    if fixed:
        text.append("no spread at all (the same duration in every episode): " + ", ".join(fixed))
    expected = {r[1]: r[5] for r in rows}
    far = []
    for kind, ms in means.items():
        pooled = sum(m * n for m, n in ms) / sum(n for _, n in ms)
        if math.isfinite(expected[kind]) and abs(pooled - expected[kind]) > 0.25 * expected[kind]:
            far.append(f"{kind} ({pooled:.1f} s vs {expected[kind]:.1f} s)")
    text.append("more than 25 % from the task model: " + (", ".join(far) if far else "none"))
    return "; ".join(text) + "."


def ended_early_table(records: list[dict], order: Sequence[str]) -> Table:
    """Per policy: episodes, episodes that ended before the assembly was done, and why (counted)."""
    groups = _by_policy(records)
    rows: list[list] = []
    for label in _ordered(groups, order):
        reasons: dict[str, int] = {}
        for r in groups[label]:
            if r.get("end_reason") is not None:
                reasons[r["end_reason"]] = reasons.get(r["end_reason"], 0) + 1
        rows.append([label, len(groups[label]), sum(reasons.values()),
                     "; ".join(f"{why} ({n})" for why, n in sorted(reasons.items())) or "-"])
    table = Table("twin_ended_early", "Twin episodes that ended before the assembly was done",
                  ["policy", "episodes", "ended early", "reasons (episodes)"], rows, headline=False)
    early = sum(r[2] for r in rows)
    table.reading = (f"Every one of the {sum(r[1] for r in rows)} episodes completed the assembly." if not early
                     else f"{early} of {sum(r[1] for r in rows)} episodes ended early; their waits and cost "
                          "are those up to their end and stay in the other tables.")
    return table


def _values(records: Iterable[dict], m: str) -> dict[int, float]:
    return {int(r["seed"]): measure(r, m) for r in records}


def _paired(a: list[dict], b: list[dict]) -> dict[str, Interval]:
    """Per measure, the paired t interval of ``a - b`` over the seeds both ran."""
    return {m: paired_difference(_values(a, m), _values(b, m), method="t") for m in MEASURES}


def _row(ivs: dict[str, Interval]) -> list[float]:
    return [x for m in MEASURES for x in (ivs[m].mean, *_bounds(ivs[m]))]


def _clear(iv: Interval) -> bool:
    return iv.n >= 2 and (iv.lo > 0 or iv.hi < 0)


def paired_table(name: str, title: str, records: list[dict], order: Sequence[str],
                 reference: str = REFERENCE) -> Table | None:
    """Each policy minus ``reference`` on the seeds both ran: human wait, robot wait and cost, mean and
    paired t 95 % interval. None without the reference or another policy sharing a seed with it."""
    groups = _by_policy(records)
    if reference not in groups:
        return None
    ref = {m: _values(groups[reference], m) for m in MEASURES}
    rows, diffs = [], {}
    for label in _ordered(groups, order):
        if label == reference:
            continue
        if not {int(r["seed"]) for r in groups[label]} & set(ref["cost"]):
            continue
        ivs = diffs[label] = _paired(groups[label], groups[reference])
        rows.append([label, *_row(ivs), ivs["cost"].n])
    if not rows:
        return None
    cols = ["policy", *[c for m in MEASURES for c in (f"{_WORDS[m]} - {reference}", "95% lo", "95% hi")],
            "shared seeds"]
    table = Table(name, title, cols, rows, floatfmt=".2f", headline=True)
    cheaper = [f"{k} ({v['cost'].mean:+.2f} [{v['cost'].lo:+.2f}, {v['cost'].hi:+.2f}])" for k, v in diffs.items()
               if _clear(v["cost"]) and v["cost"].hi < 0]
    dearer = [k for k, v in diffs.items() if _clear(v["cost"]) and v["cost"].lo > 0]
    open_ = [k for k, v in diffs.items() if not _clear(v["cost"])]
    text = [f"cost minus {reference}'s, paired t 95 % over shared seeds: cheaper: {', '.join(cheaper) or 'none'}",
            f"dearer: {', '.join(dearer) or 'none'}", f"not resolved (interval contains 0): {', '.join(open_) or 'none'}"]
    if "pace" in diffs:
        c = diffs["pace"]["cost"]
        text.append(f"the paper's PACE < PACE w/o phase {'holds' if _clear(c) and c.hi < 0 else 'is not shown'} "
                    f"here (n = {c.n})")
    table.reading = "; ".join(text) + "."
    return table


def faults_effect_table(off: list[dict], on: list[dict], order: Sequence[str], faults_note: str) -> Table | None:
    """Per policy, faults on minus faults off in the twin on the same seeds (paired t 95 %): what the faults
    cost, which the POMDP cannot show. None without a shared seed."""
    a, b = _by_policy(on), _by_policy(off)
    rows, changed = [], []
    for label in _ordered(set(a) & set(b), order):
        if not {int(r["seed"]) for r in a[label]} & {int(r["seed"]) for r in b[label]}:
            continue
        ivs = _paired(a[label], b[label])
        rows.append([label, *_row(ivs), ivs["cost"].n])
        if _clear(ivs["cost"]):
            changed.append(f"{label} {ivs['cost'].mean:+.2f} [{ivs['cost'].lo:+.2f}, {ivs['cost'].hi:+.2f}] s")
    if not rows:
        return None
    cols = ["policy", *[c for m in MEASURES for c in (f"{_WORDS[m]} on - off", "95% lo", "95% hi")],
            "shared seeds"]
    table = Table("twin_faults_effect", f"Twin: faults on minus faults off on the same seeds ({faults_note})",
                  cols, rows, floatfmt=".2f", headline=False)
    table.reading = ("The faults change the cost (paired interval excluding 0) for "
                     + ("; ".join(changed) if changed else "no policy") + f" of {len(rows)}.")
    return table


def _bounds(iv: Interval) -> tuple[float, float]:
    return (iv.lo, iv.hi) if iv.n >= 2 else (float("nan"), float("nan"))


def human_timings_matched(twin: dict, pomdp: dict, tolerance_s: float) -> bool | None:
    """Whether every human-only action the twin episode completed took, within ``tolerance_s``, the duration
    the POMDP drew on the same seed; None when the two share no action."""
    shared = set(twin.get("human_durations") or {}) & set(pomdp.get("human_durations") or {})
    if not shared:
        return None
    return all(abs(twin["human_durations"][a] - pomdp["human_durations"][a]) <= tolerance_s for a in shared)


def twin_vs_pomdp_table(twin_records: list[dict], pomdp_records: list[dict], order: Sequence[str], *,
                        tolerance_s: float, faults_note: str) -> Table | None:
    """Per policy and fault setting: the twin minus the POMDP on the same seeds (human wait, robot wait,
    cost; mean and paired t 95 % interval), and on how many seeds the human timings matched.

    ``tolerance_s``: how close a twin human action's duration must be to the POMDP's draw to count as
    matched. ``faults_note``: the sentence about the faults-on run (its options, or why it did not run),
    appended to the reading. None when no seed is shared.
    """
    pomdp = {(r["policy"], int(r["seed"])): r for r in pomdp_records}
    groups: dict[tuple[str, bool], list[dict]] = {}
    for r in twin_records:
        if (r["policy"], int(r["seed"])) in pomdp:
            groups.setdefault((r["policy"], bool(r.get("faults"))), []).append(r)
    rows: list[list] = []
    verdicts: dict[bool, list[tuple[str, str, Interval]]] = {False: [], True: []}
    for label in _ordered({k[0] for k in groups}, order):
        for faults in (False, True):
            rs = groups.get((label, faults))
            if not rs:
                continue
            mates = [pomdp[(label, int(r["seed"]))] for r in rs]
            ivs = _paired(rs, mates)
            matched = [human_timings_matched(r, q, tolerance_s) for r, q in zip(rs, mates)]
            rows.append([label, "on" if faults else "off", *_row(ivs), len(rs),
                         f"{sum(x is True for x in matched)}/{len(rs)}"])
            verdicts[faults] += [(label, m, ivs[m]) for m in MEASURES]
    if not rows:
        return None
    cols = ["policy", "faults", *[c for m in MEASURES for c in (f"{_WORDS[m]} twin - POMDP", "95% lo", "95% hi")],
            "seeds", "human timings matched"]
    title = ("Twin minus POMDP on the same seeds (each seed given to `PaceAssembly-v0` and to the twin; paired "
             "t 95 %). Matched: the seed, the policy, the split replayed; a seed's human timings count as "
             f"matched where every human-only action took the POMDP's drawn duration within {tolerance_s:g} s "
             "(last column); the robot's times are the twin's own in the twin and the duration model's in the POMDP")
    table = Table("twin_vs_pomdp", title, cols, rows, floatfmt=".2f")
    table.reading = _agreement_sentence(verdicts, rows) + " " + faults_note
    return table


def _agreement_sentence(verdicts: dict[bool, list], rows: list[list]) -> str:
    text = []
    for faults, items in verdicts.items():
        if not items:
            continue
        judged = [(p, m, iv) for p, m, iv in items if iv.n >= 2]
        agree = [(p, m) for p, m, iv in judged if not _clear(iv)]
        apart = [(p, m, iv) for p, m, iv in judged if _clear(iv)]
        where = "faults on" if faults else "faults off"
        if not judged:
            text.append(f"With {where} there are too few shared seeds for an interval.")
            continue
        widths = sorted(iv.half_width for _, m, iv in judged if m == "cost") or [float("nan")]
        ns = sorted({iv.n for *_, iv in judged})
        seeds = f"{ns[0]}" if len(ns) == 1 else f"{ns[0]}-{ns[-1]}"
        s = (f"With {where}, the twin and the POMDP agree within the paired 95 % interval (it contains 0) for "
             f"{len(agree)} of {len(judged)} (policy, measure) pairs (cost half-widths {widths[0]:.1f}-"
             f"{widths[-1]:.1f} s over {seeds} seeds; by chance alone about 1 in 20 pairs would differ)")
        if apart:
            worst = max(apart, key=lambda x: abs(x[2].mean))
            s += (f"; they differ for {', '.join(f'{p} {_WORDS[m]}' for p, m, _ in apart)}, most in {worst[0]}'s "
                  f"{_WORDS[worst[1]]} ({worst[2].mean:+.2f} [{worst[2].lo:+.2f}, {worst[2].hi:+.2f}] s)")
        text.append(s + ".")
    matched = [r[-1] for r in rows if r[1] == "off"]
    k = sum(int(m.split("/")[0]) for m in matched)
    n = sum(int(m.split("/")[1]) for m in matched)
    if n:
        text.append(f"Human timings matched on {k} of {n} faults-off episodes"
                    + ("." if k == n else ": where they do not, the difference includes the human's timing, "
                       "not only the physics."))
    return " ".join(text)
