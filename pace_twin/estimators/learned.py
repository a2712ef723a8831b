"""``gru-phase``: a small learned causal phase regressor (a GRU), trained with augmentation, shipped.

The network reads, per sample, features relative to the action's reference, so one set of weights
serves every action (and any dataset):

- ``anchors`` soft assignments of the sample to the reference at evenly spaced phases:
  ``softmax_k(-|x - r(k / (K - 1))|^2 / (2 s^2))`` with ``s`` the reference's spatial spread
  (RMS distance of its samples from their mean) times ``0.25``;
- the elapsed time over the nominal duration ``t / t_bar`` (clipped at 3);
- the hand speed over the reference's mean speed (clipped at 5).

A one-layer GRU (``hidden`` units) and a linear read-out with a sigmoid give the phase. Training
(:func:`train`, ``python scripts/train_gru_phase.py``): the training split of every action
of the built-in dataset, labelled by each demonstration's offline Soft-DTW alignment to its reference
(:func:`pace_twin.estimators.bayes.aligned_phases`: labels need no generator truth), augmented afresh
every epoch (mini-batches of 10 sequences) with a random smooth monotone time warp (labels warped with it), a 3-D offset (sd 2 cm), a
gain about the reference's mean (sd 5 %), and white noise (sd 5 mm); Adam, MSE, one torch thread,
everything drawn from the seed (``torch.use_deterministic_algorithms``), so a seed gives the same
weights. The shipped weights (``gru_phase.npz``) and their provenance (``gru_phase.json``: command,
seed, data fingerprint, versions, seconds, losses) sit beside this module.

Inference runs one sample at a time in NumPy (the GRU equations of ``torch.nn.GRU``; a test checks
both agree), deterministic. Per-step cost: ``O(anchors * d + hidden * (hidden + features))``, ~10-20 us.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from pace_twin.estimators.base import BaseEstimator
from pace_twin.estimators.completion import t_bar as nominal_duration

if TYPE_CHECKING:
    from pace_twin.data import Dataset

_log = logging.getLogger(__name__)

__all__ = ["GRUPhaseEstimator", "train", "WEIGHTS", "PROVENANCE", "Featuriser"]

WEIGHTS = Path(__file__).with_name("gru_phase.npz")
PROVENANCE = Path(__file__).with_name("gru_phase.json")
SPREAD = 0.25


class Featuriser:
    """The per-sample features of one action (see the module docstring); ``dim = anchors + 2``."""

    def __init__(self, reference: np.ndarray, t_bar: float, dt: float, anchors: int):
        self.anchors_pos = np.stack([np.interp(np.linspace(0, 1, anchors), np.linspace(0, 1, len(reference)),
                                               reference[:, k]) for k in range(reference.shape[1])], axis=1)
        spread = float(np.sqrt(((reference - reference.mean(axis=0)) ** 2).sum(axis=1).mean()))
        self.inv_2s2 = 1.0 / (2.0 * max(SPREAD * spread, 1e-6) ** 2)
        speed = np.linalg.norm(np.diff(reference, axis=0), axis=1).mean() / dt
        self.inv_speed = 1.0 / max(float(speed), 1e-9)
        self.step = dt / t_bar
        self.dt = dt
        self.dim = anchors + 2

    def one(self, x: np.ndarray, prev: np.ndarray | None, i: int) -> np.ndarray:
        d2 = ((self.anchors_pos - x) ** 2).sum(axis=1) * self.inv_2s2
        w = np.exp(-(d2 - d2.min()))
        speed = 0.0 if prev is None else float(np.linalg.norm(x - prev)) / self.dt * self.inv_speed
        return np.concatenate([w / w.sum(), [min(i * self.step, 3.0), min(speed, 5.0)]])

    def many(self, xs: np.ndarray) -> np.ndarray:
        d2 = ((xs[:, None, :] - self.anchors_pos[None]) ** 2).sum(axis=2) * self.inv_2s2
        w = np.exp(-(d2 - d2.min(axis=1, keepdims=True)))
        speed = np.concatenate([[0.0], np.linalg.norm(np.diff(xs, axis=0), axis=1) / self.dt * self.inv_speed])
        t = np.minimum(np.arange(len(xs)) * self.step, 3.0)
        return np.concatenate([w / w.sum(axis=1, keepdims=True), t[:, None], np.minimum(speed, 5.0)[:, None]], 1)


def _sigmoid(z: np.ndarray) -> np.ndarray:
    s: np.ndarray = 1.0 / (1.0 + np.exp(-z))
    return s


class GRUPhaseEstimator(BaseEstimator):
    """``gru-phase``: the shipped GRU phase regressor (or the weights file ``weights``)."""

    name = "gru-phase"
    fingerprint_files = (str(WEIGHTS),)

    def __init__(self, weights: str | None = None) -> None:
        super().__init__()
        path = Path(weights) if weights is not None else WEIGHTS
        try:
            with np.load(path) as f:
                self._w = {k: np.asarray(f[k], dtype=np.float64) for k in f.files}
        except (OSError, ValueError) as exc:
            raise ValueError(f"{self.name}: weights {path}: cannot read them ({exc})") from None
        missing = {"w_ih", "w_hh", "b_ih", "b_hh", "w_out", "b_out", "anchors"} - set(self._w)
        if missing:
            raise ValueError(f"{self.name}: weights {path}: missing arrays {sorted(missing)}")
        self.anchors = int(self._w["anchors"])
        self.hidden = self._w["w_hh"].shape[1]
        self.params = {} if weights is None else {"weights": str(weights)}
        self.fingerprint_files = (str(path),)

    def _prepare(self, reference: np.ndarray, training: list[np.ndarray], dt: float) -> None:
        t_bar = nominal_duration([(len(y) - 1) * dt for y in [reference, *training]])
        self._features = Featuriser(reference, t_bar, dt, self.anchors)

    def _start(self) -> None:
        self._h = np.zeros(self.hidden)
        self._prev: np.ndarray | None = None
        self._i = 0

    def _cell(self, f: np.ndarray, h: np.ndarray) -> np.ndarray:
        w = self._w
        gi = w["w_ih"] @ f + w["b_ih"]
        gh = w["w_hh"] @ h + w["b_hh"]
        n = self.hidden
        r = _sigmoid(gi[:n] + gh[:n])
        z = _sigmoid(gi[n:2 * n] + gh[n:2 * n])
        c = np.tanh(gi[2 * n:] + r * gh[2 * n:])
        h_next: np.ndarray = (1.0 - z) * c + z * h
        return h_next

    def _update(self, sample: np.ndarray) -> float:
        f = self._features.one(sample, self._prev, self._i)
        self._h = self._cell(f, self._h)
        self._prev = sample
        self._i += 1
        out = float(_sigmoid(self._w["w_out"] @ self._h + self._w["b_out"])[0])
        return min(1.0, max(0.0, out))


# -- training -----------------------------------------------------------------------------------------

def _warp(traj: np.ndarray, label: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Resample along a random smooth monotone warp with a random overall speed (0.8-1.25x)."""
    m = len(traj)
    new_m = max(10, int(round(m * math.exp(rng.uniform(math.log(0.8), math.log(1.25))))))
    f = np.linspace(0.0, 1.0, new_m)
    a = rng.uniform(-0.25, 0.25)
    w = np.clip(f + a * np.sin(np.pi * f) * (1.0 - f), 0.0, 1.0) * (m - 1)
    idx = np.arange(m)
    return (np.stack([np.interp(w, idx, traj[:, k]) for k in range(traj.shape[1])], axis=1),
            np.interp(w, idx, label))


