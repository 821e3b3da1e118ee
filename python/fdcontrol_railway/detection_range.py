"""Detection over the operating range (loads 0–40 %, speeds 30–70 m/s, sensor noise): the
per-sample CUSUM on the fault estimates, the CUSUM on the whitened residual and the windowed
GLR on the whitened residual, each with one threshold set calibrated over a grid of points
to the same false-alarm rate and validated on held-out runs at the grid and off it.

Everything is a function of the controller and of a plant builder ``plant_at(load, speed)``
whose disturbance inputs are unit-density white noise (columns 0, 1 the front and rear
track velocities, the rear the front delayed by ``2 l / v``; the others sensor noises):
:func:`operating_plant` for today's plant, or the deployable design's builder
(``fdcontrol_railway.ecu.ecu_plant``). The controller is any discrete controller, a
controller file's path, a :class:`~fdcontrol.tuning.schedule.ScheduledController`
scheduled on the load (frozen at each point's load, :func:`controller_at`), or a callable
``(load, speed) -> controller``.

The whitening filter is the exact innovations filter of the loop's residual
(:mod:`fdcontrol.detection.whitening`) at one design point (:data:`WHITENING_POINT`, the
middle of the range); the detection controller (:func:`detection_controller`) is the
controller with it folded in: residuals ``[f̂3, f̂4, ε3, ε4]`` (fault estimates in m, then
their normalised innovations, dimensionless).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from fdcontrol._cpus import usable_cpus
from fdcontrol.detection.calibration import runs_needed
from fdcontrol.detection.glr import GlrChannel
from fdcontrol.detection.range_calibration import (
    CusumDetector,
    GlrDetector,
    calibrate_over_points,
    delays,
    run_hours_of,
    validate,
)
from fdcontrol.detection.whitening import (
    innovations_filter,
    residual_loop,
    unit_density_variance,
    whitened_controller,
)
from fdcontrol.errors import ParameterError
from fdcontrol.runtime import DiscreteController
from fdcontrol.systems.simulation import runtime_loop
from fdcontrol.tuning.schedule import ScheduledController
from fdcontrol_railway import track
from fdcontrol_railway.practical import with_sensor_noise
from fdcontrol_railway.vehicle import loaded_plant
from fdcontrol_railway.weighting import sensor_noise


@dataclass(frozen=True, order=True)
class Point:
    """An operating point: ``load`` (fraction of the tare body mass) and ``speed`` (m/s)."""

    load: float
    speed: float

    def __str__(self) -> str:
        return f"{100 * self.load:+.0f} % / {self.speed:g} m/s"


#: The calibration grid: the corners of the range and its centre.
GRID = (Point(0.0, 30.0), Point(0.0, 70.0), Point(0.4, 30.0), Point(0.4, 70.0), Point(0.2, 50.0))
#: Points not on the grid (validation only).
OFF_GRID = (Point(0.1, 40.0), Point(0.3, 65.0), Point(0.4, 55.0))
#: Where the whitening filter is designed: the centre of the range.
WHITENING_POINT = Point(0.2, 50.0)
#: Bias sizes of the delay tables (m; 0.3 mm is below the targets, to tell the tests apart)
#: and the deflection sensors (indices of ``y``) / the
#: faults they are (``f3``, ``f4``: the plant's fault inputs are those sensors' biases).
BIAS_SIZES = (0.0003, 0.001, 0.003, 0.01)
DEFLECTION_SENSORS = (2, 3)
#: The smallest bias the tests are tuned to (m).
MIN_FAULT = 0.001
#: GLR window (samples).
GLR_WINDOW = 20
#: The tests of :func:`detectors`, in their order.
TEST_NAMES = ("raw CUSUM", "whitened CUSUM", "whitened GLR")


def operating_plant(load: float, speed: float):
    """Today's vehicle (:func:`~fdcontrol_railway.vehicle.loaded_plant`) at ``load`` with the
    track at ``speed`` and the sensor noise of :func:`~fdcontrol_railway.weighting.sensor_noise`,
    every disturbance input of unit one-sided density (the track scaled by ``√S₁(v)``)."""
    base = loaded_plant(load)
    scale = math.sqrt(track.velocity_density(speed))
    base = base.replace(Bd=base.Bd * scale, Dd=base.Dd * scale, Dzd=base.Dzd * scale)
    return with_sensor_noise(base, sensor_noise())


def disturbance(point: Point, n: int, dt: float, nd: int, seed: int) -> np.ndarray:
    """``(n, nd)`` unit-density white inputs at ``dt``: column 1 (rear track) is column 0
    (front) delayed by ``2 l / v`` to the sample (:func:`fdcontrol_railway.track.delay_samples`),
    the others independent."""
    rng = np.random.default_rng(seed)
    std = math.sqrt(unit_density_variance(dt))
    lag = track.delay_samples(dt, speed=point.speed)
    front = rng.standard_normal(n + lag) * std
    return np.column_stack([front[lag:], front[:n], rng.standard_normal((n, nd - 2)) * std])


@dataclass(frozen=True)
class Runs:
    """How runs are made: ``samples`` per run at ``dt``, the first ``warmup`` not monitored,
    faults from sample ``onset`` (counted from the run's start)."""

    dt: float = 1e-3
    samples: int = 10_000
    warmup: int = 1_000
    onset: int = 3_000
    workers: int = field(default_factory=usable_cpus)

    @property
    def hours(self) -> float:
        return run_hours_of(self.samples, self.warmup, self.dt)


def simulate_runs(
    plant, controller, point: Point, runs: Runs, seeds: Sequence[int], fault=None
) -> list[np.ndarray]:
    """Residuals after the warm-up of one run per seed; ``fault = (index, size)`` a bias of
    fault input ``index`` (m) from ``runs.onset`` on."""
    runtime_loop(plant, controller, runs.dt)  # errors surface before the threads start

    def one(seed: int) -> np.ndarray:
        loop = runtime_loop(plant, controller, runs.dt)
        d = disturbance(point, runs.samples, runs.dt, plant.nd, int(seed))
        f = np.zeros((runs.samples, plant.nf))
        if fault is not None:
            f[runs.onset :, fault[0]] = fault[1]
        return loop.run(d, f)[5][runs.warmup :]

    with ThreadPoolExecutor(max_workers=runs.workers) as pool:
        return list(pool.map(one, seeds))


def as_controller(controller):
    """``controller`` as the study takes it: a path (``str`` or ``os.PathLike``) is read as a
    controller file and its discrete form returned (its schedule, as a
    :class:`~fdcontrol.tuning.schedule.ScheduledController`, for a scheduled file); anything
    else is returned as is.

    Raises
    ------
    ParameterError
        The file has no discrete form (the study runs the loop at the controller's ``dt``).
    """
    if not isinstance(controller, (str, os.PathLike)):
        return controller
    from fdcontrol.controller_file import load_controller

    file = load_controller(controller)
    if file.schedule is not None:
        sched = file.schedule
        method = None if sched.method == "discrete-design" else sched.method
        return ScheduledController(
            breakpoints=tuple(sched.breakpoints),
            controllers=tuple(
                DiscreteController(**f.matrices(), dt=sched.dt, method=method)
                for f in sched.discrete
            ),
            parameter=sched.parameter,
            signal=sched.signal,
            unit=sched.unit,
        )
    form = file.discrete
    if form is None:
        raise ParameterError(f"`controller` {os.fspath(controller)} has no discrete form")
    return DiscreteController(**form.matrices(), dt=form.dt)


def refuse_whitened(path) -> None:
    """A :class:`ParameterError` when the controller file at ``path`` already holds whitened
    residuals (``w_*``, as :func:`save_detection_controller` names them)."""
    from fdcontrol.controller_file import load_controller

    file = load_controller(path)
    names = [] if file.signals is None else [s.name for s in file.signals.r]
    if any(name.startswith("w_") for name in names):
        raise ParameterError(
            f"`controller` {os.fspath(path)} already holds whitened residuals "
            f"({', '.join(names)}): the study folds its own filter into the controller it "
            "is given; pass the controller without detection (`fdcontrol evaluate --range` "
            "without --controller designs the deployable one, as `fdcontrol reproduce` does)"
        )


def controller_at(controller, point: Point) -> DiscreteController:
    """The discrete controller running at ``point``: ``controller`` itself (one design for the
    range), ``controller.at(point.load)`` for a :class:`ScheduledController` (scheduled on
    the measured load), or ``controller(point.load, point.speed)`` for a callable.

    Raises
    ------
    ParameterError
        Anything else, or a result that is not a :class:`DiscreteController`.
    """
    k: object
    if isinstance(controller, DiscreteController):
        k = controller
    elif isinstance(controller, ScheduledController):
        k = controller.at(point.load)
    elif callable(controller):
        k = controller(point.load, point.speed)
    else:
        raise ParameterError(
            "`controller` must be a DiscreteController, a ScheduledController, a controller "
            "file's path or a callable (load, speed) -> controller; got "
            f"{type(controller).__name__}"
        )
    if not isinstance(k, DiscreteController):
        raise ParameterError(
            f"`controller` at {point} is a {type(k).__name__}, not a DiscreteController (the "
            "study samples the loop at the controller's dt)"
        )
    return k


def detection_controller(controller, plant_at: Callable, point: Point = WHITENING_POINT):
    """``(controller with the whitening filter folded in, the filter)``: residuals
    ``[r; ε]``, the filter designed at ``point`` on the controller running there (module
    docstring). A scheduled controller gives the schedule of its whitened breakpoints (the
    folding is linear in the controller's matrices, so interpolating the whitened nodes is
    whitening the interpolated controller); a callable gives a callable."""
    if isinstance(controller, (str, os.PathLike)):
        refuse_whitened(controller)
    controller = as_controller(controller)
    k0 = controller_at(controller, point)
    filt = innovations_filter(residual_loop(plant_at(point.load, point.speed), k0))

    def fold(k: DiscreteController) -> DiscreteController:
        return whitened_controller(k, filt, keep_estimates=True)

    if isinstance(controller, DiscreteController):
        return fold(controller), filt
    if isinstance(controller, ScheduledController):
        nodes = tuple(fold(controller_at(k, point)) for k in controller.controllers)
        return replace(controller, controllers=nodes), filt
    return (lambda load, speed: fold(controller_at(controller, Point(load, speed)))), filt


def signatures(plant, controller, nr: int, window: int) -> list[np.ndarray]:
    """Noise-free response of residual channel ``nr + i`` (the whitened ones) to a unit step
    of fault ``i``, ``window`` samples from the onset (the GLR's signatures)."""
    loop = residual_loop(plant, controller)
    out = []
    for i in range(nr):
        x, rho = np.zeros(loop.n), np.empty(window)
        for k in range(window):
            rho[k] = loop.c[nr + i] @ x + loop.d_f[nr + i, i]
            x = loop.a @ x + loop.b_f[:, i]
        out.append(rho)
    return out


def residual_spread(controller, plant_at: Callable, points: Sequence[Point]) -> list[dict]:
    """Per point the stationary standard deviation of every residual channel of the
    detection controller ``controller`` (``[r; ε]``) from the loop model (track inputs
    independent, :mod:`fdcontrol.detection.whitening`), and of the innovations that point's
    own filter would leave (what a filter scheduled on the load could reach)."""
    out = []
    for p in points:
        loop = residual_loop(plant_at(p.load, p.speed), controller)
        std = np.sqrt(np.diag(loop.covariance(unit_density_variance(controller.dt))))
        nr = controller.nr // 2
        base = residual_loop(plant_at(p.load, p.speed), _estimates_only(controller, nr))
        own = innovations_filter(base).innovation_std
        out.append({"point": p, "std": std, "own_innovation_std": own})
    return out


def _estimates_only(controller, nr: int):
    """The detection controller with the first ``nr`` residuals only (the fault estimates)."""
    m = controller.matrices()
    m.update(c_r=m["c_r"][:nr], d_ru=m["d_ru"][:nr], d_ry=m["d_ry"][:nr])
    return type(controller)(**m, dt=controller.dt)


def standardisation(residuals: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Pooled mean and standard deviation per channel."""
    stacked = np.vstack(residuals)
    return stacked.mean(axis=0), stacked.std(axis=0, ddof=1)


def detectors(plant, controller, nr: int, fault_free: Sequence[np.ndarray]) -> dict:
    """The three tests of the comparison, standardised on ``fault_free`` (pooled over the
    grid): raw CUSUM (channels ``0..nr−1``, ``k`` = half :data:`MIN_FAULT` in σ), whitened
    CUSUM (channels ``nr..``, ``k`` half the first-sample jump of a :data:`MIN_FAULT` bias),
    windowed GLR on the whitened channels."""
    mu0, sigma = standardisation(fault_free)
    raw, white = tuple(range(nr)), tuple(range(nr, 2 * nr))
    rho = signatures(plant, controller, nr, GLR_WINDOW)
    jump = np.array([abs(r[0]) for r in rho]) * MIN_FAULT / sigma[nr:]
    return {
        "raw CUSUM": CusumDetector(raw, MIN_FAULT / (2 * sigma[:nr]), mu0[:nr], sigma[:nr]),
        "whitened CUSUM": CusumDetector(white, jump / 2, mu0[nr:], sigma[nr:]),
        "whitened GLR": GlrDetector(
            white, tuple(GlrChannel(r) for r in rho), mu0[nr:], sigma[nr:], name="GLR"
        ),
    }


def study(
    controller,
    plant_at: Callable = operating_plant,
    *,
    grid: Sequence[Point] = GRID,
    off_grid: Sequence[Point] = OFF_GRID,
    runs: Runs | None = None,
    false_alarm_rate: float = 10.0,
    margin: float = 2.0,
    calibration_runs: int | None = None,
    validation_runs: int = 400,
    fault_runs: int = 40,
    bias_sizes: Sequence[float] = BIAS_SIZES,
    test_names: Sequence[str] | None = None,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """The comparison over the range (module docstring): per test the thresholds, the
    held-out false-alarm rates at every point and the delays (samples) of each bias at every
    point. Thresholds are calibrated for ``false_alarm_rate / margin`` alarms/h/channel, so
    that the requirement ``false_alarm_rate`` holds on held-out runs with room for the
    spread between run sets. Seeds: calibration ``seed + 10⁶ i + j``, validation
    ``+ 5·10⁵``, faults ``+ 7·10⁵ + 10⁴ case``, ``i`` the point (disjoint for fewer than 10⁴
    runs a set).

    ``controller``: a discrete controller, a controller file's path, a
    :class:`ScheduledController` on the load, or a callable ``(load, speed) -> controller``
    (:func:`controller_at`); ``plant_at(load, speed)``: the plant at a point, disturbance
    inputs of unit density (module docstring); ``runs`` default: :class:`Runs` at the
    controller's ``dt``; ``bias_sizes`` (m): the biases of the delay table; ``test_names``:
    the names of :func:`detectors` to run (default all three; the GLR is the slow one).

    Raises
    ------
    ParameterError
        ``margin`` below 1, ``runs.dt`` not the controller's, an unusable controller
        (:func:`controller_at`), an unknown test, or an unstable loop at the whitening point.
    """
    if not (np.isfinite(margin) and margin >= 1.0):
        raise ParameterError(f"`margin` = {margin!r} is invalid: need finite >= 1")
    known = TEST_NAMES
    chosen = known if test_names is None else tuple(test_names)
    unknown = [name for name in chosen if name not in known]
    if unknown or not chosen:
        raise ParameterError(
            f"`test_names` = {test_names!r}: need a non-empty subset of {list(known)}"
        )
    say = progress or (lambda _: None)
    monitored, filt = detection_controller(controller, plant_at)
    det_centre = controller_at(monitored, WHITENING_POINT)
    runs = runs or Runs(dt=det_centre.dt)
    if abs(det_centre.dt - runs.dt) > 1e-9 * runs.dt:
        raise ParameterError(
            f"`runs.dt` = {runs.dt!r} s is not the controller's dt = {det_centre.dt!r} s"
        )
    nr = det_centre.nr // 2
    target = false_alarm_rate / margin
    n_cal = calibration_runs or runs_needed(target, runs.hours * 3600)
    centre = plant_at(WHITENING_POINT.load, WHITENING_POINT.speed)
    cal: dict[object, Sequence[np.ndarray]] = {}
    for i, p in enumerate(grid):
        seeds = range(seed + 10**6 * i, seed + 10**6 * i + n_cal)
        cal[p] = simulate_runs(
            plant_at(p.load, p.speed), controller_at(monitored, p), p, runs, seeds
        )
        say(f"  calibration runs at {p}: {n_cal}")
    every = detectors(centre, det_centre, nr, [r for rs in cal.values() for r in rs[:20]])
    tests = {name: every[name] for name in known if name in chosen}
    thresholds = {}
    for name, det in tests.items():
        thresholds[name] = calibrate_over_points(det, cal, target, runs.hours)
        say(f"  {name}: h = {np.round(thresholds[name].h, 4).tolist()}")
    del cal
    points = list(grid) + list(off_grid)
    held_out: dict[str, list] = {name: [] for name in tests}
    delay: dict[str, dict] = {name: {} for name in tests}
    for i, p in enumerate(points):
        plant, det_k = plant_at(p.load, p.speed), controller_at(monitored, p)
        base = seed + 10**6 * i + 500_000
        free = simulate_runs(plant, det_k, p, runs, range(base, base + validation_runs))
        for name, det in tests.items():
            held_out[name] += validate(det, thresholds[name].h, {p: free}, runs.hours)
        del free
        for c, (j, size) in enumerate(
            (j, s) for j in range(len(DEFLECTION_SENSORS)) for s in bias_sizes
        ):
            fb = seed + 10**6 * i + 700_000 + 10_000 * c
            faulty = simulate_runs(
                plant, det_k, p, runs, range(fb, fb + fault_runs), fault=(j, size)
            )
            for name, det in tests.items():
                found, missed = delays(det, thresholds[name].h, faulty, runs.onset - runs.warmup)
                delay[name][(p, DEFLECTION_SENSORS[j], size)] = (found, missed)
        say(f"  validated at {p}")
    return {
        "filter": filt,
        "controller": monitored,
        "tests": tests,
        "thresholds": thresholds,
        "held_out": held_out,
        "delays": delay,
        "grid": list(grid),
        "off_grid": list(off_grid),
        "runs": runs,
        "calibration_runs": n_cal,
        "validation_runs": validation_runs,
        "fault_runs": fault_runs,
        "false_alarm_rate": false_alarm_rate,
        "calibrated_rate": target,
    }


def cusum_settings(result: dict) -> list[dict]:
    """The controller file's ``cusum`` entries of the detection controller: the raw CUSUM's
    settings on the fault estimates, then the whitened CUSUM's on their innovations, each
    with the thresholds calibrated over the grid (one set for the whole range)."""
    tests, h = result["tests"], result["thresholds"]
    missing = [name for name in ("raw CUSUM", "whitened CUSUM") if name not in tests]
    if missing:
        raise ParameterError(
            f"the study ran without {', '.join(missing)}: the controller file's `cusum` needs "
            "both CUSUMs (run the study with them in `test_names`)"
        )
    raw, white = tests["raw CUSUM"], tests["whitened CUSUM"]
    return raw.settings(h["raw CUSUM"].h) + white.settings(h["whitened CUSUM"].h)


def save_detection_controller(path, result: dict, plant) -> Path:
    """Write the detection controller of :func:`study` with its calibrated CUSUM to ``path``
    (a controller file in discrete form, or a schedule of them for a scheduled controller;
    ``plant`` names the signals)."""
    from fdcontrol.controller_file import save_controller

    monitored = result["controller"]
    if isinstance(monitored, ScheduledController):
        first = monitored.controllers[0]
    elif isinstance(monitored, DiscreteController):
        first = monitored
    else:
        raise ParameterError(
            "a controller file holds a discrete controller or a schedule of them: the study's "
            f"detection controller is a {type(monitored).__name__} (a controller per point); "
            "write the controller at one load (`controller_at`)"
        )
    nr = first.nr // 2
    faults = list(plant.fault_names)[:nr]
    units = list(plant.fault_units)[:nr]
    signals = {
        "y": [(n, u) for n, u in zip(plant.output_names, plant.output_units, strict=True)],
        "u": [(n, u) for n, u in zip(plant.input_names, plant.input_units, strict=True)],
        "r": [(f"r_{f}", u) for f, u in zip(faults, units, strict=True)]
        + [(f"w_{f}", "1") for f in faults],
    }
    grid = [[p.load, p.speed] for p in result["grid"]]
    return save_controller(
        path,
        result["controller"],
        signals=signals,
        cusum=cusum_settings(result),
        provenance={
            "detector": "CUSUM on the fault estimates r_* and on their whitened innovations "
            "w_* (exact innovations filter of the loop at load "
            f"{WHITENING_POINT.load:g}, {WHITENING_POINT.speed:g} m/s, folded into the "
            "controller)",
            "thresholds_calibrated_on": grid,
            "false_alarm_rate_per_hour_per_channel": result["false_alarm_rate"],
            "thresholds_calibrated_for_per_hour_per_channel": result["calibrated_rate"],
        },
    )


def _ms(samples, dt) -> str:
    return "-" if samples is None else f"{1e3 * samples * dt:.0f}"


def tables(result: dict) -> list[str]:
    """The markdown tables of a study."""
    dt = result["runs"].dt
    lines = [
        f"Thresholds calibrated for {result['calibrated_rate']:g} alarms/h/channel on "
        f"{result['calibration_runs']} fault-free runs per grid point (requirement "
        f"{result['false_alarm_rate']:g}/h/channel), validated on {result['validation_runs']} "
        f"other runs per point; {result['fault_runs']} faulty runs per case.",
        "",
    ]
    lines += ["| test | channels | k (σ) | h (σ, or GLR log-likelihood) |", "|---|---|---|---|"]
    for name, det in result["tests"].items():
        k = getattr(det, "k", None)
        ks = "-" if k is None else ", ".join(f"{v:.3g}" for v in k)
        hs = ", ".join(f"{v:.4g}" for v in result["thresholds"][name].h)
        lines.append(f"| {name} | {list(det.channels)} | {ks} | {hs} |")
    lines += ["", "Threshold each grid point needs alone (the set is their maximum):", ""]
    lines += ["| point | " + " | ".join(result["tests"]) + " |"]
    lines += ["|---|" + "---|" * len(result["tests"])]
    for point in result["grid"]:
        cells = [
            ", ".join(f"{v:.4g}" for v in result["thresholds"][name].per_point[point])
            for name in result["tests"]
        ]
        lines.append(f"| {point} | " + " | ".join(cells) + " |")
    lines += ["", "Held-out false alarms/h per channel (95 % interval), worst channel:", ""]
    names = list(result["tests"])
    lines += ["| point | on grid | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for i, point in enumerate(result["grid"] + result["off_grid"]):
        cells = []
        for name in names:
            v = result["held_out"][name][i]
            w = v.worst
            cells.append(f"{w.rate:.3g} [{w.low:.3g}, {w.high:.3g}]")
        on = "yes" if point in result["grid"] else "no"
        lines.append(f"| {point} | {on} | " + " | ".join(cells) + " |")
    lines += ["", "Delay (ms) median / 95th percentile, P(miss), per bias and sensor:", ""]
    head = "| point | sensor | bias (mm) | " + " | ".join(names) + " |"
    lines += [head, "|---|---|---|" + "---|" * len(names)]
    keys = list(result["delays"][names[0]])
    for key in keys:
        point, sensor, size = key
        cells = []
        for name in names:
            found, missed = result["delays"][name][key]
            med = float(np.median(found)) if found else None
            p95 = float(np.percentile(found, 95)) if found else None
            n = len(found) + missed
            cells.append(f"{_ms(med, dt)} / {_ms(p95, dt)}, {missed / n:.2f}")
        lines.append(f"| {point} | {sensor} | {1e3 * size:g} | " + " | ".join(cells) + " |")
    return lines
