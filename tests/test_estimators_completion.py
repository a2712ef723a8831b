"""Completion-time prediction: formulas on hand-computed cases, the hybrid's fitted switch, Table 1 MAE."""

import numpy as np
import pytest

from pace_twin.estimators.completion import (
    TAU_MIN,
    HybridPredictor,
    completion_mae,
    completion_predictions,
    t_bar,
    t_lin,
    t_nom,
    t_o,
)
from pace_twin.estimators.metrics import per_quartile_mean, phase_mse, quartile_index


def test_t_bar_is_mean_of_reference_and_training_durations():
    assert t_bar([10.0, 12.0, 14.0]) == pytest.approx(12.0)
    with pytest.raises(ValueError, match="durations"):
        t_bar([])
    with pytest.raises(ValueError, match="durations"):
        t_bar([10.0, float("nan")])


def test_formulas_hand_computed():
    tb = 12.0
    # time only: the nominal duration until it is exceeded, then "now"
    assert t_o(5.0, tb) == 12.0
    assert t_o(20.0, tb) == 20.0  # past every training duration
    # nominal: t + (1 - tau) * t_bar
    assert t_nom(3.0, 0.25, tb) == pytest.approx(12.0)
    assert t_nom(0.0, 0.0, tb) == pytest.approx(12.0)  # tau = 0 at the start
    assert t_nom(20.0, 1.0, tb) == pytest.approx(20.0)  # past every duration, done
    assert t_nom(20.0, 0.9, tb) == pytest.approx(21.2)
    # linear: t / tau, guarded at tau = 0
    assert t_lin(6.0, 0.5) == pytest.approx(12.0)
    assert t_lin(2.0, 0.0) == pytest.approx(2.0 / TAU_MIN)  # tau = 0: finite, bounded
    assert t_lin(0.0, 0.0) == 0.0
    assert t_lin(20.0, 1.0) == pytest.approx(20.0)
    np.testing.assert_allclose(t_lin(np.array([1.0, 3.0]), np.array([0.5, 0.75])), [2.0, 4.0])


def test_hybrid_switches_only_when_both_thresholds_are_passed():
    h = HybridPredictor(t_bar=12.0, t_star=5.0, tau_star=0.4)
    assert h.predict(4.0, 0.9) == pytest.approx(4.0 + 0.1 * 12.0)  # t <= t*: nominal
    assert h.predict(6.0, 0.3) == pytest.approx(6.0 + 0.7 * 12.0)  # tau <= tau*: nominal
    assert h.predict(6.0, 0.5) == pytest.approx(12.0)  # both passed: linear
    assert h.predict(30.0, 1.0) == pytest.approx(30.0)  # past every training duration
    np.testing.assert_allclose(h.predict(np.array([4.0, 6.0]), np.array([0.9, 0.5])), [5.2, 12.0])


def _phases(durations, dt, phase_of):
    """Phase arrays for trajectories of the given durations; phase_of(k, K, T) -> phase of sample k."""
    out = []
    for T in durations:
        K = int(round(T / dt))
        out.append(np.array([phase_of(k, K, T) for k in range(K + 1)]))
    return out


def test_t_star_closed_form():
    """Phase estimates half the truth until t = s, exact after: the best switch is the last step before s.

    Before s the linear error is T (t / (t / 2T) = 2T) and the nominal error is smaller; from s on the
    linear error is 0 and the nominal one positive (T != t_bar), so C(t) is minimal at t* = s - dt.
    """
    dt, s_steps = 0.1, 40
    phases = _phases([8.0, 9.0, 10.0, 11.0, 12.0], dt,
                     lambda k, K, T: 0.5 * k / K if k < s_steps else k / K)
    h = HybridPredictor.fit(phases, dt, t_bar=10.0)
    assert h.t_star == pytest.approx((s_steps - 1) * dt)
    assert h.curves["cost_t"].shape == (121,)


def test_tau_star_closed_form():
    """Phase estimates run twice too fast up to p = 0.5 and wait there until the truth catches up.

    For tau <= p the first time the estimate reaches tau is half the true one: linear error T / 2,
    larger than the nominal error; above p the estimate is exact: linear error 0, nominal error
    |(1 - tau)(t_bar - T)| > 0. So C(tau) is minimal at tau* = p.
    """
    dt, p, c = 0.01, 0.5, 2.0
    phases = _phases([8.0, 10.0, 12.0], dt, lambda k, K, T: min(p, c * k / K) if k / K < p else k / K)
    h = HybridPredictor.fit(phases, dt, t_bar=10.0)
    assert h.tau_star == pytest.approx(p)


def test_fit_rejects_bad_phases():
    with pytest.raises(ValueError, match=r"phases\[1\]"):
        HybridPredictor.fit([np.linspace(0, 1, 5), np.array([0.0, np.nan])], 0.1, 1.0)
    with pytest.raises(ValueError, match="at least one"):
        HybridPredictor.fit([], 0.1, 1.0)


def test_quartiles_and_mae_hand_computed():
    np.testing.assert_array_equal(quartile_index(5), [0, 1, 2, 3, 3])
    np.testing.assert_array_equal(quartile_index(9), [0, 0, 1, 1, 2, 2, 3, 3, 3])
    q = per_quartile_mean([1.0, 2.0, 3.0, 4.0, 5.0])
    assert (q["q1"], q["q2"], q["q3"], q["q4"]) == (1.0, 2.0, 3.0, 4.5)
    assert q["overall"] == 3.0
    m = phase_mse([0.0, 0.5, 1.0, 1.0, 1.0], [0.0, 0.25, 0.5, 0.75, 1.0])
    assert m["q2"] == pytest.approx(0.0625) and m["q3"] == pytest.approx(0.25)
    assert m["q4"] == pytest.approx(0.0625 / 2) and m["overall"] == pytest.approx((0.0625 + 0.25 + 0.0625) / 5)

    # one stream of 3 samples at dt = 1 s (duration 2 s), t_bar = 2: time-only and nominal are exact,
    # linear says 0 at t = 0 (tau = 0: t / tau_min = 0) then 2
    preds = completion_predictions([0.0, 0.5, 1.0], 1.0, 2.0)
    np.testing.assert_allclose(preds["linear"], [0.0, 2.0, 2.0])
    table = completion_mae([np.array([0.0, 0.5, 1.0])], 1.0, 2.0, HybridPredictor(2.0, 0.0, 0.0))
    assert table["time-only"]["overall"] == 0.0 and table["nominal"]["overall"] == 0.0
    assert table["linear"]["q1"] == 2.0 and table["linear"]["q3"] == 0.0 and table["linear"]["q4"] == 0.0
    assert table["linear"]["overall"] == pytest.approx(2.0 / 3.0)
    assert table["hybrid"]["q1"] == 0.0  # t = 0 is not > t* = 0: nominal
