"""``fdcontrol fleet simulate``: a synthetic fleet's logs for the fleet replay
(:mod:`fdcontrol.fleet`), written as its Parquet partitions, with the controller file that
ran and the truth table of the faults injected.

Each vehicle runs a duty cycle (dwell at a station, accelerate at 0.6 m/s² to its own
cruising speed, cruise, brake at 0.8 m/s²), carries its own load (:func:`loaded_plant`) and
meets the track of :func:`~fdcontrol_railway.track.track_velocity_at` at its speed; the
sensors add white noise (``NOISE``, std per sample) and the closed loop is the Rust one of
:mod:`fdcontrol.detection.sensor_faults`, run in chunks of ``CHUNK_SECONDS`` whose states
carry over, so the logs are what the vehicle's controller saw (``Ul``, ``Ur`` recorded too).
The chosen vehicles get one fault each (bias, drift, gain or stuck-at on a deflection
sensor, whose fault input ``f3``/``f4`` the residuals estimate) at a random time.

The controller is the shipped design for 1 kHz (:func:`design_for_rate`) with its CUSUM
calibrated by Monte Carlo (:mod:`fdcontrol.detection.calibration`'s rules: quantile of run
maxima, then bisection on the alarm count, then independent validation runs) on fault-free
runs drawn from the fleet's own operating distribution (load, speed-profile window, sensor
noise): the false-alarm rate it is validated at is the rate the fleet should show outside
its faults. ``truth.json`` lists each fault with the detector's delay for it, measured on
independent short runs of that vehicle's load and speed (``max_delay``: the largest of
them times 1.5, plus 0.5 s).
"""

from __future__ import annotations

import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdcontrol import _core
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
from fdcontrol.runtime import Cusum
from fdcontrol.systems.simulation import runtime_loop
from fdcontrol_railway import track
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
    load_range: tuple[float, float] = (0.0, 0.2)
    speed_range: tuple[float, float] = (45.0, 60.0)
    false_alarm_rate: float = 10.0
    min_fault: float = 0.001
    calibration_runs: int = 400
    validation_runs: int = 200
    workers: int = os.cpu_count() or 1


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


def noisy_plant(load: float):
    """The loaded vehicle with the sensor noise as four more disturbances entering ``y``."""
    p = loaded_plant(load)
    ny = p.C.shape[0]
    return p.replace(
        Bd=np.hstack([p.Bd, np.zeros((p.A.shape[0], ny))]),
        Dd=np.hstack([p.Dd, np.eye(ny)]),
        Dzd=np.hstack([p.Dzd, np.zeros((p.Cz.shape[0], ny))]),
        disturbance_names=(*p.disturbance_names, *(f"noise {n}" for n in OUTPUT_NAMES)),
        disturbance_units=(*p.disturbance_units, *p.output_units),
    )


def disturbance(speed: np.ndarray, dt: float, rng: np.random.Generator) -> np.ndarray:
    """Track velocities at ``speed`` and the sensor noise: ``(N, 6)``."""
    d = track.track_velocity_at(speed, dt, seed=rng)
    noise = rng.standard_normal((speed.size, len(NOISE))) * np.array(NOISE)
    return np.hstack([d, noise])


def _conditions(spec: FleetSpec, rng: np.random.Generator) -> tuple[float, float]:
    return float(rng.uniform(*spec.load_range)), float(rng.uniform(*spec.speed_range))


def _fault_free_residual(spec: FleetSpec, controller, seed: int, seconds: float) -> np.ndarray:
    """The residual of one fault-free run of ``seconds`` at conditions drawn for ``seed``."""
    rng = np.random.default_rng([spec.seed, 1, seed])
    load, cruise = _conditions(spec, rng)
    n = round(seconds / spec.dt)
    d = disturbance(speed_profile(n, spec.dt, cruise, rng), spec.dt, rng)
    loop = runtime_loop(noisy_plant(load), controller, spec.dt, "zoh")
    return loop.run(d, np.zeros((n, 2)))[5]


