"""``fdcontrol fleet simulate``: a synthetic fleet's logs for the fleet replay
(:mod:`fdcontrol.fleet`), written as its Parquet partitions, with the controller file that
ran and the truth table of the faults injected.

Each vehicle runs a duty cycle (dwell at a station, accelerate at 0.6 m/s² to its own
cruising speed, cruise, brake at 0.8 m/s²), carries its own load and meets the track of
:func:`~fdcontrol_railway.track.track_velocity_at` at its speed. The vehicle is the ECU's
physics (:func:`~fdcontrol_railway.ecu.ecu_vehicle`: the loaded vehicle behind its 10 Hz
actuators, the physical track velocities as inputs, since the speed varies in time); the
sensors add white noise (``NOISE``, std per sample) and the closed loop is the Rust one of
:mod:`fdcontrol.detection.sensor_faults`, run in chunks of ``CHUNK_SECONDS`` whose states
carry over, so the logs are what the vehicle's controller saw (``Ul``, ``Ur`` recorded too).
The ECU reads the load from the air-spring pressure: each vehicle's *measured* load is its
true load plus an error drawn uniformly within ± :data:`~fdcontrol_railway.ecu.LOAD_ACCURACY`
(fraction of tare, the ECU model's accuracy), constant over the log; the ``load`` column is
that measured load, and a controller scheduled on the load runs frozen at it (what the
runtime does on a constant ``load`` column). The chosen vehicles get one fault each (bias,
drift, gain or stuck-at on a deflection sensor, whose fault input ``f3``/``f4`` the residuals
estimate) at a random time, or exactly the faults given (:class:`InjectedFault`,
``FleetSpec.faults``, ``--fault``).

The controller is by default the deployable one with the detection that ships
(:func:`deployable_detection`: the schedule of :func:`fdcontrol_railway.deployable.
scheduled_controller` with the exact innovations filter folded into every breakpoint,
residuals ``r_f3, r_f4`` (fault estimates, m) and ``w_f3, w_f4`` (their whitened
innovations)). Its CUSUM, on all four channels, is calibrated by Monte Carlo
(:mod:`fdcontrol.detection.calibration`'s rules: quantile of run maxima, then bisection on
the alarm count, then independent validation runs) on fault-free runs drawn from the
fleet's own operating distribution (true load, load error, speed-profile window, sensor
noise): the false-alarm rate it is validated at is the rate the fleet should show outside its
faults. ``k`` is the reproduce step's rule (:func:`fdcontrol_railway.detection_range.
detectors`): half of a ``min_fault`` bias in σ on a fault estimate, half of the first-sample
jump of that bias on a whitened channel (``w_*``). ``truth.json`` lists each fault with the
detector's delay on every channel that estimates it, measured on independent short runs of
that vehicle's load and speed (``max_delay``: the largest of them times 1.5, plus 0.5 s).
"""

from __future__ import annotations

import dataclasses
import json
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fdcontrol import _core
from fdcontrol._cpus import usable_cpus
from fdcontrol.detection import sensor_faults as sf
from fdcontrol.detection.calibration import (
    HOUR,
    count_alarms,
    run_maxima,
    run_rate,
    runs_needed,
    threshold_for_count,
)
from fdcontrol.errors import ParameterError
from fdcontrol.runtime import Cusum, DiscreteController
from fdcontrol.systems.plant import Plant
from fdcontrol.systems.simulation import runtime_loop
from fdcontrol.tuning.schedule import ScheduledController
from fdcontrol_railway import track
from fdcontrol_railway.ecu import ACTUATOR_TAU, LOAD_ACCURACY, ecu_vehicle
from fdcontrol_railway.vehicle import OUTPUT_NAMES, loaded_plant

#: Sensor noise, standard deviation per sample at 1 kHz: accelerations (m/s²), deflections (m).
NOISE = (0.02, 0.02, 1e-4, 1e-4)
#: Seconds simulated per call of the closed loop (its states carry over).
CHUNK_SECONDS = 600.0
#: The deflection sensors and the residual that estimates each one's fault (Df of eq. (3)).
FAULTY_SENSORS = {"Zl": "f3", "Zr": "f4"}
#: Fault models injected, with their sizes (m, m/s, gain − 1).
FAULTS = {"bias": 0.004, "drift": 0.0005, "gain": 0.6, "stuck": 0.0}


