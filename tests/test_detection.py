"""CUSUM design rules against published run lengths, Monte Carlo and closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.detection.rules import (
    arl0_two_sided,
    correlation_time,
    threshold_for_arl0,
)


@pytest.mark.parametrize(("h", "published"), [(4.0, 168.0), (5.0, 465.0)])
def test_arl0_matches_published_two_sided_values_for_k_half(h, published):
    # Montgomery, Introduction to Statistical Quality Control, Table 9.4 (k = 0.5).
    assert arl0_two_sided(0.5, h) == pytest.approx(published, rel=0.02)


def test_arl0_matches_monte_carlo():
    rng = np.random.default_rng(5)
    k, h, runs = 0.5, 3.0, 1500
    lengths = []
    for _ in range(runs):
        gp = gn = 0.0
        t = 0
        while True:
            s = rng.standard_normal()
            t += 1
            gp, gn = max(0.0, gp + s - k), max(0.0, gn - s - k)
            if gp > h or gn > h:
                lengths.append(t)
                break
    mean = np.mean(lengths)
    stderr = np.std(lengths) / np.sqrt(runs)
    assert abs(mean - arl0_two_sided(k, h)) < 4 * stderr + 0.03 * mean


@pytest.mark.parametrize("arl0", [50.0, 168.0, 1e4, 3.6e5])
def test_threshold_inverts_arl0(arl0):
    h = threshold_for_arl0(0.5, arl0)
    assert arl0_two_sided(0.5, h) == pytest.approx(arl0, rel=1e-9)


def test_correlation_time_of_ar1():
    rng = np.random.default_rng(2)
    phi, n = 0.9, 200_000
    x = np.zeros(n)
    noise = rng.standard_normal(n)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + noise[i]
    # acf(lag) = phi**lag < 1/e first at lag = ceil(1 / -ln phi) = 10.
    assert correlation_time(x[:, None]) == 10


def test_bad_parameters_name_themselves():
    with pytest.raises(errors.ParameterError, match="`k`"):
        arl0_two_sided(0.0, 4.0)
    with pytest.raises(errors.ParameterError, match="`h`"):
        arl0_two_sided(0.5, -1.0)
    with pytest.raises(errors.ParameterError, match="`arl0`"):
        threshold_for_arl0(0.5, 0.5)
    with pytest.raises(errors.ShapeError, match="`r`"):
        correlation_time(np.zeros(10))
    with pytest.raises(errors.NonFiniteError, match="`r`"):
        correlation_time(np.full((100, 1), np.nan))
    with pytest.raises(errors.ParameterError, match="`max_lag`"):
        correlation_time(np.ones((100, 1)), max_lag=-5)
