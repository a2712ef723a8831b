"""The paper's-findings table (pace_twin.bench.findings) computed from fabricated part tables."""

from __future__ import annotations

import json

from pace_twin.bench.findings import FINDINGS, aggregate
from pace_twin.bench.report import Report, Table

TASKS = ("rail_placing", "screw_placing", "screwing")


def phase_rows(best_screwing: str):
    rows = []
    for t in TASKS:
        mse = {"nominal": 8e-3, "oe-dtw-eu": 5e-3, "oe-dtw-wp": 4e-3, "os-dtw-eu": 1e-3, "os-dtw-wp": 2e-3}
        if t == "screwing":
            mse[best_screwing] = 5e-4
        for e, v in mse.items():
            q = [v / 4, v / 2, v, 2 * v] if e == "nominal" else [v] * 4
            rows.append([t, e, *q, v, 24])
    return rows


def completion_rows(hybrid_wins: bool):
    rows = []
    for t in TASKS:
        for e in ("os-dtw-eu", "os-dtw-wp"):
            rows += [[t, e, "nominal", 0, 0, 0, 0, 2.0], [t, e, "linear", 0, 0, 0, 0, 3.0],
                     [t, e, "hybrid", 0, 0, 0, 0, 1.5 if hybrid_wins else 2.5]]
    return rows


def assembly_rows(pace_cost: float):
    # policy, A1 h, A1 r, A2 h, A2 r, A3 h, A3 r, cost, ±, episodes
    return [["no-phase", 1.0, 3.0, 0.0, 4.0, 0.5, 4.0, 16.0, 0.3, 1000],
            ["pace-eu", 1.0, 2.0, 0.0, 3.0, 0.5, 3.0, 15.0, 0.3, 1000],
            ["pace", 0.9, 2.0, 0.0, 2.0, 0.5, 2.0, pace_cost, 0.3, 1000]]


def twin_paired_rows(cost: float):
    # policy, then mean, 95 % lo, hi of human wait, robot wait and cost minus no-phase's, shared seeds
    return [["explicit", 30.0, 28.0, 32.0, -9.0, -9.5, -8.5, 81.0, 75.0, 87.0, 200],
            ["pace", 0.0, -0.2, 0.2, cost, cost - 1.5, cost + 1.5, cost, cost - 1.5, cost + 1.5, 200]]


def run(tmp_path, **tables):
    report = Report(tmp_path, "t")
    for name, rows in tables.items():
        report.table(Table(name, name, ["c"] * len(rows[0]), rows))
    aggregate(None, None, report)
    return {r[0]: r for r in json.loads((tmp_path / "tables" / "paper_findings.json").read_text())["rows"]}


def test_findings_follow_the_tables(tmp_path):
    rows = run(tmp_path, phase_mse_exact=phase_rows("os-dtw-wp"), completion_mae=completion_rows(True),
               assembly_test=assembly_rows(13.0), twin_paired=twin_paired_rows(0.4))
    assert list(rows) == list(FINDINGS)
    assert {k: v[1] for k, v in rows.items()} == {
        "OE-DTW poor": "yes", "OS-DTW-EU best in rail and screw placing": "yes", "OS-DTW-WP best in screwing": "yes",
        "hybrid at least as good as nominal and linear": "yes", "baseline error grows with the quartile": "yes",
        "PACE < PACE w/o phase": "yes", "PACE w/EU no better than PACE w/o phase": "no",
        "robot idle cut vs PACE w/o phase without more human waiting": "yes",
        "PACE < PACE w/o phase in the twin": "no"}
    assert "cost +0.40 [-1.10, +1.90] s, paired over 200 seeds" in rows["PACE < PACE w/o phase in the twin"][2]
    assert "(45 % less;" in rows["robot idle cut vs PACE w/o phase without more human waiting"][2]


def test_findings_that_do_not_hold_or_were_not_measured(tmp_path):
    rows = run(tmp_path, phase_mse_exact=phase_rows("os-dtw-eu"), completion_mae=completion_rows(False))
    assert rows["OS-DTW-WP best in screwing"][1] == "no"
    assert rows["hybrid at least as good as nominal and linear"][1] == "no"
    assert rows["PACE < PACE w/o phase"][1] == "not measured"
    assert rows["PACE < PACE w/o phase in the twin"][1] == "not measured"


def test_the_twin_finding_holds_when_the_paired_interval_lies_below_zero(tmp_path):
    rows = run(tmp_path, twin_paired=twin_paired_rows(-2.0))
    assert rows["PACE < PACE w/o phase in the twin"][1] == "yes"