def calibrate(spec: FleetSpec, controller, *, seconds: float = 60.0, warmup: float = 1.0) -> dict:
    """The CUSUM settings of the fleet's controller and their validation (see the module)."""
    skip = round(warmup / spec.dt)
    monitored = seconds - warmup
    needed = max(runs_needed(spec.false_alarm_rate, monitored), spec.calibration_runs)
    seeds = iter(range(10**9))

    def runs(count: int) -> list[np.ndarray]:
        chosen = [next(seeds) for _ in range(count)]
        with ThreadPoolExecutor(spec.workers) as pool:
            return [
                r[skip:]
                for r in pool.map(
                    lambda s: _fault_free_residual(spec, controller, s, seconds), chosen
                )
            ]

    standard = np.vstack(runs(20))
    mu0, sigma = standard.mean(axis=0), standard.std(axis=0, ddof=1)
    k = spec.min_fault / (2 * sigma)
    residuals = runs(needed)
    maxima = np.array([run_maxima(r, k, mu0, sigma) for r in residuals])
    p = -math.expm1(-spec.false_alarm_rate * monitored / HOUR)
    h0 = np.maximum(np.quantile(maxima, 1.0 - p, axis=0), 1e-9)
    allowed = spec.false_alarm_rate * len(residuals) * monitored / HOUR
    h = threshold_for_count(residuals, k, h0, mu0, sigma, allowed)
    counts = np.array([count_alarms(r, k, h, mu0, sigma) for r in runs(spec.validation_runs)])
    validated = [run_rate(col, monitored / HOUR) for col in counts.T]
    return {
        "false_alarm_rate": spec.false_alarm_rate,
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
        "conditions": {"load": list(spec.load_range), "cruise_speed": list(spec.speed_range)},
    }


def _fault(model: str, sensor: int, onset: float) -> sf.SensorFault:
    size = FAULTS[model]
    return {
        "bias": lambda: sf.bias(sensor, size, onset),
        "drift": lambda: sf.drift(sensor, size, onset),
        "gain": lambda: sf.gain_error(sensor, 1.0 + size, onset),
        "stuck": lambda: sf.stuck_at(sensor, onset),
    }[model]()


def detector_delay(spec, controller, cal: dict, load, cruise, model, sensor, runs=10) -> list:
    """Delays (s) of the first alarm of the fault's residual after its onset on ``runs``
    independent 20 s runs (onset at 5 s) of this vehicle's load and cruising speed."""
    dt, onset = spec.dt, 5.0
    channel = list(FAULTY_SENSORS).index(OUTPUT_NAMES[sensor])
    delays = []
    for i in range(runs):
        rng = np.random.default_rng([spec.seed, 2, sensor, i])
        n = round(20.0 / dt)
        d = disturbance(np.full(n, cruise), dt, rng)
        run = sf.simulate_sensor_faults(
            noisy_plant(load), controller, d, dt, [_fault(model, sensor, onset)]
        )
        cusum = Cusum(k=cal["k"], h=cal["h"], mu0=cal["mu0"], sigma=cal["sigma"], reset=True)
        start = sf.first_sample(onset, dt)
        hits = [
            a.sample
            for a in cusum.run(run.sim.r).alarms
            if a.channel == channel and a.sample >= start
        ]
        delays.append((hits[0] - start) * dt if hits else math.inf)
    return delays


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


