"""The deployable railway controller (issue 26) on recorded data through ``fdcontrol-replay``:
the detection controller file of ``fdcontrol evaluate --range`` (``tests/data/
railway_deployable_1khz.json``, written by ``fdcontrol evaluate --range --short --controller
results/controller.json`` on main a833e30: the schedule on the measured load of ``fdcontrol
reproduce``'s ``controller.json`` with the whitened residuals folded in and CUSUM settings for
all four residuals; 64 states, 4 breakpoints) replayed open
loop (recorded ``u`` and ``y`` and the load column driving the observer) and closed loop, on
streams of the ECU plant (``fdcontrol_railway.ecu.ecu_plant``: 10 Hz actuators, track at speed,
sensor noise) at an operating point off the design grid, the load column the air-spring
estimate 2 % off the true load. Outputs finite, equal to the in-process runtime bit for bit,
the residual the loop's own."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pacsv = pytest.importorskip("pyarrow.csv")
dr = pytest.importorskip("fdcontrol_railway.detection_range")

from fdcontrol.controller_file import load_controller  # noqa: E402
from fdcontrol.runtime import ScheduledDiscreteController  # noqa: E402
from fdcontrol.systems.simulation import runtime_loop  # noqa: E402
from fdcontrol_railway.ecu import ecu_plant  # noqa: E402

DATA = Path(__file__).parent / "data" / "railway_deployable_1khz.json"
DT = 1e-3
#: The true operating point (off the grid of breakpoints and design speeds).
TRUE = dr.Point(load=0.27, speed=55.0)
#: The load the ECU measures (air-spring estimate, 2 % high).
MEASURED = 0.27 * 1.02


def _stream(tmp_path, seconds: float, seed: int):
    """``seconds`` of the vehicle at :data:`TRUE` in closed loop with the schedule frozen at
    the measured load: writes ``in.csv`` (t, y, the load column at :data:`MEASURED`, the
    recorded u) and returns ``(file, runtime, u, load, r_loop)``."""
    file = load_controller(DATA)
    sched = dr.as_controller(DATA)
    driver = dr.controller_at(sched, dr.Point(load=MEASURED, speed=TRUE.speed))
    plant = ecu_plant(TRUE.load, TRUE.speed)
    n = round(seconds / DT)
    d = dr.disturbance(TRUE, n, DT, plant.nd, seed)
    _, _, _, y, u, r_loop = runtime_loop(plant, driver, DT).run(d, np.zeros((n, plant.nf)))
    load = np.full(n, MEASURED)
    columns = {"t": np.arange(n) * DT}
    columns.update({s.name: y[:, i] for i, s in enumerate(file.signals.y)})
    columns[file.schedule.signal] = load
    columns.update({s.name: u[:, i] for i, s in enumerate(file.signals.u)})
    pacsv.write_csv(pa.table(columns), tmp_path / "in.csv")
    return file, ScheduledDiscreteController.of(sched), u, load, r_loop


def _replay(tmp_path, replay_binary, *options: str) -> np.ndarray:
    done = subprocess.run(
        [str(replay_binary), "-c", str(DATA), "-i", "in.csv", "-o", "out.csv", *options],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=3600,
    )
    assert done.returncode == 0, done.stderr
    table = pacsv.read_csv(tmp_path / "out.csv")
    return np.column_stack([table.column(i).to_numpy() for i in range(1, table.num_columns)])


def _check_stream(tmp_path, replay_binary, seconds: float) -> None:
    file, runtime, u, load, r_loop = _stream(tmp_path, seconds, seed=26)
    nu, nr = file.dims[1], file.dims[3]
    monitored = file.cusum is not None
    # y and u as the CSV holds them (the replay reads the shortest round trip of each)
    rows = pacsv.read_csv(tmp_path / "in.csv")
    y_in = np.column_stack([rows.column(s.name).to_numpy() for s in file.signals.y])
    u_in = np.column_stack([rows.column(s.name).to_numpy() for s in file.signals.u])
    opened = _replay(tmp_path, replay_binary, "--open-loop")
    assert np.isfinite(opened).all()
    u_own, r = runtime.run_open_loop(y_in, u_in, load)
    assert np.array_equal(opened[:, : nu + nr], np.hstack([u_own, r]))
    scale = np.abs(r_loop).max()
    np.testing.assert_allclose(r, r_loop, rtol=0, atol=1e-9 * scale)
    runtime.reset()
    closed = _replay(tmp_path, replay_binary)
    assert np.isfinite(closed).all()
    u_closed, r_closed = runtime.run(y_in, load)
    assert np.array_equal(closed[:, : nu + nr], np.hstack([u_closed, r_closed]))
    np.testing.assert_allclose(u_closed, u, rtol=0, atol=1e-9 * np.abs(u).max())
    if monitored:
        # the CUSUM columns follow the residual columns, one alarm column last
        assert closed.shape[1] == opened.shape[1] == nu + nr + 2 * nr + 1


def test_a_minute_of_the_vehicle_replays_open_and_closed_loop_as_in_process(
    tmp_path, replay_binary
):
    _check_stream(tmp_path, replay_binary, 60.0)


@pytest.mark.skipif(
    os.environ.get("FDCONTROL_SLOW") != "1",
    reason="slow (18 min on a 2-core machine at load 5): set FDCONTROL_SLOW=1",
)
def test_an_hour_of_the_vehicle_replays_finite_open_and_closed_loop(tmp_path, replay_binary):
    """3.6e6 rows at 1 kHz (issue 26: a 1 h stream of track-plus-noise data with recorded u
    replays to finite outputs, equal to the in-process run)."""
    _check_stream(tmp_path, replay_binary, 3600.0)
