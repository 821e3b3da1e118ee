"""Fault signal builders, each checked against a second construction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fdcontrol import errors
from fdcontrol.systems import faults

finite = st.floats(-100.0, 100.0)
times = st.lists(st.floats(-10.0, 20.0), min_size=1, max_size=50).map(np.array)


@settings(max_examples=60, deadline=None)
@given(times, finite, finite)
def test_step_elementwise(t, onset, magnitude):
    expected = [magnitude if ti >= onset else 0.0 for ti in t]
    np.testing.assert_array_equal(faults.step(t, onset, magnitude), expected)


@settings(max_examples=60, deadline=None)
@given(times, finite, st.floats(1e-3, 50.0), finite)
def test_ramp_is_piecewise_linear_interpolation(t, start, rise, magnitude):
    end = start + rise
    expected = np.interp(t, [start, end], [0.0, magnitude])
    # a subnormal magnitude carries no relative precision: 1e-300 absolute floors the tolerance
    np.testing.assert_allclose(
        faults.ramp(t, start, end, magnitude),
        expected,
        rtol=1e-12,
        atol=1e-12 * abs(magnitude) + 1e-300,
    )


@settings(max_examples=60, deadline=None)
@given(times, finite, st.floats(1e-3, 30.0), finite)
def test_pulse_is_a_difference_of_steps(t, start, width, magnitude):
    expected = faults.step(t, start, magnitude) - faults.step(t, start + width, magnitude)
    np.testing.assert_array_equal(faults.pulse(t, start, width, magnitude), expected)


def test_pulse_area():
    dt = 1e-4
    t = np.arange(200_000) * dt
    f = faults.pulse(t, 3.0, 1.5, magnitude=2.0)
    assert f.sum() * dt == pytest.approx(3.0, abs=2 * 2.0 * dt)


def test_intermittent_equals_a_train_of_pulses():
    t = np.arange(0, 20000) * 1e-3 + 0.5e-3  # samples between the switching instants
    start, period, width, stop = 1.0, 2.5, 0.75, 14.0
    f = faults.intermittent(t, start, period, width, magnitude=-0.3, stop=stop)
    onsets = [start + k * period for k in range(10) if start + k * period < stop]
    expected = sum(faults.pulse(t, s, width, -0.3) for s in onsets)
    expected = np.where(t < stop, expected, 0.0)
    np.testing.assert_array_equal(f, expected)
    assert len(onsets) == 6
    assert np.count_nonzero(np.diff(f) < 0) == 6  # six pulses, each switched off once


def test_intermittent_duty_cycle_and_full_width():
    t = np.arange(100_000) * 1e-4 + 0.5e-4
    f = faults.intermittent(t, 0.0, 0.2, 0.05)
    assert f.mean() == pytest.approx(0.25, abs=1e-3)
    np.testing.assert_array_equal(faults.intermittent(t, 0.0, 0.2, 0.2), faults.step(t, 0.0))


def test_paper_scenario():
    dt = 1e-3
    t = np.arange(10_001) * dt
    f = faults.paper_scenario(t)
    assert f.shape == (t.size, 2)
    i3, i4 = round(2.0 / dt), round(6.0 / dt)
    assert t[i3] == 2.0 and t[i4] == 6.0
    np.testing.assert_array_equal(f[:i3, 0], 0.0)
    np.testing.assert_array_equal(f[i3:, 0], 1.0)
    np.testing.assert_array_equal(f[:i4, 1], 0.0)
    np.testing.assert_array_equal(f[i4:, 1], -1.0)
    g = faults.paper_scenario(t, f3_magnitude=0.01, f4_magnitude=-0.02)
    np.testing.assert_allclose(g, f * [0.01, 0.02])
    assert (faults.PAPER_F3_TIME, faults.PAPER_F4_TIME) == (2.0, 6.0)
    assert (faults.PAPER_F3_MAGNITUDE, faults.PAPER_F4_MAGNITUDE) == (1.0, -1.0)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: faults.step(np.zeros((2, 2)), 0.0), errors.ShapeError, "1-D"),
        (lambda: faults.step([0.0, math.nan], 0.0), errors.NonFiniteError, r"\[1\]"),
        (lambda: faults.step(["a"], 0.0), errors.ShapeError, "numeric"),
        (lambda: faults.step([0.0], math.inf), errors.ParameterError, "time"),
        (lambda: faults.step([0.0], 1.0, magnitude=True), errors.ParameterError, "magnitude"),
        (lambda: faults.ramp([0.0], 1.0, 1.0), errors.ParameterError, "end"),
        (lambda: faults.pulse([0.0], 0.0, 0.0), errors.ParameterError, "width"),
        (lambda: faults.intermittent([0.0], 0.0, 1.0, 2.0), errors.ParameterError, "width"),
        (lambda: faults.intermittent([0.0], 0.0, -1.0, 0.5), errors.ParameterError, "period"),
        (
            lambda: faults.intermittent([0.0], 1.0, 1.0, 0.5, stop=1.0),
            errors.ParameterError,
            "stop",
        ),
    ],
)
def test_bad_arguments(call, error, match):
    with pytest.raises(error, match=match):
        call()
