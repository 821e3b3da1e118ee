"""Isolation of single faults on the railway vehicle's 4 sensors and 2 actuators (issue 26,
item 4; ``fdcontrol study isolation``, ``docs/isolation.md``).

1. **Structure** (:func:`structures`): the structure matrix of the 6 faults against the two
   track inputs (front and rear independent: see the docs for the delay), with the paper's 4
   sensors and with each extra sensor of the sensor study (:data:`~fdcontrol_railway.sensors.
   CANDIDATES`), on the physical vehicle (:func:`fault_plant`).
2. **Bank** (:func:`monitor`): the nullspace bank of :mod:`fdcontrol.detection.residual_bank`
   for the vehicle at the measured load, sampled by Tustin at the controller's rate and
   appended to the controller as extra residual rows.
3. **Monte Carlo** (:func:`attribution_rates`): thresholds of every residual calibrated to
   :data:`FALSE_ALARM_RATE` per channel at the nominal point and validated on held-out runs
   at every operating point; 5σ biases on each fault, the signature decision of
   :mod:`fdcontrol.detection.signatures`, the share of runs attributed to the right fault.

Everything is a function of the controller (any ``DiscreteController`` on the paper's four
sensors): the bank reads ``(u, y)`` only, so it works with whichever controller runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from fdcontrol._cpus import usable_cpus
from fdcontrol.detection.calibration import (
    HOUR,
    ThresholdCalibration,
    calibrate_threshold,
    count_alarms,
    run_rate,
)
from fdcontrol.detection.isolation import StructureMatrix, structure_matrix
from fdcontrol.detection.residual_bank import ResidualBank, append_bank, design_bank
from fdcontrol.detection.signatures import alarm_signature, attribute, groups_of
from fdcontrol.detection.structure import transfer_at
from fdcontrol.errors import TimebaseError
from fdcontrol.runtime import Cusum, DiscreteController
from fdcontrol.systems.plant import Plant
from fdcontrol.systems.simulation import runtime_loop
from fdcontrol_railway import track
from fdcontrol_railway.practical import with_sensor_noise
from fdcontrol_railway.sensors import CANDIDATES, PAPER_SENSORS, subset_plant
from fdcontrol_railway.vehicle import INPUT_NAMES, VehicleParams

#: The extra sensors of the sensor study, tried one and two at a time.
EXTRA_SENSORS = tuple(s.name for s in CANDIDATES if s.name not in PAPER_SENSORS)
#: The structure's band (rad/s): 0.1 rad/s to the track band edge, 86 rad/s (13.7 Hz), and a
#: margin (``fdcontrol_railway.weighting.track_band``).
BAND = (0.1, 130.0)
#: Poles of the generators (rad/s): 20 rad/s, about the air spring's own 23.8 rad/s.
RATE = 20.0
#: Fault size in units of its fault-free RMS (``σ``): the bias to attribute.
SIGMAS = 5.0
#: False-alarm target per residual channel (alarms/hour).
FALSE_ALARM_RATE = 10.0
#: Largest CUSUM drift (units of σ): beyond it the CUSUM is a per-sample limit check whose
#: threshold the calibration cannot resolve (no fault-free run comes near it).
MAX_DRIFT = 3.0
#: Signature window after the first alarm (s).
WINDOW = 0.5
#: Nominal operating point: empty vehicle at the paper's speed.
NOMINAL = (0.0, track.TRAIN_SPEED)
#: The operating range: body load (fraction of tare) and speed (m/s).
LOADS = (0.0, 0.2, 0.4)
SPEEDS = (30.0, 55.0, 70.0)


def loaded_params(load: float) -> VehicleParams:
    """:class:`VehicleParams` with body mass and pitch inertia times ``1 + load`` (the
    meaning of :func:`fdcontrol_railway.vehicle.loaded_plant`)."""
    p = VehicleParams()
    scale = 1.0 + float(load)
    return replace(
        p, body_mass=p.body_mass * scale, body_pitch_inertia=p.body_pitch_inertia * scale
    )


def fault_plant(sensors: Sequence[str] = PAPER_SENSORS, load: float = 0.0) -> Plant:
    """The physical vehicle at ``load`` with ``sensors``, a bias fault on every sensor and on
    both actuator forces (faults ``f_<sensor>`` then ``f_Ul, f_Ur``), no noise channels."""
    plant = subset_plant(sensors, sensors, params=loaded_params(load), noise=False)
    return plant.with_actuator_faults(list(INPUT_NAMES), append=True)


def noise_densities(sensors: Sequence[str]) -> list[float]:
    """The candidates' noise densities (unit/√Hz) of ``sensors``."""
    by_name = {s.name: s.noise for s in CANDIDATES}
    return [by_name[s] for s in sensors]