@dataclass(frozen=True)
class FleetSpec:
    """What to simulate; times in seconds, speeds in m/s, rates in alarms/h/channel."""

    vehicles: int = 8
    hours: float = 1.0
    faulty: int = 2
    seed: int = 0
    date: str = "2026-01-05"
    dt: float = 1e-3
    load_range: tuple[float, float] = (0.0, 0.4)
    load_accuracy: float = LOAD_ACCURACY
    speed_range: tuple[float, float] = (45.0, 60.0)
    false_alarm_rate: float = 10.0
    min_fault: float = 0.001
    calibration_runs: int = 400
    calibration_seconds: float = 60.0
    validation_runs: int = 200
    workers: int = field(default_factory=usable_cpus)
    #: ``(model, sensor)`` of each faulty vehicle in turn (a key of :data:`FAULTS`, one of
    #: :data:`FAULTY_SENSORS`); empty: the models and sensors in turn.
    fault_cases: tuple[tuple[str, str], ...] = ()
    #: The faults to inject, each on its own vehicle (then ``faulty`` is their number and
    #: ``fault_cases`` is empty); empty: ``faulty`` vehicles drawn at random.
    faults: tuple[InjectedFault, ...] = ()


#: The fields of a fault written as text (:func:`parse_fault`), the optional ones last.
FAULT_FIELDS = ("VEHICLE", "SENSOR", "MODEL", "SIZE", "ONSET")


@dataclass(frozen=True)
class InjectedFault:
    """One fault to inject: on vehicle ``vehicle`` (its index, ``vNN``), sensor ``sensor`` (one
    of :data:`FAULTY_SENSORS`), model ``model`` (a key of :data:`FAULTS`) of size ``size``
    (bias m, drift m/s, a negative one downwards; gain: the gain − 1; stuck: none; ``None``:
    :data:`FAULTS`'), from ``onset`` seconds after the vehicle's first logged sample
    (``None``: drawn in 30–70 % of the log, as for a random fault)."""

    vehicle: int
    sensor: str
    model: str
    size: float | None = None
    onset: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.vehicle, int) or self.vehicle < 0:
            raise ParameterError(f"fault {self}: VEHICLE {self.vehicle!r} must be an index >= 0")
        if self.sensor not in FAULTY_SENSORS:
            raise ParameterError(
                f"fault {self}: SENSOR {self.sensor!r} is not one of {', '.join(FAULTY_SENSORS)}"
            )
        if self.model not in FAULTS:
            raise ParameterError(
                f"fault {self}: MODEL {self.model!r} is not one of {', '.join(FAULTS)}"
            )
        size = self.size
        if size is not None:
            if not math.isfinite(size):
                raise ParameterError(f"fault {self}: SIZE {size!r} is not a finite number")
            if self.model == "stuck" and size != 0.0:
                raise ParameterError(
                    f"fault {self}: SIZE {size!r} for a stuck sensor (it has none: leave it out)"
                )
            if self.model in ("bias", "drift") and size == 0.0:
                raise ParameterError(f"fault {self}: SIZE 0 of a {self.model} is no fault")
            if self.model == "gain" and not (size >= -1.0 and size != 0.0):
                raise ParameterError(
                    f"fault {self}: SIZE {size!r} is the gain − 1 of a gain error: need it "
                    ">= -1 and not 0 (no fault)"
                )
        if self.onset is not None and not (math.isfinite(self.onset) and self.onset >= 0.0):
            raise ParameterError(
                f"fault {self}: ONSET {self.onset!r} must be a time >= 0 s after the log's start"
            )

    @property
    def name(self) -> str:
        """The vehicle's name in the logs (``vNN``)."""
        return f"v{self.vehicle:02d}" if isinstance(self.vehicle, int) else repr(self.vehicle)

    def __str__(self) -> str:
        fields = [self.name, str(self.sensor), str(self.model)]
        if self.size is not None or self.onset is not None:
            fields.append("" if self.size is None else f"{self.size:g}")
        if self.onset is not None:
            fields.append(f"{self.onset:g}")
        return ":".join(fields)


def parse_fault(text: str) -> InjectedFault:
    """The fault of ``VEHICLE:SENSOR:MODEL[:SIZE[:ONSET]]`` (``v03:Zl:bias:0.004:1200``:
    vehicle ``v03`` (or ``3``), a 4 mm bias on ``Zl`` from 1200 s after its log's start); an
    empty SIZE is the model's default (``v03:Zr:drift::900``).

    Raises
    ------
    ParameterError
        Naming the text and the field that is wrong.
    """
    parts = text.split(":")
    if not 3 <= len(parts) <= len(FAULT_FIELDS):
        raise ParameterError(
            f"fault {text!r}: need {':'.join(FAULT_FIELDS[:3])}[:SIZE[:ONSET]], got "
            f"{len(parts)} field{'s' if len(parts) != 1 else ''}"
        )
    vehicle = parts[0].strip()
    digits = vehicle[1:] if vehicle[:1] == "v" else vehicle
    if not (digits.isascii() and digits.isdigit()):
        raise ParameterError(
            f"fault {text!r}: VEHICLE {vehicle!r} is not a vehicle (vNN, or its number NN)"
        )

    def number(field: str, value: str) -> float | None:
        if value.strip() == "":
            return None
        try:
            x = float(value)
        except ValueError:
            raise ParameterError(f"fault {text!r}: {field} {value!r} is not a number") from None
        if not math.isfinite(x):
            raise ParameterError(f"fault {text!r}: {field} {value!r} is not a finite number")
        return x

    size = number("SIZE", parts[3]) if len(parts) > 3 else None
    onset = number("ONSET", parts[4]) if len(parts) > 4 else None
    return InjectedFault(int(digits), parts[1].strip(), parts[2].strip(), size, onset)


