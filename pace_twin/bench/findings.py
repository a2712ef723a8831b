"""The paper's findings, checked against this run's tables: one row per finding, reproduced or not, with
the numbers that decide it.

No cells of its own: it runs after the other parts and reads the tables they wrote (``phase_mse_exact``,
``completion_mae``, ``assembly_test``); a finding whose table is missing is reported as not measured.

=======================================================  =================================================
finding (paper)                                          reproduced when (this run's tables)
=======================================================  =================================================
OE-DTW poor                                              in every task, OE-DTW-EU's and OE-DTW-WP's overall
                                                         phase MSE exceed OS-DTW-EU's and OS-DTW-WP's
OS-DTW-EU best in rail and screw placing                 lowest overall phase MSE of all estimators in both
OS-DTW-WP best in screwing                               lowest overall phase MSE of all estimators there
hybrid at least as good as nominal and linear            for every (task, DTW estimator): hybrid MAE <=
                                                         min(nominal, linear) overall (0.1 % tolerance)
baseline error grows with the quartile                   the time-only baseline's MSE Q1 <= Q2 <= Q3 <= Q4
                                                         in every task
PACE < PACE w/o phase                                    PACE's mean cost (test split) is below PACE w/o
                                                         phase's by more than the larger 95 % half-width
PACE w/EU no better than PACE w/o phase                  PACE w/EU's mean cost is not below PACE w/o
                                                         phase's by more than the larger 95 % half-width
robot idle cut vs PACE w/o phase, no more human waiting  PACE's robot wait (A1-A3) below PACE w/o phase's
                                                         and its human wait not above it (paper: about a
                                                         third less with real users)
=======================================================  =================================================
"""

from __future__ import annotations

import json
from typing import cast

from pace_twin.bench.cells import CellRun
from pace_twin.bench.report import Report, Table

__all__ = ["plan", "aggregate", "FINDINGS"]

FINDINGS = ("OE-DTW poor", "OS-DTW-EU best in rail and screw placing", "OS-DTW-WP best in screwing",
            "hybrid at least as good as nominal and linear", "baseline error grows with the quartile",
            "PACE < PACE w/o phase", "PACE w/EU no better than PACE w/o phase",
            "robot idle cut vs PACE w/o phase without more human waiting")
_DTW = ("oe-dtw-eu", "oe-dtw-wp", "os-dtw-eu", "os-dtw-wp")
#: Relative difference of two MAEs counted as equal (a hybrid that never switches can differ from nominal
#: in the last digits).
_SAME = 1e-3


def plan(config) -> list:
    return []


def _load(report: Report, name: str):
    path = report.out / "tables" / f"{name}.json"
    return json.loads(path.read_text())["rows"] if path.is_file() else None


def _phase_rows(phase) -> list[tuple[bool | None, str]]:
    if not phase:
        return [(None, "phase_mse_exact not measured")] * 4
    mse = {(r[0], r[1]): r[6] for r in phase}
    quart = {(r[0], r[1]): r[2:6] for r in phase}
    tasks = list(dict.fromkeys(r[0] for r in phase))
    out: list[tuple[bool | None, str]] = []
    # OE-DTW poor
    ok: bool | None = True
    notes = []
    for t in tasks:
        oe = [mse.get((t, e)) for e in ("oe-dtw-eu", "oe-dtw-wp")]
        os_ = [mse.get((t, e)) for e in ("os-dtw-eu", "os-dtw-wp")]
        if None in oe + os_:
            ok = None
            continue
        ok = ok and min(cast("list[float]", oe)) > max(cast("list[float]", os_)) if ok is not None else None
        notes.append(f"{t}: OE {oe[0]:.3g}/{oe[1]:.3g} vs OS {os_[0]:.3g}/{os_[1]:.3g}")
    out.append((ok, "; ".join(notes) + " (EU/WP)"))

    def best(t):
        cands = {e: v for (task, e), v in mse.items() if task == t}
        return min(cands, key=cands.get) if cands else None

    placing = [t for t in ("rail_placing", "screw_placing") if t in tasks]
    out.append((all(best(t) == "os-dtw-eu" for t in placing) if placing else None,
                "; ".join(f"{t}: best {best(t)} {mse[(t, best(t))]:.3g}, OS-DTW-EU {mse.get((t, 'os-dtw-eu'), float('nan')):.3g}"
                          for t in placing) or "not measured"))
    out.append((best("screwing") == "os-dtw-wp" if "screwing" in tasks else None,
                f"screwing: best {best('screwing')} {mse[('screwing', best('screwing'))]:.3g}, OS-DTW-WP "
                f"{mse.get(('screwing', 'os-dtw-wp'), float('nan')):.3g}, OS-DTW-EU "
                f"{mse.get(('screwing', 'os-dtw-eu'), float('nan')):.3g}" if "screwing" in tasks else "not measured"))
    grows = {t: quart[(t, "nominal")] for t in tasks if (t, "nominal") in quart}
    out.append((all(all(a <= b for a, b in zip(q, q[1:])) for q in grows.values()) if grows else None,
                "; ".join(f"{t}: " + " / ".join(f"{v:.3g}" for v in q) for t, q in grows.items()) or "not measured"))
    return out


