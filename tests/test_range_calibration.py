"""One threshold set over several operating points (fdcontrol.detection.range_calibration)
and the railway study built on it (fdcontrol_railway.detection_range), on small Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from detection_cases import observer_controller
from fdcontrol.controller_file import load_controller
from fdcontrol.detection.calibration import HOUR
from fdcontrol.detection.glr import GlrChannel
from fdcontrol.detection.range_calibration import (
    CusumDetector,
    GlrDetector,
    calibrate_over_points,
    delays,
    threshold_at_point,
    validate,
)
from fdcontrol.errors import ParameterError
from fdcontrol.runtime import Cusum
from fdcontrol.tuning.schedule import ScheduledController
from fdcontrol_railway import detection_range as dr
from fdcontrol_railway import track


def _runs(scale, n=20, samples=2000, seed=0):
    rng = np.random.default_rng(seed)
    return [scale * rng.standard_normal((samples, 2)) for _ in range(n)]


def _cusum():
    return CusumDetector((0, 1), np.array([0.5, 0.5]), np.zeros(2), np.ones(2))


def _count(det, runs, h):
    """Alarms per channel, recounted with the runtime's CUSUM directly."""
    total = np.zeros(2, dtype=int)
    for r in runs:
        for a in Cusum(k=0.5, h=h, reset=True).run(r).alarms:
            total[a.channel] += 1
    return total


def test_threshold_at_a_point_is_the_smallest_meeting_the_count():
    runs = _runs(1.0)
    h = threshold_at_point(_cusum(), runs, allowed=3)
    assert np.all(_count(None, runs, h) <= 3)
    assert np.all(_count(None, runs, h * (1 - 1e-6)) > 3)  # minimal


def test_one_set_over_points_is_the_largest_and_meets_every_point():
    by_point = {"calm": _runs(1.0, seed=1), "rough": _runs(1.6, seed=2)}
    run_hours = 2000 * 1e-3 / HOUR
    rate = 3 / (20 * run_hours)  # three alarms allowed per point
    result = calibrate_over_points(_cusum(), by_point, rate, run_hours)
    np.testing.assert_array_equal(result.h, np.maximum(*result.per_point.values()))
    np.testing.assert_array_equal(result.h, result.per_point["rough"])  # the rough point binds
    for runs in by_point.values():
        assert np.all(_count(None, runs, result.h) <= 3)


def test_validation_counts_every_alarm_over_the_monitored_hours():
    runs = _runs(1.0, seed=3)
    run_hours = 2000 * 1e-3 / HOUR
    (v,) = validate(_cusum(), 2.0, {"p": runs}, run_hours)
    counts = _count(None, runs, 2.0)
    for e, c in zip(v.rates, counts, strict=True):
        assert e.count == c and e.rate == pytest.approx(c / (20 * run_hours))
    assert v.any_channel.count == counts.sum()


def test_delays_are_from_the_onset_to_the_first_alarm_of_any_channel():
    r = np.zeros((100, 2))
    r[5, 1] = 50.0  # a false alarm before the onset is not a detection
    r[60:, 0] = 3.0
    found, missed = delays(_cusum(), 4.0, [r, np.zeros((100, 2))], onset=50)
    # g+ = 2.5 per sample from sample 60: 2.5, 5.0 > 4 at sample 61
    assert found == [11] and missed == 1


def test_glr_detector_uses_the_channels_and_standardisation():
    rng = np.random.default_rng(4)
    r = np.column_stack([rng.standard_normal(300), 10 + 2 * rng.standard_normal(300)])
    det = GlrDetector((1,), (GlrChannel(np.ones(5)),), np.array([10.0]), np.array([2.0]))
    from fdcontrol.detection.glr import glr_alarms

    assert det.alarms(r, 3.0) == [glr_alarms(GlrChannel(np.ones(5)), (r[:, 1] - 10) / 2, 3.0)]
    assert det.maxima(r)[0] == pytest.approx(det.maxima(det.prepare(r))[0])