def speed_profile(n: int, dt: float, cruise: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` samples of a duty cycle at ``cruise`` m/s, from a random point of the cycle (the
    cycle is built every 0.1 s and interpolated at ``dt``)."""
    step, knots, total = 0.1, [0.0], 0.0
    speeds = [0.0]
    while total < n * dt + 1200.0:
        for seconds, v_end in (
            (rng.uniform(30, 90), 0.0),
            (cruise / 0.6, cruise),
            (rng.uniform(120, 600), cruise),
            (cruise / 0.8, 0.0),
        ):
            total += seconds
            knots.append(total)
            speeds.append(v_end)
    grid = np.arange(0.0, total, step)
    coarse = np.interp(grid, knots, speeds)
    start = rng.uniform(0.0, total - n * dt - step)
    return np.maximum(np.interp(start + np.arange(n) * dt, grid, coarse), 0.0)


def with_noise_inputs(p: Plant) -> Plant:
    """``p`` with the sensor noise as one more disturbance per measurement, entering ``y``
    with gain 1 (in the sensor's unit)."""
    ny = p.C.shape[0]
    return p.replace(
        Bd=np.hstack([p.Bd, np.zeros((p.A.shape[0], ny))]),
        Dd=np.hstack([p.Dd, np.eye(ny)]),
        Dzd=np.hstack([p.Dzd, np.zeros((p.Cz.shape[0], ny))]),
        disturbance_names=(*p.disturbance_names, *(f"noise {n}" for n in OUTPUT_NAMES)),
        disturbance_units=(*p.disturbance_units, *p.output_units),
    )


def noisy_plant(load: float) -> Plant:
    """The paper's loaded vehicle (no actuator lag) with the sensor noise inputs."""
    return with_noise_inputs(loaded_plant(load))


def fleet_vehicle(load: float) -> Plant:
    """The fleet's vehicle at ``load``: the ECU physics (:func:`~fdcontrol_railway.ecu.
    ecu_vehicle`, physical track inputs) with the sensor noise inputs (``disturbance``'s six
    columns: track front, rear, then the four noises)."""
    return with_noise_inputs(ecu_vehicle(load))


def disturbance(speed: np.ndarray, dt: float, rng: np.random.Generator) -> np.ndarray:
    """Track velocities at ``speed`` and the sensor noise: ``(N, 6)``."""
    d = track.track_velocity_at(speed, dt, seed=rng)
    noise = rng.standard_normal((speed.size, len(NOISE))) * np.array(NOISE)
    return np.hstack([d, noise])


@dataclass(frozen=True)
class FleetController:
    """What the vehicles run: a discrete controller, or a schedule of them on the measured
    load (``signal`` ``"load"``), with the names and units of its residuals and a line
    saying what it is."""

    controller: DiscreteController | ScheduledController
    residuals: tuple[tuple[str, str], ...]
    description: str

    @property
    def dt(self) -> float:
        """The sample time (s)."""
        dt = self.controller.dt
        if dt is None:
            raise ParameterError(f"{self.description} is continuous; the fleet runs at a dt")
        return float(dt)

    def at(self, measured_load: float) -> DiscreteController:
        """The controller a vehicle runs when its ECU measures ``measured_load``."""
        k = self.controller
        if isinstance(k, ScheduledController):
            frozen = k.at(measured_load)
            assert isinstance(frozen, DiscreteController)  # a schedule of discrete ones
            return frozen
        return k


def deployable_detection() -> FleetController:
    """The deployable schedule with its whitened residual folded in
    (:func:`fdcontrol_railway.detection_range.detection_controller` on
    :func:`~fdcontrol_railway.ecu.ecu_plant`): residuals ``r_f3, r_f4`` (m), ``w_f3, w_f4``
    (1), as ``fdcontrol reproduce``'s ``controller.json`` names them."""
    from fdcontrol_railway import detection_range as dr
    from fdcontrol_railway.deployable import scheduled_controller
    from fdcontrol_railway.ecu import ecu_plant

    monitored, _ = dr.detection_controller(scheduled_controller(), ecu_plant)
    plant = ecu_plant()
    faults = list(zip(plant.fault_names, plant.fault_units, strict=True))
    residuals = tuple((f"r_{f}", u) for f, u in faults) + tuple((f"w_{f}", "1") for f, _ in faults)
    return FleetController(
        monitored,
        residuals,
        "the deployable controller (specs/railway.toml, scheduled on the measured load) with "
        "the exact innovations filter of its loop at "
        f"{dr.WHITENING_POINT} folded into every breakpoint",
    )


def file_controller(path) -> FleetController:
    """The controller of the file ``path``: its discrete form, or its schedule (which must be
    on the ``load`` column), with the file's residual names.

    Raises
    ------
    ParameterError
        The file has neither a discrete form nor a schedule, or a schedule on another signal.
    """
    from fdcontrol.controller_file import load_controller
    from fdcontrol_railway.detection_range import as_controller

    file = load_controller(path)
    if file.schedule is None and file.discrete is None:
        raise ParameterError(
            f"`controller_file` = {str(path)!r} holds no discrete form (a continuous-only "
            "controller); the fleet is simulated with a discrete controller or a schedule of "
            "them"
        )
    if file.schedule is not None and file.schedule.signal != "load":
        raise ParameterError(
            f"`controller_file` = {str(path)!r} is scheduled on {file.schedule.signal!r}: the "
            "fleet's logs carry the measured load as `load`, the only signal it schedules on"
        )
    residuals = tuple((r.name, r.unit) for r in file.signals.r)
    return FleetController(as_controller(path), residuals, f"the controller file {path}")


def fault_channels(residuals, fault: str) -> list[int]:
    """Indices of the residuals that estimate the fault input ``fault`` (``"f3"``): the one
    named ``fault`` and those named ``*_fault`` (``r_f3``, ``w_f3``)."""
    return [i for i, (n, _) in enumerate(residuals) if n == fault or n.endswith(f"_{fault}")]


def fault_sensors(plant: Plant) -> dict[str, str]:
    """The sensor each fault input of ``plant`` is a fault of: the output whose ``Df`` row is
    the input's only non-zero entry, when ``Bf`` does not move the states with it (the
    fleet report names a fault's sensor by it)."""
    out = {}
    for j, name in enumerate(plant.fault_names):
        rows = np.flatnonzero(plant.Df[:, j])
        if rows.size == 1 and not np.any(plant.Bf[:, j]):
            out[name] = plant.output_names[int(rows[0])]
    return out


def shipped_channel(residuals, fault: str) -> int:
    """The residual a fault is reported on: its whitened one (``w_*``) if there, else the
    first that estimates it."""
    channels = fault_channels(residuals, fault)
    white = [i for i in channels if residuals[i][0].startswith("w_")]
    return (white or channels)[0]


def _conditions(spec: FleetSpec, rng: np.random.Generator) -> tuple[float, float, float]:
    """``(true load, measured load, cruising speed)`` drawn from the fleet's distribution."""
    load = float(rng.uniform(*spec.load_range))
    cruise = float(rng.uniform(*spec.speed_range))
    measured = load + float(rng.uniform(-spec.load_accuracy, spec.load_accuracy))
    return load, measured, cruise


def vehicle_conditions(spec: FleetSpec, vehicle: int) -> tuple[float, float, float]:
    """Vehicle ``vehicle``'s ``(true load, measured load, cruising speed)``."""
    return _conditions(spec, np.random.default_rng([spec.seed, 3, vehicle]))


def loop_radius(fc: FleetController, load: float, measured: float) -> float:
    """Spectral radius of the discrete loop of the vehicle at ``load`` and its controller at
    ``measured`` (:func:`fdcontrol_railway.ecu_check.check_point`: an independent
    discretisation of the same physics, the model's actuator lag)."""
    from fdcontrol_railway.ecu_check import check_point

    check = check_point(fc.controller, load, 50.0, ACTUATOR_TAU, measured - load, rms=False)
    return check.loop_radius


def _fault_free_residual(spec: FleetSpec, fc: FleetController, seed: int, seconds: float):
    """The residual of one fault-free run of ``seconds`` at conditions drawn for ``seed``."""
    rng = np.random.default_rng([spec.seed, 1, seed])
    load, measured, cruise = _conditions(spec, rng)
    n = round(seconds / spec.dt)
    d = disturbance(speed_profile(n, spec.dt, cruise, rng), spec.dt, rng)
    loop = runtime_loop(fleet_vehicle(load), fc.at(measured), spec.dt, "zoh")
    return loop.run(d, np.zeros((n, 2)))[5]


def cusum_drift(spec: FleetSpec, fc: FleetController, sigma: np.ndarray) -> np.ndarray:
    """``k`` (σ) of every residual (module docstring): ``min_fault / (2 σ)`` on a fault
    estimate; on a whitened channel ``w_*``, half the first-sample jump of a ``min_fault``
    bias of its fault in σ, from the loop model at
    :data:`~fdcontrol_railway.detection_range.WHITENING_POINT` (the reproduce step's
    :func:`~fdcontrol_railway.detection_range.detectors`)."""
    from fdcontrol.detection.whitening import residual_loop
    from fdcontrol_railway.detection_range import WHITENING_POINT
    from fdcontrol_railway.ecu import ecu_plant

    point = WHITENING_POINT
    plant = ecu_plant(point.load, point.speed)
    loop = residual_loop(plant, fc.at(point.load))
    k = np.empty(len(fc.residuals))
    for i, (name, _unit) in enumerate(fc.residuals):
        if name.startswith("w_"):
            j = list(plant.fault_names).index(name[2:])
            k[i] = abs(loop.d_f[i, j]) * spec.min_fault / (2 * sigma[i])
        else:
            k[i] = spec.min_fault / (2 * sigma[i])
    return k


def calibrate(spec: FleetSpec, fc: FleetController, *, warmup: float = 1.0) -> dict:
    """The CUSUM settings of the fleet's controller and their validation (see the module):
    runs of ``spec.calibration_seconds``, the first ``warmup`` seconds not monitored."""
    seconds = spec.calibration_seconds
    skip = round(warmup / spec.dt)
    monitored = seconds - warmup
    needed = max(runs_needed(spec.false_alarm_rate, monitored), spec.calibration_runs)
    seeds = iter(range(10**9))

    def runs(count: int) -> list[np.ndarray]:
        chosen = [next(seeds) for _ in range(count)]
        with ThreadPoolExecutor(spec.workers) as pool:
            return [
                r[skip:]
                for r in pool.map(lambda s: _fault_free_residual(spec, fc, s, seconds), chosen)
            ]

    standard = np.vstack(runs(20))
    mu0, sigma = standard.mean(axis=0), standard.std(axis=0, ddof=1)
    k = cusum_drift(spec, fc, sigma)
    residuals = runs(needed)
    maxima = np.array([run_maxima(r, k, mu0, sigma) for r in residuals])
    p = -math.expm1(-spec.false_alarm_rate * monitored / HOUR)
    h0 = np.maximum(np.quantile(maxima, 1.0 - p, axis=0), 1e-9)
    allowed = spec.false_alarm_rate * len(residuals) * monitored / HOUR
    h = threshold_for_count(residuals, k, h0, mu0, sigma, allowed)
    del residuals
    counts = np.array([count_alarms(r, k, h, mu0, sigma) for r in runs(spec.validation_runs)])
    validated = [run_rate(col, monitored / HOUR) for col in counts.T]
    return {
        "false_alarm_rate": spec.false_alarm_rate,
        "channels": [name for name, _ in fc.residuals],
        "k": k.tolist(),
        "h": h.tolist(),
        "mu0": mu0.tolist(),
        "sigma": sigma.tolist(),
        "runs": {"standardisation": 20, "calibration": needed, "validation": spec.validation_runs},
        "run_seconds": seconds,
        "warmup": warmup,
        "validated": [
            {"rate": e.rate, "low": e.low, "high": e.high, "count": e.count} for e in validated
        ],
        "conditions": {
            "load": list(spec.load_range),
            "load_accuracy": spec.load_accuracy,
            "cruise_speed": list(spec.speed_range),
        },
    }


def _fault(model: str, sensor: int, onset: float, size: float | None = None) -> sf.SensorFault:
    """The fault ``model`` of ``size`` (default :data:`FAULTS`') on output ``sensor``."""
    size = FAULTS[model] if size is None else size
    way = -1 if size < 0 else 1
    return {
        "bias": lambda: sf.bias(sensor, abs(size), onset, direction=way),
        "drift": lambda: sf.drift(sensor, abs(size), onset, direction=way),
        "gain": lambda: sf.gain_error(sensor, 1.0 + size, onset),
        "stuck": lambda: sf.stuck_at(sensor, onset),
    }[model]()


def detector_delay(
    spec: FleetSpec,
    fc: FleetController,
    cal: dict,
    load,
    measured,
    cruise,
    model,
    sensor,
    runs=10,
    size=None,
) -> dict[str, list[float]]:
    """Per residual that estimates the fault (of ``size``, default :data:`FAULTS`'), the
    delays (s) of its first alarm after the onset on ``runs`` independent 20 s runs (onset at
    5 s) of this vehicle's true and measured load at its cruising speed."""
    dt, onset = spec.dt, 5.0
    channels = fault_channels(fc.residuals, FAULTY_SENSORS[OUTPUT_NAMES[sensor]])
    delays: dict[str, list[float]] = {fc.residuals[c][0]: [] for c in channels}
    for i in range(runs):
        rng = np.random.default_rng([spec.seed, 2, sensor, i])
        n = round(20.0 / dt)
        d = disturbance(np.full(n, cruise), dt, rng)
        run = sf.simulate_sensor_faults(
            fleet_vehicle(load), fc.at(measured), d, dt, [_fault(model, sensor, onset, size)]
        )
        cusum = Cusum(k=cal["k"], h=cal["h"], mu0=cal["mu0"], sigma=cal["sigma"], reset=True)
        start = sf.first_sample(onset, dt)
        alarms = [a for a in cusum.run(run.sim.r).alarms if a.sample >= start]
        for c in channels:
            hits = [a.sample for a in alarms if a.channel == c]
            delays[fc.residuals[c][0]].append((hits[0] - start) * dt if hits else math.inf)
    return delays


def max_delay(delays: list[float]) -> float:
    """The window a finding of the fault must start in (s): 1.5 times the largest measured
    delay plus 0.5 s; 60 s if a run missed it."""
    finite = [d for d in delays if math.isfinite(d)]
    return (1.5 * max(finite) + 0.5) if finite and len(finite) == len(delays) else 60.0


def _continued(fault: sf.SensorFault, onset: int, at: int, frozen, dt: float):
    """The faults that continue ``fault`` (on from sample ``onset`` of the whole run) in a
    chunk starting at sample ``at`` (``frozen``: the reported values before the onset)."""
    j = fault.sensor
    if onset > at or (onset == at and fault.kind != "stuck"):
        return [dataclass_replace(fault, onset=(onset - at) * dt)]
    if fault.kind == "bias" or fault.kind == "gain":
        return [dataclass_replace(fault, onset=0.0)]
    if fault.kind == "drift":
        offset = fault.value * (at - onset) * dt
        return [
            sf.bias(j, abs(offset), 0.0, direction=1 if offset >= 0 else -1),
            sf.drift(j, fault.value, 0.0),
        ]
    value = float(frozen[j])
    return [
        sf.gain_error(j, 0.0, 0.0),
        sf.bias(j, abs(value), 0.0, direction=1 if value >= 0 else -1),
    ]


def dataclass_replace(fault, **changes):
    import dataclasses

    return dataclasses.replace(fault, **changes)


def simulate_vehicle(
    spec: FleetSpec, fc: FleetController, vehicle: int, fault, folder: Path
) -> dict:
    """Simulates one vehicle and writes its partition; returns its conditions."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rng = np.random.default_rng([spec.seed, 3, vehicle])
    load, measured, cruise = _conditions(spec, rng)
    dt, n = spec.dt, round(spec.hours * HOUR / spec.dt)
    start = round((6 * 3600 + 60 * vehicle) / dt)
    loop = runtime_loop(fleet_vehicle(load), fc.at(measured), dt, "zoh")
    speed = speed_profile(n, dt, cruise, rng)
    chunk = round(CHUNK_SECONDS / dt)
    onset = None if fault is None else sf.first_sample(fault.onset, dt)
    frozen = None
    folder.mkdir(parents=True, exist_ok=True)
    for index, at in enumerate(range(0, n, chunk)):
        m = min(chunk, n - at)
        d = disturbance(speed[at : at + m], dt, rng)
        faults = (
            []
            if fault is None or onset is None or onset >= at + m
            else _continued(fault, onset, at, frozen, dt)
        )
        specs = [sf.runtime_spec(f, i, OUTPUT_NAMES, m, dt) for i, f in enumerate(faults)]
        _x, _xh, _z, y, u, _r, _reading = _core.run_with_sensor_faults(
            loop, d, np.zeros((m, 2)), specs
        )
        if onset is not None and at <= onset - 1 < at + m:
            frozen = y[onset - 1 - at].copy()
        t = (start + at + np.arange(m)) * dt
        columns = {"t": t, **{name: y[:, i] for i, name in enumerate(OUTPUT_NAMES)}}
        columns.update({"Ul": u[:, 0], "Ur": u[:, 1], "load": np.full(m, measured)})
        pq.write_table(
            pa.table(columns), folder / f"part-{index:03d}.parquet", row_group_size=100_000
        )
    return {"load": load, "measured_load": measured, "cruise_speed": cruise, "start": start * dt}


def _check_spec(spec: FleetSpec) -> None:
    if not (1 <= spec.vehicles <= 10_000 and 0 <= spec.faulty <= spec.vehicles):
        raise ParameterError(
            f"need 1 <= vehicles <= 10000 and 0 <= faulty <= vehicles, got {spec.vehicles} "
            f"vehicles with {spec.faulty} faulty"
        )
    if not (math.isfinite(spec.hours) and spec.hours * HOUR >= 60.0 and spec.hours <= 24.0):
        raise ParameterError(f"`hours` = {spec.hours!r}: need 1 minute to 24 hours")
    if not (math.isfinite(spec.calibration_seconds) and spec.calibration_seconds >= 2.0):
        raise ParameterError(
            f"`calibration_seconds` = {spec.calibration_seconds!r}: need at least 2 s"
        )
    if not (math.isfinite(spec.load_accuracy) and 0.0 <= spec.load_accuracy < 1.0):
        raise ParameterError(f"`load_accuracy` = {spec.load_accuracy!r}: need 0 <= it < 1")
    for case in spec.fault_cases:
        if len(case) != 2 or case[0] not in FAULTS or case[1] not in FAULTY_SENSORS:
            raise ParameterError(
                f"`fault_cases` entry {case!r}: need (model, sensor) with a model of "
                f"{list(FAULTS)} and a sensor of {list(FAULTY_SENSORS)}"
            )
    if spec.faults and spec.fault_cases:
        raise ParameterError("give `faults` or `fault_cases`, not both")
    if spec.faults and spec.faulty != len(spec.faults):
        raise ParameterError(
            f"`faulty` = {spec.faulty} with {len(spec.faults)} faults given: the faulty "
            "vehicles are the faults' (leave `faulty` (--faulty) out, or give it their number)"
        )
    seen: dict[int, InjectedFault] = {}
    for fault in spec.faults:
        if not isinstance(fault, InjectedFault):
            raise ParameterError(f"`faults` entry {fault!r}: need an InjectedFault")
        if fault.vehicle >= spec.vehicles:
            raise ParameterError(
                f"fault {fault}: VEHICLE {fault.name} is not in the fleet of {spec.vehicles} "
                f"vehicles (v00–v{spec.vehicles - 1:02d})"
            )
        if fault.vehicle in seen:
            raise ParameterError(
                f"fault {fault}: vehicle {fault.name} has a fault already ({seen[fault.vehicle]});"
                " one fault per vehicle"
            )
        seen[fault.vehicle] = fault
        if fault.onset is not None and not fault.onset < spec.hours * HOUR:
            raise ParameterError(
                f"fault {fault}: ONSET {fault.onset:g} s is not within the log's "
                f"{spec.hours * HOUR:g} s"
            )


def _check_loops(spec: FleetSpec, fc: FleetController) -> None:
    """Refuses a controller whose loop is unstable on a vehicle of the fleet, or at a corner
    of the calibration's distribution (true load at either end, the load error at either
    bound)."""
    cases = [(f"vehicle v{v:02d}", *vehicle_conditions(spec, v)[:2]) for v in range(spec.vehicles)]
    a = spec.load_accuracy
    cases += [
        ("the calibration's range", load, load + e) for load in spec.load_range for e in (-a, a)
    ]
    for where, load, measured in cases:
        radius = loop_radius(fc, load, measured)
        if not radius < 1.0:
            raise ParameterError(
                f"{fc.description}: the closed loop with the vehicle at load {load:+.3f}, "
                f"measured {measured:+.3f} ({where}) is unstable (spectral radius "
                f"{radius:.6f} per sample, actuator lag {1e3 * ACTUATOR_TAU:.1f} ms)"
            )


def simulate_fleet(spec: FleetSpec, out, *, controller_file=None, progress=print) -> dict:
    """Writes the fleet of ``spec`` into ``out``: ``vehicle=vNN/date=D/part-*.parquet``,
    ``controller.json`` (the deployable detection controller, or ``controller_file``'s
    controller, with the fleet's CUSUM) and ``truth.json``. Returns the paths.

    Raises
    ------
    ParameterError
        A bad spec; a controller file without a discrete form or scheduled on another signal
        than the load, or at another sample time than ``spec.dt``; a residual set without one
        for each deflection-sensor fault; a loop unstable on a vehicle of the fleet.
    """
    from fdcontrol.controller_file import save_controller
    from fdcontrol_railway.vehicle import INPUT_NAMES, INPUT_UNITS, OUTPUT_UNITS

    _check_spec(spec)
    if controller_file is None:
        progress("designing the deployable controller (specs/railway.toml) and its whitening")
        fc = deployable_detection()
    else:
        fc = file_controller(controller_file)
    if abs(fc.dt - spec.dt) > 1e-9 * spec.dt:
        raise ParameterError(
            f"{fc.description} samples every {fc.dt!r} s; the fleet's logs are at {spec.dt!r} s"
        )
    for fault in FAULTY_SENSORS.values():
        if not fault_channels(fc.residuals, fault):
            raise ParameterError(
                f"{fc.description} has no residual for the fault {fault} (residuals "
                f"{[n for n, _ in fc.residuals]}; need one named {fault} or *_{fault})"
            )
    _check_loops(spec, fc)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    progress("calibrating the CUSUM on the fleet's operating distribution")
    cal = calibrate(spec, fc)
    rates = ", ".join(
        f"{n} {v['rate']:.3g} [{v['low']:.3g}, {v['high']:.3g}]"
        for n, v in zip(cal["channels"], cal["validated"], strict=True)
    )
    progress(f"  h = {np.round(cal['h'], 3).tolist()}, validated {rates} alarms/h")
    settings = [
        {"mu0": m, "sigma": s, "k": k, "h": h, "reset": True, "head_start": 0.0}
        for m, s, k, h in zip(cal["mu0"], cal["sigma"], cal["k"], cal["h"], strict=True)
    ]
    signals = {
        "y": list(zip(OUTPUT_NAMES, OUTPUT_UNITS, strict=True)),
        "u": list(zip(INPUT_NAMES, INPUT_UNITS, strict=True)),
        "r": list(fc.residuals),
    }
    path = save_controller(
        out / "controller.json",
        fc.controller,
        signals=signals,
        cusum=settings,
        provenance={
            "calibration": cal,
            "fault_sensors": fault_sensors(fleet_vehicle(0.0)),
            "controller": fc.description,
            "vehicle": "fdcontrol_railway.fleet_sim.fleet_vehicle (ecu_vehicle: actuator lag "
            f"{1e3 * ACTUATOR_TAU:.2f} ms, physical track, sensor noise std {list(NOISE)})",
            "made_by": "fdcontrol fleet simulate",
        },
    )
    rng = np.random.default_rng([spec.seed, 4])
    models, sensors = list(FAULTS), list(FAULTY_SENSORS)
    # Vehicle -> (fault model, index of the faulty output, onset in seconds of its log, size).
    faults: dict[int, tuple[str, int, float, float]] = {}
    vehicles: list[dict] = []
    truth: list[dict] = []
    if spec.faults:
        for given in sorted(spec.faults, key=lambda f: f.vehicle):
            onset = (
                float(rng.uniform(0.3, 0.7) * spec.hours * HOUR)
                if given.onset is None
                else float(given.onset)
            )
            size = FAULTS[given.model] if given.size is None else float(given.size)
            faults[given.vehicle] = (given.model, OUTPUT_NAMES.index(given.sensor), onset, size)
    else:
        faulty = sorted(rng.choice(spec.vehicles, size=spec.faulty, replace=False).tolist())
        for i, v in enumerate(faulty):
            model, sensor_name = (
                spec.fault_cases[i % len(spec.fault_cases)]
                if spec.fault_cases
                else (models[i % len(models)], sensors[i % len(sensors)])
            )
            onset = float(rng.uniform(0.3, 0.7) * spec.hours * HOUR)
            faults[v] = (model, OUTPUT_NAMES.index(sensor_name), onset, FAULTS[model])
    logs = out

    def one(v: int) -> dict:
        case = faults.get(v)
        fault = None if case is None else _fault(*case)
        folder = logs / f"vehicle=v{v:02d}" / f"date={spec.date}"
        return simulate_vehicle(spec, fc, v, fault, folder)

    with ThreadPoolExecutor(min(spec.workers, spec.vehicles)) as pool:
        for v, info in enumerate(pool.map(one, range(spec.vehicles))):
            vehicles.append({"vehicle": f"v{v:02d}", **info})
            progress(
                f"  vehicle v{v:02d}: load {info['load']:+.3f} (measured "
                f"{info['measured_load']:+.3f}), cruise {info['cruise_speed']:.1f} m/s"
            )
    for v, (model, sensor, onset, size) in faults.items():
        info = vehicles[v]
        delays = detector_delay(
            spec,
            fc,
            cal,
            info["load"],
            info["measured_load"],
            info["cruise_speed"],
            model,
            sensor,
            size=size,
        )
        fault_name = FAULTY_SENSORS[OUTPUT_NAMES[sensor]]
        shipped = fc.residuals[shipped_channel(fc.residuals, fault_name)][0]
        truth.append(
            {
                "vehicle": f"v{v:02d}",
                "date": spec.date,
                "sensor": OUTPUT_NAMES[sensor],
                "fault": fault_name,
                "residual": shipped,
                "model": model,
                "size": size,
                "onset": info["start"] + sf.first_sample(onset, spec.dt) * spec.dt,
                "delays": delays[shipped],
                "max_delay": max_delay(delays[shipped]),
                "channels": {
                    name: {"delays": d, "max_delay": max_delay(d)} for name, d in delays.items()
                },
            }
        )
    written = {**spec.__dict__, "faults": [dataclasses.asdict(f) for f in spec.faults]}
    doc = {"faults": truth, "vehicles": vehicles, "spec": written}
    (out / "truth.json").write_text(json.dumps(doc, indent=2, default=list))
    return {"logs": logs, "controller": path, "truth": out / "truth.json"}