def structures(load: float = 0.0) -> dict[str, StructureMatrix]:
    """The structure matrix with the paper's sensors, and with each extra sensor and each
    left/right pair of the sensor study added (key: the extra sensors, ``"paper"`` alone)."""
    out = {"paper": structure_matrix(fault_plant(PAPER_SENSORS, load), [0, 1], band=BAND)}
    extras = [(s,) for s in EXTRA_SENSORS] + [("Z1l''", "Z1r''"), ("Zl'", "Zr'")]
    for extra in extras:
        plant = fault_plant((*PAPER_SENSORS, *extra), load)
        out["+".join(extra)] = structure_matrix(plant, [0, 1], band=BAND)
    out["Fl+Fr (airspring force, not a candidate)"] = structure_matrix(
        airspring_plant(load), [0, 1], band=BAND
    )
    return out


def airspring_plant(load: float = 0.0) -> Plant:
    """:func:`fault_plant` with the airspring forces ``F = ks (Z − (Z2 − Z1))`` of both ends
    measured as well (the air-spring pressure, fitted for load weighing; not a candidate of the
    sensor study, and its own faults not modelled): the sensor with DC content on the force
    path."""
    p = fault_plant(PAPER_SENSORS, load)
    ks = loaded_params(load).secondary_stiffness
    rows = np.zeros((2, p.n))
    rows[0, 4], rows[0, 6], rows[1, 5], rows[1, 7] = ks, -ks, ks, -ks
    return p.replace(
        C=np.vstack([p.C, rows]),
        D=np.vstack([p.D, np.zeros((2, p.nu))]),
        Dd=np.vstack([p.Dd, np.zeros((2, p.nd))]),
        Df=np.vstack([p.Df, np.zeros((2, p.nf))]),
        output_names=(*p.output_names, "Fl", "Fr"),
        output_units=(*p.output_units, "N", "N"),
        name="railway vehicle with airspring force sensors",
    )


def delayed_track_separation(
    load: float = 0.0, speed: float = track.TRAIN_SPEED, points: int = 200
) -> dict:
    """With one track input and the rear its delay (``G_yd(jω) = G_l + G_r e^{-jωτ}``, rank 1
    at each frequency): the smallest singular value of ``[G_yd g_Zl g_Ul]`` over the band
    (columns at unit norm) per side, and ``[G_yd_l G_yd_r g_Zl g_Ul]`` for comparison (the
    independent-inputs model: 0, not isolable)."""
    plant = fault_plant(PAPER_SENSORS, load)
    tau = track.front_rear_delay(speed)
    omega = np.geomspace(BAND[0], BAND[1], points)
    rows: dict[str, list[list[float]]] = {"delayed": [], "independent": []}
    for w in omega:
        gd = transfer_at(plant.A, plant.Bd, plant.C, plant.Dd, 1j * w)
        gf = transfer_at(plant.A, plant.Bf, plant.C, plant.Df, 1j * w)
        delayed = gd[:, :1] + gd[:, 1:] * np.exp(-1j * w * tau)
        for key, g in (("delayed", delayed), ("independent", gd)):
            worst = []
            for sensor, actuator in ((2, 4), (3, 5)):
                m = np.hstack([g, gf[:, [sensor, actuator]]])
                m = m / np.linalg.norm(m, axis=0)
                sv = np.linalg.svd(m, compute_uv=False)
                worst.append(float(sv[-1] / sv[0]))
            rows[key].append(worst)
    return {
        "speed": speed,
        "delay_s": tau,
        "min_sv_delayed": float(np.min(rows["delayed"])),
        "max_sv_independent": float(np.max(rows["independent"])),
    }


@dataclass(frozen=True)
class Runs:
    """Lengths and counts of the Monte-Carlo runs (seconds)."""

    duration: float = 6.0
    warmup: float = 1.0
    onset: float = 3.0
    runs_per_fault: int = 100
    validation_runs: int = 200
    calibration_runs: int | None = None
    seed: int = 0
    workers: int = 2

    def samples(self, dt: float) -> int:
        return round(self.duration / dt)


