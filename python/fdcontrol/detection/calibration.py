"""CUSUM thresholds calibrated by Monte Carlo on the closed loop's own residual.

Siegmund's rule (:mod:`fdcontrol.detection.rules`) assumes independent samples; a residual
sampled much faster than it decorrelates violates that, so here the threshold comes from
fault-free closed-loop runs through the Rust runtime, one independent disturbance record
(seed) per run, in three disjoint sets of seeds:

1. *standardisation* runs give ``mu0`` and ``sigma`` of each residual channel;
2. *calibration* runs choose ``h`` per channel. The largest CUSUM statistic
   ``max_t max(g+, g-)`` of each run (after ``warmup``) gives a first guess: a run of ``T``
   seconds raises a first false alarm with probability ``p = 1 − exp(−λ T)`` if alarms came
   at a steady rate ``λ``, so the ``1 − p*`` quantile of the maxima is the threshold for
   ``λ*``. Alarms of a correlated residual cluster, though (after a reset the excursion that
   caused an alarm is often still there), so ``h`` is then raised by bisection until the
   runtime's CUSUM with reset, counting every alarm as the deployed runtime does, raises at
   most ``λ*`` alarms per hour on the calibration runs;
3. *validation* runs, never used to choose anything, run the runtime's CUSUM with reset at
   the chosen ``(k, h)`` and count the alarms; the false-alarm rate is the count over the
   monitored time. Alarms cluster, so the counts are over-dispersed and a Poisson interval
   would be too narrow: the confidence interval is Fay and Feuer's gamma interval on the
   per-run counts (:func:`run_rate`), exact (Garwood) when they show no clustering and wider
   by the clustering they show. Siegmund's
   ``h`` for the same target is validated on the same runs, to say how far off it is.

The quantile is only as good as the number of calibration runs that exceed it, so a target
needs at least :data:`MIN_EXCEEDANCES` / ``p*`` runs; a target that needs more runs than
``max_runs`` is a :class:`~fdcontrol.errors.ParameterError` before any simulation.
Rates are in alarms per hour per channel.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.stats

from fdcontrol._cpus import usable_cpus
from fdcontrol.detection.rules import threshold_for_arl0
from fdcontrol.errors import ParameterError
from fdcontrol.runtime import Cusum
from fdcontrol.systems.simulation import runtime_loop

logger = logging.getLogger(__name__)

__all__ = [
    "MIN_EXCEEDANCES",
    "ArlEstimate",
    "RateEstimate",
    "ThresholdCalibration",
    "arl_iid",
    "calibrate_threshold",
    "count_alarms",
    "poisson_rate",
    "residual_runs",
    "run_rate",
    "runs_needed",
]

#: Fewest calibration runs whose maximum must exceed the chosen threshold.
MIN_EXCEEDANCES = 10
#: Most residual samples (runs x samples) kept in memory for the calibration runs.
MAX_STORED_SAMPLES = 10_000_000
#: Bisection steps on ``h`` (the bracket shrinks by 2^-30).
BISECTION_STEPS = 30
#: Smallest threshold :func:`threshold_for_count` tries when it searches downwards (σ).
H_MIN = 1e-9
#: A threshold no statistic reaches: used to record the statistics without alarms.
_NO_ALARM = 1e300
#: Seconds per hour.
HOUR = 3600.0

Progress = Callable[[int, int, str], None]


def _positive(name: str, value, *, integer: bool = False, allow_zero: bool = False):
    kinds = (int, np.integer) if integer else (int, float, np.integer, np.floating)
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise ParameterError(f"`{name}` must be {'an integer' if integer else 'a number'}")
    ok = value >= 0 if allow_zero else value > 0
    if not (math.isfinite(value) and ok):
        raise ParameterError(
            f"`{name}` = {value!r} is invalid: need finite {'>=' if allow_zero else '>'} 0"
        )
    return value


@dataclass(frozen=True)
class RateEstimate:
    """An event rate (per hour) from a count over an exposure, with its confidence interval.

    ``dispersion`` is the estimated variance of the count over its mean (1 for a Poisson
    count; larger when the events cluster); ``largest`` the largest count of one run (1 when
    no run had two events).
    """

    count: int
    exposure_hours: float
    rate: float
    low: float
    high: float
    confidence: float
    dispersion: float = 1.0
    largest: int = 1

    def contains(self, value: float) -> bool:
        """True when ``value`` lies in the confidence interval."""
        return self.low <= value <= self.high


def _alpha(confidence) -> float:
    ok = isinstance(confidence, int | float | np.floating) and not isinstance(confidence, bool)
    if not (ok and 0.0 < confidence < 1.0):
        raise ParameterError(f"`confidence` = {confidence!r} is invalid: need 0 < confidence < 1")
    return 1.0 - float(confidence)


def poisson_rate(count: int, exposure_hours: float, confidence: float = 0.95) -> RateEstimate:
    """Rate ``count / exposure`` (per hour) with the Garwood interval
    ``[χ²(α/2; 2c)/2, χ²(1−α/2; 2c+2)/2] / exposure``."""
    alpha = _alpha(confidence)
    low = 0.0 if count == 0 else scipy.stats.chi2.ppf(alpha / 2, 2 * count) / 2
    high = scipy.stats.chi2.ppf(1 - alpha / 2, 2 * count + 2) / 2
    return RateEstimate(
        count,
        exposure_hours,
        count / exposure_hours,
        low / exposure_hours,
        high / exposure_hours,
        confidence,
    )


def run_rate(counts, run_hours: float, confidence: float = 0.95) -> RateEstimate:
    """Rate (per hour) of events counted in independent runs of ``run_hours`` each, with Fay
    and Feuer's gamma interval (Stat. Med. 16:791, 1997) for a sum of clustered counts.

    With ``c`` events in all, ``v = max(c, n/(n−1) Σ (c_i − c̄)²)`` the variance of ``c``
    estimated from the spread of the ``n`` per-run counts ``c_i`` (never below the Poisson
    variance) and ``w = max(1, max c_i)`` the largest run count, the interval for the
    expected count is

        [ v/(2c) · χ²(α/2; 2c²/v),  (v + w²)/(2(c + w)) · χ²(1−α/2; 2(c + w)²/(v + w²)) ],

    divided by the exposure ``n · run_hours``. Why this one: the alarms of a correlated
    residual come in clusters inside a run and the runs are independent, so ``c`` is a sum
    of clusters, a weighted Poisson sum with the cluster sizes as weights, which is the case
    the interval was made for (``v`` then estimates ``Σ size²``, ``w`` the largest size).
    When no run has two events and the counts are not over-dispersed (``v = c``, ``w = 1``)
    it is exactly the Garwood interval of :func:`poisson_rate`; a plain Poisson interval
    would be too narrow by about the square root of the dispersion, and a t interval on the
    per-run counts is far too narrow at few events (1 alarm: ``[0, 3.96]`` /h instead of
    ``[0.03, 7.43]`` for 300 runs of 9 s). Coverage measured by simulation
    (``tests/test_rate_intervals.py``, ``benchmarks/rate_coverage.py``): within
    ±3 % of the confidence for Poisson counts of 7.5 or more and for compound Poisson
    (Neyman type A, geometric clusters) and CUSUM-on-AR(1) alarms from about 10 expected
    clusters; with fewer clusters it falls below (92–94 % at 5 expected clusters, 84–86 %
    at 3), as any interval from the counts alone must: a run without alarms says nothing
    about how large the clusters are.
    """
    alpha = _alpha(confidence)
    counts = np.asarray(counts)
    if counts.ndim != 1 or counts.size == 0:
        raise ParameterError(f"`counts` must be a non-empty 1-D array; got shape {counts.shape}")
    if not (
        np.all(np.isfinite(counts)) and np.all(counts >= 0) and np.all(counts == np.round(counts))
    ):
        raise ParameterError("`counts` must be non-negative whole numbers")
    _positive("run_hours", run_hours)
    counts = counts.astype(float)
    total, n = float(counts.sum()), counts.size
    hours = n * run_hours
    spread = n / (n - 1) * float(np.sum((counts - total / n) ** 2)) if n > 1 else 0.0
    v = max(total, spread)
    w = max(1.0, float(counts.max()))
    low = 0.0
    if total > 0:
        low = float(v / (2 * total) * scipy.stats.chi2.ppf(alpha / 2, 2 * total**2 / v))
    shape = 2 * (total + w) ** 2 / (v + w * w)
    high = float((v + w * w) / (2 * (total + w)) * scipy.stats.chi2.ppf(1 - alpha / 2, shape))
    return RateEstimate(
        int(total),
        hours,
        total / hours,
        low / hours,
        high / hours,
        confidence,
        dispersion=v / total if total else 1.0,
        largest=int(w),
    )


@dataclass(frozen=True)
class ArlEstimate:
    """Average run length (samples) by Monte Carlo, with a batch-means confidence interval."""

    arl: float
    low: float
    high: float
    alarms: int
    samples: int

    def contains(self, value: float) -> bool:
        """True when ``value`` lies in the confidence interval."""
        return self.low <= value <= self.high


def arl_iid(
    k: float,
    h: float,
    n_samples: int,
    *,
    one_sided: bool = False,
    seed: int = 0,
    batches: int = 50,
    confidence: float = 0.95,
) -> ArlEstimate:
    """In-control ARL of the runtime's CUSUM (with reset) on i.i.d. unit Gaussian samples.

    Each statistic restarts after its own alarm, so the alarms of one side form a renewal
    process whose mean gap is the one-sided ARL; the two-sided ARL is the mean gap of the
    alarms of both sides. The interval comes from the alarm rates of ``batches`` equal
    batches (t distribution), inverted to run lengths.
    """
    _positive("n_samples", n_samples, integer=True)
    s = np.random.default_rng(seed).standard_normal((int(n_samples), 1))
    alarms = Cusum(k=k, h=h, reset=True).run(s).alarms
    hits = np.array([a.sample for a in alarms if not one_sided or a.direction == "up"])
    edges = np.linspace(0, n_samples, batches + 1)
    counts = np.histogram(hits, bins=edges)[0]
    rates = counts / np.diff(edges)
    mean, se = rates.mean(), rates.std(ddof=1) / math.sqrt(batches)
    t = scipy.stats.t.ppf(0.5 + confidence / 2, batches - 1)
    return ArlEstimate(
        arl=float(n_samples / max(hits.size, 1)),
        low=float(1 / (mean + t * se)),
        high=float(1 / max(mean - t * se, 1e-300)),
        alarms=int(hits.size),
        samples=int(n_samples),
    )


def runs_needed(false_alarm_rate: float, monitored_seconds: float) -> int:
    """Calibration runs for :data:`MIN_EXCEEDANCES` of them to exceed the threshold of the
    target rate (alarms/hour) over ``monitored_seconds`` each."""
    p = -math.expm1(-false_alarm_rate * monitored_seconds / HOUR)
    return math.ceil(MIN_EXCEEDANCES / p)


def _log_progress(done: int, total: int, label: str) -> None:
    """The default progress report: an INFO record on this module's logger at every quarter
    of the runs (the ``fdcontrol`` command shows it on stderr)."""
    if done == total or done % max(total // 4, 1) == 0:
        logger.info("  %-12s %d/%d runs", label, done, total)


def residual_runs(
    plant,
    controller,
    dt: float,
    disturbance: Callable[[int], np.ndarray],
    seeds: Sequence[int],
    *,
    warmup_samples: int = 0,
    workers: int | None = None,
    progress: Progress | None = None,
    label: str = "runs",
) -> Iterator[np.ndarray]:
    """Fault-free residuals ``r[warmup_samples:]`` of one run per seed, in seed order.

    ``disturbance(seed)`` gives the run's ``(N, nd)`` disturbance. The runs go through the
    Rust runtime on ``workers`` threads (default: the usable CPUs,
    :func:`~fdcontrol._cpus.usable_cpus`), which release the GIL.
    """
    nf = plant.Bf.shape[1]
    loop_of = lambda: runtime_loop(plant, controller, dt, "zoh")  # noqa: E731
    loop_of()  # errors in the plant or controller surface here, before the threads start

    def one(seed: int) -> np.ndarray:
        d = np.asarray(disturbance(int(seed)), dtype=np.float64)
        loop = loop_of()
        return loop.run(d, np.zeros((d.shape[0], nf)))[5][warmup_samples:]

    workers = workers or usable_cpus()
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for done, r in enumerate(pool.map(one, seeds), start=1):
            if progress is not None:
                progress(done, len(seeds), label)
            yield r


def run_maxima(r: np.ndarray, k, mu0, sigma) -> np.ndarray:
    """Largest ``max(g+, g-)`` of each channel over ``r`` (the runtime's CUSUM, no alarms)."""
    result = Cusum(k=k, h=_NO_ALARM, mu0=mu0, sigma=sigma, reset=False).run(r)
    return np.maximum(result.g_pos.max(axis=0), result.g_neg.max(axis=0))


def count_alarms(r: np.ndarray, k, h, mu0, sigma) -> np.ndarray:
    """Alarms of each channel (either direction) of the runtime's CUSUM with reset."""
    nr = r.shape[1]
    counts = np.zeros(nr, dtype=int)
    for a in Cusum(k=k, h=h, mu0=mu0, sigma=sigma, reset=True).run(r).alarms:
        counts[a.channel] += 1
    return counts


@dataclass(frozen=True)
class ThresholdCalibration:
    """CUSUM settings from :func:`calibrate_threshold` and their validation.

    ``k``, ``h`` in units of ``sigma``; rates in alarms per hour per channel.
    """

    false_alarm_rate: float
    dt: float
    k: np.ndarray
    h: np.ndarray
    mu0: np.ndarray
    sigma: np.ndarray
    validated: list[RateEstimate]
    siegmund_h: np.ndarray
    siegmund_validated: list[RateEstimate]
    runs: dict[str, int]
    monitored_seconds: float
    seconds: float
    samples_per_second: float

    def cusum_settings(self) -> list[dict]:
        """The controller file's ``cusum`` entries (reset after each alarm, no head start)."""
        return [
            {
                "mu0": float(m),
                "sigma": float(s),
                "k": float(k),
                "h": float(h),
                "reset": True,
                "head_start": 0.0,
            }
            for m, s, k, h in zip(self.mu0, self.sigma, self.k, self.h, strict=True)
        ]

    def within_target(self) -> list[bool]:
        """Per channel: the target lies in the validated rate's confidence interval."""
        return [v.contains(self.false_alarm_rate) for v in self.validated]


@dataclass(frozen=True)
class MonteCarloPlan:
    """Runs and their lengths for :func:`calibrate_threshold` (samples and seeds)."""

    samples: int
    warmup: int
    standardisation: range
    calibration: range
    validation: range

    @property
    def total(self) -> int:
        return len(self.standardisation) + len(self.calibration) + len(self.validation)


def plan_runs(
    false_alarm_rate: float,
    dt: float,
    duration: float,
    warmup: float,
    *,
    calibration_runs: int | None,
    validation_runs: int,
    standardisation_runs: int,
    max_runs: int,
    seed: int,
) -> MonteCarloPlan:
    """Check every argument and the run budget before any simulation."""
    _positive("false_alarm_rate", false_alarm_rate)
    _positive("dt", dt)
    _positive("duration", duration)
    _positive("warmup", warmup, allow_zero=True)
    for name, value in (
        ("validation_runs", validation_runs),
        ("max_runs", max_runs),
        ("standardisation_runs", standardisation_runs),
    ):
        _positive(name, value, integer=True)
    _positive("seed", seed, integer=True, allow_zero=True)
    samples, skip = round(duration / dt), round(warmup / dt)
    if samples - skip < 2:
        raise ParameterError(
            f"`warmup` = {warmup!r} s leaves no monitored samples of a {duration!r} s run"
        )
    needed = runs_needed(false_alarm_rate, (samples - skip) * dt)
    if calibration_runs is None:
        calibration_runs = needed
    _positive("calibration_runs", calibration_runs, integer=True)
    if calibration_runs * samples > MAX_STORED_SAMPLES and calibration_runs == needed:
        raise ParameterError(
            f"`false_alarm_rate` = {false_alarm_rate!r} /h is unreachable within the memory "
            f"budget: {needed} calibration runs of {samples} samples are needed, more than "
            f"{MAX_STORED_SAMPLES} stored residual samples"
        )
    if calibration_runs * samples > MAX_STORED_SAMPLES:
        raise ParameterError(
            f"`calibration_runs` = {calibration_runs} runs of {samples} samples exceed the "
            f"memory budget of {MAX_STORED_SAMPLES} stored residual samples"
        )
    if (
        calibration_runs < needed
        or calibration_runs + validation_runs + standardisation_runs > max_runs
    ):
        raise ParameterError(
            f"`false_alarm_rate` = {false_alarm_rate!r} /h is unreachable within the budget: "
            f"{needed} calibration runs of {duration!r} s are needed (for {MIN_EXCEEDANCES} "
            f"exceedances), plus {validation_runs + standardisation_runs} others, but "
            f"calibration_runs = {calibration_runs} and max_runs = {max_runs}"
        )
    start = seed
    ranges = []
    for count in (standardisation_runs, calibration_runs, validation_runs):
        ranges.append(range(start, start + count))
        start += count
    return MonteCarloPlan(samples, skip, *ranges)


def _standardise(runs: Iterator[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Pooled mean and standard deviation of each channel over all runs."""
    count, total, squares = 0, 0.0, 0.0
    for r in runs:
        count += r.shape[0]
        total = total + r.sum(axis=0)
        squares = squares + (r**2).sum(axis=0)
    mu0 = np.asarray(total / count)
    return mu0, np.sqrt((squares - count * mu0**2) / (count - 1))


def _quantile_threshold(maxima: np.ndarray, p: float) -> np.ndarray:
    """Per channel the ``1 − p`` quantile of the run maxima (``maxima`` runs x channels),
    kept above 0 (the runtime needs ``h > 0``)."""
    h = np.quantile(maxima, 1.0 - p, axis=0)
    return np.maximum(h, H_MIN)


def threshold_for_count(
    residuals, k, h0, mu0, sigma, allowed: float, *, floor: bool = True
) -> np.ndarray:
    """Smallest ``h`` (per channel, to bisection precision) at which the runtime's CUSUM with
    reset raises at most ``allowed`` alarms over ``residuals``.

    ``floor=True`` (the calibration): the smallest ``h >= h0`` (``h0`` is there the
    first-passage quantile, a lower limit by construction); ``floor=False``: the search also
    goes below ``h0`` (halving, down to :data:`H_MIN`), so the answer is the threshold the
    residuals need whatever ``h0`` was. The count is taken to fall as ``h`` grows (true of
    every bracket the search visits; with reset it need not be strictly monotone, and the
    answer is then the crossing bisection finds).
    """
    count = lambda h: sum(count_alarms(r, k, h, mu0, sigma) for r in residuals)  # noqa: E731
    low = np.asarray(h0, dtype=float).copy()
    high = low.copy()
    while np.any(too_many := count(high) > allowed):
        low, high = np.where(too_many, high, low), np.where(too_many, 2 * high, high)
    if not floor:
        while np.any(need := (low == high) & (low > H_MIN)):
            trial = np.where(need, np.maximum(low / 2, H_MIN), low)
            ok = count(trial) <= allowed
            low, high = np.where(need, trial, low), np.where(need & ok, trial, high)
    elif np.all(count(low) <= allowed):
        return low
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (low + high)
        ok = count(mid) <= allowed
        low, high = np.where(ok, low, mid), np.where(ok, mid, high)
    return high


def _validate(runs, k, hs, mu0, sigma, run_hours: float, confidence: float):
    """Alarm rates (per channel) of each threshold set in ``hs`` on the validation runs."""
    counts: list[list[np.ndarray]] = [[] for _ in hs]
    for r in runs:
        for c, h in zip(counts, hs, strict=True):
            c.append(count_alarms(r, k, h, mu0, sigma))
    return [[run_rate(col, run_hours, confidence) for col in np.array(c).T] for c in counts]


def calibrate_threshold(
    plant,
    controller,
    dt: float,
    disturbance: Callable[[int], np.ndarray],
    *,
    false_alarm_rate: float,
    k,
    duration: float = 10.0,
    warmup: float = 1.0,
    calibration_runs: int | None = None,
    validation_runs: int = 200,
    standardisation_runs: int = 20,
    max_runs: int = 20_000,
    seed: int = 0,
    confidence: float = 0.95,
    workers: int | None = None,
    progress: Progress | None = _log_progress,
) -> ThresholdCalibration:
    """Choose ``h`` per residual channel for ``false_alarm_rate`` (alarms/hour/channel) at
    drift ``k`` (units of ``sigma``: scalar, per channel, or a function of the
    standardisation's ``sigma`` array, e.g. ``lambda s: 0.001 / (2 * s)`` for a 1 mm shift),
    and validate it.

    ``disturbance(seed)`` gives a fault-free run's ``(N, nd)`` disturbance at ``dt`` seconds
    with ``N = round(duration / dt)``; the first ``warmup`` seconds of each run are not
    monitored. Seeds ``seed, seed + 1, ...`` go to standardisation, calibration and
    validation runs in turn (disjoint), so a result is reproducible from ``seed``.
    ``calibration_runs`` defaults to :func:`runs_needed`. See the module documentation.
    """
    plan = plan_runs(
        false_alarm_rate,
        dt,
        duration,
        warmup,
        calibration_runs=calibration_runs,
        validation_runs=validation_runs,
        standardisation_runs=standardisation_runs,
        max_runs=max_runs,
        seed=seed,
    )
    started = time.perf_counter()
    go = lambda seeds, label: residual_runs(  # noqa: E731
        plant,
        controller,
        dt,
        disturbance,
        seeds,
        warmup_samples=plan.warmup,
        workers=workers,
        progress=progress,
        label=label,
    )
    mu0, sigma = _standardise(go(plan.standardisation, "standardise"))
    k = np.broadcast_to(np.asarray(k(sigma) if callable(k) else k, dtype=float), mu0.shape)
    k = k.copy()
    monitored = (plan.samples - plan.warmup) * dt
    residuals = list(go(plan.calibration, "calibrate"))
    maxima = np.array([run_maxima(r, k, mu0, sigma) for r in residuals])
    h0 = _quantile_threshold(maxima, -math.expm1(-false_alarm_rate * monitored / HOUR))
    allowed = false_alarm_rate * len(residuals) * monitored / HOUR
    h = threshold_for_count(residuals, k, h0, mu0, sigma, allowed)
    del residuals
    arl0 = HOUR / (false_alarm_rate * dt)
    h_siegmund = np.array([threshold_for_arl0(ki, arl0) for ki in k])
    validated, siegmund = _validate(
        go(plan.validation, "validate"),
        k,
        [h, h_siegmund],
        mu0,
        sigma,
        monitored / HOUR,
        confidence,
    )
    seconds = time.perf_counter() - started
    runs = {
        "standardisation": len(plan.standardisation),
        "calibration": len(plan.calibration),
        "validation": len(plan.validation),
    }
    return ThresholdCalibration(
        false_alarm_rate=false_alarm_rate,
        dt=dt,
        k=k,
        h=h,
        mu0=mu0,
        sigma=sigma,
        validated=validated,
        siegmund_h=h_siegmund,
        siegmund_validated=siegmund,
        runs=runs,
        monitored_seconds=monitored,
        seconds=seconds,
        samples_per_second=plan.total * plan.samples / seconds,
    )
