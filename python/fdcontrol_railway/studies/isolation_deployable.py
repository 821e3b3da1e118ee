"""Isolation of single faults for the deployable controller (issue 26, item 4; the table of
``docs/isolation.md``, section 5).

The closed loop is the shipped schedule (:func:`fdcontrol_railway.deployable.
scheduled_controller`, at each point's load) on the ECU plant with the two bogie
accelerometers (:func:`~fdcontrol_railway.deployable_isolation.ecu_sim_plant`: 10 Hz
actuators, track at speed with the exact front-rear delay, sensor noise), sampled at 1 kHz.

1. **Bank** (:func:`monitor_at`): the nullspace bank of :mod:`fdcontrol.detection.
   residual_bank` designed on the ECU plant (actuators in the loop, actuator faults at the
   command) at the point's load (scheduled on the measured load, taken as exact), Tustin-
   sampled and appended to the controller at that load; its fault scales fixed over the range
   (the 5σ sizes at :data:`REFERENCE`).
2. **Thresholds** (:func:`calibrate`): one CUSUM per bank residual, ``mu0`` and ``sigma``
   pooled over the grid, drift ``k`` half the smallest DC shift a 5σ fault the row sees at DC
   gives it (at most :data:`~fdcontrol_railway.studies.isolation.MAX_DRIFT`), one threshold
   set for the whole range: per channel the largest of the grid points' thresholds for
   ``FALSE_ALARM_RATE / MARGIN`` (:func:`fdcontrol.detection.range_calibration.
   threshold_at_point`).
3. **Validation and attribution** (:func:`point_study`) at every point, on the grid and off it:
   held-out fault-free runs (false alarms/h per channel with their interval), and 5σ biases on
   each fault (sign alternating), attributed by the signature decision of
   :mod:`fdcontrol.detection.signatures`; shares with their Clopper-Pearson interval.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.stats

from fdcontrol.detection.range_calibration import (
    CusumDetector,
    run_hours_of,
    threshold_at_point,
    validate,
)
from fdcontrol.detection.residual_bank import ResidualBank, append_bank, design_bank
from fdcontrol.detection.signatures import alarm_signature, attribute, groups_of
from fdcontrol.detection.structure import transfer_at
from fdcontrol.errors import ParameterError
from fdcontrol.runtime import Cusum, DiscreteController
from fdcontrol.systems.plant import Plant
from fdcontrol.systems.simulation import runtime_loop
from fdcontrol_railway import detection_range as dr
from fdcontrol_railway.deployable_isolation import BOGIE_SENSORS, ecu_fault_plant, ecu_sim_plant
from fdcontrol_railway.studies import isolation as iso

#: Calibration grid and the points validated off it (those of the deployable detection).
GRID = dr.GRID
OFF_GRID = dr.OFF_GRID
#: Where the bank's fault scales and the CUSUM drifts are set: the centre of the range.
REFERENCE = dr.WHITENING_POINT
#: Issue 26's false-alarm requirement (alarms/h/channel) and the calibration's margin on it.
FALSE_ALARM_RATE = 10.0
MARGIN = 2.0
#: Issue 26's attribution requirement (share of runs).
REQUIRED_SHARE = 0.95


@dataclass(frozen=True)
class McRuns:
    """Sizes of the Monte Carlo: fault-free runs per grid point to standardise on and to
    calibrate on, held-out runs per point, faulty runs per (point, fault), runs for the 5σ
    sizes per point; fault-free runs of ``samples``, faulty ones of ``fault_samples`` at
    ``dt``, the first ``warmup`` not monitored, biases from ``onset`` (samples)."""

    standardise: int = 20
    calibration: int = 400
    validation: int = 400
    faults: int = 100
    sizes: int = 4
    samples: int = 10_000
    fault_samples: int = 5_000
    warmup: int = 1_000
    onset: int = 3_000
    window: int = 500
    dt: float = 1e-3
    workers: int = 2

    def __post_init__(self) -> None:
        for name in ("standardise", "calibration", "validation", "faults", "sizes"):
            value = getattr(self, name)
            if not (isinstance(value, int) and 1 <= value < 10_000):
                raise ParameterError(
                    f"McRuns.{name} = {value!r} runs: need an integer in [1, 10000) (the seed "
                    "sets are disjoint below 10^4 runs)"
                )
        if not (self.warmup < self.onset < self.fault_samples - self.window):
            raise ParameterError(
                f"McRuns: need warmup ({self.warmup}) < onset ({self.onset}) < fault_samples "
                f"({self.fault_samples}) - window ({self.window}) samples"
            )

    @property
    def hours(self) -> float:
        return run_hours_of(self.samples, self.warmup, self.dt)

    def free(self) -> dr.Runs:
        return dr.Runs(self.dt, self.samples, self.warmup, self.onset, self.workers)

    def faulty(self) -> dr.Runs:
        return dr.Runs(self.dt, self.fault_samples, self.warmup, self.onset, self.workers)


@dataclass
class Monitor:
    """One point's loop: the simulated plant, the controller with the bank appended, the
    bank, and the bank's residual channels."""

    point: dr.Point
    plant: Plant
    controller: DiscreteController
    bank: ResidualBank
    channels: tuple[int, ...]


