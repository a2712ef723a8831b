"""The replayed hand's largest per-step speed in twin episodes, and where it happens.

Records the mocap hand's target every physics step (wrapping ``HumanSide.move_hand``) with the human's
state and joint stage, and prints per seed the largest speed (m/s) between consecutive steps and the
transition it falls on::

    PYTHONPATH=$PWD python benchmarks/hand_jumps.py --seeds 0 1 2 3 4
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def hand_speeds(seed: int, policy: str = "explicit") -> dict:
    """One episode of ``policy`` on ``seed``: the largest per-step hand speed, m/s, its time and states."""
    from pace_twin.policies.twin import twin_runner
    from pace_twin.twin.human_side import HumanSide
    from pace_twin.twin.scene import TIMESTEP

    rows: list[tuple[float, np.ndarray, str]] = []
    original = HumanSide.move_hand

    def recording(self, target):
        original(self, target)
        rows.append((float(self.data.time), self.hand().copy(), f"{self.state.name}/{self.stage.name}/j{self.j}"))

    HumanSide.move_hand = recording
    try:
        summary = twin_runner(policy, seed).run()
    finally:
        HumanSide.move_hand = original
    t = np.array([r[0] for r in rows])
    p = np.array([r[1] for r in rows])
    # every move is for one physics step; between moves (the human pending) the hand stands still
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) / TIMESTEP
    top = np.argsort(v)[::-1][:5]
    return {"seed": seed, "max_speed_mps": float(v.max()), "t_s": float(t[top[0] + 1]),
            "top": [(round(float(v[i]), 2), round(float(t[i + 1]), 3), rows[i][2], rows[i + 1][2]) for i in top],
            "protective_stops": summary.get("protective_stops"), "end_reason": summary.get("end_reason")}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--policy", default="explicit")
    args = ap.parse_args()
    for s in args.seeds:
        print(json.dumps(hand_speeds(s, args.policy)), flush=True)