def _completion_row(completion) -> tuple[bool | None, str]:
    if not completion:
        return None, "completion_mae not measured"
    mae = {(r[0], r[1], r[2]): r[7] for r in completion}
    pairs = sorted({(t, e) for t, e, _ in mae if e in _DTW})
    good = [(t, e) for t, e in pairs if mae.get((t, e, "hybrid"), float("inf"))
            <= min(mae.get((t, e, "nominal"), float("inf")), mae.get((t, e, "linear"), float("inf"))) * (1 + _SAME)]
    worst = max(pairs, key=lambda p: mae[(*p, "hybrid")] - min(mae[(*p, "nominal")], mae[(*p, "linear")]),
                default=None)
    note = f"{len(good)} of {len(pairs)} (task, DTW estimator) pairs"
    if worst is not None:
        note += (f"; largest excess: {worst[0]} {worst[1]} hybrid {mae[(*worst, 'hybrid')]:.3g} s vs nominal "
                 f"{mae[(*worst, 'nominal')]:.3g} / linear {mae[(*worst, 'linear')]:.3g}")
    return (len(good) == len(pairs)) if pairs else None, note


def _assembly_rows(assembly) -> list[tuple[bool | None, str]]:
    by = {r[0]: r for r in assembly or []}
    if not {"pace", "no-phase"} <= set(by):
        return [(None, "assembly_test not measured")] * 3
    pace, nop = by["pace"], by["no-phase"]
    margin = max(pace[8], nop[8])
    out = [(pace[7] < nop[7] - margin,
            f"cost PACE {pace[7]:.2f} ± {pace[8]:.2f} vs PACE w/o phase {nop[7]:.2f} ± {nop[8]:.2f}")]
    if "pace-eu" in by:
        eu = by["pace-eu"]
        margin = max(eu[8], nop[8])
        out.append((eu[7] >= nop[7] - margin,
                    f"cost PACE w/EU {eu[7]:.2f} ± {eu[8]:.2f} vs PACE w/o phase {nop[7]:.2f} ± {nop[8]:.2f}"))
    else:
        out.append((None, "pace-eu not evaluated"))
    robot = {k: sum(by[k][i] for i in (2, 4, 6)) for k in ("pace", "no-phase")}
    human = {k: sum(by[k][i] for i in (1, 3, 5)) for k in ("pace", "no-phase")}
    cut = 1 - robot["pace"] / robot["no-phase"] if robot["no-phase"] > 0 else float("nan")
    out.append((robot["pace"] < robot["no-phase"] and human["pace"] <= human["no-phase"],
                f"robot wait {robot['pace']:.2f} vs {robot['no-phase']:.2f} s ({100 * cut:.0f} % less; paper: "
                f"about a third less), human wait {human['pace']:.2f} vs {human['no-phase']:.2f} s"))
    return out


def aggregate(config, run: CellRun, report: Report) -> dict:
    phase = _phase_rows(_load(report, "phase_mse_exact"))  # in FINDINGS order, the completion row 4th
    results = [*phase[:3], _completion_row(_load(report, "completion_mae")), phase[3],
               *_assembly_rows(_load(report, "assembly_test"))]
    rows = [[name, {True: "yes", False: "no", None: "not measured"}[ok], note]
            for name, (ok, note) in zip(FINDINGS, results)]
    table = Table("paper_findings", "The paper's findings in this run (phase: test split against the exact phase; "
                  "assembly: test split)", ["finding", "reproduced", "numbers"], rows)
    held = [r[0] for r in rows if r[1] == "yes"]
    table.reading = (f"{len(held)} of {len(rows)} findings reproduced"
                     + (f" ({', '.join(held)})" if held else "") + "; "
                     + f"not reproduced: {', '.join(r[0] for r in rows if r[1] == 'no') or 'none'}.")
    report.section("The paper's findings", "Each row is computed from the tables above (definitions: "
                   "`pace_twin/bench/findings.py`). Not a target: the data are generated from published figures "
                   "about people and sensors, never tuned towards these outcomes.")
    report.table(table)
    return {"paper_findings": table.to_json()}
