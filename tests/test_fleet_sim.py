"""The railway fleet simulation (fdcontrol_railway.fleet_sim): the track at a varying speed,
the closed loop run in chunks equal to one run with the same faults, the ECU vehicle, and a
small fleet of the deployable controller with its whitened detection, replayed on a 2-worker
LocalCluster bit for bit as fdcontrol-replay replays the same data as CSV."""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from fdcontrol import _core
from fdcontrol.detection import sensor_faults as sf
from fdcontrol.errors import ParameterError
from fdcontrol.systems.simulation import runtime_loop
from fdcontrol_railway import fleet_sim as fs
from fdcontrol_railway import track
from random_systems import random_controller


def test_the_track_at_a_constant_speed_is_the_paper_process():
    dt, v = 1e-3, 55.0
    d = track.track_velocity_at(np.full(400_000, v), dt, seed=1)
    expected = track.sample_variance(track.velocity_density(v), dt)
    assert d[:, 0].var() == pytest.approx(expected, rel=0.02)
    # The rear meets the front's slope 2l later: sample k sees the slope of the sample whose
    # stretch of track holds the point 2l behind, k - ceil(2l / (v dt)); the paper's
    # whole-sample delay rounds the same 345.45 samples to 345.
    lag = math.ceil(2 * track.SEMI_SPACING / (v * dt))
    assert abs(lag - track.delay_samples(dt, speed=v)) <= 1
    k = np.arange(lag, 400_000)
    assert np.array_equal(d[k, 1], d[k - lag, 0])


def test_a_stopped_train_meets_no_track_and_speeds_are_checked():
    speed = np.concatenate([np.zeros(100), np.full(100, 10.0)])
    d = track.track_velocity_at(speed, 1e-3, seed=0)
    assert np.all(d[:100] == 0.0) and np.all(d[100:, 0] != 0.0)
    with pytest.raises(ValueError, match="speed"):
        track.track_velocity_at(np.array([1.0, -1.0]), 1e-3)


def test_the_duty_cycle_stays_within_its_speeds():
    rng = np.random.default_rng(0)
    v = fs.speed_profile(200_000, 1e-3, 50.0, rng)
    assert v.min() >= 0.0 and v.max() <= 50.0 + 1e-9
    assert np.all(np.abs(np.diff(v)) <= 0.8e-3 + 1e-9)


@pytest.mark.parametrize("model", ["bias", "drift", "gain", "stuck"])
def test_chunks_continue_the_faults_of_one_run(model):
    plant = fs.fleet_vehicle(0.1)
    controller = random_controller(3, (2, 2, 4, 2), a_scale=0.3, shift=1.0)
    dt, n, chunk = 1e-3, 3000, 700
    rng = np.random.default_rng(5)
    d = fs.disturbance(np.full(n, 40.0), dt, rng)
    fault = fs._fault(model, 2, 1.2)
    whole = sf.simulate_sensor_faults(plant, controller, d, dt, [fault]).sim.y
    loop = runtime_loop(plant, controller, dt, "zoh")
    onset, frozen, parts = sf.first_sample(1.2, dt), None, []
    names = ["a", "b", "c", "e"]
    for at in range(0, n, chunk):
        m = min(chunk, n - at)
        faults = [] if onset >= at + m else fs._continued(fault, onset, at, frozen, dt)
        specs = [sf.runtime_spec(f, i, names, m, dt) for i, f in enumerate(faults)]
        y = _core.run_with_sensor_faults(loop, d[at : at + m], np.zeros((m, 2)), specs)[3]
        if at <= onset - 1 < at + m:
            frozen = y[onset - 1 - at].copy()
        parts.append(y)
    np.testing.assert_allclose(np.vstack(parts), whole, rtol=1e-12, atol=1e-15)