def clopper_pearson(successes: int, runs: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) two-sided interval of a binomial share."""
    if not (0 <= successes <= runs and runs >= 1):
        raise ParameterError(f"need 0 <= successes ({successes}) <= runs ({runs}), runs >= 1")
    alpha = 1.0 - confidence
    low = (
        0.0 if successes == 0 else scipy.stats.beta.ppf(alpha / 2, successes, runs - successes + 1)
    )
    high = (
        1.0
        if successes == runs
        else scipy.stats.beta.ppf(1 - alpha / 2, successes + 1, runs - successes)
    )
    return float(low), float(high)


def monitor_at(
    schedule, point: dr.Point, scales: Sequence[float] | np.ndarray | None, dt: float
) -> Monitor:
    """The loop at ``point``: the schedule at its load with the bank designed on the ECU plant
    at that load (fault scales ``scales``, default 1 per fault)."""
    k = dr.controller_at(schedule, point)
    if abs(k.dt - dt) > 1e-9 * dt:
        raise ParameterError(f"the controller's dt = {k.dt!r} s is not the runs' {dt!r} s")
    bank = design_bank(
        ecu_fault_plant(BOGIE_SENSORS, point.load),
        disturbances=[0, 1],
        rate=iso.RATE,
        band=iso.BAND,
        noise=iso.noise_densities(BOGIE_SENSORS),
        fault_scale=None if scales is None else [float(v) for v in scales],
    ).discretize(dt, "tustin")
    full = append_bank(k, bank)
    assert isinstance(full, DiscreteController)  # a sampled controller and a sampled bank
    plant = ecu_sim_plant(BOGIE_SENSORS, point.load, point.speed)
    return Monitor(point, plant, full, bank, tuple(range(k.nr, k.nr + bank.nr)))


def fault_sizes(m: Monitor, runs: McRuns, seed: int) -> np.ndarray:
    """:data:`~fdcontrol_railway.studies.isolation.SIGMAS` times the fault-free RMS of each
    sensor reading and each force command at ``m``'s point, over ``runs.sizes`` runs: one
    size per fault (sensors, then actuators)."""
    n = runs.samples
    rms = []
    for s in range(seed, seed + runs.sizes):
        d = dr.disturbance(m.point, n, runs.dt, m.plant.nd, s)
        _, _, _, y, u, _ = runtime_loop(m.plant, m.controller, runs.dt).run(
            d, np.zeros((n, m.plant.nf))
        )
        rms.append(np.sqrt(np.mean(np.hstack([y, u])[runs.warmup :] ** 2, axis=0)))
    return iso.SIGMAS * np.mean(rms, axis=0)


def drifts(m: Monitor, sizes: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """CUSUM drift (σ) per bank channel: half the smallest DC shift a fault of ``sizes`` gives
    a row that sees it at DC (the bank reads ``u``, so the shift is the open-loop one), at
    most :data:`~fdcontrol_railway.studies.isolation.MAX_DRIFT`; 0.5 for a row that sees no
    fault at DC."""
    p = m.plant.discretize(m.controller.dt)
    g_f = transfer_at(p.A, p.Bf, p.C, p.Df, 1.0)
    r_y, _ = m.bank.at(1.0)
    shift = np.abs(r_y @ g_f).real * sizes[None, :]
    k = np.full(len(m.channels), 0.5)
    for i in range(len(m.channels)):
        seen = m.bank.structure_dc[i].astype(bool)
        if seen.any():
            k[i] = min(iso.MAX_DRIFT, 0.5 * float(np.min(shift[i, seen])) / sigma[i])
    return k


def _free_runs(m: Monitor, runs: McRuns, seeds) -> list[np.ndarray]:
    """Bank residuals of fault-free runs after the warm-up."""
    out = dr.simulate_runs(m.plant, m.controller, m.point, runs.free(), seeds)
    return [r[:, list(m.channels)] for r in out]


@dataclass
class Calibration:
    """The bank's CUSUM over the range: the detector (bank channels numbered from 0), the
    threshold set and each grid point's own thresholds."""

    detector: CusumDetector
    h: np.ndarray
    per_point: dict
    sizes_reference: np.ndarray
    seconds: float


