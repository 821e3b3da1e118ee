"""The false-alarm rate interval (``run_rate``): exact (Garwood) for unclustered counts,
checked against the Poisson tail probabilities it inverts, and its coverage by simulation at
a known rate, for Poisson, compound Poisson and CUSUM-on-AR(1) alarm counts."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize
import scipy.stats

import rate_scenarios as rs
from fdcontrol import errors
from fdcontrol.detection.calibration import poisson_rate, run_rate

HOURS = 9.0 / 3600.0


def exact_poisson_limits(count: int, confidence: float) -> tuple[float, float]:
    """The exact interval by its definition: the means at which ``P(X >= c)`` and
    ``P(X <= c)`` equal ``α/2``, found by root finding on the Poisson distribution."""
    a = (1 - confidence) / 2
    low = (
        0.0
        if count == 0
        else scipy.optimize.brentq(
            lambda mu: scipy.stats.poisson.sf(count - 1, mu) - a, 1e-12, 10 * count + 10
        )
    )
    high = scipy.optimize.brentq(
        lambda mu: scipy.stats.poisson.cdf(count, mu) - a, 1e-12, 10 * count + 20
    )
    return low, high


@pytest.mark.parametrize("count", [0, 1, 5, 40])
def test_unclustered_counts_give_the_exact_poisson_interval(count):
    counts = np.zeros(300, dtype=int)
    counts[:count] = 1  # at most one alarm per run, no over-dispersion
    est = run_rate(counts, HOURS)
    low, high = exact_poisson_limits(count, 0.95)
    exposure = 300 * HOURS
    assert est.low == pytest.approx(low / exposure, rel=1e-9, abs=1e-12)
    assert est.high == pytest.approx(high / exposure, rel=1e-9)
    assert (est.dispersion, est.largest) == (1.0, 1)
    assert poisson_rate(count, exposure).high == pytest.approx(est.high, rel=1e-12)


def test_the_issue_example_one_alarm_in_300_runs_of_9_s():
    counts = np.zeros(300, dtype=int)
    counts[17] = 1
    est = run_rate(counts, HOURS)
    assert (round(est.low, 2), round(est.high, 2)) == (0.03, 7.43)


def test_clustered_counts_widen_the_interval():
    # the same five alarms in two runs (3 + 2) instead of five: over-dispersed
    spread, clustered = np.zeros(300, dtype=int), np.zeros(300, dtype=int)
    spread[:5] = 1
    clustered[:2] = (3, 2)
    a, b = run_rate(spread, HOURS), run_rate(clustered, HOURS)
    assert a.rate == b.rate
    assert b.low < a.low and b.high > a.high
    assert b.dispersion > 2 and b.largest == 3


def test_bad_counts_are_parameter_errors():
    for bad in ([], [[1, 2]], [1, -1], [0.5, 1], [np.nan]):
        with pytest.raises(errors.ParameterError, match="counts"):
            run_rate(np.array(bad), HOURS)
    with pytest.raises(errors.ParameterError, match="confidence"):
        run_rate(np.zeros(3, dtype=int), HOURS, confidence=1.5)
    with pytest.raises(errors.ParameterError, match="run_hours"):
        run_rate(np.zeros(3, dtype=int), 0.0)


COUNT_SCENARIOS = [
    ("poisson", dict(mean=7.5)),
    ("poisson", dict(mean=15)),
    ("poisson", dict(mean=100)),
    ("neyman_a", dict(clusters=10, size=2)),
    ("neyman_a", dict(clusters=30, size=2)),
    ("geometric", dict(clusters=10, size=3)),
    ("geometric", dict(clusters=30, size=3)),
]


@pytest.mark.parametrize(("name", "kwargs"), COUNT_SCENARIOS)
def test_coverage_of_the_95_percent_interval_is_within_3_percent(name, kwargs):
    rng = np.random.default_rng([27, len(name), *map(int, kwargs.values())])
    counts, truth = getattr(rs, name)(rng, n=300, m=2000, **kwargs)
    assert rs.coverage(counts, truth) == pytest.approx(0.95, abs=0.03)


def test_the_clustered_scenarios_are_clustered():
    # Without this, the coverage above would not test clustering: the exact Poisson interval
    # of the total count (which ignores clusters) covers far less than 95 % here.
    rng = np.random.default_rng(3)
    counts, truth = rs.geometric(rng, clusters=30, size=3, n=300, m=2000)
    exposure = 300 * HOURS
    plain = np.mean(
        [poisson_rate(int(c), exposure).contains(truth / exposure) for c in counts.sum(axis=1)]
    )
    assert plain < 0.8
    assert rs.coverage(counts, truth) > 0.92


def test_coverage_for_a_real_cusum_on_an_ar1_residual():
    # The runtime's CUSUM with reset, k = 2σ, h = 8σ, on r[t] = 0.97 r[t-1] + e[t] (a
    # correlation time of 33 samples): alarms cluster (dispersion about 2.5), ~19 alarms in
    # ~10 runs of the 40 of a replication. The truth is the mean of 40 000 other runs.
    rng = np.random.default_rng(2027)
    counts, truth = rs.ar1_cusum(rng, n=40, m=1000)
    d = rs.describe(counts)
    assert d["dispersion"] > 2.0 and d["mean_runs_with_alarms"] > 8
    assert rs.coverage(counts, truth) == pytest.approx(0.95, abs=0.03)