def test_a_bad_target_or_no_runs_is_a_parameter_error():
    with pytest.raises(ParameterError, match="false_alarm_rate"):
        calibrate_over_points(_cusum(), {"p": _runs(1.0, n=2)}, 0.0, 1.0)
    with pytest.raises(ParameterError, match="at least one run"):
        calibrate_over_points(_cusum(), {"p": []}, 1.0, 1.0)


def test_disturbance_delays_the_rear_track_and_has_unit_density():
    point = dr.Point(0.1, 40.0)
    d = dr.disturbance(point, 20_000, 1e-3, 6, seed=3)
    lag = track.delay_samples(1e-3, speed=40.0)
    np.testing.assert_array_equal(d[lag:, 1], d[:-lag, 0])
    np.testing.assert_allclose(d.var(axis=0), 500.0, rtol=0.05)  # 1 / (2 dt)


def test_operating_plant_scales_the_track_to_unit_density():
    plant = dr.operating_plant(0.3, 60.0)
    loaded = dr.loaded_plant(0.3)
    root = np.sqrt(track.velocity_density(60.0))
    np.testing.assert_allclose(plant.Bd[:, :2], loaded.Bd * root)
    assert plant.nd == 6  # two tracks and four sensor noises


@pytest.fixture(scope="module")
def small_study():
    controller = observer_controller(dr.operating_plant(0.0, 30.0), 1e-3)
    runs = dr.Runs(samples=2500, warmup=500, onset=1500, workers=2)
    result = dr.study(
        controller,
        grid=(dr.Point(0.0, 30.0), dr.Point(0.4, 70.0)),
        off_grid=(dr.Point(0.2, 50.0),),
        runs=runs,
        false_alarm_rate=2000.0,
        calibration_runs=12,
        validation_runs=6,
        fault_runs=4,
    )
    return controller, result


def test_study_calibrates_one_set_and_measures_every_point(small_study):
    _, result = small_study
    assert set(result["tests"]) == {"raw CUSUM", "whitened CUSUM", "whitened GLR"}
    for name, thresholds in result["thresholds"].items():
        assert set(thresholds.per_point) == set(result["grid"])
        assert len(result["held_out"][name]) == 3
    keys = result["delays"]["raw CUSUM"]
    assert len(keys) == 3 * 2 * len(dr.BIAS_SIZES)
    # a 10 mm bias is found by every test at every point
    for name in result["tests"]:
        for (point, sensor, size), (_, missed) in result["delays"][name].items():
            if size == 0.01:
                assert missed == 0, (name, point, sensor)


def test_detection_controller_file_replays_the_calibrated_cusum(small_study, tmp_path):
    _, result = small_study
    path = dr.save_detection_controller(tmp_path / "k.json", result, dr.operating_plant(0.0, 55.0))
    file = load_controller(path)
    assert [s.name for s in file.signals.r] == ["r_f3", "r_f4", "w_f3", "w_f4"]
    settings = dr.cusum_settings(result)
    assert [c.h for c in file.cusum] == [s["h"] for s in settings]
    h = result["thresholds"]
    np.testing.assert_array_equal([c.h for c in file.cusum[:2]], h["raw CUSUM"].h)
    np.testing.assert_array_equal([c.h for c in file.cusum[2:]], h["whitened CUSUM"].h)
    np.testing.assert_array_equal(file.discrete.a, result["controller"].a)