def calibrate(schedule, runs: McRuns, seed: int = 0, say=None) -> Calibration:
    """Thresholds for the whole range (module docstring, step 2)."""
    say = say or (lambda _line: None)
    start = time.perf_counter()
    reference = monitor_at(schedule, REFERENCE, None, runs.dt)
    sizes = fault_sizes(reference, runs, seed + 9_000_000)
    monitors = {p: monitor_at(schedule, p, sizes, runs.dt) for p in GRID}
    pooled = []
    for i, m in enumerate(monitors.values()):
        base = seed + 10**6 * i + 300_000
        pooled += _free_runs(m, runs, range(base, base + runs.standardise))
    stacked = np.vstack(pooled)
    mu0, sigma = stacked.mean(axis=0), stacked.std(axis=0, ddof=1)
    del pooled, stacked
    m_ref = monitor_at(schedule, REFERENCE, sizes, runs.dt)
    k = drifts(m_ref, sizes, sigma)
    detector = CusumDetector(tuple(range(len(m_ref.channels))), k, mu0, sigma, name="bank CUSUM")
    allowed = FALSE_ALARM_RATE / MARGIN * runs.calibration * runs.hours
    per_point = {}
    for i, (p, m) in enumerate(monitors.items()):
        base = seed + 10**6 * i
        cal = _free_runs(m, runs, range(base, base + runs.calibration))
        per_point[p] = threshold_at_point(detector, cal, allowed)
        del cal
        say(f"  calibrated at {p}: h = {np.round(per_point[p], 2).tolist()}")
    h = np.max(np.array(list(per_point.values())), axis=0)
    return Calibration(detector, h, per_point, sizes, time.perf_counter() - start)


def attribution(m: Monitor, cal: Calibration, sizes: np.ndarray, runs: McRuns, seed: int):
    """Per fault of the bank: ``runs.faults`` runs with a bias of ``sizes[j]`` from
    ``runs.onset`` (sign alternating with the seed); the candidates of each run's decision
    (``None``: no alarm after the onset) and its delay (samples)."""
    det = cal.detector
    structure = m.bank.structure
    faulty = runs.faulty()
    onset = runs.onset - runs.warmup
    channels = list(m.channels)
    out = []
    for j in range(m.plant.nf):

        def decide(r: np.ndarray) -> tuple[tuple[int, ...] | None, int | None]:
            cusum = Cusum(k=det.k, h=cal.h, mu0=det.mu0, sigma=det.sigma, reset=True)
            alarms = [(a.sample, a.channel) for a in cusum.run(r[:, channels]).alarms]
            sig, first = alarm_signature(
                alarms, range(len(channels)), start=onset, window=runs.window
            )
            if first is None:
                return None, None
            return attribute(sig, structure, first).candidates, first - onset

        base = seed + 10_000 * j
        plus = range(base, base + runs.faults, 2)
        minus = range(base + 1, base + runs.faults, 2)
        found = []
        for seeds, sign in ((plus, 1.0), (minus, -1.0)):
            rs = dr.simulate_runs(
                m.plant, m.controller, m.point, faulty, seeds, fault=(j, sign * sizes[j])
            )
            found += [decide(r) for r in rs]
        out.append(found)
    return out


def summarise(m: Monitor, found: list, sizes: np.ndarray, dt: float) -> list[dict]:
    """Per fault: the shares of right, right-group, wrong and missed runs, the right share's
    interval, what the wrong runs were attributed to, the median delay (s)."""
    names = m.plant.fault_names
    groups = groups_of(m.bank.structure)
    out = []
    for j, cases in enumerate(found):
        total = len(cases)
        group = next(g for g in groups if j in g)
        right = sum(c == (j,) for c, _ in cases)
        in_group = sum(c is not None and tuple(c) == group for c, _ in cases)
        missed = sum(c is None for c, _ in cases)
        wrong: dict[str, int] = {}
        for c, _ in cases:
            if c is not None and c != (j,) and tuple(c) != group:
                key = "/".join(names[i] for i in c)
                wrong[key] = wrong.get(key, 0) + 1
        delays = [d for c, d in cases if d is not None]
        low, high = clopper_pearson(right, total)
        out.append(
            {
                "fault": names[j],
                "size": float(sizes[j]),
                "runs": total,
                "right": right / total,
                "right_low": low,
                "right_high": high,
                "group": [names[g] for g in group],
                "right_group": (in_group if len(group) > 1 else right) / total,
                "missed": missed / total,
                "wrong": dict(sorted(wrong.items(), key=lambda kv: -kv[1])),
                "median_delay_s": float(np.median(delays)) * dt if delays else None,
            }
        )
    return out


