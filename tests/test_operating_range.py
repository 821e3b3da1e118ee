"""The operating-range grid as a sweep: the same point in-process and on a real Dask
LocalCluster, and the static fault-tracking error against the residual's own definition."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol.sweep import SweepTask, run_sweep
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.weighted.design import synthesize_weighted
from fdcontrol_railway.studies.operating_range import grid_point, loaded_plant, point_summary
from fdcontrol_railway.weighting import railway_weighted_plant


@pytest.fixture(scope="module")
def controller():
    return synthesize_weighted(railway_weighted_plant(loaded_plant(0.0))).controller


def test_a_grid_point_is_the_same_in_process_and_on_a_local_cluster(controller):
    task = SweepTask(args=(controller, 0.3, 70.0), label={"load": 0.3, "speed": 70.0})
    [serial] = run_sweep(point_summary, [task], scheduler="serial")
    [dask] = run_sweep(point_summary, [task], scheduler="local", n_workers=1)
    assert serial.ok and dask.ok
    assert dask.value == serial.value == point_summary(controller, 0.3, 70.0)


def test_static_tracking_error_is_the_dc_gain_of_e_from_f(controller):
    point = grid_point(controller, 0.2, 55.0)
    loop = closed_loop(loaded_plant(0.2), controller)  # T_inf (9): e = r - f
    a, b, c, d = loop.block("e", "f")
    dc = c @ np.linalg.solve(-a, b) + d
    assert point.static_tracking_error == pytest.approx(np.max(np.abs(dc)), rel=1e-6, abs=1e-12)
    assert point.stable
