"""Monte-Carlo CUSUM calibration: ARL0 on i.i.d. input against the published exact values,
and the validated false-alarm rate of a calibrated residual against its target."""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol import errors
from fdcontrol.detection import calibration as cal
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.plant import Plant


def test_two_sided_arl0_k05_h4_matches_published_168():
    # Two-sided CUSUM k = 0.5, h = 4: ARL0 ≈ 168 (half the one-sided 336; Montgomery,
    # Introduction to Statistical Quality Control, Table 9.3 / Hawkins & Olwell 1998).
    est = cal.arl_iid(0.5, 4.0, 2_000_000, seed=1)
    assert est.contains(168.0), est
    assert est.high / est.low < 1.1  # the interval is informative


def test_one_sided_arl0_k05_h3_matches_published_117_6():
    est = cal.arl_iid(0.5, 3.0, 2_000_000, one_sided=True, seed=2)
    assert est.contains(117.6), est


def test_arl_iid_rejects_the_one_sided_value_for_two_sided():
    # The estimate can fail: the two-sided ARL at h = 4 is not the one-sided 336.
    assert not cal.arl_iid(0.5, 4.0, 1_000_000, seed=3).contains(336.0)


def test_poisson_interval_matches_closed_form_for_zero_count():
    est = cal.poisson_rate(0, 2.0, 0.95)
    assert est.low == 0.0
    assert est.high == pytest.approx(-np.log(0.025) / 2.0)


def small_loop():
    """A stable sampled loop with a correlated residual (the filter's slow mode)."""
    plant = Plant(
        A=np.array([[-2.0, 1.0], [0.0, -5.0]]),
        B=np.array([[0.0], [1.0]]),
        Bd=np.array([[1.0], [0.5]]),
        Bf=np.zeros((2, 1)),
        C=np.eye(2),
        D=np.zeros((2, 1)),
        Dd=np.zeros((2, 1)),
        Df=np.array([[1.0], [0.0]]),
        Cz=np.eye(2),
        Dz=np.zeros((2, 1)),
        Dzd=np.zeros((2, 1)),
    )
    controller = ObserverController(
        a=np.array([[-3.0]]),
        b_u=np.zeros((1, 1)),
        b_y=np.array([[1.0, 0.0]]),
        c=np.array([[-0.5]]),
        d=np.zeros((1, 2)),
        c_r=np.array([[1.0]]),
        d_ru=np.zeros((1, 1)),
        d_ry=np.array([[0.0, 1.0]]),
    )
    return plant, controller


DT = 0.01


