"""Detection performance of the railway design on realistic sensor faults (``fdcontrol
evaluate``): the CUSUM calibrated by Monte Carlo to a false-alarm rate, then detection delay
and missed-detection probability against fault size for each fault model and sensor, the
isolation matrix, the operating curve, and the false-alarm rate off the calibrated operating
point (other body masses and speeds) with a threshold calibrated over the range.

Every run is the Rust closed loop (plant ZOH, discrete controller) on an independent track
record (:func:`fdcontrol_railway.track.track_velocity`, one seed per run), with the faults
computed inside the loop (:mod:`fdcontrol.detection.sensor_faults`) and the runtime's CUSUM on
the residual, so the settings written to the controller file replay the same alarms.
A run's delay is the time from the fault's onset to the first alarm of any channel at or after
it; a run with no alarm by the end of the run is a missed detection.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fdcontrol import _core
from fdcontrol._cpus import usable_cpus
from fdcontrol.detection import sensor_faults as sf
from fdcontrol.detection.calibration import (
    HOUR,
    ThresholdCalibration,
    calibrate_threshold,
    count_alarms,
    residual_runs,
    run_rate,
)
from fdcontrol.errors import ParameterError, ShapeError
from fdcontrol.runtime import Cusum, DiscreteController
from fdcontrol.runtime.controller import Controller
from fdcontrol.systems.plant import Plant
from fdcontrol_railway import track

logger = logging.getLogger(__name__)

#: Fault sizes of the short form (``fdcontrol reproduce``): bias faults (m).
SHORT_BIAS_SIZES = (0.001, 0.003, 0.01)


@dataclass(frozen=True)
class FaultCase:
    """One fault model at one size on one sensor; ``size`` in the model's unit (m, m/s, or
    ``|gain − 1|``)."""

    model: str
    sensor: int
    size: float

    def fault(self, onset: float, duration: float) -> sf.SensorFault:
        """The sensor fault of this case with its onset (s)."""
        j, s = self.sensor, self.size
        builders: dict[str, Callable[[], sf.SensorFault]] = {
            "bias": lambda: sf.bias(j, s, onset),
            "drift": lambda: sf.drift(j, s, onset),
            "gain": lambda: sf.gain_error(j, 1.0 + s, onset),
            "stuck": lambda: sf.stuck_at(j, onset),
            "intermittent": lambda: sf.intermittent(j, s, onset, period=0.5, width=0.1),
            "noise": lambda: sf.noise_burst(j, s, onset, duration, seed=7),
        }
        if self.model not in builders:
            raise ParameterError(f"`model` = {self.model!r} is invalid: one of {sorted(builders)}")
        return builders[self.model]()


@dataclass(frozen=True)
class Detection:
    """Delays (s) of the detected runs, misses, and the first-alarm channel counts."""

    case: FaultCase
    runs: int
    delays: list[float]
    missed: int
    first_channel: list[int]

    @property
    def missed_probability(self) -> float:
        return self.missed / self.runs

    @property
    def median_delay(self) -> float | None:
        return float(np.median(self.delays)) if self.delays else None

    @property
    def p95_delay(self) -> float | None:
        return float(np.percentile(self.delays, 95)) if self.delays else None

    def as_dict(self) -> dict:
        return {
            "model": self.case.model,
            "sensor": self.case.sensor,
            "size": self.case.size,
            "runs": self.runs,
            "missed_probability": self.missed_probability,
            "median_delay": self.median_delay,
            "p95_delay": self.p95_delay,
            "first_channel": self.first_channel,
        }


@dataclass
class Setup:
    """The loop evaluated and how its runs are made."""

    plant: Plant
    controller: Controller
    dt: float = 1e-3
    duration: float = 10.0
    warmup: float = 1.0
    onset: float = 3.0
    speed: float = track.TRAIN_SPEED
    workers: int = field(default_factory=usable_cpus)

    @property
    def samples(self) -> int:
        return round(self.duration / self.dt)

    def disturbance(self, speed: float | None = None) -> Callable[[int], np.ndarray]:
        """``seed -> (N, 2)`` track velocities at ``speed`` (m/s; default the setup's)."""
        v = self.speed if speed is None else speed
        return lambda seed: track.track_velocity(self.samples, self.dt, speed=v, seed=seed)


def first_alarms(r: np.ndarray, cal: ThresholdCalibration, h=None):
    """``(sample, channel)`` of every alarm of the runtime's CUSUM (reset) on ``r``."""
    cusum = Cusum(k=cal.k, h=cal.h if h is None else h, mu0=cal.mu0, sigma=cal.sigma, reset=True)
    return [(a.sample, a.channel) for a in cusum.run(r).alarms]


def _delay(alarms, onset_sample: int, dt: float) -> tuple[float | None, int | None]:
    after = [(s, c) for s, c in alarms if s >= onset_sample]
    return (None, None) if not after else ((after[0][0] - onset_sample) * dt, after[0][1])


def faulty_residuals(setup: Setup, case: FaultCase, seeds: Sequence[int]) -> list[np.ndarray]:
    """Residuals of one faulty run per seed (threads; the runtime releases the GIL)."""
    fault = case.fault(setup.onset, setup.duration)
    dist = setup.disturbance()

    def one(seed: int) -> np.ndarray:
        run = sf.simulate_sensor_faults(
            setup.plant, setup.controller, dist(seed), setup.dt, [fault]
        )
        return run.sim.r

    with ThreadPoolExecutor(max_workers=setup.workers) as pool:
        return list(pool.map(one, seeds))


def detect(setup: Setup, cal: ThresholdCalibration, case: FaultCase, residuals) -> Detection:
    """Delays, misses and first channels of ``case`` from its faulty residuals."""
    onset_sample = sf.first_sample(setup.onset, setup.dt)
    delays, missed, first = [], 0, [0] * len(cal.h)
    for r in residuals:
        delay, channel = _delay(first_alarms(r, cal), onset_sample, setup.dt)
        if delay is None or channel is None:
            missed += 1
        else:
            delays.append(delay)
            first[channel] += 1
    return Detection(case, len(residuals), delays, missed, first)


def performance(setup, cal, cases: Sequence[FaultCase], runs: int, seed: int, progress=None):
    """One :class:`Detection` per case, ``runs`` runs each on seeds from ``seed``."""
    out = []
    for i, case in enumerate(cases):
        seeds = range(seed + i * runs, seed + (i + 1) * runs)
        out.append(detect(setup, cal, case, faulty_residuals(setup, case, seeds)))
        if progress is not None:
            progress(
                f"    {case.model} {case.size:g} {UNITS.get(case.model, '')} on sensor "
                f"{case.sensor}: P(miss) = {out[-1].missed_probability:.2f}, median delay "
                f"{_milliseconds(out[-1].median_delay)}"
            )
    return out


def _milliseconds(seconds: float | None) -> str:
    """A delay for a progress line: ``"14.5 ms"``, or ``"none (every run missed)"``."""
    return "none (every run missed)" if seconds is None else f"{1e3 * seconds:.1f} ms"


def operating_curve(setup, cal, case: FaultCase, fault_free, faulty, factors) -> list[dict]:
    """Delay (median, 95th percentile) and false-alarm rate (/h/channel, worst channel) as
    the thresholds are scaled by each of ``factors``, from stored residuals."""
    onset_sample = sf.first_sample(setup.onset, setup.dt)
    run_hours = (setup.samples - round(setup.warmup / setup.dt)) * setup.dt / HOUR
    rows = []
    for factor in factors:
        h = cal.h * factor
        counts = np.array([count_alarms(r, cal.k, h, cal.mu0, cal.sigma) for r in fault_free])
        rates = [run_rate(col, run_hours) for col in counts.T]
        worst = max(rates, key=lambda e: e.rate)
        delays = [_delay(first_alarms(r, cal, h), onset_sample, setup.dt)[0] for r in faulty]
        hit = [d for d in delays if d is not None]
        rows.append(
            {
                "h_factor": float(factor),
                "false_alarm_rate": worst.rate,
                "false_alarm_rate_low": worst.low,
                "false_alarm_rate_high": worst.high,
                "median_delay": float(np.median(hit)) if hit else None,
                "p95_delay": float(np.percentile(hit, 95)) if hit else None,
                "missed_probability": 1 - len(hit) / len(delays),
            }
        )
    return rows


@dataclass(frozen=True)
class OperatingPoint:
    """A plant other than the calibrated one: body mass factor and train speed (m/s)."""

    mass_factor: float
    speed: float

    def plant(self):
        """The vehicle at this body mass factor: ``loaded_plant(mass_factor − 1)``, the same
        plant as the operating range's for the same load (pitch inertia scaled alike)."""
        from fdcontrol_railway.vehicle import loaded_plant

        return loaded_plant(self.mass_factor - 1.0)


#: Offset of a mismatch point's held-out seeds from its fitting seeds (they never overlap
#: while ``runs · len(points)`` stays below it).
HELD_OUT_OFFSET = 50_000


def mismatch(setup: Setup, cal: ThresholdCalibration, points, runs: int, seed: int) -> dict:
    """False-alarm rate of the calibrated thresholds at each operating point, the threshold
    each point needs for the target, the robust threshold, and its rate on held-out runs.

    Per point ``i``, ``runs`` fault-free runs on the seeds ``seed + i·runs + j`` (the
    fitting runs) give the rate at the calibrated ``h`` (an honest estimate: ``h`` was not
    chosen on them) and ``h_needed``, the smallest ``h`` at which they raise at most the
    target's count, searched below the calibrated ``h`` as well as above it. The robust
    threshold is the largest ``h_needed`` (per channel). It is fitted on the fitting runs,
    so its rate is measured on ``runs`` other runs per point (seeds
    ``seed + HELD_OUT_OFFSET + i·runs + j``) and reported at every point."""
    from fdcontrol.detection.calibration import threshold_for_count

    skip = round(setup.warmup / setup.dt)
    run_hours = (setup.samples - skip) * setup.dt / HOUR
    allowed = cal.false_alarm_rate * runs * run_hours
    if runs * len(points) > HELD_OUT_OFFSET:
        raise ParameterError(
            f"`runs` = {runs} x {len(points)} points would reuse held-out "
            f"seeds (at most {HELD_OUT_OFFSET} runs in all)"
        )

    def residuals_at(point, first: int) -> list[np.ndarray]:
        return list(
            residual_runs(
                point.plant(),
                setup.controller,
                setup.dt,
                setup.disturbance(point.speed),
                range(first, first + runs),
                warmup_samples=skip,
                workers=setup.workers,
            )
        )

    def rates_at(residuals, h) -> list:
        counts = np.array([count_alarms(r, cal.k, h, cal.mu0, cal.sigma) for r in residuals])
        return [run_rate(col, run_hours) for col in counts.T]

    rows, needed = [], []
    for i, point in enumerate(points):
        first = seed + i * runs
        residuals = residuals_at(point, first)
        rates = rates_at(residuals, cal.h)
        h_point = threshold_for_count(
            residuals, cal.k, cal.h, cal.mu0, cal.sigma, allowed, floor=False
        )
        needed.append(h_point)
        rows.append(
            {
                "mass_factor": point.mass_factor,
                "speed": point.speed,
                "seeds": [first, first + runs],
                "held_out_seeds": [first + HELD_OUT_OFFSET, first + HELD_OUT_OFFSET + runs],
                **_rate_columns("false_alarm_rate", rates),
                "h_needed": [float(v) for v in h_point],
            }
        )
    robust = np.max(np.array(needed), axis=0)
    for point, row in zip(points, rows, strict=True):
        held_out = residuals_at(point, row["held_out_seeds"][0])
        row.update(_rate_columns("held_out_robust", rates_at(held_out, robust)))
    return {
        "points": rows,
        "h_calibrated": [float(v) for v in cal.h],
        "h_robust": [float(v) for v in robust],
        "runs_per_point": runs,
        "allowed_alarms": allowed,
    }


def _rate_columns(name: str, rates) -> dict:
    """``name``, ``name_low``, ``name_high`` and ``name_count``: per channel, from rates."""
    return {
        name: [e.rate for e in rates],
        f"{name}_low": [e.low for e in rates],
        f"{name}_high": [e.high for e in rates],
        f"{name}_count": [e.count for e in rates],
    }


def calibrate_setup(
    setup: Setup, p: Plan, false_alarm_rate: float, min_fault: float, seed: int
) -> ThresholdCalibration:
    """The CUSUM of ``setup``'s loop calibrated to ``false_alarm_rate`` (alarms/h/channel),
    ``k`` tuned to a bias of ``min_fault`` (m), validated on ``p.validation_runs`` runs."""
    return calibrate_threshold(
        setup.plant,
        setup.controller,
        setup.dt,
        setup.disturbance(),
        false_alarm_rate=false_alarm_rate,
        k=lambda sigma: min_fault / (2 * sigma),
        duration=setup.duration,
        warmup=setup.warmup,
        validation_runs=p.validation_runs,
        seed=seed,
        workers=setup.workers,
    )


def mismatch_study(
    setup: Setup, p: Plan, false_alarm_rate: float, min_fault: float, seed: int
) -> dict:
    """The mismatch study on the physical vehicle: thresholds calibrated on the nominal
    ``vehicle_plant`` (mass factor 1, the setup's speed), then run at every operating point.

    The operating points perturb ``vehicle_plant``, so their baseline must be that plant too:
    against thresholds calibrated on the printed ``paper_plant`` the printed-versus-rebuilt
    difference alone raised the nominal point's false-alarm rate about tenfold."""
    import dataclasses

    nominal = dataclasses.replace(setup, plant=OperatingPoint(1.0, setup.speed).plant())
    cal = calibrate_setup(nominal, p, false_alarm_rate, min_fault, seed)
    points = [OperatingPoint(m, v) for m, v in MISMATCH_POINTS]
    study = mismatch(nominal, cal, points, p.mismatch_runs, seed + 100_000)
    robust = dataclasses.replace(cal, h=np.array(study["h_robust"]))
    faulty = faulty_residuals(
        nominal, p.reference, range(seed + 200_000, seed + 200_000 + p.curve_runs)
    )
    study["calibrated_on"] = "vehicle_plant (mass factor 1.0)"
    study["calibration"] = calibration_dict(cal)
    study["reference_fault_calibrated"] = detect(nominal, cal, p.reference, faulty).as_dict()
    study["reference_fault_robust"] = detect(nominal, robust, p.reference, faulty).as_dict()
    return study


#: Sizes of the full evaluation per fault model (m, m/s, |gain − 1|, m, m; stuck-at: none).
FULL_SIZES = {
    "bias": (0.0003, 0.001, 0.003, 0.01),
    "drift": (0.001, 0.003, 0.01, 0.03),
    "gain": (0.1, 0.3, 1.0),
    "intermittent": (0.001, 0.003, 0.01),
    "noise": (0.001, 0.003, 0.01),
    "stuck": (0.0,),
}
#: Units of the sizes.
UNITS = {"bias": "m", "drift": "m/s", "gain": "|g-1|", "intermittent": "m", "noise": "m (std)"}
#: Operating points of the mismatch study: (body mass factor, speed m/s).
MISMATCH_POINTS = ((1.0, 55.0), (1.4, 55.0), (0.8, 55.0), (1.0, 40.0), (1.0, 70.0), (1.4, 70.0))
#: Threshold factors of the operating curve.
CURVE_FACTORS = (0.25, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0, 3.0, 4.0)


@dataclass(frozen=True)
class Plan:
    """What an evaluation runs: fault cases, runs per case, and the studies included."""

    cases: tuple[FaultCase, ...]
    runs: int
    curve_runs: int
    mismatch_runs: int
    validation_runs: int
    reference: FaultCase


def plan(short: bool, sensors=(2, 3)) -> Plan:
    """The short form (bias faults of 1, 3, 10 mm; no mismatch study) or the full one."""
    sizes = {"bias": SHORT_BIAS_SIZES} if short else FULL_SIZES
    cases = tuple(FaultCase(m, j, s) for m, ss in sizes.items() for j in sensors for s in ss)
    return Plan(
        cases,
        runs=20 if short else 50,
        curve_runs=40 if short else 200,
        mismatch_runs=0 if short else 100,
        validation_runs=100 if short else 300,
        reference=FaultCase("bias", sensors[0], 0.003),
    )


def isolation(setup, cal, sensors, runs: int, seed: int) -> dict:
    """First-alarm channel shares for a bias of each sensor's fault-free RMS reading."""
    from fdcontrol.systems.simulation import simulate, time_rms

    d = setup.disturbance()(seed)
    rms = time_rms(simulate(setup.plant, setup.controller, d, None, setup.dt).y)
    cases = [FaultCase("bias", j, float(rms[j])) for j in sensors]
    found = performance(setup, cal, cases, runs, seed + 1)
    matrix = np.array([np.array(f.first_channel) / f.runs for f in found])
    return {
        "sensors": list(sensors),
        "bias": [c.size for c in cases],
        "matrix": matrix.tolist(),
        "missed_probability": [f.missed_probability for f in found],
    }


def evaluate(
    setup: Setup,
    out_dir,
    *,
    false_alarm_rate: float,
    min_fault: float,
    short: bool,
    seed: int = 0,
    progress=None,
) -> dict:
    """Calibrate, evaluate and write ``evaluation.json``, the figures and the controller file
    with the calibrated CUSUM (``controller_evaluated.json``) into ``out_dir``."""
    import dataclasses
    import json
    import time
    from pathlib import Path

    from fdcontrol.controller_file import save_controller
    from fdcontrol_railway.studies import evaluation_figures as figs

    progress = logger.info if progress is None else progress
    started, out, p = time.perf_counter(), Path(out_dir), plan(short)
    out.mkdir(parents=True, exist_ok=True)
    cal = calibrate_setup(setup, p, false_alarm_rate, min_fault, seed)
    progress(_calibration_line(cal))
    base = seed + 1_000_000
    found = performance(setup, cal, p.cases, p.runs, base, progress)
    ref = p.reference
    fault_free = list(
        residual_runs(
            setup.plant,
            setup.controller,
            setup.dt,
            setup.disturbance(),
            range(base + 500_000, base + 500_000 + p.curve_runs),
            warmup_samples=round(setup.warmup / setup.dt),
            workers=setup.workers,
        )
    )
    faulty = faulty_residuals(setup, ref, range(base + 600_000, base + 600_000 + p.curve_runs))
    curve = operating_curve(setup, cal, ref, fault_free, faulty, CURVE_FACTORS)
    result: dict[str, Any] = {
        "dt": setup.dt,
        "duration": setup.duration,
        "warmup": setup.warmup,
        "onset": setup.onset,
        "seed": seed,
        "min_fault": min_fault,
        "calibration": calibration_dict(cal),
        "detections": [d.as_dict() for d in found],
        "operating_curve": {"fault": dataclasses.asdict(ref), "rows": curve},
        "isolation": isolation(setup, cal, (0, 1, 2, 3), p.runs, base + 700_000),
    }
    if p.mismatch_runs:
        result["mismatch"] = mismatch_study(setup, p, false_alarm_rate, min_fault, base + 800_000)
    files = {
        "delay_vs_size": figs.delay_vs_size(
            out / "eval_delay_vs_size.png",
            [d for d in result["detections"] if d["size"] > 0],
            {m: UNITS[m] for m in {c.model for c in p.cases} if m in UNITS},
        ),
        "operating_curve": figs.operating_curve(
            out / "eval_operating_curve.png",
            curve,
            false_alarm_rate,
            f"{ref.model} {ref.size:g} m on sensor {ref.sensor}",
        ),
        "isolation": figs.isolation_matrix(
            out / "eval_isolation.png",
            np.array(result["isolation"]["matrix"]),
            [f"sensor {j}" for j in (0, 1, 2, 3)],
            [f"r{i + 1}" for i in range(len(cal.h))],
        ),
        "controller": save_controller(
            out / "controller_evaluated.json",
            setup.controller,
            discrete_dt=_discrete_dt(setup),
            cusum=cal.cusum_settings(),
        ),
    }
    files["evaluation"] = out / "evaluation.json"
    result["files"] = {k: str(v) for k, v in files.items()}
    result["seconds"] = time.perf_counter() - started
    files["evaluation"].write_text(json.dumps(result, indent=2, default=_plain))
    return result


def calibration_dict(cal: ThresholdCalibration) -> dict:
    """The calibration's settings and validation as plain JSON values."""
    est = lambda e: {  # noqa: E731
        "count": e.count,
        "hours": e.exposure_hours,
        "rate": e.rate,
        "low": e.low,
        "high": e.high,
        "dispersion": e.dispersion,
        "largest_run_count": e.largest,
    }
    return {
        "false_alarm_rate": cal.false_alarm_rate,
        "k": cal.k.tolist(),
        "h": cal.h.tolist(),
        "mu0": cal.mu0.tolist(),
        "sigma": cal.sigma.tolist(),
        "runs": cal.runs,
        "validated": [est(e) for e in cal.validated],
        "within_target": [bool(v) for v in cal.within_target()],
        "siegmund_h": cal.siegmund_h.tolist(),
        "siegmund_validated": [est(e) for e in cal.siegmund_validated],
        "seconds": cal.seconds,
        "samples_per_second": cal.samples_per_second,
    }


def _calibration_line(cal: ThresholdCalibration) -> str:
    v = ", ".join(f"{e.rate:.3g} [{e.low:.3g}, {e.high:.3g}]" for e in cal.validated)
    s = ", ".join(f"{e.rate:.3g}" for e in cal.siegmund_validated)
    return (
        f"    calibrated h = {np.round(cal.h, 3).tolist()} (k = {np.round(cal.k, 3).tolist()})"
        f" for {cal.false_alarm_rate:g} /h/channel; validated {v} /h; Siegmund's h "
        f"{np.round(cal.siegmund_h, 3).tolist()} gives {s} /h; {sum(cal.runs.values())} "
        f"runs in {cal.seconds:.1f} s ({cal.samples_per_second:.3g} samples/s)"
    )


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _discrete_dt(setup: Setup) -> float | None:
    """The sample time of the discrete form to save beside a continuous controller; ``None``
    for a discrete controller (saved as its own discrete form)."""
    return None if isinstance(setup.controller, DiscreteController) else setup.dt


def setup_from_file(controller_path, dt: float = 1e-3, plant=None) -> Setup:
    """``plant`` (default the literal railway plant of Section IV) with the controller of the
    file ``controller_path``: its continuous form, run at ``dt``; or, for a design made in
    discrete time (no continuous form), its discrete form, which runs at its own sample time
    only (``dt`` must be that).

    Raises
    ------
    ShapeError
        The controller does not fit ``plant`` (its ``ny``, ``nu``, ``nr`` against the plant's
        sensors, actuators and faults; for the railway plant the message says so).
    ParameterError
        No form that runs at ``dt``.
    """
    from fdcontrol.controller_file import DISCRETE_DESIGN, load_controller
    from fdcontrol_railway.vehicle import paper_plant

    railway = plant is None
    plant = paper_plant() if railway else plant
    file = load_controller(controller_path)
    _check_fits(file, controller_path, plant, railway)
    if file.continuous is not None:
        return Setup(plant, file.continuous, dt=dt)
    form = file.discrete
    if form is None or form.method != DISCRETE_DESIGN:
        raise ParameterError(f"`controller` {controller_path} has no continuous matrices")
    if abs(dt - form.dt) > _core.DT_MATCH_RTOL * form.dt:
        raise ParameterError(
            f"`dt` = {dt!r} is invalid: {controller_path} was designed for dt = {form.dt!r} s"
        )
    return Setup(plant, DiscreteController(**form.matrices(), dt=form.dt), dt=form.dt)


def _check_fits(file, path, plant, railway: bool) -> None:
    """:class:`ShapeError` unless the file's controller has the plant's ``ny``, ``nu`` and
    ``nr = nf`` (before any simulation, instead of a shape error deep in a run)."""
    _, nu, ny, nr = file.dims
    if (ny, nu, nr) == (plant.ny, plant.nu, plant.nf):
        return
    names = (
        f"ny = {plant.ny} sensors {', '.join(plant.output_names)}; nu = {plant.nu} actuators "
        f"{', '.join(plant.input_names)}; nr = {plant.nf} residuals, one per fault "
        f"{', '.join(plant.fault_names)}"
    )
    whose = (
        "`fdcontrol evaluate` is the railway application's command: it evaluates a controller "
        "of the railway vehicle of Section IV"
        if railway
        else f"the plant {plant.name!r} has"
    )
    raise ShapeError(
        f"`--controller` {path} has ny = {ny} measurements, nu = {nu} controls and nr = {nr} "
        f"residuals, but {whose} ({names})"
        + (
            "; for another plant, calibrate and evaluate from Python "
            "(fdcontrol.detection.calibration, fdcontrol.detection.sensor_faults)"
            if railway
            else ""
        )
    )


@dataclass
class EvaluationSection:
    """``fdcontrol reproduce``'s short evaluation (``report.json`` key ``sensor_faults``)."""

    result: dict

    def as_dict(self) -> dict:
        """The evaluation's JSON content."""
        return self.result

    def markdown(self) -> list[str]:
        """The section of ``REPORT.md``."""
        r, c = self.result, self.result["calibration"]
        val = "; ".join(
            f"{e['rate']:.3g} [{e['low']:.3g}, {e['high']:.3g}]" for e in c["validated"]
        )
        sieg = "; ".join(f"{e['rate']:.3g}" for e in c["siegmund_validated"])
        lines = [
            "## Sensor faults: Monte-Carlo threshold and detection delay",
            "",
            f"Sampled-data loop at dt = {r['dt']:g} s, runs of {r['duration']:g} s (first "
            f"{r['warmup']:g} s not monitored), one track seed per run, faults from "
            f"{r['onset']:g} s (`fdcontrol evaluate`; docs/evaluation.md).",
            "",
            f"- CUSUM: k = {_fmt(c['k'])} σ (a {1e3 * r['min_fault']:g} mm shift), h = "
            f"{_fmt(c['h'])} σ for {c['false_alarm_rate']:g} alarms/h/channel from "
            f"{c['runs']['calibration']} fault-free runs; validated on "
            f"{c['runs']['validation']} other runs: {val} alarms/h (95 % interval).",
            f"- Siegmund's h for the same target ({_fmt(c['siegmund_h'])} σ, independent "
            f"samples assumed) gives {sieg} alarms/h on the same validation runs.",
            "",
            "| fault | sensor | size | P(miss) | median delay (s) | 95th pct (s) |",
            "|---|---|---|---|---|---|",
        ]
        for d in r["detections"]:
            lines.append(
                f"| {d['model']} | {d['sensor']} | {d['size']:g} | "
                f"{d['missed_probability']:.2f} | {_g(d['median_delay'])} | "
                f"{_g(d['p95_delay'])} |"
            )
        return [*lines, ""]


def _fmt(values) -> str:
    return ", ".join(f"{v:.3g}" for v in values)


def _g(value) -> str:
    return "-" if value is None else f"{value:.3g}"


def evaluation_step(out_dir, plant, controller, progress) -> EvaluationSection:
    """``fdcontrol reproduce``'s step: the short evaluation at 1 kHz (bias faults of 1, 3 and
    10 mm on both deflection sensors, 10 false alarms/h/channel)."""
    setup = Setup(plant, controller)
    result = evaluate(
        setup, out_dir, false_alarm_rate=10.0, min_fault=0.001, short=True, progress=progress
    )
    return EvaluationSection(result)
