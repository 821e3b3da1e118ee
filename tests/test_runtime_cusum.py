"""The CUSUM residual evaluator through the Rust runtime, checked against a plain-Python Page
CUSUM written from the documented rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fdcontrol import errors
from fdcontrol.runtime import Alarm, Cusum, CusumResult


def reference(r, k, h, mu0, sigma, head_start, reset):
    """Two-sided Page CUSUM, sample by sample: statistics, alarms.

    g = max(0, g_prev + inc - k) with inc = +s (up) or -s (down), s = (r - mu0)/sigma; an
    alarm when g > h (reset: every exceedance, and the next sample starts from the head start;
    no reset: only when the previous value was <= h). Onset: last sample with g == 0.
    """
    n_samples, nr = r.shape
    k, h, mu0, sigma, hs = (np.broadcast_to(v, (nr,)) for v in (k, h, mu0, sigma, head_start))
    g = {d: hs.astype(float).copy() for d in ("up", "down")}
    pending = {d: [False] * nr for d in g}
    above = {d: [False] * nr for d in g}
    last_zero = {d: [None] * nr for d in g}
    g_out = {d: np.zeros((n_samples, nr)) for d in g}
    alarms = []
    for t in range(n_samples):
        for i in range(nr):
            s = (r[t, i] - mu0[i]) / sigma[i]
            for d, inc in (("up", s), ("down", -s)):
                prev = hs[i] if pending[d][i] else g[d][i]
                pending[d][i] = False
                value = max(0.0, prev + inc - k[i])
                g[d][i] = value
                if value == 0.0:
                    last_zero[d][i] = t
                exceeded = value > h[i]
                fire = exceeded and (reset or not above[d][i])
                above[d][i] = exceeded
                if fire:
                    alarms.append(Alarm(t, i, d, last_zero[d][i], value))
                    if reset:
                        pending[d][i] = True
                        above[d][i] = False
                        last_zero[d][i] = t if hs[i] == 0.0 else None
            g_out["up"][t, i] = g["up"][i]
            g_out["down"][t, i] = g["down"][i]
    return g_out["up"], g_out["down"], alarms


def residuals(seed: int, n_samples: int, nr: int) -> np.ndarray:
    """Noise with a few mean shifts up and down, so that both statistics raise alarms."""
    rng = np.random.default_rng(seed)
    r = rng.standard_normal((n_samples, nr))
    for _ in range(3):
        start = rng.integers(0, n_samples)
        r[start : start + rng.integers(5, 60), rng.integers(0, nr)] += rng.choice([-3.0, 3.0])
    return r


def assert_alarms_equal(got, want):
    assert [a[:4] for a in got] == [a[:4] for a in want]
    np.testing.assert_allclose([a.statistic for a in got], [a.statistic for a in want], rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    nr=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
    k=st.floats(0.0, 1.0),
    h=st.floats(0.5, 6.0),
    head_fraction=st.sampled_from([0.0, 0.0, 0.5, 0.9]),
    reset=st.booleans(),
    mu0=st.floats(-1.0, 1.0),
    sigma=st.floats(0.5, 2.0),
)
def test_run_equals_the_reference_cusum(nr, seed, k, h, head_fraction, reset, mu0, sigma):
    r = mu0 + sigma * residuals(seed, 400, nr)
    head = head_fraction * h
    cusum = Cusum(k, h, mu0=mu0, sigma=sigma, reset=reset, head_start=head)
    result = cusum.run(r)
    g_pos, g_neg, alarms = reference(r, k, h, mu0, sigma, head, reset)
    np.testing.assert_allclose(result.g_pos, g_pos, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(result.g_neg, g_neg, rtol=1e-12, atol=1e-12)
    assert_alarms_equal(result.alarms, alarms)
    assert result.first_sample == 0 and cusum.samples == 400 and cusum.nr == nr


def test_per_channel_settings_equal_the_reference():
    r = residuals(1, 500, 3)
    k, h, mu0, sigma, head = (
        [0.2, 0.5, 0.8],
        [3.0, 4.0, 5.0],
        [0.1, -0.2, 0.0],
        [1.0, 2.0, 0.5],
        1.0,
    )
    cusum = Cusum(k, h, mu0, sigma, True, head)
    result = cusum.run(r)
    want = reference(r, np.array(k), np.array(h), np.array(mu0), np.array(sigma), head, True)
    np.testing.assert_allclose(result.g_pos, want[0], rtol=1e-12, atol=1e-12)
    assert_alarms_equal(result.alarms, want[2])
    np.testing.assert_array_equal(cusum.k, k)
    np.testing.assert_array_equal(cusum.head_start, [1.0, 1.0, 1.0])


def test_state_and_sample_indices_carry_over_between_calls():
    r = residuals(2, 600, 2)
    whole = Cusum(0.5, 4.0).run(r)
    assert whole.alarms, "the fixture must raise alarms"
    split = Cusum(0.5, 4.0)
    parts = [split.run(r[:250]), split.run(r[250:251]), split.run(r[251:])]
    assert [p.first_sample for p in parts] == [0, 250, 251]
    np.testing.assert_array_equal(np.vstack([p.g_pos for p in parts]), whole.g_pos)
    np.testing.assert_array_equal(np.vstack([p.g_neg for p in parts]), whole.g_neg)
    assert [a for p in parts for a in p.alarms] == whole.alarms


def test_update_equals_run():
    r = residuals(3, 300, 2)
    whole = Cusum(0.25, 3.0, reset=False).run(r)
    one = Cusum(0.25, 3.0, reset=False)
    alarms = []
    for t in range(300):
        alarms += one.update(r[t])
        np.testing.assert_array_equal(one.g_pos, whole.g_pos[t])
        np.testing.assert_array_equal(one.g_neg, whole.g_neg[t])
    assert alarms == whole.alarms
    assert all(isinstance(a, Alarm) and a.direction in ("up", "down") for a in alarms)


def test_alarm_fields_on_a_step_fault():
    r = np.zeros((40, 1))
    r[10:, 0] = 1.0  # s = 1 from sample 10: g+ grows by 1 - k = 0.5 per sample
    result = Cusum(0.5, 2.0).run(r)
    first = result.alarms[0]
    # g+ = 0.5 (t - 9) exceeds 2 first at t = 14; it was last zero at t = 9.
    assert first == Alarm(sample=14, channel=0, direction="up", onset=9, statistic=2.5)
    assert isinstance(result, CusumResult)
    # After the reset g+ restarts from 0: next alarm 5 samples later, onset at the reset.
    assert result.alarms[1][:4] == (19, 0, "up", 14)


def test_reset_restarts_statistics_and_sample_indices():
    r = residuals(4, 200, 2)
    cusum = Cusum(0.5, 3.0, head_start=1.5)
    first = cusum.run(r)
    cusum.reset()
    assert cusum.samples == 0
    np.testing.assert_array_equal(cusum.g_pos, [1.5, 1.5])
    again = cusum.run(r)
    assert again.first_sample == 0
    assert again.alarms == first.alarms


def test_channel_count_is_fixed_by_nr_sequences_or_first_use():
    lazy = Cusum(0.5, 3.0)
    assert lazy.nr is None and lazy.g_pos is None and lazy.k.shape == ()
    with pytest.raises(errors.ShapeError):
        lazy.run(np.zeros(5))  # a failed first call does not fix the count
    assert lazy.nr is None
    lazy.update(np.zeros(3))
    assert lazy.nr == 3 and lazy.k.shape == (3,)
    with pytest.raises(errors.ShapeError, match=r"expected \(N, 3\)"):
        lazy.run(np.zeros((4, 2)))
    assert Cusum(0.5, 3.0, nr=2).nr == 2
    assert Cusum([0.5, 0.5], 3.0).nr == 2
    with pytest.raises(errors.ShapeError, match="`h` has 3 entries, expected 2"):
        Cusum([0.5, 0.5], [1.0, 2.0, 3.0])
    with pytest.raises(errors.ShapeError, match="given by `nr`"):
        Cusum([0.5, 0.5], 1.0, nr=3)


def test_calibrated_estimates_mean_and_sample_deviation():
    rng = np.random.default_rng(5)
    r = np.array([2.0, -1.0]) + np.array([0.5, 3.0]) * rng.standard_normal((1000, 2))
    cusum = Cusum.calibrated(r, k=0.5, h=5.0, head_start=2.5)
    np.testing.assert_allclose(cusum.mu0, r.mean(axis=0), rtol=1e-13)
    np.testing.assert_allclose(cusum.sigma, r.std(axis=0, ddof=1), rtol=1e-13)
    np.testing.assert_array_equal(cusum.head_start, [2.5, 2.5])
    assert cusum.nr == 2 and cusum.reset_after_alarm
    with pytest.raises(errors.ParameterError, match=r"sigma\[1\]"):
        Cusum.calibrated(np.column_stack([r[:, 0], np.ones(1000)]), 0.5, 5.0)
    with pytest.raises(errors.ShapeError, match="at least 2 samples"):
        Cusum.calibrated(r[:1], 0.5, 5.0)


def test_a_failed_run_changes_nothing():
    r = residuals(6, 100, 2)
    cusum = Cusum(0.5, 3.0)
    cusum.run(r[:50])
    g_pos, samples = cusum.g_pos, cusum.samples
    bad = r[50:].copy()
    bad[20, 1] = np.nan
    with pytest.raises(errors.NonFiniteError, match=r"`r` has a non-finite entry NaN at \[70, 1\]"):
        cusum.run(bad)
    np.testing.assert_array_equal(cusum.g_pos, g_pos)
    assert cusum.samples == samples
    np.testing.assert_array_equal(cusum.run(r[50:]).g_pos, Cusum(0.5, 3.0).run(r).g_pos[50:])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"k": -0.1, "h": 1.0}, r"`k\[0\]` = -0.1 is invalid"),
        ({"k": 0.5, "h": 0.0}, r"`h\[0\]`"),
        ({"k": 0.5, "h": float("nan")}, r"`h\[0\]`"),
        ({"k": 0.5, "h": 1.0, "sigma": 0.0}, r"`sigma\[0\]`"),
        ({"k": 0.5, "h": 1.0, "mu0": float("inf")}, r"`mu0\[0\]`"),
        ({"k": 0.5, "h": 1.0, "head_start": 1.0}, r"`head_start\[0\]`"),
        ({"k": [0.5, -1.0], "h": 1.0}, r"`k\[1\]`"),
        ({"k": 0.5, "h": 1.0, "nr": 0}, "`nr`"),
        ({"k": 0.5, "h": 1.0, "nr": 2.5}, "`nr`"),
    ],
)
def test_bad_settings_raise_parameter_errors(kwargs, match):
    with pytest.raises(errors.ParameterError, match=match):
        Cusum(**kwargs)


def test_bad_setting_types_and_shapes():
    with pytest.raises(errors.InputError, match="`reset`"):
        Cusum(0.5, 1.0, reset="yes")
    with pytest.raises(errors.InputError, match="`k`"):
        Cusum("big", 1.0)
    with pytest.raises(errors.ShapeError, match="`h` must be a scalar or one value per channel"):
        Cusum(0.5, np.ones((2, 2)))


@pytest.mark.parametrize(
    ("kwargs", "name"), [({"k": [], "h": 5.0}, "k"), ({"k": 0.1, "h": []}, "h")]
)
def test_an_empty_setting_is_named_not_r(kwargs, name):
    # issue 30, item 13: Cusum(k=[], h=5) blamed `r`, an argument not yet given
    with pytest.raises(errors.ShapeError, match=rf"^`{name}` has no entries; give a scalar"):
        Cusum(**kwargs)
