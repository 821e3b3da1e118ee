"""The pieces of fdcontrol reproduce's detection step (fdcontrol_railway.deployable_detection)
that its run in tests/test_reproduce.py does not reach: run counts refused, delays with
missed runs."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol.errors import ParameterError
from fdcontrol_railway.deployable_detection import DetectionRuns, _seconds


@pytest.mark.parametrize("field", ["calibration", "validation", "faults"])
@pytest.mark.parametrize("value", [0, -3, 10_000, 2.5])
def test_run_counts_outside_the_seed_scheme_are_refused_by_name(field, value):
    with pytest.raises(ParameterError, match=f"`{field}`"):
        DetectionRuns(**{field: value})


def test_a_missed_run_counts_as_an_infinite_delay():
    dt = 1e-3
    # 3 found (10, 20, 30 samples) and 2 missed: the median is the third of five sorted
    assert _seconds([10, 20, 30], 2, dt, 50) == pytest.approx(30 * dt)
    assert _seconds([10, 20, 30], 3, dt, 50) is None  # the median run missed
    assert _seconds([], 4, dt, 50) is None
    # misses among an even count: the delay at or above the median, never interpolated
    assert _seconds([10, 20, 30], 1, dt, 50) == pytest.approx(30 * dt)
    # no miss: numpy's percentile of the delays themselves
    found = [5, 7, 9, 40]
    assert _seconds(found, 0, dt, 95) == pytest.approx(float(np.percentile(found, 95)) * dt)
