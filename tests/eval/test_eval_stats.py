"""cdplan.eval.stats against hand-computed and scipy values."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy import stats as sps

from cdplan.eval.stats import (
    bootstrap_ci,
    levene_ttest,
    metric_cis,
    paired_difference,
    seed_interval,
)


def _mean(x, axis=-1):
    return np.mean(x, axis=axis)


def test_bootstrap_matches_scipy_percentile():
    rng = np.random.default_rng(3)
    x = rng.normal(2.0, 1.0, 80)
    ours = bootstrap_ci(x, _mean, n_resamples=3000, seed=7)
    ref = sps.bootstrap(
        (x,), _mean, n_resamples=3000, method="percentile", rng=np.random.default_rng(7)
    ).confidence_interval
    # Same resampling scheme, different draws (ours resamples indices): agree to MC error.
    assert ours[0] == pytest.approx(ref.low, abs=0.06)
    assert ours[1] == pytest.approx(ref.high, abs=0.06)
    assert ours[0] < x.mean() < ours[1]
    # Seeded: the same seed gives the same interval.
    assert bootstrap_ci(x, _mean, n_resamples=3000, seed=7) == ours


def test_bootstrap_degenerate_and_empty():
    assert bootstrap_ci(np.zeros(10), _mean) == (0.0, 0.0)
    assert bootstrap_ci(np.ones(1), _mean) == (1.0, 1.0)
    assert bootstrap_ci(np.zeros(0), _mean) is None
    with pytest.raises(ValueError, match=re.escape("confidence: expected a level in")):
        bootstrap_ci(np.ones(3), _mean, confidence=1.5)


def test_metric_cis_nav_time_is_paired_over_successes():
    recs = [
        {"outcome": "success", "time": 8.0, "reward": 0.4},
        {"outcome": "success", "time": 10.0, "reward": 0.3},
        {"outcome": "collision", "time": 3.0, "reward": -0.25},
        {"outcome": "timeout", "time": 24.0, "reward": 0.0},
    ] * 10
    ci = metric_cis(recs, n_resamples=500, seed=1)
    lo, hi = ci["nav_time"]
    # Nav time only averages successful episodes: always within [8, 10] s.
    assert 8.0 <= lo <= 9.0 <= hi <= 10.0
    assert ci["success_rate"][0] < 0.5 < ci["success_rate"][1]
    assert ci["failure_rate"][0] < 0.5 < ci["failure_rate"][1]
    none = metric_cis([{"outcome": "collision", "time": 1.0, "reward": -0.25}] * 3)
    assert none["nav_time"] is None
    assert none["collision_rate"] == (1.0, 1.0)


def test_seed_interval_is_the_t_interval():
    x = [0.90, 0.93, 0.95]
    lo, hi = seed_interval(x)
    m = np.mean(x)
    half = sps.t.ppf(0.975, 2) * np.std(x, ddof=1) / math.sqrt(3)
    assert lo == pytest.approx(m - half)
    assert hi == pytest.approx(m + half)
    assert seed_interval([0.9]) is None
    assert seed_interval([0.9, None]) is None
    assert seed_interval([0.5, 0.5]) == (0.5, 0.5)


def test_levene_ttest_picks_student_or_welch():
    rng = np.random.default_rng(0)
    a = rng.normal(0.89, 0.01, 15)
    b = rng.normal(0.95, 0.01, 15)
    r = levene_ttest(a, b)
    assert r["levene"]["p"] == pytest.approx(sps.levene(a, b, center="mean").pvalue)
    assert r["student_p"] == pytest.approx(sps.ttest_ind(a, b).pvalue)
    assert r["welch_p"] == pytest.approx(sps.ttest_ind(a, b, equal_var=False).pvalue)
    assert r["t_test"] == ("student" if r["levene"]["p"] >= 0.05 else "welch")
    wide = np.concatenate([a[:8] - 0.2, a[8:] + 0.2])
    r2 = levene_ttest(wide, b)
    assert r2["levene"]["p"] < 0.05 and r2["t_test"] == "welch"
    assert r2["p"] == r2["welch_p"]
    with pytest.raises(ValueError, match=re.escape("samples: expected two 1-d samples")):
        levene_ttest([1.0], [1.0, 2.0])


def test_paired_difference():
    a = [1, 0, 1, 1, 0, 1, 0, 1] * 5
    b = [1, 1, 1, 1, 0, 1, 1, 1] * 5
    r = paired_difference(a, b, n_resamples=500)
    assert r["difference"] == pytest.approx(0.25) and r["n"] == 40
    assert 0.0 < r["ci95"][0] < 0.25 < r["ci95"][1]
    assert paired_difference([1, 0], [1, 0])["ci95"] == [0.0, 0.0]
    with pytest.raises(ValueError, match=re.escape("equal length")):
        paired_difference([1, 0], [1])