def test_detection_file_replays_the_in_process_alarms_in_both_front_ends(
    small_study, tmp_path, replay_binary
):
    import subprocess
    import sys

    from fdcontrol.systems.simulation import runtime_loop

    _, result = small_study
    plant = dr.operating_plant(0.3, 60.0)  # off the grid
    path = dr.save_detection_controller(tmp_path / "k.json", result, plant)
    n = 3000
    d = dr.disturbance(dr.Point(0.3, 60.0), n, 1e-3, plant.nd, seed=11)
    f = np.zeros((n, plant.nf))
    f[2000:, 0] = 0.003
    out = runtime_loop(plant, result["controller"], 1e-3).run(d, f)
    y, r = out[3], out[5]
    settings = dr.cusum_settings(result)
    cusum = Cusum(**{key: [s[key] for s in settings] for key in ("k", "h", "mu0", "sigma")})
    alarms = cusum.run(r).alarms
    assert any(a.sample >= 2000 for a in alarms), (
        "the bias must alarm for the check to mean anything"
    )
    names = [s.name for s in load_controller(path).signals.y]
    lines = ["t," + ",".join(names)] + [
        ",".join(repr(float(v)) for v in (i * 1e-3, *row)) for i, row in enumerate(y)
    ]
    csv = ("\n".join(lines) + "\n").encode()
    args = ["--controller", str(path), "--input", "-", "--quiet"]
    binary = subprocess.run([replay_binary, *args], input=csv, capture_output=True, check=False)
    python = subprocess.run(
        [sys.executable, "-m", "fdcontrol.cli", "replay", *args],
        input=csv,
        capture_output=True,
        check=False,
    )
    assert binary.returncode == 0, binary.stderr
    assert (python.returncode, python.stdout, python.stderr) == (
        binary.returncode,
        binary.stdout,
        binary.stderr,
    )
    text = binary.stdout.decode().splitlines()
    header = text[0].split(",")
    table = np.loadtxt(text, delimiter=",", skiprows=1, ndmin=2)
    rows = np.nonzero(table[:, header.index("alarm")] > 0)[0].tolist()
    assert rows == sorted({a.sample for a in alarms})
    np.testing.assert_array_equal(table[:, header.index("w_f3")], r[:, 2])


def test_evaluate_range_writes_the_tables_and_the_detection_file(tmp_path, monkeypatch):
    from fdcontrol.cli import main
    from fdcontrol.controller_file import save_controller

    controller = observer_controller(dr.operating_plant(0.0, 30.0), 1e-3)
    path = save_controller(tmp_path / "observer.json", controller)
    real = dr.study

    def small(k, **kwargs):  # the command's study at test size
        assert kwargs.pop("false_alarm_rate") == 3000.0
        assert kwargs["plant_at"] is dr.operating_plant  # a file without a schedule: the paper's
        return real(
            k,
            grid=(dr.Point(0.0, 30.0),),
            off_grid=(dr.Point(0.4, 70.0),),
            runs=dr.Runs(samples=2000, warmup=500, onset=1000, workers=2),
            false_alarm_rate=3000.0,
            calibration_runs=8,
            validation_runs=4,
            fault_runs=3,
            seed=kwargs["seed"],
            progress=kwargs["progress"],
        )

    monkeypatch.setattr(dr, "study", small)
    out = tmp_path / "out"
    args = ["evaluate", "--range", "--controller", str(path), "--out", str(out)]
    code = main([*args, "--false-alarm-rate", "3000"])
    assert code == 0
    text = (out / "detection_range.md").read_text()
    assert "| +40 % / 70 m/s | no |" in text and "whitened CUSUM" in text
    file = load_controller(out / "controller_detection.json")
    assert file.discrete.a.shape[0] > controller.n and len(file.cusum) == 4


def test_a_scheduled_controller_file_is_read_as_its_schedule(tmp_path):
    from fdcontrol.controller_file import save_controller

    ks = tuple(observer_controller(dr.operating_plant(load, 50.0), 1e-3) for load in (0.0, 0.4))
    schedule = ScheduledController(
        breakpoints=(0.0, 0.4), controllers=ks, parameter="load", signal="load"
    )
    read = dr.as_controller(save_controller(tmp_path / "scheduled.json", schedule))
    assert isinstance(read, ScheduledController) and read.breakpoints == (0.0, 0.4)
    assert (read.parameter, read.signal) == ("load", "load")
    for mine, theirs in zip(read.controllers, ks, strict=True):
        for name, matrix in theirs.matrices().items():
            np.testing.assert_array_equal(mine.matrices()[name], matrix, err_msg=name)
        assert mine.dt == theirs.dt


def _two_loads():
    k0 = observer_controller(dr.operating_plant(0.0, 50.0), 1e-3)
    k1 = observer_controller(dr.operating_plant(0.4, 50.0), 1e-3)
    return k0, k1


