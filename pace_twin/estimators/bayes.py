"""``hmm-phase``: a Bayesian tracker, a discretised hidden Markov model over phase and phase rate.

The hidden state is (phase bin i of ``bins`` in [0, 1], rate level r of ``rates``). Between samples the
phase advances by ``rate_r * dt / t_bar`` (split linearly between the two nearest bins; the last bin
absorbs, the action is then done); the rate keeps its level except with probability ``switch`` per step,
when it is drawn again from its prior. The rate levels are spaced geometrically over the speeds of the
reference and training demonstrations (``t_bar / T_k``), widened by 25 % either side.

The observation model is a Gaussian per phase bin: mean and per-axis variance of the hand position over
the reference and the training demonstrations, each mapped onto the reference's phase by its offline
Soft-DTW alignment (:func:`pace_twin.dtw.soft_dtw_alignment`); the variance has a floor of
``(noise_floor)^2``. Consecutive samples are far from independent given the state, so each likelihood is
tempered by ``1 / temperature``.

``update`` returns the posterior mean phase (the estimate minimising the expected squared error);
``confidence`` is ``1 - sd / sd_uniform``, the posterior's phase spread against a uniform posterior's
(1 / sqrt(12)): 1 for a point mass, 0 for knowing nothing. ``posterior`` gives the marginals.

Per-step cost: one likelihood over ``bins`` (O(bins * d)), one shift (a bincount) over ``bins * len(rates)``
states (O(bins * rates)), a rate mixing and two reductions; about 20-40 us at the defaults
(``benchmarks/bench_estimators.py``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from pace_twin.estimators.base import BaseEstimator, check_int, check_positive
from pace_twin.estimators.completion import t_bar as nominal_duration

__all__ = ["HMMPhaseEstimator", "aligned_phases"]


def aligned_phases(demonstrations: Iterable[np.ndarray], reference: np.ndarray, gamma: float = 0.01) -> list[np.ndarray]:
    """The phase of each demonstration's samples on the reference's time axis: its offline Soft-DTW
    alignment to the reference (squared Euclidean), made non-decreasing, in [0, 1]. [(m_k,)]."""
    from pace_twin.dtw import alignment_phase, soft_dtw_alignment

    out = []
    for demo in demonstrations:
        if demo is reference:
            out.append(np.linspace(0.0, 1.0, len(demo)))
            continue
        expected, _ = soft_dtw_alignment(demo, reference, gamma, "sqeuclidean")
        out.append(np.maximum.accumulate(np.clip(alignment_phase(expected), 0.0, 1.0)))
    return out


class HMMPhaseEstimator(BaseEstimator):
    """``hmm-phase``: discretised HMM over (phase, phase rate); posterior-mean phase, posterior confidence.

    Args:
        bins: phase bins (>= 10). n_rates: rate levels (>= 1). switch: per-step probability of redrawing
        the rate (in [0, 1)). temperature: likelihood tempering (> 0; larger trusts the samples less).
        noise_floor: floor of the observation model's per-axis standard deviation (m, > 0).
    """

    name = "hmm-phase"
    search_space = {"temperature": ("log", 1.0, 1000.0), "switch": ("log", 1e-4, 0.2),
                    "noise_floor": ("log", 1e-3, 0.05)}

    def __init__(self, bins: int = 200, n_rates: int = 9, switch: float = 0.01, temperature: float = 100.0,
                 noise_floor: float = 0.01) -> None:
        super().__init__()
        self.bins = check_int(bins, f"{self.name}: bins", low=10)
        self.n_rates = check_int(n_rates, f"{self.name}: n_rates", low=1)
        try:
            self.switch = float(switch)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name}: switch: expected a probability in [0, 1), got {switch!r}") from None
        if not 0.0 <= self.switch < 1.0:
            raise ValueError(f"{self.name}: switch: expected a probability in [0, 1), got {switch!r}")
        self.temperature = check_positive(temperature, f"{self.name}: temperature")
        self.noise_floor = check_positive(noise_floor, f"{self.name}: noise_floor")
        self.params = {"bins": self.bins, "n_rates": self.n_rates, "switch": self.switch,
                       "temperature": self.temperature, "noise_floor": self.noise_floor}
        self.phases = np.linspace(0.0, 1.0, self.bins)
        self._p = np.zeros((self.n_rates, self.bins))

    def _prepare(self, reference: np.ndarray, training: list[np.ndarray], dt: float) -> None:
        demos = [reference, *training]
        t_bar = nominal_duration([(len(y) - 1) * dt for y in demos])
        speeds = np.array([t_bar / ((len(y) - 1) * dt) for y in demos])
        lo, hi = speeds.min() / 1.25, speeds.max() * 1.25
        self.rates = np.geomspace(lo, hi, self.n_rates) if self.n_rates > 1 else np.array([1.0])
        # observation model per phase bin from the aligned demonstrations
        phases = aligned_phases(demos, reference)
        idx = np.concatenate([np.clip(np.rint(p * (self.bins - 1)).astype(int), 0, self.bins - 1) for p in phases])
        xs = np.concatenate(demos)
        counts = np.bincount(idx, minlength=self.bins).astype(float)
        mean = np.stack([np.bincount(idx, xs[:, k], self.bins) for k in range(xs.shape[1])], axis=1)
        ref_on_bins = np.stack([np.interp(self.phases, np.linspace(0, 1, len(reference)), reference[:, k])
                                for k in range(reference.shape[1])], axis=1)
        # a bin no demonstration reached takes the reference's position there (counted once)
        mean = (mean + ref_on_bins) / (counts[:, None] + 1.0)
        sq = np.stack([np.bincount(idx, (xs[:, k] - mean[idx, k]) ** 2, self.bins) for k in range(xs.shape[1])], 1)
        var = sq / np.maximum(counts[:, None], 1.0)
        self._mean = mean
        self._inv_var = 1.0 / (np.maximum(var, self.noise_floor ** 2) * self.temperature)
        self._log_norm = -0.5 * np.log(var.clip(self.noise_floor ** 2)).sum(axis=1) / self.temperature
        # the phase shift of each rate level: every state's mass goes to two destination states (the two
        # nearest bins of its advanced phase, the last bin absorbing), summed with one bincount per step
        dst, weight = [], []
        src = np.arange(self.bins)
        for r, rate in enumerate(self.rates):
            step = rate * dt / t_bar * (self.bins - 1)
            k0 = int(math.floor(step))
            f = step - k0
            for shift, w in ((k0, 1.0 - f), (k0 + 1, f)):
                dst.append(r * self.bins + np.minimum(src + shift, self.bins - 1))
                weight.append(np.full(self.bins, w))
        self._dst = np.stack(dst).reshape(self.n_rates, 2, self.bins).transpose(1, 0, 2).ravel()
        self._w_shift = np.stack(weight).reshape(self.n_rates, 2, self.bins).transpose(1, 0, 2).ravel()
        # prior over the rate levels: a log-normal fitted to the demonstrations' speeds
        log_s = np.log(speeds)
        sd = max(float(np.std(log_s)), 0.05)
        prior = np.exp(-0.5 * ((np.log(self.rates) - log_s.mean()) / sd) ** 2)
        self._rate_prior = prior / prior.sum()
        self.t_bar = t_bar

    def _start(self) -> None:
        self._p = np.zeros((self.n_rates, self.bins))
        self._p[:, 0] = self._rate_prior
        self._first = True
        self._conf: float | None = None

    def _update(self, sample: np.ndarray) -> float:
        p: np.ndarray = self._p
        if not self._first:
            moved = np.concatenate([p.ravel(), p.ravel()]) * self._w_shift
            p = np.bincount(self._dst, moved, self.n_rates * self.bins).reshape(self.n_rates, self.bins)
            if self.switch > 0:
                p = (1.0 - self.switch) * p + self.switch * self._rate_prior[:, None] * p.sum(axis=0)
        d = sample - self._mean
        loglik = self._log_norm - 0.5 * np.einsum("bk,bk->b", d * d, self._inv_var)
        lik = np.exp(loglik - loglik.max())
        post = p * lik
        total = post.sum()
        if not total > 0 or not math.isfinite(total):  # the sample is impossible under every state: keep the prior
            post, total = p, p.sum()
        post = post / total
        self._p = post
        self._first = False
        marginal = post.sum(axis=0)
        mean = float(marginal @ self.phases)
        var = max(float(marginal @ (self.phases - mean) ** 2), 0.0)
        self._conf = float(np.clip(1.0 - math.sqrt(var) * math.sqrt(12.0), 0.0, 1.0))
        return min(1.0, max(0.0, mean))

    @property
    def confidence(self) -> float | None:
        return self._conf if self._started else None

    @property
    def posterior(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(phase marginal (bins,), rate marginal (n_rates,)) after the last sample, or None."""
        if not self._started or self._first:
            return None
        return self._p.sum(axis=0), self._p.sum(axis=1)
