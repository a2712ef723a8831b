"""``promp-phase``: phase estimation with probabilistic movement primitives, after Maeda et al. (2017).

G. J. Maeda, G. Neumann, M. Ewerton, R. Lioutikov, O. Kroemer, J. Peters, "Probabilistic movement
primitives for coordination of multiple human-robot collaborative tasks", Autonomous Robots 41 (2017),
Sec. 5 ("Phase estimation for fast action recognition and trajectory generation"); the ProMP itself is
Paraschos et al., "Probabilistic movement primitives", NIPS 2013.

A ProMP per action is learnt from the demonstrations (the reference and the training split), each
time-normalised to its own duration: ``y_k(z) = Phi(z)^T w_k + eps`` with ``basis`` normalised Gaussian
radial basis functions over the phase z in [0, 1], ``w_k`` fitted by ridge regression per axis,
``w ~ N(mu_w, Sigma_w)`` (mean and covariance over the demonstrations, per axis) and ``eps ~ N(0,
sigma_y^2)`` (the fits' residual variance, floored at ``noise_floor^2``). As in Maeda et al., the
human's speed is a phase rate ``alpha`` (phase per second), ``z_t = alpha * t``, and the candidate rates
are those of the demonstrations (``1 / T_k``), here on a geometric grid of ``n_alpha`` values spanning
them widened by 25 %. Given the samples so far, each candidate's likelihood ``p(y_1..t | alpha) =
N(Psi_alpha mu_w, Psi_alpha Sigma_w Psi_alpha^T + sigma_y^2 I)`` is accumulated online, exactly, as a
product of one-step predictive densities (a Kalman filter on w per candidate and axis); the estimate is
``min(1, alpha_hat * t)`` with ``alpha_hat`` the most likely rate (their maximum-likelihood choice, with
the demonstrations' rate distribution as prior). Beyond ``z = 1`` the primitive is held at its end.

No ``confidence``: the posterior mass of the chosen rate does not track the phase error on our data
(measured: steps of higher mass are not the more accurate ones), so none is claimed. The filter's covariances and gains do not depend on the samples and are precomputed by ``prepare``
(``O(steps * n_alpha * d * basis)`` memory, steps = the slowest candidate's duration in samples); per
step only the candidates' means move: ``O(n_alpha * d * basis)`` (``benchmarks/bench_estimators.py``).
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np

from pace_twin.estimators.base import BaseEstimator, check_int, check_positive

__all__ = ["ProMPPhaseEstimator", "rbf_features"]


def rbf_features(z: np.ndarray, basis: int) -> np.ndarray:
    """Normalised Gaussian RBFs at phases ``z`` (m,), centres evenly over [0, 1], width from spacing: (m, basis)."""
    z = np.clip(np.asarray(z, dtype=np.float64), 0.0, 1.0)
    centres = np.linspace(0.0, 1.0, basis)
    width = (1.0 / (basis - 1)) ** 2
    phi = np.exp(-0.5 * (z[:, None] - centres[None, :]) ** 2 / width)
    normalised: np.ndarray = phi / phi.sum(axis=1, keepdims=True)
    return normalised


class ProMPPhaseEstimator(BaseEstimator):
    """``promp-phase``: most likely phase rate under a ProMP of the demonstrations (Maeda et al. 2017).

    Args:
        basis: radial basis functions (>= 3). n_alpha: candidate phase rates (>= 1). ridge: ridge
        regularisation of the weight fits (> 0). noise_floor: floor of sigma_y (m, > 0). tempering:
        exponent (0, 1] applied to each predictive density (1: their exact likelihood).
    """

    name = "promp-phase"
    search_space = {"basis": ("int", 6, 40), "noise_floor": ("log", 1e-3, 0.1), "tempering": ("float", 0.05, 1.0)}

    def __init__(self, basis: int = 20, n_alpha: int = 31, ridge: float = 1e-6, noise_floor: float = 0.01,
                 tempering: float = 1.0) -> None:
        super().__init__()
        self.basis = check_int(basis, f"{self.name}: basis", low=3)
        self.n_alpha = check_int(n_alpha, f"{self.name}: n_alpha", low=1)
        vals = {key: check_positive(v, f"{self.name}: {key}")
                for key, v in (("ridge", ridge), ("noise_floor", noise_floor), ("tempering", tempering))}
        if vals["tempering"] > 1:
            raise ValueError(f"{self.name}: tempering: expected a number in (0, 1], got {tempering!r}")
        self.ridge, self.noise_floor, self.tempering = vals["ridge"], vals["noise_floor"], vals["tempering"]
        self.params = {"basis": self.basis, "n_alpha": self.n_alpha, "ridge": self.ridge,
                       "noise_floor": self.noise_floor, "tempering": self.tempering}

    def _prepare(self, reference: np.ndarray, training: list[np.ndarray], dt: float) -> None:
        demos = [reference, *training]
        d = reference.shape[1]
        per_demo: list[np.ndarray] = []
        residuals = []
        for y in demos:
            phi = rbf_features(np.linspace(0.0, 1.0, len(y)), self.basis)
            gram = phi.T @ phi + self.ridge * np.eye(self.basis)
            w = np.linalg.solve(gram, phi.T @ y)  # (basis, d)
            per_demo.append(w)
            residuals.append(y - phi @ w)
        weights = np.stack(per_demo)  # (K, basis, d)
        self.mu_w = weights.mean(axis=0).T  # (d, basis)
        centred = weights - weights.mean(axis=0)
        k = len(demos)
        cov = np.einsum("kbd,kcd->dbc", centred, centred) / max(k - 1, 1)
        self.sigma_w = cov + 1e-8 * np.eye(self.basis)[None]  # (d, basis, basis)
        self.sigma_y2 = np.maximum(np.concatenate(residuals).var(axis=0), self.noise_floor ** 2)  # (d,)
        rates = np.array([1.0 / ((len(y) - 1) * dt) for y in demos])
        lo, hi = rates.min() / 1.25, rates.max() * 1.25
        self.alphas = np.geomspace(lo, hi, self.n_alpha) if self.n_alpha > 1 else np.array([rates.mean()])
        log_r = np.log(rates)
        sd = max(float(np.std(log_r)), 0.05)
        self._log_prior = -0.5 * ((np.log(self.alphas) - log_r.mean()) / sd) ** 2
        # the features of every candidate at every step until all have reached z = 1 (the estimate is 1
        # for every candidate from then on); the Kalman covariances, gains and predictive variances do not
        # depend on the samples, so they are computed here once: per step only the means move
        steps = int(math.ceil(1.0 / (self.alphas.min() * dt))) + 1
        z = self.alphas[None, :] * dt * np.arange(steps)[:, None]  # (steps, A)
        self._phi = rbf_features(z.ravel(), self.basis).reshape(steps, self.n_alpha, self.basis)
        cov = np.broadcast_to(self.sigma_w, (self.n_alpha, *self.sigma_w.shape)).copy()  # (A, d, B, B)
        self._gain = np.empty((steps, self.n_alpha, d, self.basis))
        self._log_s = np.empty((steps, self.n_alpha, d))
        self._inv_s = np.empty((steps, self.n_alpha, d))
        for t in range(steps):
            phi = self._phi[t]
            cov_phi = np.einsum("adbc,ac->adb", cov, phi)
            s = np.einsum("adb,ab->ad", cov_phi, phi) + self.sigma_y2
            gain = cov_phi / s[..., None]
            cov -= gain[..., :, None] * cov_phi[..., None, :]
            self._gain[t], self._log_s[t], self._inv_s[t] = gain, np.log(s), 1.0 / s

    def _start(self) -> None:
        self._mean = np.broadcast_to(self.mu_w, (self.n_alpha, *self.mu_w.shape)).copy()  # (A, d, B)
        self._loglik = self._log_prior.copy()
        self._i = 0

    def _update(self, sample: np.ndarray) -> float:
        t = min(self._i, len(self._phi) - 1)
        pred = np.einsum("adb,ab->ad", self._mean, self._phi[t])  # (A, d)
        innov = sample[None, :] - pred
        self._loglik = self._loglik - (0.5 * self.tempering) * (innov * innov * self._inv_s[t] + self._log_s[t]).sum(axis=1)
        self._mean = self._mean + self._gain[t] * innov[..., None]
        best = int(np.argmax(self._loglik))
        tau = min(1.0, float(self.alphas[best]) * self._i * cast(float, self.dt))  # set by prepare
        self._i += 1
        return tau