def simulate_vehicle(spec: FleetSpec, controller, vehicle: int, fault, folder: Path) -> dict:
    """Simulates one vehicle and writes its partition; returns its conditions."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rng = np.random.default_rng([spec.seed, 3, vehicle])
    load, cruise = _conditions(spec, rng)
    dt, n = spec.dt, round(spec.hours * HOUR / spec.dt)
    start = round((6 * 3600 + 60 * vehicle) / dt)
    loop = runtime_loop(noisy_plant(load), controller, dt, "zoh")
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
        columns.update({"Ul": u[:, 0], "Ur": u[:, 1], "load": np.full(m, load)})
        pq.write_table(
            pa.table(columns), folder / f"part-{index:03d}.parquet", row_group_size=100_000
        )
    return {"load": load, "cruise_speed": cruise, "start": start * dt}


def simulate_fleet(spec: FleetSpec, out, *, controller_file=None, progress=print) -> dict:
    """Writes the fleet of ``spec`` into ``out``: ``vehicle=vNN/date=D/part-*.parquet``,
    ``controller.json`` (the design, or ``controller_file``'s controller, with the fleet's
    CUSUM) and ``truth.json``. Returns the paths."""
    from fdcontrol.controller_file import load_controller, save_controller
    from fdcontrol.runtime import DiscreteController
    from fdcontrol_railway.rate_design import design_for_rate
    from fdcontrol_railway.vehicle import INPUT_NAMES, INPUT_UNITS, OUTPUT_UNITS, paper_plant

    if not (1 <= spec.vehicles <= 10_000 and 0 <= spec.faulty <= spec.vehicles):
        raise ParameterError(
            f"need 1 <= vehicles <= 10000 and 0 <= faulty <= vehicles, got {spec.vehicles} "
            f"vehicles with {spec.faulty} faulty"
        )
    if not (math.isfinite(spec.hours) and spec.hours * HOUR >= 60.0 and spec.hours <= 24.0):
        raise ParameterError(f"`hours` = {spec.hours!r}: need 1 minute to 24 hours")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if controller_file is None:
        progress(f"designing the controller for dt = {spec.dt:g} s")
        controller = design_for_rate(paper_plant(), spec.dt).controller
    else:
        form = load_controller(controller_file).discrete
        if form is None:
            raise ParameterError(
                f"`controller_file` = {str(controller_file)!r} holds no discrete form (a "
                "continuous-only or scheduled controller); the fleet is simulated with a "
                "discrete controller"
            )
        controller = DiscreteController(**form.matrices(), dt=form.dt)
    progress("calibrating the CUSUM on the fleet's operating distribution")
    cal = calibrate(spec, controller)
    rates = ", ".join(
        f"{v['rate']:.3g} [{v['low']:.3g}, {v['high']:.3g}]" for v in cal["validated"]
    )
    progress(f"  h = {np.round(cal['h'], 3).tolist()}, validated {rates} alarms/h/channel")
    settings = [
        {"mu0": m, "sigma": s, "k": k, "h": h, "reset": True, "head_start": 0.0}
        for m, s, k, h in zip(cal["mu0"], cal["sigma"], cal["k"], cal["h"], strict=True)
    ]
    signals = {
        "y": list(zip(OUTPUT_NAMES, OUTPUT_UNITS, strict=True)),
        "u": list(zip(INPUT_NAMES, INPUT_UNITS, strict=True)),
        "r": [("f3", "m"), ("f4", "m")],
    }
    path = save_controller(
        out / "controller.json",
        controller,
        signals=signals,
        cusum=settings,
        provenance={"calibration": cal, "made_by": "fdcontrol fleet simulate"},
    )
    rng = np.random.default_rng([spec.seed, 4])
    faulty = sorted(rng.choice(spec.vehicles, size=spec.faulty, replace=False).tolist())
    models, sensors = list(FAULTS), list(FAULTY_SENSORS)
    # Vehicle -> (fault model, index of the faulty output, onset in seconds of its log).
    faults: dict[int, tuple[str, int, float]] = {}
    vehicles: list[dict] = []
    truth: list[dict] = []
    for i, v in enumerate(faulty):
        model, sensor_name = models[i % len(models)], sensors[i % len(sensors)]
        onset = float(rng.uniform(0.3, 0.7) * spec.hours * HOUR)
        faults[v] = (model, OUTPUT_NAMES.index(sensor_name), onset)
    logs = out

    def one(v: int) -> dict:
        model_sensor = faults.get(v)
        fault = (
            None
            if model_sensor is None
            else _fault(model_sensor[0], model_sensor[1], model_sensor[2])
        )
        folder = logs / f"vehicle=v{v:02d}" / f"date={spec.date}"
        return simulate_vehicle(spec, controller, v, fault, folder)

    with ThreadPoolExecutor(min(spec.workers, spec.vehicles)) as pool:
        for v, info in enumerate(pool.map(one, range(spec.vehicles))):
            vehicles.append({"vehicle": f"v{v:02d}", **info})
            progress(
                f"  vehicle v{v:02d}: load {info['load']:+.2f}, cruise "
                f"{info['cruise_speed']:.1f} m/s"
            )
    for v, (model, sensor, onset) in faults.items():
        info = vehicles[v]
        delays = detector_delay(
            spec, controller, cal, info["load"], info["cruise_speed"], model, sensor
        )
        finite = [d for d in delays if math.isfinite(d)]
        truth.append(
            {
                "vehicle": f"v{v:02d}",
                "date": spec.date,
                "sensor": OUTPUT_NAMES[sensor],
                "residual": FAULTY_SENSORS[OUTPUT_NAMES[sensor]],
                "model": model,
                "size": FAULTS[model],
                "onset": info["start"] + sf.first_sample(onset, spec.dt) * spec.dt,
                "delays": delays,
                "max_delay": (1.5 * max(finite) + 0.5) if len(finite) == len(delays) else 60.0,
            }
        )
    doc = {"faults": truth, "vehicles": vehicles, "spec": {**spec.__dict__}}
    (out / "truth.json").write_text(json.dumps(doc, indent=2, default=list))
    return {"logs": logs, "controller": path, "truth": out / "truth.json"}