def white(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal((1000, 1))


def test_validated_false_alarm_rate_is_within_the_target_interval():
    plant, controller = small_loop()
    result = cal.calibrate_threshold(
        plant,
        controller,
        DT,
        white,
        false_alarm_rate=36.0,
        k=0.5,
        duration=10.0,
        warmup=1.0,
        calibration_runs=6000,
        validation_runs=2000,
        seed=5,
        workers=2,
        progress=None,
    )
    assert result.runs == {"standardisation": 20, "calibration": 6000, "validation": 2000}
    assert result.within_target() == [True], result.validated
    assert result.validated[0].count > 20
    # Siegmund's rule assumes independent samples; here it is far off the target.
    assert not result.siegmund_validated[0].contains(36.0), result.siegmund_validated
    settings = result.cusum_settings()[0]
    assert settings["h"] == result.h[0] and settings["reset"] is True


def test_same_seed_same_thresholds():
    plant, controller = small_loop()
    kwargs = dict(
        false_alarm_rate=360.0,
        k=0.5,
        calibration_runs=30,
        validation_runs=5,
        standardisation_runs=3,
        progress=None,
    )
    a = cal.calibrate_threshold(plant, controller, DT, white, seed=9, workers=2, **kwargs)
    b = cal.calibrate_threshold(plant, controller, DT, white, seed=9, workers=1, **kwargs)
    np.testing.assert_array_equal(a.h, b.h)
    np.testing.assert_array_equal(a.sigma, b.sigma)


def test_unreachable_target_is_refused_before_simulating():
    plant, controller = small_loop()

    def never(seed):
        raise AssertionError("simulated although the target is unreachable")

    with pytest.raises(errors.ParameterError, match=r"false_alarm_rate.*unreachable"):
        cal.calibrate_threshold(
            plant, controller, DT, never, false_alarm_rate=1e-3, k=0.5, max_runs=5000, progress=None
        )
    with pytest.raises(errors.ParameterError, match="false_alarm_rate"):
        cal.calibrate_threshold(
            plant, controller, DT, never, false_alarm_rate=float("nan"), k=0.5, progress=None
        )


def test_calibrated_settings_in_the_controller_file_replay_the_same_alarms(tmp_path, replay_binary):
    import subprocess

    from fdcontrol.controller_file import save_controller
    from fdcontrol.detection import sensor_faults as sf
    from fdcontrol.runtime import Cusum

    plant, controller = small_loop()
    result = cal.calibrate_threshold(
        plant,
        controller,
        DT,
        white,
        false_alarm_rate=360.0,
        k=0.5,
        calibration_runs=40,
        validation_runs=5,
        standardisation_runs=3,
        seed=1,
        progress=None,
    )
    run = sf.simulate_sensor_faults(plant, controller, white(99), DT, [sf.bias(0, 0.3, 5.0)])
    settings = result.cusum_settings()
    inprocess = (
        Cusum(
            k=[s["k"] for s in settings],
            h=[s["h"] for s in settings],
            mu0=[s["mu0"] for s in settings],
            sigma=[s["sigma"] for s in settings],
            reset=True,
        )
        .run(run.sim.r)
        .alarms
    )
    assert inprocess, "the bias fault must raise alarms for the comparison to mean anything"
    path = save_controller(tmp_path / "c.json", controller, discrete_dt=DT, cusum=settings)
    lines = ["t,y1,y2"] + [
        ",".join(repr(float(v)) for v in (i * DT, *row)) for i, row in enumerate(run.sim.y)
    ]
    out = subprocess.run(
        [replay_binary, "--controller", path, "--input", "-", "--quiet"],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    header = out.stdout.splitlines()[0].split(",")
    table = np.loadtxt(out.stdout.splitlines(), delimiter=",", skiprows=1, ndmin=2)
    replay_rows = np.nonzero(table[:, header.index("alarm")] > 0)[0].tolist()
    assert replay_rows == sorted({a.sample for a in inprocess})
    np.testing.assert_array_equal(table[:, header.index("r1")], run.sim.r[:, 0])


def _ar1_runs(seed: int, runs: int, samples: int) -> list[np.ndarray]:
    """Runs of an AR(1) residual (correlated, so alarms cluster), two channels."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(runs):
        e = rng.standard_normal((samples, 2))
        r = np.zeros_like(e)
        for t in range(1, len(e)):
            r[t] = 0.9 * r[t - 1] + e[t]
        out.append(r)
    return out


def test_threshold_for_count_is_the_smallest_h_meeting_the_count():
    runs = _ar1_runs(4, 30, 3000)
    k, mu0, sigma = np.array([0.5, 0.5]), np.zeros(2), np.full(2, 2.3)
    h = cal.threshold_for_count(runs, k, np.array([1.0, 1.0]), mu0, sigma, allowed=12)
    count = lambda hh: sum(cal.count_alarms(r, k, hh, mu0, sigma) for r in runs)  # noqa: E731
    assert np.all(count(h) <= 12)
    assert np.all(count(h * (1 - 1e-6)) > 12)


def test_threshold_for_count_without_floor_searches_below_the_start():
    runs = _ar1_runs(5, 20, 2000)
    k, mu0, sigma = np.array([0.5, 0.5]), np.zeros(2), np.full(2, 2.3)
    count = lambda hh: sum(cal.count_alarms(r, k, hh, mu0, sigma) for r in runs)  # noqa: E731
    start = np.array([200.0, 150.0])  # far above what 10 alarms need
    floored = cal.threshold_for_count(runs, k, start, mu0, sigma, allowed=10)
    np.testing.assert_array_equal(floored, start)  # the calibration's floor: h >= start
    h = cal.threshold_for_count(runs, k, start, mu0, sigma, allowed=10, floor=False)
    assert np.all(h < 0.6 * start)
    assert np.all(count(h) <= 10)
    assert np.all(count(h * (1 - 1e-6)) > 10)
    # an unreachable count (no alarm allowed even at the smallest threshold tried) stops at
    # H_MIN instead of searching forever; a count every threshold meets gives H_MIN too
    quiet = [np.zeros((50, 2))]
    np.testing.assert_array_equal(
        cal.threshold_for_count(quiet, k, start, mu0, sigma, allowed=0, floor=False),
        np.full(2, cal.H_MIN),
    )
