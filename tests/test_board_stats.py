"""The leaderboard's intervals (hubev_gym.tools.board_stats): the expanded percentile bootstrap of a
non-negative metric against scipy, inside [0, ∞) and around the mean whatever the data, its
coverage on a known distribution, the Student-t interval of a signed one, and the minimum n."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from hubev_gym.tools.board_stats import (
    BINARY,
    BOOTSTRAP_BATCH,
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    MIN_N,
    NONNEGATIVE,
    REAL,
    bootstrap_ci95,
    expanded_level,
    mean_ci95,
    metric_stats,
    wilson_interval,
)


@pytest.mark.parametrize("n", [2, 6, 20, 60, 10**6])
def test_expanded_level_is_hesterbergs(n):
    """The level whose normal quantile is √(n/(n − 1)) t_{n−1}(0.975) (the ``resample`` R
    package's ``ExpandProbs``): 0.995 at n = 6, 0.968 at n = 20, 95 % in the limit."""
    tail = stats.norm.cdf(stats.t.ppf(0.025, n - 1) * math.sqrt(n / (n - 1)))
    assert expanded_level(n) == pytest.approx(1.0 - 2.0 * tail, abs=1e-15)
    assert expanded_level(n) > 0.95
    if n in (6, 20, 10**6):
        assert expanded_level(n) == pytest.approx({6: 0.9951, 20: 0.9682, 10**6: 0.95}[n], abs=1e-4)
    with pytest.raises(ValueError):
        expanded_level(1)


@pytest.mark.parametrize("values", [
    [0.0, 0.0, 0.0, 0.0, 0.0, 5.98],                       # one outlier: a long upper arm
    list(np.random.default_rng(1).exponential(size=20)),
    list(np.random.default_rng(2).lognormal(0.0, 1.5, size=60)),
    [0.81, 0.81, 0.83, 0.80, 0.81, 0.82, 0.81],
])
def test_bootstrap_interval_equals_scipy(values):
    """Bit for bit scipy.stats.bootstrap's percentile interval at the expanded level, from the
    fixed seed; the same on every call."""
    res = stats.bootstrap((np.asarray(values),), np.mean, n_resamples=BOOTSTRAP_RESAMPLES,
                          batch=BOOTSTRAP_BATCH, vectorized=True, method="percentile",
                          confidence_level=expanded_level(len(values)),
                          random_state=np.random.default_rng(BOOTSTRAP_SEED))
    lo, hi = bootstrap_ci95(values)
    assert (lo, hi) == (res.confidence_interval.low, res.confidence_interval.high)
    assert bootstrap_ci95(values) == (lo, hi)
    assert 0.0 <= lo <= np.mean(values) <= hi


def test_bootstrap_interval_of_a_skewed_sample_is_asymmetric_and_above_zero():
    """Where Student t reaches below 0 (mean 1.00 ± 1.20 of five zeros and a 6), the bootstrap
    interval stays in [0, 6] and its upper arm is the long one."""
    x = [0.0, 0.0, 0.0, 0.0, 0.0, 5.98]
    mean, half = mean_ci95(x)
    assert mean - half < 0.0
    lo, hi = bootstrap_ci95(x)
    assert 0.0 <= lo < mean < hi <= max(x)
    assert hi - mean > mean - lo


def test_degenerate_samples():
    assert bootstrap_ci95([0.8] * 6) == (np.mean([0.8] * 6),) * 2   # constant: the mean, no width
    assert all(math.isnan(v) for v in bootstrap_ci95([2.0]))


_NONNEGATIVE = st.floats(min_value=0.0, max_value=1e6, allow_nan=False, allow_subnormal=False)


@settings(max_examples=150, deadline=None)
@given(st.lists(_NONNEGATIVE, min_size=MIN_N, max_size=40))
def test_bootstrap_interval_of_nonnegative_data_lies_in_the_support_around_the_mean(values):
    """For any non-negative sample of at least MIN_N values: 0 ≤ lo ≤ mean ≤ hi, and
    min ≤ lo, hi ≤ max up to round-off (a mean of six equal values can come out one ulp above
    them). The endpoints are quantiles of resample means, so inside [min, max] by construction,
    and ≥ 0 exactly (a mean of non-negative floats is one). That the sample mean is inside is
    checked, not proved: each tail cut off holds at most 2.5 % of the resample means, far less
    than lies on either side of the mean (with one value apart from n − 1 equal ones, the most
    lopsided sample, (1 − 1/n)ⁿ ≥ 1/4 of them on one side)."""
    lo, hi = bootstrap_ci95(values)
    mean = float(np.mean(values))
    assert 0.0 <= lo <= mean <= hi, (lo, mean, hi)
    ulp = 1e-12 * max(values)
    assert min(values) - ulp <= lo and hi <= max(values) + ulp, (lo, hi)


@pytest.mark.slow
def test_coverage_on_exponential_samples():
    """2000 samples of 20 from Exp(1) (true mean 1): the interval covers 1 in 0.90-0.96 of them.
    No interval reaches 95 % on so skewed a mean at n = 20; a 20 000-sample simulation gives this
    method 0.928 (Student t 0.921, the plain percentile 0.907, BCa 0.917). At 2000 samples the
    Monte Carlo standard error is 0.006, so 0.90-0.96 is ± 4.5 of them around 0.928; the data
    and the resamples are seeded, so the count is the same on every run."""
    rng = np.random.default_rng(2024)
    hits = 0
    for _ in range(2000):
        lo, hi = bootstrap_ci95(rng.exponential(size=20))
        hits += lo <= 1.0 <= hi
    assert 0.90 <= hits / 2000 <= 0.96, hits / 2000


def test_coverage_on_normal_samples():
    """1000 samples of 10 from N(5, 1): the expansion is the t quantile's, so the interval is close
    to nominal for a mean of normal data (0.949 in a 4000-sample simulation): coverage 0.93-0.97
    (Monte Carlo standard error 0.007)."""
    rng = np.random.default_rng(7)
    hits = sum(lo <= 5.0 <= hi for lo, hi in (bootstrap_ci95(rng.normal(5.0, 1.0, 10)) for _ in range(1000)))
    assert 0.93 <= hits / 1000 <= 0.97, hits / 1000


def test_minimum_n():
    """No interval of a continuous metric below MIN_N samples (NaN, the count kept); rates keep
    Wilson's at any n."""
    assert MIN_N == 6
    for support in (NONNEGATIVE, REAL):
        few = metric_stats([0.0, 0.0, 5.98], "x", support)
        assert few["x_mean"] == pytest.approx(1.9933333) and few["x_n"] == 3
        assert math.isnan(few["x_lo"]) and math.isnan(few["x_hi"])
        enough = metric_stats([0.0, 0.0, 5.98, 1.0, 2.0, 0.5], "x", support)
        assert enough["x_n"] == 6 and enough["x_lo"] < enough["x_mean"] < enough["x_hi"]
    assert math.isnan(metric_stats([1.0, 2.0], "x", REAL)["x_ci95"])
    one = metric_stats([1.0], "x", BINARY)
    assert (one["x_count"], one["x_n"]) == (1, 1)
    assert (one["x_lo"], one["x_hi"]) == pytest.approx(tuple(100 * v for v in wilson_interval(1, 1)))
    with pytest.raises(ValueError, match="support"):
        metric_stats([1.0], "x", "positive")


def test_signed_metrics_keep_the_student_t_interval():
    x = [940.0, -58.0, 653.0, 917.0, 931.0, 923.0, 700.0]
    out = metric_stats(x, "return", REAL)
    mean, half = mean_ci95(x)
    assert (out["return_mean"], out["return_ci95"]) == (mean, half)
    assert (out["return_lo"], out["return_hi"]) == (mean - half, mean + half)
    ref = stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))
    assert (out["return_lo"], out["return_hi"]) == pytest.approx(ref, rel=1e-12)