def dc_transients(m: Monitor, cal: Calibration, sizes: np.ndarray, runs: McRuns) -> list[dict]:
    """For every fault ``j`` the bank cannot tell from another at DC, and every row that sees
    ``j`` generically but not at DC (only the bias's onset transient reaches it): the largest
    CUSUM statistic (σ, two-sided, the range's drift, never restarted) of the noise-free
    response to the 5σ bias ``sizes[j]``, against that row's threshold ``h``. Below ``h`` the
    row alarms only when the noise adds enough, and without that alarm the signature ties
    ``j`` with its DC partner."""
    det = cal.detector
    n = runs.fault_samples
    structure, dc = m.bank.structure, m.bank.structure_dc
    out = []
    for j, name in enumerate(m.plant.fault_names):
        rows = [i for i in range(structure.shape[0]) if structure[i, j] and not dc[i, j]]
        if not rows:
            continue
        f = np.zeros((n, m.plant.nf))
        f[runs.onset :, j] = sizes[j]
        d = np.zeros((n, m.plant.nd))
        r = runtime_loop(m.plant, m.controller, runs.dt).run(d, f)[5][:, list(m.channels)]
        free = Cusum(k=det.k, h=1e300, mu0=np.zeros(det.k.size), sigma=det.sigma, reset=False)
        g = free.run(r)
        peak = np.maximum(g.g_pos.max(axis=0), g.g_neg.max(axis=0))
        for i in rows:
            out.append(
                {
                    "fault": name,
                    "row": m.bank.labels[i],
                    "peak_sigma": float(np.max(np.abs(r[:, i])) / det.sigma[i]),
                    "cusum_peak": float(peak[i]),
                    "h": float(cal.h[i]),
                }
            )
    return out


def point_study(schedule, point: dr.Point, cal: Calibration, runs: McRuns, seed: int) -> dict:
    """At ``point``: the held-out false alarms/h per bank channel (interval) with the range's
    thresholds, the 5σ sizes there and the attribution of every fault."""
    m = monitor_at(schedule, point, cal.sizes_reference, runs.dt)
    free = _free_runs(m, runs, range(seed + 500_000, seed + 500_000 + runs.validation))
    held = validate(cal.detector, cal.h, {point: free}, runs.hours)[0]
    del free
    sizes = fault_sizes(m, runs, seed + 600_000)
    found = attribution(m, cal, sizes, runs, seed + 700_000)
    return {
        "transients": dc_transients(m, cal, sizes, runs),
        "point": point,
        "on_grid": point in GRID,
        "false_alarms": [
            {"rate": e.rate, "low": e.low, "high": e.high, "count": e.count} for e in held.rates
        ],
        "attribution": summarise(m, found, sizes, runs.dt),
        "bank_labels": list(m.bank.labels),
        "faults": list(m.plant.fault_names),
    }


def study(
    schedule=None,
    runs: McRuns | None = None,
    *,
    points: Sequence[dr.Point] | None = None,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """The Monte Carlo (module docstring): calibrate over :data:`GRID`, then every point of
    ``points`` (default the grid and :data:`OFF_GRID`). ``schedule`` default the shipped one
    (:func:`fdcontrol_railway.deployable.scheduled_controller`)."""
    if schedule is None:
        from fdcontrol_railway import deployable

        schedule = deployable.scheduled_controller()
    runs = runs or McRuns()
    say = progress or (lambda _line: None)
    start = time.perf_counter()
    cal = calibrate(schedule, runs, seed, say)
    chosen = list(GRID) + list(OFF_GRID) if points is None else list(points)
    out = []
    for i, p in enumerate(chosen):
        out.append(point_study(schedule, p, cal, runs, seed + 10**6 * (i + 20)))
        worst = min(a["right"] for a in out[-1]["attribution"])
        say(f"  {p}: worst attribution {worst:.2f}")
    return {
        "runs": runs,
        "calibration": cal,
        "points": out,
        "false_alarm_rate": FALSE_ALARM_RATE,
        "calibrated_rate": FALSE_ALARM_RATE / MARGIN,
        "seconds": time.perf_counter() - start,
    }


__all__ = ["McRuns", "clopper_pearson", "study"]
