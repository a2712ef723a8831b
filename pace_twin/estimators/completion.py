"""Completion-time prediction from a phase estimate (paper Section 2.3; docs/methods.md section 2).

With ``t`` the elapsed time of the action (s), ``tau`` the estimated phase and ``t_bar`` the nominal
duration (mean duration of the reference and the training trajectories):

    t_o(t)        = max(t_bar, t)            time only
    t_nom(t, tau) = t + (1 - tau) * t_bar    nominal
    t_lin(t, tau) = t / max(tau, tau_min)    linear (Maderna et al. 2019), guarded near tau = 0

The hybrid predictor starts nominal and switches to linear once both ``t > t*`` and ``tau > tau*``
(paper 4.2), ``t*`` and ``tau*`` fitted on training phases by :meth:`HybridPredictor.fit`. At time t
the expectation runs over the training trajectories still in progress (``t <= t_end``), a choice of this
project (the paper does not say). The phase-side cost uses, per trajectory, the first sample whose
(running maximum of the) phase reaches tau; a trajectory whose phase never reaches tau does not count.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike

from pace_twin.estimators.metrics import QUARTILES, nanmean, per_quartile_mean

__all__ = [
    "TAU_MIN",
    "METHODS",
    "t_bar",
    "t_o",
    "t_nom",
    "t_lin",
    "HybridPredictor",
    "completion_predictions",
    "completion_mae",
]

#: Phase below which the linear prediction is bounded: ``t_lin = t / TAU_MIN`` (100x the elapsed time).
TAU_MIN = 0.01

#: Predictor names, in the row order of the paper's Table 1.
METHODS = ("time-only", "nominal", "linear", "hybrid")


def t_bar(durations: Sequence[float]) -> float:
    """Nominal duration (s): the mean of ``durations``, those of the reference and the training set."""
    d = np.asarray(list(durations), dtype=np.float64)
    if d.ndim != 1 or d.size == 0 or not np.all(np.isfinite(d)) or np.any(d < 0):
        raise ValueError(f"durations: expected a non-empty list of finite non-negative seconds, got {d.tolist()}")
    return float(d.mean())


def t_o(t: ArrayLike, t_bar: float) -> Any:
    """Time-only prediction ``max(t_bar, t)`` (s); ``t`` scalar or array."""
    return np.maximum(t_bar, t)


def t_nom(t: ArrayLike, tau: ArrayLike, t_bar: float) -> np.ndarray:
    """Nominal prediction ``t + (1 - tau) * t_bar`` (s)."""
    return np.asarray(t, dtype=np.float64) + (1.0 - np.asarray(tau, dtype=np.float64)) * t_bar


def t_lin(t: ArrayLike, tau: ArrayLike, tau_min: float = TAU_MIN) -> np.ndarray:
    """Linear prediction ``t / tau`` (s), with tau floored at ``tau_min`` so tau = 0 stays finite."""
    return np.asarray(t, dtype=np.float64) / np.maximum(np.asarray(tau, dtype=np.float64), tau_min)


def _as_float(x: Any) -> Any:
    return float(x) if np.ndim(x) == 0 else x


def _check_phases(phases: Iterable[ArrayLike], where: str = "phases") -> list[np.ndarray]:
    out = []
    for k, p in enumerate(phases):
        a = np.asarray(p, dtype=np.float64)
        if a.ndim != 1 or a.size < 2 or not np.all(np.isfinite(a)):
            raise ValueError(f"{where}[{k}]: expected a finite (m,) phase array with m >= 2, got shape {a.shape}")
        out.append(a)
    if not out:
        raise ValueError(f"{where}: expected at least one phase array")
    return out


@dataclass
class HybridPredictor:
    """Nominal until ``t > t_star`` and ``tau > tau_star``, then linear.

    Attributes: ``t_bar`` (s), ``t_star`` (s), ``tau_star`` (phase), ``tau_min``; after :meth:`fit`,
    ``curves`` holds the switching costs ``C(t)`` and ``C(tau)`` on their grids (for plots).
    """

    t_bar: float
    t_star: float
    tau_star: float
    tau_min: float = TAU_MIN
    curves: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def predict(self, t: ArrayLike, tau: ArrayLike) -> Any:
        """Predicted completion time (s) at elapsed time ``t`` with phase ``tau`` (scalars or arrays)."""
        t = np.asarray(t, dtype=np.float64)
        tau = np.asarray(tau, dtype=np.float64)
        linear = (t > self.t_star) & (tau > self.tau_star)
        return _as_float(np.where(linear, t_lin(t, tau, self.tau_min), t_nom(t, tau, self.t_bar)))

    def to_dict(self) -> dict[str, Any]:
        return {"t_bar": self.t_bar, "t_star": self.t_star, "tau_star": self.tau_star, "tau_min": self.tau_min}

    @classmethod
    def fit(cls, phases: Sequence[np.ndarray], dt: float, t_bar: float, *, tau_grid: int = 201,
            tau_min: float = TAU_MIN) -> "HybridPredictor":
        """Fit ``t*`` and ``tau*`` on the estimated phases (m_k,) of the training trajectories.

        Sample i of a trajectory is at time ``i * dt``; its duration is ``(m_k - 1) * dt``.

            C(t_k)   = sum_{j <= k} MAE_nom(t_j) + sum_{j > k} MAE_lin(t_j),   t* = argmin C
            C(tau_g) = sum_{h <= g} MAE_nom(z_h) dz + sum_{h > g} MAE_lin(z_h) dz,  tau* = argmin C

        on the time grid ``0, dt, ..., max t_end`` and ``tau_grid`` phases ``z`` in [0, 1]. Ties go to the
        earliest switch.
        """
        ph = _check_phases(phases)
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: expected a positive number of seconds, got {dt!r}")
        ends = np.array([(p.size - 1) * dt for p in ph])
        k_max = max(p.size for p in ph)

        # time side: per-step sums over the trajectories in progress
        nom_sum = np.zeros(k_max)
        lin_sum = np.zeros(k_max)
        count = np.zeros(k_max)
        for p, end in zip(ph, ends):
            t = np.arange(p.size) * dt
            nom_sum[: p.size] += np.abs(t_nom(t, p, t_bar) - end)
            lin_sum[: p.size] += np.abs(t_lin(t, p, tau_min) - end)
            count[: p.size] += 1
        mae_nom_t = nom_sum / count
        mae_lin_t = lin_sum / count
        cost_t = np.cumsum(mae_nom_t) + (mae_lin_t.sum() - np.cumsum(mae_lin_t))
        k_star = int(np.argmin(cost_t))

        # phase side: each trajectory at the first sample whose running-max phase reaches z
        z = np.linspace(0.0, 1.0, tau_grid)
        nom_sum = np.zeros(tau_grid)
        lin_sum = np.zeros(tau_grid)
        count = np.zeros(tau_grid)
        for p, end in zip(ph, ends):
            idx = np.searchsorted(np.maximum.accumulate(p), z, side="left")
            ok = idx < p.size
            t = idx[ok] * dt
            nom_sum[ok] += np.abs(t_nom(t, z[ok], t_bar) - end)
            lin_sum[ok] += np.abs(t_lin(t, z[ok], tau_min) - end)
            count[ok] += 1
        with np.errstate(invalid="ignore", divide="ignore"):
            mae_nom_z = np.where(count > 0, nom_sum / np.maximum(count, 1), 0.0)
            mae_lin_z = np.where(count > 0, lin_sum / np.maximum(count, 1), 0.0)
        dz = z[1] - z[0]
        cost_z = (np.cumsum(mae_nom_z) + (mae_lin_z.sum() - np.cumsum(mae_lin_z))) * dz
        g_star = int(np.argmin(cost_z))

        curves = {"t": np.arange(k_max) * dt, "cost_t": cost_t, "mae_nom_t": mae_nom_t, "mae_lin_t": mae_lin_t,
                  "tau": z, "cost_tau": cost_z, "mae_nom_tau": mae_nom_z, "mae_lin_tau": mae_lin_z}
        return cls(t_bar=float(t_bar), t_star=float(k_star * dt), tau_star=float(z[g_star]),
                   tau_min=tau_min, curves=curves)


def completion_predictions(phase: ArrayLike, dt: float, t_bar: float, hybrid: HybridPredictor | None = None
                           ) -> dict[str, np.ndarray]:
    """Per-step completion-time predictions (m,) in s of one stream for every method in :data:`METHODS`.

    ``phase`` (m,) are the estimates at times ``i * dt``; "hybrid" needs a fitted ``hybrid``.
    """
    p = np.asarray(phase, dtype=np.float64)
    t = np.arange(p.size) * dt
    out = {"time-only": t_o(t, t_bar) * np.ones_like(t), "nominal": t_nom(t, p, t_bar), "linear": t_lin(t, p)}
    if hybrid is not None:
        out["hybrid"] = np.asarray(hybrid.predict(t, p), dtype=np.float64)
    return out


def completion_mae(phases: Sequence[np.ndarray], dt: float, t_bar: float, hybrid: HybridPredictor | None = None
                   ) -> dict[str, dict[str, float]]:
    """Table 1 of the paper: per method, the MAE (s) per quartile (q1..q4) and overall.

    Each stream's errors are averaged within its own quartiles, then averaged over the streams.
    """
    ph = _check_phases(phases)
    rows: dict[str, list[dict[str, float]]] = {}
    for p in ph:
        end = (p.size - 1) * dt
        for method, pred in completion_predictions(p, dt, t_bar, hybrid).items():
            rows.setdefault(method, []).append(per_quartile_mean(np.abs(pred - end)))
    return {method: {k: nanmean(r[k] for r in recs) for k in (*QUARTILES, "overall")}
            for method, recs in rows.items()}