def test_a_scheduled_controller_is_whitened_at_every_load():
    from fdcontrol.detection.whitening import (
        innovations_filter,
        residual_loop,
        whitened_controller,
    )
    from fdcontrol.tuning.schedule import ScheduledController

    k0, k1 = _two_loads()
    sched = ScheduledController((0.0, 0.4), (k0, k1), parameter="load", signal="load")
    det, filt = dr.detection_controller(sched, dr.operating_plant)
    assert isinstance(det, ScheduledController) and det.breakpoints == sched.breakpoints
    # the filter is designed on the controller running at the whitening point
    centre = dr.operating_plant(dr.WHITENING_POINT.load, dr.WHITENING_POINT.speed)
    direct = innovations_filter(residual_loop(centre, sched.at(dr.WHITENING_POINT.load)))
    np.testing.assert_allclose(filt.innovation_std, direct.innovation_std, rtol=1e-9)
    # interpolating the whitened nodes = whitening the interpolated controller
    for load in (0.0, 0.1, 0.33, 0.4, 0.7):
        got = dr.controller_at(det, dr.Point(load, 40.0)).matrices()
        want = whitened_controller(sched.at(load), filt, keep_estimates=True).matrices()
        for name in want:
            np.testing.assert_allclose(got[name], want[name], rtol=1e-12, atol=1e-12)


def test_controller_at_takes_a_callable_and_refuses_anything_else(tmp_path):
    from fdcontrol.controller_file import save_controller

    k0, k1 = _two_loads()

    def per_point(load, speed):
        return k1 if load > 0.2 else k0

    assert dr.controller_at(per_point, dr.Point(0.3, 60.0)) is k1
    assert dr.controller_at(per_point, dr.Point(0.1, 60.0)) is k0
    det, _ = dr.detection_controller(per_point, dr.operating_plant)
    assert dr.controller_at(det, dr.Point(0.3, 60.0)).nr == 2 * k1.nr
    with pytest.raises(ParameterError, match="DiscreteController, a ScheduledController"):
        dr.controller_at(3.0, dr.Point(0.0, 30.0))
    with pytest.raises(ParameterError, match="at \\+10 % / 40 m/s is a str"):
        dr.controller_at(lambda load, speed: "k", dr.Point(0.1, 40.0))
    path = save_controller(tmp_path / "k0.json", k0)
    read = dr.as_controller(path)
    np.testing.assert_allclose(read.a, k0.a, rtol=1e-15, atol=0)
    assert read.dt == k0.dt


def test_a_schedule_of_one_design_gives_the_fixed_design_study(small_study, tmp_path):
    from fdcontrol.tuning.schedule import ScheduledController

    controller, fixed = small_study
    sched = ScheduledController((0.0, 0.4), (controller, controller), parameter="load")
    result = dr.study(
        sched,
        grid=(dr.Point(0.0, 30.0), dr.Point(0.4, 70.0)),
        off_grid=(dr.Point(0.2, 50.0),),
        runs=dr.Runs(samples=2500, warmup=500, onset=1500, workers=2),
        false_alarm_rate=2000.0,
        calibration_runs=12,
        validation_runs=6,
        fault_runs=4,
    )
    for name in fixed["thresholds"]:
        np.testing.assert_array_equal(result["thresholds"][name].h, fixed["thresholds"][name].h)
        got = [[e.count for e in v.rates] for v in result["held_out"][name]]
        assert got == [[e.count for e in v.rates] for v in fixed["held_out"][name]]
    assert result["delays"] == fixed["delays"]
    # the scheduled detection controller is written as a schedule with the calibrated CUSUM
    path = dr.save_detection_controller(
        tmp_path / "detection.json", result, dr.operating_plant(0.0, 55.0)
    )
    file = load_controller(path)
    assert file.schedule is not None and tuple(file.schedule.breakpoints) == (0.0, 0.4)
    assert len(file.cusum) == 4
    whitened = result["controller"].controllers[0]
    np.testing.assert_array_equal(file.schedule.discrete[0].matrices()["a"], whitened.a)


