"""Policy evaluation over seeds: per-episode records, then the paper's tables (Tables 3 and 4).

``evaluate`` runs each policy on the same seeds (same seed, same world for every policy) and returns an
:class:`Evaluation`: ``records`` (one dict per policy and seed) kept apart from ``summary`` (mean and
95 % interval per policy of the cost and, per joint action A1..A3, of the human and robot waits). The
intervals are Student t, or the BCa bootstrap for skewed samples (:func:`pace_twin.stats.mean_interval`,
each says which in ``method``); :func:`paired_costs` compares policies seed by seed on the seeds they share.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pace_twin.files import atomic_write_text, staged_folder
from pace_twin.provenance import library_versions
from pace_twin.stats import METHODS_NOTE, mean_interval, paired_difference
from pace_twin.tasks.chair_assembly import JOINT_IDS
from pace_twin.tasks.records import EpisodeRecord, JointWaits, StepInfo

__all__ = ["Evaluation", "evaluate", "run_episode", "aggregate", "paired_costs"]

WAIT_KEYS = ("human_wait", "robot_wait")
#: The policy others are compared with, seed by seed, where it was evaluated (the paper's method).
REFERENCE = "pace"


def run_episode(env, policy, seed: int) -> EpisodeRecord:
    """One episode of ``policy`` in ``env`` on ``seed``: cost, waits per joint action, decisions."""
    info: StepInfo
    obs, info = env.reset(seed=int(seed))
    policy.reset(seed=int(seed))
    total = 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs, info))
        total -= float(reward)
    waits = {jid: JointWaits(human_wait=float(info["waits"][jid]["human_wait"]),
                             robot_wait=float(info["waits"][jid]["robot_wait"])) for jid in JOINT_IDS}
    return EpisodeRecord(policy=policy.name, seed=int(seed), cost=total, decisions=int(info["decision_count"]),
                         time=float(info["time"]), truncated=bool(truncated),
                         **waits)  # type: ignore[typeddict-item]  # A1..A3: JOINT_IDS


def _stat(values) -> dict:
    s = mean_interval(values)
    return {"mean": s.mean, "ci95": [s.lo, s.hi], "method": s.method}


def aggregate(records: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """``{policy: {"cost": {"mean", "ci95"}, "A1": {"human_wait": {...}, "robot_wait": {...}}, ..., "n": k}}``."""
    by_policy: dict[str, list[Mapping[str, Any]]] = {}
    for r in records:
        by_policy.setdefault(r["policy"], []).append(r)
    out = {}
    for name, rs in by_policy.items():
        entry: dict[str, Any] = {"cost": _stat([r["cost"] for r in rs])}
        for jid in JOINT_IDS:
            entry[jid] = {k: _stat([r[jid][k] for r in rs]) for k in WAIT_KEYS}
        entry["n"] = len(rs)
        entry["truncated"] = int(sum(r["truncated"] for r in rs))
        out[name] = entry
    return out


def paired_costs(records: Iterable[Mapping[str, Any]], reference: str) -> dict[str, Any]:
    """``{policy: {"mean", "ci95", "n", "method"}}``: the cost of each policy minus that of ``reference``,
    paired on the seeds both ran (negative: cheaper than the reference). Empty without the reference."""
    costs: dict[str, dict[int, float]] = {}
    for r in records:
        costs.setdefault(r["policy"], {})[int(r["seed"])] = float(r["cost"])
    if reference not in costs:
        return {}
    return {name: paired_difference(c, costs[reference]).to_dict() for name, c in costs.items()
            if name != reference and set(c) & set(costs[reference])}


@dataclass
class Evaluation:
    """Per-episode ``records`` and their ``summary`` (see :func:`aggregate`), plus what made them."""

    records: list[Any]  # EpisodeRecord
    summary: dict
    meta: dict = field(default_factory=dict)

    def table_rows(self) -> list[list[str]]:
        header = ["policy"] + [f"{j} {k.replace('_', ' ')} (s)" for j in JOINT_IDS for k in WAIT_KEYS] + ["cost"]
        rows = [header]
        for name, e in self.summary.items():
            cells = [name]
            for jid in JOINT_IDS:
                for k in WAIT_KEYS:
                    cells.append(_fmt(e[jid][k]))
            cells.append(_fmt(e["cost"]))
            rows.append(cells)
        return rows

    def to_markdown(self) -> str:
        rows = self.table_rows()
        lines = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
        lines += ["| " + " | ".join(r) + " |" for r in rows[1:]]
        m = self.meta
        lines.append("")
        lines.append(f"Mean ± 95 % interval half-width over {m.get('n_seeds')} seeds, split {m.get('split')!r}, "
                     f"lambda = {m.get('lam')}. {METHODS_NOTE}")
        reference = REFERENCE if REFERENCE in self.summary else next(iter(self.summary), None)
        paired = paired_costs(self.records, reference) if reference else {}
        if paired:
            lines.append("")
            lines.append(f"Cost minus {reference}'s, paired on shared seeds: " + "; ".join(
                f"{name} {d['mean']:+.2f} [{d['ci95'][0]:+.2f}, {d['ci95'][1]:+.2f}] ({d['method']}, n={d['n']})"
                for name, d in paired.items()) + ".")
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        cols = ["policy", "metric", "mean", "ci95_lo", "ci95_hi", "n"]
        lines = [",".join(cols)]
        for name, e in self.summary.items():
            metrics = [("cost", e["cost"])] + [(f"{j}.{k}", e[j][k]) for j in JOINT_IDS for k in WAIT_KEYS]
            for metric, s in metrics:
                lines.append(f"{name},{metric},{s['mean']:.6f},{s['ci95'][0]:.6f},{s['ci95'][1]:.6f},{e['n']}")
        return "\n".join(lines) + "\n"

    def save(self, out: str | Path) -> None:
        """Write ``results.json`` (summary + ``meta``), ``results.md``, ``results.csv``, ``episodes.csv``
        (staged, so all four appear together or none)."""
        with staged_folder(out) as stage:
            self._write(stage)

    def _write(self, out: Path) -> None:
        doc = {**self.summary, "meta": self.meta}
        atomic_write_text(out / "results.json", json.dumps(doc, indent=2) + "\n")
        atomic_write_text(out / "results.md", self.to_markdown())
        atomic_write_text(out / "results.csv", self.to_csv())
        cols = ["policy", "seed", "cost", "decisions", "time", "truncated"] + [f"{j}.{k}" for j in JOINT_IDS for k in WAIT_KEYS]
        lines = [",".join(cols)]
        for r in self.records:
            vals = [r["policy"], str(r["seed"]), f"{r['cost']:.6f}", str(r["decisions"]), f"{r['time']:.4f}",
                    str(int(r["truncated"]))] + [f"{r[j][k]:.6f}" for j in JOINT_IDS for k in WAIT_KEYS]
            lines.append(",".join(vals))
        atomic_write_text(out / "episodes.csv", "\n".join(lines) + "\n")


def _fmt(s: dict) -> str:
    return f"{s['mean']:.2f} ± {(s['ci95'][1] - s['ci95'][0]) / 2:.2f}"


def evaluate(policy_names: Sequence[str | object], seeds: int | Iterable[int], split: str = "test", *,
             env_id: str = "pace_twin/PaceAssembly-v0", env_kwargs: dict | None = None,
             policy_params: dict[str, dict] | None = None, progress: bool = True) -> Evaluation:
    """Run each policy on every seed and aggregate.

    Args:
        policy_names: registry names for :func:`pace_twin.policies.make` or policy objects.
        seeds: an int ``n`` (seeds 0..n-1) or the seeds themselves.
        split: demonstrations the episodes replay (``train`` or ``test``, ...).
        env_id: the Gymnasium id (``pace_twin/PaceAssembly-v0`` or ``pace_twin/PaceTwin-v0``).
        env_kwargs: extra environment options (e.g. ``lam``, ``dataset``, ``durations``), on top of the
            options each policy needs (its ``env_kwargs``: estimator, phase).
        policy_params: per policy name, keyword parameters for :func:`pace_twin.policies.make`.
        progress: show a tqdm bar.
    """
    import gymnasium as gym
    from tqdm.auto import tqdm

    import pace_twin.envs  # noqa: F401  (registers the environments)
    from pace_twin.policies import make

    seeds = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds: expected at least one seed")
    env_kwargs = dict(env_kwargs or {})
    policy_params = dict(policy_params or {})
    policies: list[Any] = [make(p, **policy_params.get(p, {})) if isinstance(p, str) else p for p in policy_names]
    if "lam" in env_kwargs:
        for p in policies:
            if hasattr(p, "lam"):
                p.lam = float(env_kwargs["lam"])
    records: list[EpisodeRecord] = []
    durations = None
    t0 = time.perf_counter()
    bar = tqdm(total=len(seeds) * len(policies), desc=f"eval {split}", unit="ep", disable=not progress)
    for policy in policies:
        kwargs = {**policy.env_kwargs, **env_kwargs, "split": split}
        env = gym.make(env_id, disable_env_checker=True, **kwargs)
        if durations is None and hasattr(env.unwrapped, "durations"):
            durations = env.unwrapped.durations.to_dict()
        bar.set_postfix_str(policy.name)
        for s in seeds:
            records.append(run_episode(env, policy, s))
            bar.update()
        env.close()
    bar.close()
    meta = {
        "split": split,
        "env_id": env_id,
        "n_seeds": len(seeds),
        "seeds": [seeds[0], seeds[-1]] if seeds == list(range(seeds[0], seeds[0] + len(seeds))) else seeds,
        "lam": float(env_kwargs.get("lam", 3.0)),
        "policies": {p.name: {"env_kwargs": dict(p.env_kwargs),
                              **({"config": {k: p.config[k] for k in ("timesteps", "seed", "command", "estimator_resolved")
                                             if k in p.config}} if hasattr(p, "config") else {})} for p in policies},
        "durations": durations,
        "env_kwargs": {k: (v if isinstance(v, (int, float, str, bool)) else repr(v)) for k, v in env_kwargs.items()},
        "versions": library_versions(("pace-twin", "gymnasium", "numpy", "stable-baselines3")),
        "wall_time_s": round(time.perf_counter() - t0, 2),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "ci95": METHODS_NOTE,
    }
    return Evaluation(records, aggregate(records), meta)