@dataclass
class Monitor:
    """A closed loop with the bank: the simulated plant (faults, noise channels after the
    track), the controller with the bank appended, the bank, and what the bank's rows see."""

    plant: Plant
    controller: DiscreteController
    bank: ResidualBank
    sensors: tuple[str, ...]
    load: float
    channels: tuple[int, ...]

    @property
    def fault_names(self) -> tuple[str, ...]:
        return self.plant.fault_names


def monitor(
    controller,
    sensors: Sequence[str] = PAPER_SENSORS,
    load: float = 0.0,
    *,
    bank_sizes: np.ndarray,
    bank_load: float | None = None,
) -> Monitor:
    """The loop of ``controller`` (on the paper's four sensors, sampled) on the vehicle at
    ``load`` with ``sensors``, and the bank designed for the vehicle at ``bank_load`` (default
    ``load``: scheduled on the measured load) with the fault scales ``bank_sizes`` (one per
    fault: fixed over the range, so the bank's scaling and the CUSUM's ``sigma`` stay),
    Tustin-sampled at the controller's ``dt``."""
    sensors = tuple(sensors)
    plant = with_sensor_noise(fault_plant(sensors, load), noise_densities(sensors))
    design_load = load if bank_load is None else bank_load
    bank = design_bank(
        fault_plant(sensors, design_load),
        disturbances=[0, 1],
        rate=RATE,
        band=BAND,
        noise=noise_densities(sensors),
        fault_scale=[float(v) for v in bank_sizes],
    ).discretize(controller.dt, "tustin")
    full = _sampled(append_bank(controller, bank))
    channels = tuple(range(controller.nr, controller.nr + bank.nr))
    return Monitor(plant, full, bank, sensors, float(load), channels)


def plain_loop(controller, sensors: Sequence[str] = PAPER_SENSORS, load: float = 0.0) -> Monitor:
    """The loop without a bank (the controller given zero gains on the extra sensors)."""
    sensors = tuple(sensors)
    plant = with_sensor_noise(fault_plant(sensors, load), noise_densities(sensors))
    empty = _empty_bank(controller, len(sensors))
    plain = _sampled(append_bank(controller, empty))
    return Monitor(plant, plain, empty, sensors, float(load), ())


def _sampled(controller) -> DiscreteController:
    """``controller`` if it is sampled; the study runs the loop at its ``dt``."""
    if not isinstance(controller, DiscreteController):
        raise TimebaseError(
            f"the isolation study runs a sampled controller; got a {type(controller).__name__}"
        )
    return controller


def _empty_bank(controller, ny: int) -> ResidualBank:
    """A bank with no rows reading ``ny`` sensors: appended, it gives the controller zero
    gains on the extra sensors."""
    e = np.zeros
    return ResidualBank(
        (),
        e((0, 0)),
        e((0, ny)),
        e((0, controller.nu)),
        e((0, 0)),
        e((0, ny)),
        e((0, controller.nu)),
        (),
        (),
        (),
        controller.dt,
        "tustin",
    )


def disturbance(m: Monitor, samples: int, dt: float, speed: float):
    """``seed -> (N, nd)``: the track at ``speed`` and unit-density white noise on every noise
    channel (variance ``1/(2 dt)`` per sample, :func:`fdcontrol_railway.track.sample_variance`)."""
    n_noise = m.plant.nd - 2
    sigma = math.sqrt(track.sample_variance(1.0, dt))

    def make(seed: int) -> np.ndarray:
        d = track.track_velocity(samples, dt, speed=speed, seed=seed)
        rng = np.random.default_rng([seed, 7])
        return np.hstack([d, sigma * rng.standard_normal((samples, n_noise))])

    return make


def fault_sizes(m: Monitor, speed: float, runs: Runs, count: int = 4) -> np.ndarray:
    """``SIGMAS`` times the fault-free RMS of each sensor reading and each actuator force
    (the loop's own ``u``), averaged over ``count`` runs at ``speed``: one size per fault."""
    dt = m.controller.dt
    n = runs.samples(dt)
    dist = disturbance(m, n, dt, speed)
    skip = round(runs.warmup / dt)
    rms = []
    for seed in range(10_000_000, 10_000_000 + count):
        loop = runtime_loop(m.plant, m.controller, dt, "zoh")
        _, _, _, y, u, _ = loop.run(dist(seed), np.zeros((n, m.plant.nf)))
        rms.append(np.sqrt(np.mean(np.hstack([y, u])[skip:] ** 2, axis=0)))
    return SIGMAS * np.mean(rms, axis=0)