def test_a_controller_file_without_a_discrete_form_is_refused_by_name(tmp_path):
    """A continuous-only controller file cannot drive the sampled fleet: a ParameterError
    naming the file, before any vehicle is simulated."""
    from fdcontrol.controller_file import save_controller
    from fdcontrol.errors import ParameterError

    path = save_controller(tmp_path / "continuous.json", random_controller(0, (3, 2, 4, 2)))
    with pytest.raises(ParameterError, match=r"continuous\.json.*no discrete form"):
        fs.simulate_fleet(
            fs.FleetSpec(vehicles=1, faulty=0), tmp_path / "out", controller_file=path
        )
    assert not list((tmp_path / "out").glob("vehicle=*"))
    from schedule_reference import scheduled

    other = save_controller(
        tmp_path / "on_speed.json",
        scheduled((0.0, 1.0), dims=(3, 2, 4, 2), parameter="speed", signal="speed"),
    )
    with pytest.raises(ParameterError, match=r"on_speed\.json.*scheduled on 'speed'"):
        fs.simulate_fleet(
            fs.FleetSpec(vehicles=1, faulty=0), tmp_path / "out", controller_file=other
        )
    from fdcontrol.runtime import DiscreteController

    z = np.zeros
    diverging = DiscreteController(
        a=[[1.5]],
        b_u=z((1, 2)),
        b_y=z((1, 4)),
        c=[[1.0], [1.0]],
        d=z((2, 4)),
        c_r=z((2, 1)),
        d_ru=z((2, 2)),
        d_ry=z((2, 4)),
        dt=1e-3,
    )
    unstable = save_controller(
        tmp_path / "unstable.json", diverging, signals={"r": [("f3", "m"), ("f4", "m")]}
    )
    with pytest.raises(ParameterError, match=r"unstable\.json.*vehicle v00.*is unstable"):
        fs.simulate_fleet(
            fs.FleetSpec(vehicles=1, faulty=0), tmp_path / "out", controller_file=unstable
        )


def test_the_fleet_vehicle_is_the_ecu_plant_with_the_physical_track():
    """ecu_vehicle has ecu_plant's physics (actuator states, outputs, goals) and its track
    inputs are ecu_plant's unit-density ones times 1/sqrt(S1(v)) at any speed; the fleet's
    vehicle adds one noise input per sensor with gain 1."""
    from fdcontrol_railway.ecu import ecu_plant, ecu_vehicle

    for load, speed in ((0.0, 30.0), (0.35, 70.0)):
        design, physical = ecu_plant(load, speed), ecu_vehicle(load)
        for name in ("A", "B", "Bf", "C", "D", "Df", "Cz", "Dz"):
            assert np.array_equal(getattr(design, name), getattr(physical, name)), name
        scale = math.sqrt(track.velocity_density(speed))
        np.testing.assert_allclose(design.Bd[:, :2], physical.Bd * scale, rtol=1e-15)
        np.testing.assert_allclose(design.Dd[:, :2], physical.Dd * scale, rtol=1e-15)
        assert physical.disturbance_units == ("m/s", "m/s")
        assert physical.regulated_names == design.regulated_names
    vehicle = fs.fleet_vehicle(0.2)
    assert vehicle.nd == 6 and np.array_equal(vehicle.Dd[:, 2:], np.eye(4))
    assert np.all(vehicle.Bd[:, 2:] == 0.0)


pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

#: A small fleet: 2 vehicles x 2 minutes, one with a 4 mm bias on Zl; the CUSUM calibrated
#: for 50 alarms/h/channel on 10 s runs (fewer runs than the command's 10 /h on 60 s runs).
SMALL = fs.FleetSpec(
    vehicles=2,
    hours=2 / 60,
    faulty=1,
    seed=3,
    false_alarm_rate=50.0,
    calibration_runs=60,
    validation_runs=30,
    calibration_seconds=10.0,
)


@pytest.fixture(scope="module")
def small_fleet(tmp_path_factory):
    """The small fleet's logs, controller.json and truth.json."""
    out = tmp_path_factory.mktemp("fleet")
    paths = fs.simulate_fleet(SMALL, out, progress=lambda _: None)
    truth = json.loads(paths["truth"].read_text())
    return out, paths["controller"], truth