def test_runs_at_another_rate_than_the_controller_is_a_parameter_error():
    k0, _ = _two_loads()
    with pytest.raises(ParameterError, match="not the controller's dt"):
        dr.study(k0, runs=dr.Runs(dt=2e-3), calibration_runs=1, validation_runs=1, fault_runs=1)


def test_study_runs_the_chosen_tests_and_biases_only():
    controller = observer_controller(dr.operating_plant(0.0, 30.0), 1e-3)
    runs = dr.Runs(samples=2500, warmup=500, onset=1500, workers=2)
    with pytest.raises(ParameterError, match="test_names"):
        dr.study(controller, runs=runs, test_names=("whitened CUSUM", "Shewhart"))
    with pytest.raises(ParameterError, match="test_names"):
        dr.study(controller, runs=runs, test_names=())
    result = dr.study(
        controller,
        grid=(dr.Point(0.0, 30.0),),
        off_grid=(),
        runs=runs,
        false_alarm_rate=2000.0,
        calibration_runs=6,
        validation_runs=3,
        fault_runs=2,
        bias_sizes=(0.003,),
        test_names=("whitened CUSUM",),
    )
    assert list(result["tests"]) == list(result["thresholds"]) == ["whitened CUSUM"]
    assert sorted(result["delays"]["whitened CUSUM"]) == [
        (dr.Point(0.0, 30.0), sensor, 0.003) for sensor in dr.DEFLECTION_SENSORS
    ]


def _threshold_counting_every_run(detector, runs, allowed):
    """The bisection of ``threshold_at_point`` with every run counted at every step (the
    reference for its pruning of runs that stay below the step's threshold)."""
    from fdcontrol.detection.calibration import BISECTION_STEPS

    high = np.max([detector.maxima(r) for r in runs], axis=0) * (1 + 1e-9) + 1e-12
    low = np.zeros_like(high)
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (low + high)
        counts = np.sum([[len(a) for a in detector.alarms(r, mid)] for r in runs], axis=0)
        ok = counts <= allowed
        low, high = np.where(ok, low, mid), np.where(ok, mid, high)
    return high


@pytest.mark.parametrize("allowed", [0, 1, 4])
def test_the_pruned_bisection_is_the_bisection_over_every_run(allowed):
    # correlated runs of unequal roughness: a few runs carry the alarms, most stay below
    rng = np.random.default_rng(allowed)
    runs = []
    for i in range(30):
        e = rng.standard_normal((1500, 2)) * (1.0 + (i % 7 == 0))
        for k in range(1, len(e)):
            e[k] += 0.8 * e[k - 1]
        runs.append(e)
    glr = GlrDetector(
        (0, 1),
        (GlrChannel(np.ones(10)), GlrChannel(np.linspace(1.0, 0.2, 10))),
        np.zeros(2),
        np.full(2, 3.0),
    )
    for detector in (_cusum(), glr):
        prepared = [detector.prepare(r) for r in runs]
        np.testing.assert_array_equal(
            threshold_at_point(detector, prepared, allowed),
            _threshold_counting_every_run(detector, prepared, allowed),
        )


def test_a_file_with_whitened_residuals_is_not_whitened_again(small_study, tmp_path):
    _, result = small_study
    path = dr.save_detection_controller(tmp_path / "k.json", result, dr.operating_plant(0.0, 55.0))
    with pytest.raises(ParameterError, match=r"already holds whitened residuals.*w_f3"):
        dr.detection_controller(path, dr.operating_plant)
    # read as a controller to run, the file is its detection controller
    np.testing.assert_array_equal(dr.as_controller(path).a, result["controller"].a)


def test_evaluate_range_refuses_a_detection_file_before_simulating(small_study, tmp_path, capsys):
    from fdcontrol.cli import main

    _, result = small_study
    path = dr.save_detection_controller(tmp_path / "k.json", result, dr.operating_plant(0.0, 55.0))
    argv = ["evaluate", "--range", "--controller", str(path), "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "already holds whitened residuals" in err
    assert not (tmp_path / "out").exists()