def _augment(traj: np.ndarray, label: np.ndarray, reference: np.ndarray, rng: np.random.Generator
             ) -> tuple[np.ndarray, np.ndarray]:
    x, y = _warp(traj, label, rng)
    centre = reference.mean(axis=0)
    x = centre + (x - centre) * rng.normal(1.0, 0.05) + rng.normal(0.0, 0.02, 3)
    return x + rng.normal(0.0, 0.005, x.shape), y


def train(out: str | Path | None = None, *, seed: int = 0, epochs: int = 150, hidden: int = 32, anchors: int = 16,
          batch: int = 10,
          dataset: Dataset | None = None, actions: Iterable[str] | None = None, max_sequences: int | None = None, progress: bool = False,
          command: str | None = None) -> dict[str, Any]:
    """Train the GRU on the training split (see the module docstring); write ``gru_phase.npz`` and
    ``gru_phase.json`` into ``out`` (None: write nothing). Returns the weights and the provenance."""
    import torch

    from pace_twin.estimators.bayes import aligned_phases

    if dataset is None:
        from pace_twin.data import builtin_dataset

        dataset = builtin_dataset()
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    deterministic = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        items = []  # (positions, labels, reference, featuriser)
        for action in actions or dataset.actions:
            ref = dataset.reference(action).positions
            training = [t.positions for t in dataset.split(action, "training")][:max_sequences]
            dt = cast(float, dataset.dt)
            tb = nominal_duration([(len(y) - 1) * dt for y in [ref, *training]])
            feat = Featuriser(ref, tb, dt, anchors)
            for traj, lab in zip(training, aligned_phases(training, ref)):
                items.append((traj, lab, ref, feat))
        gru: Any = torch.nn.GRU(anchors + 2, hidden, batch_first=True).double()
        head = torch.nn.Linear(hidden, 1).double()
        opt = torch.optim.Adam([*gru.parameters(), *head.parameters()], lr=3e-3)
        losses = []
        for epoch in range(epochs):
            seqs = [_augment(x, y, ref, rng) for x, y, ref, _ in items]
            order = rng.permutation(len(items))
            total = 0.0
            for start in range(0, len(order), batch):
                chosen = order[start:start + batch]
                feats = [torch.from_numpy(items[k][3].many(seqs[k][0])) for k in chosen]
                labels = [torch.from_numpy(seqs[k][1]) for k in chosen]
                lengths = torch.tensor([len(f) for f in feats])
                xb = torch.nn.utils.rnn.pad_sequence(feats, batch_first=True)
                yb = torch.nn.utils.rnn.pad_sequence(labels, batch_first=True)
                mask = (torch.arange(xb.shape[1])[None, :] < lengths[:, None]).double()
                h, _ = gru(xb)
                pred = torch.sigmoid(head(h))[..., 0]
                loss = (((pred - yb) ** 2) * mask).sum() / mask.sum()
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(chosen)
            losses.append(total / len(order))
            if progress and (epoch % 10 == 0 or epoch == epochs - 1):
                _log.info("epoch %d: loss %.5f", epoch, losses[-1])
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)
    weights: dict[str, Any] = {"w_ih": gru.weight_ih_l0.detach().numpy().copy(), "w_hh": gru.weight_hh_l0.detach().numpy().copy(),
               "b_ih": gru.bias_ih_l0.detach().numpy().copy(), "b_hh": gru.bias_hh_l0.detach().numpy().copy(),
               "w_out": head.weight.detach().numpy().copy(), "b_out": head.bias.detach().numpy().copy(),
               "anchors": np.array(anchors)}
    from pace_twin.provenance import library_versions

    provenance = {
        "command": command or f"pace_twin.estimators.learned.train(seed={seed}, epochs={epochs})",
        "seed": seed, "epochs": epochs, "batch": batch, "hidden": hidden, "anchors": anchors, "split": "training",
        "actions": list(actions or dataset.actions), "sequences": len(items),
        "labels": "offline Soft-DTW alignment to the reference (gamma 0.01, squared Euclidean)",
        "augmentation": "per epoch: smooth monotone time warp (speed 0.8-1.25x, a in [-0.25, 0.25]), offset sd "
                        "0.02 m, gain sd 5 %, noise sd 0.005 m",
        "data_fingerprint": dataset.fingerprint(), "loss_first": losses[0], "loss_last": losses[-1],
        "seconds": round(time.perf_counter() - t0, 1),
        "versions": library_versions(("pace-twin", "torch", "numpy")),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    if out is not None:
        from pace_twin.files import atomic_path, atomic_write_text

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        with atomic_path(out / WEIGHTS.name) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **weights)
        atomic_write_text(out / PROVENANCE.name, json.dumps(provenance, indent=1) + "\n")
    return {"weights": weights, "provenance": provenance}