def test_the_written_controller_is_the_deployable_schedule_with_whitened_residuals(small_fleet):
    """controller.json is a schedule on the load of the deployable breakpoints, residuals
    r_f3, r_f4, w_f3, w_f4 with a CUSUM each; frozen at a load it computes the deployable
    controller's controls and fault estimates (the whitening adds w, changes neither)."""
    from fdcontrol.controller_file import load_controller
    from fdcontrol_railway import deployable
    from fdcontrol_railway.detection_range import as_controller

    _out, path, _truth = small_fleet
    file = load_controller(path)
    assert file.schedule is not None and file.schedule.signal == "load"
    assert tuple(file.schedule.breakpoints) == deployable.BREAKPOINTS
    assert [s.name for s in file.signals.r] == ["r_f3", "r_f4", "w_f3", "w_f4"]
    assert [s.name for s in file.signals.y] == ["Z3l''", "Z3r''", "Zl", "Zr"]
    assert len(file.cusum) == 4 and all(c.reset for c in file.cusum)
    calibration = file.provenance["calibration"]
    assert calibration["channels"] == ["r_f3", "r_f4", "w_f3", "w_f4"]
    assert len(calibration["validated"]) == 4
    ours = as_controller(path).at(0.13)
    shipped = deployable.scheduled_controller().at(0.13)
    y = np.random.default_rng(1).standard_normal((400, 4)) * [0.1, 0.1, 1e-3, 1e-3]
    u_ours, r_ours = ours.run(y)
    u_ship, r_ship = shipped.run(y)
    scale = np.abs(u_ship).max()
    np.testing.assert_allclose(u_ours, u_ship, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(r_ours[:, :2], r_ship, rtol=0, atol=1e-9 * np.abs(r_ship).max())
    assert np.abs(r_ours[:, 2:]).max() > 0


@pytest.mark.parametrize("form", ["discrete", "schedule"])
def test_a_controller_file_runs_on_every_vehicle_at_its_measured_load(small_fleet, tmp_path, form):
    """``controller_file`` with a discrete form (the small fleet's schedule frozen at +20 %)
    or a schedule on the load (the small fleet's own controller.json): controller.json is
    that controller, in that form, with the file's residuals and a fresh CUSUM, and the logs'
    load column is still each vehicle's measured load."""
    from fdcontrol.controller_file import load_controller, save_controller
    from fdcontrol_railway.detection_range import as_controller

    _out, path, _truth = small_fleet
    file = load_controller(path)
    given = path
    if form == "discrete":
        given = save_controller(
            tmp_path / "frozen.json",
            as_controller(path).at(0.2),
            signals={"r": [(s.name, s.unit) for s in file.signals.r]},
        )
    spec = fs.FleetSpec(
        vehicles=1,
        hours=1 / 60,
        faulty=0,
        seed=4,
        false_alarm_rate=200.0,
        calibration_runs=20,
        validation_runs=10,
        calibration_seconds=5.0,
    )
    paths = fs.simulate_fleet(spec, tmp_path / "fleet", controller_file=given, progress=print)
    written = load_controller(paths["controller"])
    assert (written.schedule is None) == (form == "discrete")
    assert [s.name for s in written.signals.r] == ["r_f3", "r_f4", "w_f3", "w_f4"]
    assert len(written.cusum) == 4 and written.cusum != file.cusum
    truth = json.loads(paths["truth"].read_text())
    measured = truth["vehicles"][0]["measured_load"]
    ran, expected = as_controller(paths["controller"]), as_controller(given)
    if form == "schedule":
        ran, expected = ran.at(measured), expected.at(measured)
    for name, matrix in expected.matrices().items():
        np.testing.assert_array_equal(ran.matrices()[name], matrix, err_msg=name)
    files = sorted((tmp_path / "fleet").glob("vehicle=v00/date=*/*.parquet"))
    load = pq.read_table(files[0], columns=["load"])["load"].to_numpy()
    assert np.all(load == measured)


def test_the_whitened_drift_is_half_the_runtime_jump_of_the_smallest_fault(small_fleet):
    """k of w_f3/w_f4 (σ) is half the first-sample jump of a min_fault bias, here measured by
    the runtime's loop (noise-free ECU plant at the whitening point, a sensor-fault bias)
    instead of the residual-loop model the simulation takes it from; k of r_f3/r_f4 is
    min_fault / (2 σ)."""
    from fdcontrol.controller_file import load_controller
    from fdcontrol.detection import sensor_faults as sf
    from fdcontrol_railway.detection_range import WHITENING_POINT, as_controller
    from fdcontrol_railway.ecu import ecu_plant

    _out, path, _truth = small_fleet
    cusum = load_controller(path).cusum
    k = as_controller(path).at(WHITENING_POINT.load)
    plant = ecu_plant(WHITENING_POINT.load, WHITENING_POINT.speed)
    n, onset, dt = 50, 20, SMALL.dt
    for channel, sensor in ((2, 2), (3, 3)):
        run = sf.simulate_sensor_faults(
            plant, k, np.zeros((n, plant.nd)), dt, [sf.bias(sensor, SMALL.min_fault, onset * dt)]
        )
        jump = abs(run.sim.r[onset, channel] - run.sim.r[onset - 1, channel])
        assert cusum[channel].k == pytest.approx(jump / (2 * cusum[channel].sigma), rel=1e-9)
    for channel in (0, 1):
        expected = SMALL.min_fault / (2 * cusum[channel].sigma)
        assert cusum[channel].k == pytest.approx(expected, rel=1e-12)


def test_the_load_column_is_the_measured_load(small_fleet):
    """Each vehicle's load column is its measured load: constant, within LOAD_ACCURACY of the
    true load in truth.json and not equal to it."""
    from fdcontrol_railway.ecu import LOAD_ACCURACY

    out, _path, truth = small_fleet
    for vehicle in truth["vehicles"]:
        files = sorted((out / f"vehicle={vehicle['vehicle']}").glob("date=*/*.parquet"))
        load = np.concatenate(
            [pq.read_table(f, columns=["load"])["load"].to_numpy() for f in files]
        )
        assert np.all(load == vehicle["measured_load"])
        assert 0 < abs(vehicle["measured_load"] - vehicle["load"]) <= LOAD_ACCURACY


def _csv(files, path, columns):
    table = pa.concat_tables([pq.read_table(f, columns=columns) for f in files])
    lines = [",".join(columns)]
    for row in zip(*(table.column(c).to_pylist() for c in columns), strict=True):
        lines.append(",".join(repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n")


def test_the_replay_finds_the_fault_on_its_channels_as_fdcontrol_replay_does(
    small_fleet, tmp_path, replay_binary
):
    """The fleet replay of the small fleet on a real 2-worker LocalCluster: every partition's
    rows equal fdcontrol-replay's on the same data as CSV (t, the sensors, the load column)
    bit for bit; the replay's controls are the logged ones (the vehicle ran the schedule at
    its measured load); the injected bias is found on w_f3 (and r_f3), within the measured
    delay, and the fault-free vehicle has no finding on the faulty sensor's channels."""
    distributed = pytest.importorskip("distributed")
    from fdcontrol.fleet.replay import replay_fleet
    from fdcontrol.fleet.schema import discover
    from fleet_reference import assert_rows_equal_csv, replay_csv

    logs, path, truth = small_fleet
    out = tmp_path / "out"
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        run = replay_fleet(path, logs, out, scheduler=client, rows=True)
        assert len(client.scheduler_info()["workers"]) == 2
    assert all(r.ok for r in run.results), [r.error for r in run.results]
    columns = ["t", "Z3l''", "Z3r''", "Zl", "Zr", "load"]
    for partition, result in zip(discover(logs), run.results, strict=True):
        csv = tmp_path / f"{partition.vehicle}.csv"
        _csv(partition.files, csv, columns)
        proc, replayed = replay_csv(replay_binary, path, csv)
        assert proc.returncode == 0, proc.stderr
        rows = pq.read_table(out / result.value["rows_file"])
        assert_rows_equal_csv(rows, replayed)
        logged = pa.concat_tables([pq.read_table(f, columns=["Ul", "Ur"]) for f in partition.files])
        for name in ("Ul", "Ur"):
            want = logged[name].to_numpy()
            got = rows.column(name).to_numpy()
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())
    findings = json.loads((out / "findings.json").read_text())
    (fault,) = findings["truth"]["faults"]
    assert fault["vehicle"] == truth["faults"][0]["vehicle"] and fault["sensor"] == "Zl"
    assert fault["residual"] == "w_f3" and fault["found"]
    assert "w_f3" in fault["found_on"] and 0.0 <= fault["delay"] <= fault["max_delay"]
    faulty = {f["vehicle"] for f in truth["faults"]}
    on_f3 = [f for f in findings["findings"] if f["channel"] in ("r_f3", "w_f3")]
    assert on_f3 and all(f["vehicle"] in faulty for f in on_f3)


#: A drift on Zr that the whitening filter's mixing carries into w_f3: the small fleet with
#: the drift on Zr as its fault.
DRIFT = dataclasses.replace(SMALL, fault_cases=(("drift", "Zr"),))


def test_a_drift_on_zr_that_raises_w_f3_is_found_exactly_on_zr(tmp_path):
    """The whitened channels mix the sensors: the Zr drift raises a finding on w_f3 too (a
    per-channel reading calls it a fault of Zl). The report attributes the event to f4, the
    input whose estimate r_f4 alarmed, names its sensor Zr from the controller file's
    fault_sensors (the plant's Df), lists w_f3 as also raised, and finds exactly the injected
    fault, its first alarm and Page's onset within the measured delay; the fault-free vehicle
    has no fault."""
    from fdcontrol.fleet.replay import replay_fleet

    paths = fs.simulate_fleet(DRIFT, tmp_path, progress=lambda _: None)
    truth = json.loads(paths["truth"].read_text())
    (injected,) = truth["faults"]
    assert (injected["sensor"], injected["model"], injected["fault"]) == ("Zr", "drift", "f4")
    replay_fleet(paths["controller"], tmp_path, tmp_path / "out", scheduler="serial")
    report = json.loads((tmp_path / "out" / "findings.json").read_text())
    channels = {f["channel"] for f in report["findings"] if f["vehicle"] == injected["vehicle"]}
    assert "w_f3" in channels and "r_f3" not in channels  # the mixing, and the isolation
    assert report["truth"]["exact"], report["truth"]["unexpected"]
    (fault,) = report["faults"]
    assert (fault["vehicle"], fault["fault"], fault["sensor"]) == (injected["vehicle"], "f4", "Zr")
    assert fault["rule"] == "estimate" and "w_f3" in fault["also"]
    (row,) = report["truth"]["faults"]
    assert row["found"] and row["found_sensor"] == "Zr"
    assert "w_f3" in row["also_on"] and set(row["found_on"]) <= {"r_f4", "w_f4"}
    windows = {c: v["max_delay"] for c, v in injected["channels"].items()}
    assert 0.0 <= row["delay"] <= max(windows[c] for c in row["found_on"])
    assert 0.0 <= row["estimated_onset"] - injected["onset"] <= max(windows.values())


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("v03:Zl:bias:0.004:1200", fs.InjectedFault(3, "Zl", "bias", 0.004, 1200.0)),
        ("7:Zr:drift::900", fs.InjectedFault(7, "Zr", "drift", None, 900.0)),
        ("v12:Zr:gain:-0.5", fs.InjectedFault(12, "Zr", "gain", -0.5, None)),
        ("v00:Zl:stuck", fs.InjectedFault(0, "Zl", "stuck", None, None)),
    ],
)
def test_a_fault_is_read_from_its_text(text, expected):
    """VEHICLE:SENSOR:MODEL[:SIZE[:ONSET]], the empty or missing fields the defaults; its
    text reads back as the same fault."""
    fault = fs.parse_fault(text)
    assert fault == expected
    assert fs.parse_fault(str(fault)) == fault


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("v03:Zl", "need VEHICLE:SENSOR:MODEL"),
        ("v03:Zl:bias:1:2:3", "got 6 fields"),
        ("car3:Zl:bias", "VEHICLE 'car3'"),
        ("v03:Zx:bias", "SENSOR 'Zx'"),
        ("v03:Zl:melt", "MODEL 'melt'"),
        ("v03:Zl:bias:4mm", "SIZE '4mm' is not a number"),
        ("v03:Zl:bias:inf", "SIZE 'inf' is not a finite number"),
        ("v03:Zl:bias:0", "SIZE 0 of a bias"),
        ("v03:Zl:gain:-1.5", "SIZE -1.5 is the gain − 1"),
        ("v03:Zl:stuck:0.1", "SIZE 0.1 for a stuck sensor"),
        ("v03:Zl:bias::-5", "ONSET -5.0"),
        ("v03:Zl:bias::soon", "ONSET 'soon' is not a number"),
    ],
)
def test_a_bad_fault_text_is_refused_naming_its_field(text, field):
    with pytest.raises(ParameterError, match=re.escape(field)):
        fs.parse_fault(text)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"faults": (fs.InjectedFault(2, "Zl", "bias"),)}, "VEHICLE v02 is not in the fleet"),
        (
            {
                "faults": (fs.InjectedFault(0, "Zl", "bias"), fs.InjectedFault(0, "Zr", "drift")),
                "faulty": 2,
            },
            "vehicle v00 has a fault already (v00:Zl:bias)",
        ),
        ({"faults": (fs.InjectedFault(1, "Zl", "bias", None, 120.0),)}, "ONSET 120 s"),
        ({"faults": (fs.InjectedFault(1, "Zl", "bias"),), "faulty": 2}, "`faulty` = 2 with 1"),
        (
            {"faults": (fs.InjectedFault(1, "Zl", "bias"),), "fault_cases": (("bias", "Zl"),)},
            "not both",
        ),
    ],
)
def test_faults_that_do_not_fit_the_fleet_are_refused_before_anything_runs(changes, message):
    """The vehicle must be in the fleet, one fault per vehicle, the onset within the log."""
    spec = dataclasses.replace(SMALL, **changes)
    with pytest.raises(ParameterError, match=re.escape(message)):
        fs.simulate_fleet(spec, "/nonexistent/never-written", progress=lambda _: None)


