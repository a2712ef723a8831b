"""Intervals honest for their sample size: t for small n, BCa bootstrap for skew, pairing on shared seeds."""

import numpy as np
import pytest
from scipy import stats

from pace_twin.stats import bootstrap_interval, mean_interval, paired_difference, t_interval


def test_t_interval_at_three_values_is_wider_than_the_normal_one():
    x = [1.0, 2.0, 4.0]
    s = t_interval(x)
    sd = np.std(x, ddof=1)
    assert s.method == "t" and s.n == 3
    assert s.half_width == pytest.approx(stats.t.ppf(0.975, 2) * sd / np.sqrt(3))
    assert s.half_width / (1.96 * sd / np.sqrt(3)) == pytest.approx(4.303 / 1.96, rel=1e-3)  # about 2.2x


def test_t_interval_covers_the_mean_at_its_nominal_rate():
    rng = np.random.default_rng(0)
    draws = rng.normal(5.0, 2.0, (2000, 4))
    covered = np.mean([(i := t_interval(d)).lo <= 5.0 <= i.hi for d in draws])
    assert 0.93 < covered < 0.97, covered  # a 1.96 interval covers about 0.83 at n = 4


def test_skewed_samples_get_a_seeded_bootstrap():
    rng = np.random.default_rng(1)
    waits = np.where(rng.random(200) < 0.8, 0.0, rng.exponential(5.0, 200))  # mostly zero, long tail
    a = mean_interval(waits, seed=3)
    assert a.method == "bootstrap-bca"
    assert a == mean_interval(waits, seed=3)  # same seed, same interval
    assert a.lo < waits.mean() < a.hi
    assert mean_interval(rng.normal(size=200)).method == "t"
    assert bootstrap_interval([2.0, 2.0, 2.0]).method == "t"  # constant: zero width, no resampling
    assert mean_interval([7.0]).method == "none"


def test_pairing_removes_the_shared_world_variance():
    rng = np.random.default_rng(2)
    world = rng.normal(100.0, 20.0, 30)  # what the seed decides, common to both policies
    a = dict(enumerate(world + 1.0 + rng.normal(0, 0.5, 30)))
    b = dict(enumerate(world))
    d = paired_difference(a, b)
    assert d.n == 30 and d.lo > 0  # a real +1 s difference, clear when paired ...
    unpaired = t_interval(list(a.values())).half_width + t_interval(list(b.values())).half_width
    assert d.half_width < unpaired / 10  # ... and lost in the world variance unpaired
    assert paired_difference({0: 1.0, 5: 2.0}, {5: 1.5, 9: 0.0}).n == 1
    with pytest.raises(ValueError, match="share no seed"):
        paired_difference({0: 1.0}, {1: 1.0})
