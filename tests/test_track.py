"""The stochastic track input: density, sampled variance, Welch spectrum, delay, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st

from fdcontrol import errors
from fdcontrol_railway import track
from fdcontrol_railway.vehicle import SEMI_SPACING


def test_paper_density_and_delay():
    assert track.velocity_density() == pytest.approx(2 * math.pi**2 * 2.5e-7 * 55.0, rel=1e-15)
    assert track.TRAIN_SPEED == 55.0 and track.TRACK_ROUGHNESS == 2.5e-7
    # 2 l / v = 19 / 55 s = 0.3454... s -> 345 samples at 1 ms
    assert track.delay_samples(1e-3) == 345
    assert track.realised_delay(1e-3) == pytest.approx(0.345)
    assert track.delay_samples(19 / 55 / 100) == 100  # dt dividing 2l/v: exact


def test_variance_rule_equals_the_density_integrated_to_nyquist():
    """σ² = ∫_0^{1/(2dt)} S_1 df, and the step average of white noise: S_1/2 · dt / dt²."""
    s1, dt = 3.0, 0.01
    assert track.sample_variance(s1, dt) == pytest.approx(s1 * (1 / (2 * dt)), rel=1e-15)
    assert track.sample_variance(s1, dt) == pytest.approx((s1 / 2) * dt / dt**2, rel=1e-15)


def test_step_average_of_a_finer_white_noise_has_the_stated_variance():
    """Independent check of σ² = S_1/(2 dt): build the noise at a 50 times finer step, then
    average it over each coarse step, as a zero-order hold at dt would see it."""
    s1, dt, fine = 2.0, 0.02, 50
    n = 20000
    rng = np.random.default_rng(5)
    fine_samples = rng.standard_normal((n, fine)) * math.sqrt(track.sample_variance(s1, dt / fine))
    averaged = fine_samples.mean(axis=1)
    target = track.sample_variance(s1, dt)
    # the sample variance of n Gaussian samples has relative std sqrt(2/(n-1))
    assert abs(averaged.var(ddof=1) / target - 1) < 5 * math.sqrt(2 / (n - 1))


@pytest.mark.parametrize("dt", [1e-3, 5e-3])
def test_sample_variance_and_mean_within_statistical_tolerance(dt):
    n = 2**18
    x = track.track_velocity(n, dt, seed=1)
    target = track.sample_variance(track.velocity_density(), dt)
    assert x.shape == (n, 2)
    for col in range(2):
        var = x[:, col].var(ddof=1)
        assert abs(var / target - 1) < 5 * math.sqrt(2 / (n - 1))
        assert abs(x[:, col].mean()) < 5 * math.sqrt(target / n)
    # Gaussian: a Kolmogorov-Smirnov test at a 1e-4 level on the standardised samples
    assert scipy.stats.kstest(x[:, 0] / math.sqrt(target), "norm").pvalue > 1e-4


def test_welch_density_is_flat_at_the_target():
    dt, n, nperseg = 2e-3, 2**20, 1024
    x = track.track_velocity(n, dt, seed=2)
    target = track.velocity_density()
    for col in range(2):
        # no detrending: the process has zero mean, and removing segment means biases bin 1
        freq, pxx = scipy.signal.welch(x[:, col], fs=1 / dt, nperseg=nperseg, detrend=False)
        inner = pxx[1:-1]  # DC and Nyquist bins have other statistics
        segments = 2 * n // nperseg - 1
        # per-bin relative std of a Hann, 50 %-overlap Welch estimate is about 1.05/sqrt(K)
        per_bin = 1.05 / math.sqrt(segments)
        # the mean over ~500 bins (neighbours correlated through the window: ×2 margin)
        assert abs(inner.mean() / target - 1) < 5 * 2 * per_bin / math.sqrt(inner.size)
        assert np.all(np.abs(inner / target - 1) < 6 * per_bin)
        low, high = inner[: inner.size // 2].mean(), inner[inner.size // 2 :].mean()
        assert abs(low / high - 1) < 5 * 2 * 2 * per_bin / math.sqrt(inner.size)
        assert freq[-1] == pytest.approx(1 / (2 * dt))


def test_rear_is_the_front_delayed_exactly_to_the_sample():
    dt, n = 1e-3, 5000
    x = track.track_velocity(n, dt, seed=3)
    k = track.delay_samples(dt)
    np.testing.assert_array_equal(x[k:, 1], x[:-k, 0])
    # independent: the cross-correlation peaks at lag k
    lags = scipy.signal.correlation_lags(n, n)
    xc = scipy.signal.correlate(x[:, 1], x[:, 0])
    assert lags[np.argmax(xc)] == k
    assert not np.array_equal(x[:, 0], x[:, 1])


@settings(max_examples=60, deadline=None)
@given(
    dt=st.floats(1e-4, 0.05),
    speed=st.floats(1.0, 100.0),
    semi_spacing=st.floats(0.0, 15.0),
    n=st.integers(1, 300),
)
def test_delay_is_the_nearest_whole_sample(dt, speed, semi_spacing, n):
    k = track.delay_samples(dt, speed=speed, semi_spacing=semi_spacing)
    tau = 2 * semi_spacing / speed
    assert abs(k * dt - tau) <= dt / 2 * (1 + 1e-12)
    x = track.track_velocity(n, dt, speed=speed, semi_spacing=semi_spacing, seed=4)
    if k < n:
        np.testing.assert_array_equal(x[k:, 1], x[: n - k, 0])


def test_zero_spacing_means_identical_columns():
    x = track.track_velocity(100, 1e-3, semi_spacing=0.0, seed=0)
    np.testing.assert_array_equal(x[:, 0], x[:, 1])


def test_seeding_is_deterministic():
    a = track.track_velocity(1000, 1e-3, seed=42)
    np.testing.assert_array_equal(a, track.track_velocity(1000, 1e-3, seed=42))
    np.testing.assert_array_equal(
        a, track.track_velocity(1000, 1e-3, seed=np.random.default_rng(42))
    )
    assert not np.array_equal(a, track.track_velocity(1000, 1e-3, seed=43))
    # documented layout: one draw of N + k samples, the rear's k-sample history first
    white = np.random.default_rng(42).standard_normal(1000 + 345)
    sigma = math.sqrt(track.sample_variance(track.velocity_density(), 1e-3))
    np.testing.assert_allclose(a[:, 0], white[345:] * sigma, rtol=1e-15)


def test_roughness_scales_the_amplitude():
    a = track.track_velocity(100, 1e-3, seed=7)
    b = track.track_velocity(100, 1e-3, roughness=4 * track.TRACK_ROUGHNESS, seed=7)
    np.testing.assert_allclose(b, 2 * a, rtol=1e-14)
    assert not track.track_velocity(10, 1e-3, roughness=0.0, seed=1).any()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_samples": 0}, "n_samples"),
        ({"n_samples": 2.5}, "n_samples"),
        ({"n_samples": True}, "n_samples"),
        ({"dt": 0.0}, "dt"),
        ({"dt": -1e-3}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"speed": 0.0}, "speed"),
        ({"roughness": -1.0}, "roughness"),
        ({"semi_spacing": float("inf")}, "semi_spacing"),
        ({"speed": "fast"}, "speed"),
    ],
)
def test_bad_arguments(kwargs, match):
    args = {"n_samples": 10, "dt": 1e-3} | kwargs
    n, dt = args.pop("n_samples"), args.pop("dt")
    with pytest.raises(errors.ParameterError, match=match):
        track.track_velocity(n, dt, **args)


def test_default_spacing_is_the_vehicle_s():
    assert track.delay_samples(1e-3) == track.delay_samples(1e-3, semi_spacing=SEMI_SPACING)