def test_the_fault_option_of_fleet_simulate(monkeypatch, capsys, tmp_path):
    """``--fault`` (repeatable) gives the spec its faults and their number as ``faulty``; a
    bad one is argparse's error (status 2) naming the option and the field; a fault outside
    the fleet is the command's error naming it."""
    from fdcontrol.cli import main

    seen = []

    def fake_simulate(spec, out, **_):
        seen.append(spec)
        return {}

    monkeypatch.setattr(fs, "simulate_fleet", fake_simulate)
    argv = ["fleet", "simulate", "--out", str(tmp_path), "--vehicles", "4"]
    assert main([*argv, "--fault", "v03:Zl:bias:0.002:600", "--fault", "1:Zr:stuck"]) == 0
    (spec,) = seen
    assert spec.faulty == 2 and spec.faults == (
        fs.InjectedFault(3, "Zl", "bias", 0.002, 600.0),
        fs.InjectedFault(1, "Zr", "stuck"),
    )
    assert main(argv) == 0 and seen[-1].faulty == 2 and seen[-1].faults == ()
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--fault", "v03:Zl:bias:x"])
    assert exit_.value.code == 2
    assert "argument --fault: fault 'v03:Zl:bias:x': SIZE 'x'" in capsys.readouterr().err
    monkeypatch.undo()
    assert main([*argv, "--fault", "v04:Zl:bias"]) == 2
    assert "VEHICLE v04 is not in the fleet of 4 vehicles" in capsys.readouterr().err