def drifts(m: Monitor, sizes: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """CUSUM drift ``k`` (units of σ) per residual channel: half the smallest DC shift that a
    fault of ``sizes`` gives a bank row that sees it at DC, at most :data:`MAX_DRIFT` (0.5 for
    the controller's rows)."""
    k = np.full(sigma.shape, 0.5)
    p = m.plant.discretize(m.controller.dt)
    g_f = transfer_at(p.A, p.Bf, p.C, p.Df, 1.0)
    r_y, _ = m.bank.at(1.0)
    shift = np.abs(r_y @ g_f).real * sizes[None, :]
    for i, channel in enumerate(m.channels):
        seen = m.bank.structure_dc[i].astype(bool)
        k[channel] = min(MAX_DRIFT, 0.5 * np.min(shift[i, seen]) / sigma[channel])
    return k


def calibrate(m: Monitor, speed: float, sizes: np.ndarray, runs: Runs) -> ThresholdCalibration:
    """Thresholds of every channel for :data:`FALSE_ALARM_RATE` at ``speed``, validated on
    held-out runs (:func:`fdcontrol.detection.calibration.calibrate_threshold`)."""
    dt = m.controller.dt
    return calibrate_threshold(
        m.plant,
        m.controller,
        dt,
        disturbance(m, runs.samples(dt), dt, speed),
        false_alarm_rate=FALSE_ALARM_RATE,
        k=lambda sigma: drifts(m, sizes, sigma),
        duration=runs.duration,
        warmup=runs.warmup,
        calibration_runs=runs.calibration_runs,
        validation_runs=runs.validation_runs,
        seed=runs.seed,
        workers=runs.workers,
        progress=None,
    )


def validate(m: Monitor, cal: ThresholdCalibration, speed: float, runs: Runs, seed: int) -> list:
    """False-alarm rate (alarms/h, with its interval) of each bank channel on fault-free
    held-out runs at ``speed`` with the thresholds of ``cal``."""
    dt = m.controller.dt
    n, skip = runs.samples(dt), round(runs.warmup / dt)
    dist = disturbance(m, n, dt, speed)

    def one(s: int) -> np.ndarray:
        loop = runtime_loop(m.plant, m.controller, dt, "zoh")
        r = loop.run(dist(s), np.zeros((n, m.plant.nf)))[5][skip:]
        return count_alarms(r, cal.k, cal.h, cal.mu0, cal.sigma)

    seeds = range(seed, seed + runs.validation_runs)
    with ThreadPoolExecutor(max_workers=runs.workers) as pool:
        counts = np.array(list(pool.map(one, seeds)))
    hours = (n - skip) * dt / HOUR
    return [run_rate(counts[:, c], hours) for c in m.channels]


def attribution_rates(
    m: Monitor, cal: ThresholdCalibration, speed: float, sizes: np.ndarray, runs: Runs, seed: int
) -> list[dict]:
    """Per fault: ``runs.runs_per_fault`` runs with a bias of ``sizes[j]`` (sign alternating
    with the seed) from ``runs.onset``; shares of runs attributed to the fault, to its
    non-isolable group (the bank's equal columns), to something else, and missed."""
    dt = m.controller.dt
    n = runs.samples(dt)
    onset = round(runs.onset / dt)
    window = round(WINDOW / dt)
    dist = disturbance(m, n, dt, speed)
    structure = m.bank.structure
    groups = groups_of(structure)
    out = []
    for j, name in enumerate(m.fault_names):

        def one(s: int, j=j) -> tuple:
            f = np.zeros((n, m.plant.nf))
            f[onset:, j] = sizes[j] * (1 if s % 2 == 0 else -1)
            loop = runtime_loop(m.plant, m.controller, dt, "zoh")
            r = loop.run(dist(s), f)[5]
            cusum = Cusum(k=cal.k, h=cal.h, mu0=cal.mu0, sigma=cal.sigma, reset=True)
            alarms = [(a.sample, a.channel) for a in cusum.run(r).alarms]
            sig, first = alarm_signature(alarms, m.channels, start=onset, window=window)
            a = attribute(sig, structure, first)
            return a.fault, a.candidates, first

        seeds = range(seed + 1000 * j, seed + 1000 * j + runs.runs_per_fault)
        with ThreadPoolExecutor(max_workers=runs.workers) as pool:
            found = list(pool.map(one, seeds))
        group = next(g for g in groups if j in g)
        right = sum(f == j for f, _, _ in found)
        in_group = sum(tuple(c) == group for _, c, _ in found)
        missed = sum(first is None for _, _, first in found)
        delays = [(first - onset) * dt for _, _, first in found if first is not None]
        total = len(found)
        out.append(
            {
                "fault": name,
                "size": float(sizes[j]),
                "runs": total,
                "right": right / total,
                "group": [m.fault_names[g] for g in group],
                "right_group": in_group / total if len(group) > 1 else right / total,
                "wrong": (total - missed - max(right, in_group)) / total,
                "missed": missed / total,
                "median_delay_s": float(np.median(delays)) if delays else None,
            }
        )
    return out


def workers_default() -> int:
    """Threads of the Monte Carlo: the usable CPUs (the runtime releases the GIL)."""
    return usable_cpus()


#: The sensor sets of the Monte Carlo: the paper's four, and with the cheapest extra pair
#: that makes every fault isolable (:func:`structures`: the bogie accelerometers).
CONFIGURATIONS = {"paper": PAPER_SENSORS, "Z1l''+Z1r''": (*PAPER_SENSORS, "Z1l''", "Z1r''")}


def point_study(controller, sensors, load, speed, cal, bank_sizes, runs: Runs, seed: int) -> dict:
    """At one operating point: the bank scheduled on ``load``, the 5σ sizes there, the
    false-alarm rate per bank channel with the thresholds ``cal`` on held-out runs, and the
    attribution rates."""
    sizes = fault_sizes(plain_loop(controller, sensors, load), speed, runs)
    m = monitor(controller, sensors, load, bank_sizes=bank_sizes)
    rates = validate(m, cal, speed, runs, seed)
    return {
        "load": load,
        "speed": speed,
        "false_alarms": [_rate(r) for r in rates],
        "attribution": attribution_rates(m, cal, speed, sizes, runs, seed + 100_000),
    }


def _rate(r) -> dict:
    return {
        "rate": r.rate,
        "low": r.low,
        "high": r.high,
        "count": r.count,
        "hours": r.exposure_hours,
    }


def configuration_study(
    controller, name: str, runs: Runs, loads=LOADS, speeds=SPEEDS, progress=print
) -> dict:
    """Calibrate at the nominal point, then every point of ``loads x speeds``."""
    sensors = CONFIGURATIONS[name]
    load0, speed0 = NOMINAL
    bank_sizes = fault_sizes(plain_loop(controller, sensors, load0), speed0, runs)
    m = monitor(controller, sensors, load0, bank_sizes=bank_sizes)
    cal = calibrate(m, speed0, bank_sizes, runs)
    progress(f"  {name}: calibrated in {cal.seconds:.0f} s")
    out = {
        "sensors": list(sensors),
        "bank": {
            "labels": list(m.bank.labels),
            "states": m.bank.n,
            "structure": m.bank.structure.tolist(),
            "structure_dc": m.bank.structure_dc.tolist(),
            "faults": list(m.fault_names),
        },
        "sizes_nominal": bank_sizes.tolist(),
        "calibration": {
            "k": [float(cal.k[c]) for c in m.channels],
            "h": [float(cal.h[c]) for c in m.channels],
            "runs": cal.runs,
            "validated": [_rate(cal.validated[c]) for c in m.channels],
        },
        "points": [],
    }
    for i, load in enumerate(loads):
        for j, speed in enumerate(speeds):
            seed = 20_000_000 + 1_000_000 * (3 * i + j)
            point = point_study(controller, sensors, load, speed, cal, bank_sizes, runs, seed)
            out["points"].append(point)
            worst = min(a["right_group"] for a in point["attribution"])
            progress(f"  {name}: load {load:g}, {speed:g} m/s: worst attribution {worst:.3f}")
    unscheduled = monitor(controller, sensors, max(loads), bank_sizes=bank_sizes, bank_load=load0)
    out["unscheduled_false_alarms"] = {
        "load": max(loads),
        "speed": max(speeds),
        "rates": [_rate(r) for r in validate(unscheduled, cal, max(speeds), runs, 90_000_000)],
    }
    out["controller_with_bank"] = m
    out["cal"] = cal
    return out
