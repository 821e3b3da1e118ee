"""The pieces of fdcontrol reproduce's detection step (fdcontrol_railway.deployable_detection)
that its run in tests/test_reproduce.py does not reach: run counts refused, delays with
missed runs."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats

from fdcontrol.errors import ParameterError
from fdcontrol_railway.deployable_detection import DetectionRuns, _seconds, provable_alarms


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


def _check_row(name: str, radius: float, unstable: int, error: float, force: float):
    from fdcontrol_railway.deployable_report import CheckRow

    return CheckRow(
        controller=name,
        controller_radius=radius,
        unstable_loops=unstable,
        loops=8,
        worst_loop_radius=radius,
        residual_error_rms_exact_load=error,
        residual_error_rms_measured_load=error,
        force_rms=force,
        comfort_wk_rms=0.1,
        stroke_rms=0.01,
        peak_command=None,
        clipped_fraction=None,
    )


def test_the_done_when_table_reads_the_shipped_row_and_says_unstable_and_missed():
    from types import SimpleNamespace

    from fdcontrol_railway.deployable_detection import (
        DeployableDetectionSection,
        HeldOutRow,
        done_when_markdown,
    )

    rows = [
        _check_row("paper", 1.46, 5, math.inf, math.inf),
        _check_row("unscheduled", 0.99991, 0, 1.5e-4, 900.0),
        _check_row("scheduled", 0.99992, 0, 1.4e-4, 950.0),
    ]
    check = SimpleNamespace(
        rows=rows,
        ships="the unscheduled controller",
        check_lags_ms=[0.0, 20.0],
        check_loads=[-0.1, 0.5],
        load_errors=[0.0, 0.03],
    )
    detection = DeployableDetectionSection(
        **{name: [] for name in ("channels", "k", "h", "raw_k", "raw_h", "delays")},
        test="whitened CUSUM",
        false_alarm_rate=10.0,
        calibrated_rate=5.0,
        calibration_runs=1,
        validation_runs=1,
        fault_runs=1,
        run_seconds=10.0,
        held_out=[HeldOutRow("p", True, 0.0, 0.0, 7.4)],
        worst_rate=0.0,
        worst_high=7.4,
        points_proved=1,
        provable_alarms=0,
        worst_median_delay={"1 mm": None, "3 mm": 0.004},
        controller_file="controller.json",
        seconds=1.0,
    )
    paper = SimpleNamespace(
        result={
            "calibration": {"validated": [{"rate": 4.0, "low": 0.1, "high": 22.3}]},
            "detections": [
                {"model": "bias", "size": 0.003, "median_delay": None, "missed_probability": 1}
            ],
        }
    )
    table = {
        line.split(" | ")[0].lstrip("| "): [c.strip(" |") for c in line.split(" | ")[1:]]
        for line in done_when_markdown(check, detection, paper)
        if line.startswith("| ") and not line.startswith("| figure")
    }
    cells = list(table.values())
    assert cells[0] == ["1.4600000", "0.9999100"]  # the unscheduled row ships
    assert cells[2] == ["unstable", "0.150"] and cells[3] == ["unstable", "900"]
    one_mm, three_mm = cells[5], cells[6]
    assert one_mm == ["not measured", "missed"]
    assert three_mm[0] == "missed" and three_mm[1].startswith("4 ")


def _garwood_high(alarms: int, hours: float) -> float:
    """Exact Poisson 95 % upper bound per hour (Garwood): what Fay and Feuer's interval is
    for alarms one per run."""
    return float(scipy.stats.chi2.ppf(0.975, 2 * (alarms + 1))) / 2 / hours


@pytest.mark.parametrize("runs", [20, 200, 400, 1000])
def test_the_provable_alarm_count_is_the_last_one_whose_exact_bound_is_within(runs):
    hours = 9.0 / 3600
    alarms = provable_alarms(runs, hours, 10.0)
    assert _garwood_high(alarms + 1, runs * hours) > 10.0
    if alarms >= 0:
        assert _garwood_high(alarms, runs * hours) <= 10.0
    assert {200: 0, 400: 3}.get(runs, alarms) == alarms  # 7.38 / 11.1 and 8.77 / 10.2 per h