#: The small fleet with a given fault instead of the drawn one: a 3 mm bias on Zl of v00 at
#: 45 s into its log.
GIVEN = dataclasses.replace(SMALL, faults=(fs.parse_fault("v00:Zl:bias:0.003:45"),), fault_cases=())


def test_a_given_fault_is_injected_where_and_when_it_says_and_found_there(tmp_path):
    """The Zl log of v00 jumps by the bias (3 mm, against sensor noise of 0.1 mm per sample)
    at the sample 45 s after its first one and nowhere else; truth.json names it, and the
    fleet replay finds exactly it, its first alarm within the measured delay."""
    from fdcontrol.fleet.replay import replay_fleet

    paths = fs.simulate_fleet(GIVEN, tmp_path, progress=lambda _: None)
    truth = json.loads(paths["truth"].read_text())
    (injected,) = truth["faults"]
    assert (injected["vehicle"], injected["sensor"], injected["model"]) == ("v00", "Zl", "bias")
    assert injected["size"] == 0.003
    files = sorted((tmp_path / "vehicle=v00").glob("date=*/*.parquet"))
    table = pa.concat_tables([pq.read_table(f, columns=["t", "Zl"]) for f in files])
    t, zl = table["t"].to_numpy(), table["Zl"].to_numpy()
    step = np.diff(zl)
    jump = int(np.argmax(np.abs(step))) + 1
    assert t[jump] == pytest.approx(t[0] + 45.0, abs=1e-9)
    assert injected["onset"] == pytest.approx(t[jump], abs=1e-9)
    assert step[jump - 1] == pytest.approx(0.003, abs=1e-3)
    assert np.max(np.abs(np.delete(step, jump - 1))) < 1e-3
    replay_fleet(paths["controller"], tmp_path, tmp_path / "out", scheduler="serial")
    report = json.loads((tmp_path / "out" / "findings.json").read_text())
    assert report["truth"]["exact"], report["truth"]["unexpected"]
    (row,) = report["truth"]["faults"]
    assert row["found"] and row["found_sensor"] == "Zl"
    windows = {c: v["max_delay"] for c, v in injected["channels"].items()}
    assert 0.0 <= row["delay"] <= max(windows[c] for c in row["found_on"])
