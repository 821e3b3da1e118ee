"""``fdcontrol evaluate``: fault cases and the command's errors before any simulation."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.cli import main
from fdcontrol.controller_file import save_controller
from fdcontrol.runtime.observer import ObserverController
from fdcontrol_railway.studies.evaluation import FaultCase, plan


@pytest.mark.parametrize("model", ["bias", "drift", "gain", "stuck", "intermittent", "noise"])
def test_every_fault_model_builds_its_sensor_fault(model):
    fault = FaultCase(model, 2, 0.003).fault(onset=3.0, duration=10.0)
    assert fault.sensor == 2 and fault.onset == 3.0
    assert fault.kind == {"stuck": "stuck", "noise": "noise"}.get(model, model)


def test_unknown_model_is_a_parameter_error():
    with pytest.raises(errors.ParameterError, match="`model`"):
        FaultCase("melted", 2, 0.003).fault(onset=3.0, duration=10.0)


def test_short_plan_is_bias_faults_of_1_3_10_mm_on_both_deflection_sensors():
    cases = plan(short=True).cases
    assert {(c.model, c.sensor, c.size) for c in cases} == {
        ("bias", j, s) for j in (2, 3) for s in (0.001, 0.003, 0.01)
    }


def _controller_file(tmp_path):
    rng = np.random.default_rng(0)
    n, nu, ny, nr = 3, 2, 4, 2
    k = ObserverController(
        a=-np.eye(n),
        b_u=rng.standard_normal((n, nu)),
        b_y=rng.standard_normal((n, ny)),
        c=rng.standard_normal((nu, n)),
        d=np.zeros((nu, ny)),
        c_r=rng.standard_normal((nr, n)),
        d_ru=np.zeros((nr, nu)),
        d_ry=np.zeros((nr, ny)),
    )
    return save_controller(tmp_path / "k.json", k)


def test_cli_refuses_an_unreachable_target_before_simulating(tmp_path, capsys):
    path = _controller_file(tmp_path)
    argv = [
        "evaluate",
        "--controller",
        str(path),
        "--false-alarm-rate",
        "1e-4",
        "--out",
        str(tmp_path / "out"),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "false_alarm_rate" in err and "unreachable" in err
    assert not (tmp_path / "out" / "evaluation.json").exists()


def test_cli_reports_a_missing_controller_file(tmp_path, capsys):
    assert main(["evaluate", "--controller", str(tmp_path / "none.json")]) == 2
    assert "none.json" in capsys.readouterr().err


@pytest.fixture(scope="module")
def mismatch_case():
    """A small mismatch study (8 runs of 2 s per point, target 360 /h) and its inputs."""
    import dataclasses

    from fdcontrol_railway.reproduce import design_step, plants_step
    from fdcontrol_railway.studies import evaluation as ev

    plants = plants_step()
    controller = design_step(plants, lambda _m: None).design.controller
    setup = ev.Setup(plants.plant, controller, duration=2.0, warmup=0.5, onset=1.0)
    p = dataclasses.replace(ev.plan(True), mismatch_runs=8, validation_runs=8, curve_runs=8)
    study = ev.mismatch_study(setup, p, 360.0, 0.001, seed=7)
    return setup, controller, study


def _point_counts(setup, controller, study, row, seeds_key, h):
    """Alarms per channel of the study's CUSUM at ``h`` on the runs of ``row[seeds_key]``,
    simulated again here from the seeds the study reports."""
    from fdcontrol.detection.calibration import count_alarms, residual_runs
    from fdcontrol_railway.studies import evaluation as ev

    c = study["calibration"]
    point = ev.OperatingPoint(row["mass_factor"], row["speed"])
    runs = residual_runs(
        point.plant(),
        controller,
        setup.dt,
        setup.disturbance(row["speed"]),
        range(*row[seeds_key]),
        warmup_samples=round(setup.warmup / setup.dt),
        workers=setup.workers,
    )
    return sum(
        count_alarms(r, np.array(c["k"]), np.asarray(h), np.array(c["mu0"]), np.array(c["sigma"]))
        for r in runs
    )


def test_mismatch_study_calibrates_on_the_nominal_vehicle_plant(mismatch_case):
    """The operating points perturb ``vehicle_plant``, so the study's thresholds are those of
    a direct calibration on the nominal vehicle plant (not the literal plant the rest of the
    evaluation uses)."""
    from fdcontrol.detection.calibration import calibrate_threshold
    from fdcontrol_railway.studies import evaluation as ev

    setup, controller, study = mismatch_case
    direct = calibrate_threshold(
        ev.OperatingPoint(1.0, setup.speed).plant(),
        controller,
        setup.dt,
        setup.disturbance(),
        false_alarm_rate=360.0,
        k=lambda sigma: 0.001 / (2 * sigma),
        duration=2.0,
        warmup=0.5,
        validation_runs=8,
        seed=7,
        workers=setup.workers,
    )
    np.testing.assert_array_equal(study["calibration"]["h"], direct.h)
    assert len(study["points"]) == len(ev.MISMATCH_POINTS)


def test_h_needed_is_the_smallest_threshold_meeting_the_target_not_floored(mismatch_case):
    """Recounted on the point's runs simulated again: at ``h_needed`` at most the allowed
    alarms, just below it more; and some point needs less than the calibrated ``h`` (the
    study used to report the calibrated ``h`` there)."""
    setup, controller, study = mismatch_case
    allowed, below = study["allowed_alarms"], []
    for row in study["points"]:
        h = np.array(row["h_needed"])
        assert np.all(_point_counts(setup, controller, study, row, "seeds", h) <= allowed)
        assert np.all(
            _point_counts(setup, controller, study, row, "seeds", h * (1 - 1e-6)) > allowed
        )
        np.testing.assert_array_equal(
            _point_counts(setup, controller, study, row, "seeds", study["h_calibrated"]),
            row["false_alarm_rate_count"],
        )
        below.append(h < np.array(study["h_calibrated"]))
    assert np.any(below), "no point needs less than the calibrated threshold"


def test_robust_threshold_meets_the_target_everywhere_and_is_measured_on_held_out_runs(
    mismatch_case,
):
    setup, controller, study = mismatch_case
    robust, allowed = np.array(study["h_robust"]), study["allowed_alarms"]
    binding = np.zeros_like(robust, dtype=bool)
    fitted = set()
    for row in study["points"]:
        fitted |= set(range(*row["seeds"]))
        assert np.all(_point_counts(setup, controller, study, row, "seeds", robust) <= allowed)
        binding |= _point_counts(setup, controller, study, row, "seeds", robust * (1 - 1e-6)) > (
            allowed
        )
    assert np.all(binding), "the robust threshold is larger than any point needs"
    for row in study["points"]:
        held_out = set(range(*row["held_out_seeds"]))
        assert len(held_out) == study["runs_per_point"] and not held_out & fitted
        assert min(held_out) >= 7 + sum(study["calibration"]["runs"].values())  # not calibration
        np.testing.assert_array_equal(
            _point_counts(setup, controller, study, row, "held_out_seeds", robust),
            row["held_out_robust_count"],
        )
        assert all(
            lo <= r <= hi
            for lo, r, hi in zip(
                row["held_out_robust_low"],
                row["held_out_robust"],
                row["held_out_robust_high"],
                strict=True,
            )
        )


@pytest.mark.parametrize("mass_factor", [0.8, 1.0, 1.4])
def test_mismatch_points_are_the_operating_range_plants_of_the_same_load(mass_factor):
    """One meaning of a load: the mismatch study's vehicle at body mass × m is the operating
    range's ``loaded_plant(m − 1)``, and both scale the pitch inertia with the mass, checked
    against the equations of motion (A[0,4] = −ks/mb, A[1,4] = l ks/Iy, B[0,0] = −1/mb,
    B[1,0] = l/Iy for the front side)."""
    from fdcontrol_railway.studies import evaluation as ev
    from fdcontrol_railway.studies.operating_range import loaded_plant
    from fdcontrol_railway.vehicle import VehicleParams

    point = ev.OperatingPoint(mass_factor, 55.0).plant()
    grid = loaded_plant(mass_factor - 1.0)
    for name in ("A", "B", "Bd", "C", "D", "Dd", "Cz", "Dz", "Dzd"):
        np.testing.assert_array_equal(getattr(point, name), getattr(grid, name), err_msg=name)
    p = VehicleParams()
    mb, iy = p.body_mass * mass_factor, p.body_pitch_inertia * mass_factor
    ks, ls = p.secondary_stiffness, p.semi_spacing
    np.testing.assert_allclose(
        [point.A[0, 4], point.A[1, 4], point.B[0, 0], point.B[1, 0]],
        [-ks / mb, ls * ks / iy, -1.0 / mb, ls / iy],
        rtol=1e-12,
    )


def test_a_load_of_minus_one_or_nan_is_a_parameter_error():
    from fdcontrol_railway.vehicle import loaded_plant

    for bad in (-1.0, float("nan"), "0.4"):
        with pytest.raises(errors.ParameterError, match="`load`"):
            loaded_plant(bad)


# ------------------------------------------- issue 30, items 15 and 16: the railway's command


def _other_controller_file(tmp_path):
    """A controller of some other plant: ny = 2, nu = 1, nr = 1."""
    from random_systems import random_controller

    return save_controller(tmp_path / "mine.json", random_controller(0, (2, 1, 2, 1)))


def test_a_controller_of_another_plant_is_refused_naming_the_railway_plant(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["evaluate", "--controller", str(_other_controller_file(tmp_path)), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "has ny = 2 measurements, nu = 1 controls and nr = 1 residuals" in err
    assert "`fdcontrol evaluate` is the railway application's command" in err
    assert "ny = 4 sensors Z3l'', Z3r'', Zl, Zr; nu = 2 actuators Ul, Ur" in err
    assert not out.exists()  # refused before any simulation


def test_setup_from_file_checks_the_controller_against_the_plant_given(tmp_path):
    from fdcontrol_railway.studies.evaluation import setup_from_file
    from oscillator_case import oscillator

    railway = _controller_file(tmp_path)  # ny = 4, nu = 2, nr = 2: the railway's dimensions
    with pytest.raises(errors.ShapeError, match=r"the plant 'oscillator' has \(ny = 2 sensors"):
        setup_from_file(railway, plant=oscillator())
    assert setup_from_file(railway).plant.output_names == ("Z3l''", "Z3r''", "Zl", "Zr")
    mine = setup_from_file(_other_controller_file(tmp_path), plant=oscillator())
    assert mine.plant.name == "oscillator" and mine.controller.ny == 2


def _help(capsys, *argv) -> str:
    with pytest.raises(SystemExit):
        main([*argv, "--help"])
    return " ".join(capsys.readouterr().out.split())  # argparse wraps at the width


def test_the_help_says_the_commands_are_the_railways_with_units_and_sensors(capsys):
    from fdcontrol_railway.cli import SENSOR_NAMES
    from fdcontrol_railway.sensors import CANDIDATES

    text = _help(capsys, "evaluate")
    assert "Railway only" in text and "ny = 4, nu = 2, nr = 2" in text
    assert "sample time, s" in text and "false alarms per hour per residual channel" in text
    assert "bias (m)" in text and "Zl, Zr suspension deflections in m" in text
    text = _help(capsys, "study", "sensors")
    assert SENSOR_NAMES == tuple((c.name, c.unit) for c in CANDIDATES)
    for name, unit in SENSOR_NAMES:
        assert f"{name} ({unit})" in text
    assert "railway" in _help(capsys, "study")


def test_a_progress_line_gives_the_delay_in_milliseconds():
    from fdcontrol_railway.studies.evaluation import _milliseconds

    assert _milliseconds(0.014499999999999999) == "14.5 ms"  # printed raw before
    assert _milliseconds(None) == "none (every run missed)"
