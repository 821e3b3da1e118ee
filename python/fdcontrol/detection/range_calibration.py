"""One threshold set for a range of operating points, validated on held-out runs at each.

A *detector* turns a residual record ``r`` (N, nr) into alarms per channel, restarting
after each alarm (the runtime's CUSUM with ``reset``): :class:`CusumDetector` (the Rust
runtime's per-sample CUSUM on chosen channels) and :class:`GlrDetector` (the windowed GLR
of :mod:`fdcontrol.detection.glr`). Given fault-free calibration runs at every operating
point, :func:`calibrate_over_points` chooses per channel the smallest ``h`` at which *every*
point raises at most the target number of alarms (the largest of the points' own
thresholds, each found by bisection on its alarm count); :func:`validate` counts alarms on
other runs (held out: other seeds, and points that were not calibrated on) and gives each
point's rate with the interval of :func:`fdcontrol.detection.calibration.run_rate`;
:func:`delays` gives the detection delays of faulty runs. Rates in alarms per hour per
channel; times in samples unless named ``_s``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fdcontrol.detection.calibration import (
    BISECTION_STEPS,
    HOUR,
    RateEstimate,
    run_rate,
)
from fdcontrol.detection.glr import GlrChannel, glr_alarms, prefix_maxima
from fdcontrol.errors import ParameterError
from fdcontrol.runtime import Cusum

__all__ = [
    "CusumDetector",
    "GlrDetector",
    "PointValidation",
    "calibrate_over_points",
    "delays",
    "validate",
]

_NO_ALARM = 1e300


@dataclass(frozen=True)
class CusumDetector:
    """The runtime's two-sided CUSUM with reset on ``channels`` of ``r``: drift ``k`` and
    standardisation ``mu0``, ``sigma`` per channel (as the controller file's ``cusum``)."""

    channels: tuple[int, ...]
    k: np.ndarray
    mu0: np.ndarray
    sigma: np.ndarray
    name: str = "CUSUM"

    def prepare(self, r: np.ndarray) -> np.ndarray:
        """The record itself (the CUSUM is fast enough to rerun at every threshold)."""
        return r

    def _cusum(self, h) -> Cusum:
        return Cusum(k=self.k, h=h, mu0=self.mu0, sigma=self.sigma, reset=True)

    def maxima(self, r: np.ndarray) -> np.ndarray:
        """Largest ``max(g+, g−)`` per channel (no alarm)."""
        out = Cusum(k=self.k, h=_NO_ALARM, mu0=self.mu0, sigma=self.sigma, reset=False).run(
            r[:, self.channels]
        )
        return np.maximum(out.g_pos.max(axis=0), out.g_neg.max(axis=0))

    def alarms(self, r: np.ndarray, h) -> list[list[int]]:
        """Alarm samples of each channel at thresholds ``h``."""
        found: list[list[int]] = [[] for _ in self.channels]
        for a in self._cusum(h).run(r[:, self.channels]).alarms:
            found[a.channel].append(a.sample)
        return found

    def settings(self, h) -> list[dict]:
        """The controller file's ``cusum`` entries of these channels at ``h``."""
        h = np.broadcast_to(np.asarray(h, dtype=float), self.k.shape)
        return [
            {"mu0": float(m), "sigma": float(s), "k": float(k), "h": float(hh), "reset": True}
            | {"head_start": 0.0}
            for m, s, k, hh in zip(self.mu0, self.sigma, self.k, h, strict=True)
        ]


@dataclass(frozen=True)
class GlrDetector:
    """The windowed GLR (G1) on ``channels`` of ``r``, one signature per channel, on
    ``(r − mu0) / sigma``."""

    channels: tuple[int, ...]
    signatures: tuple[GlrChannel, ...]
    mu0: np.ndarray
    sigma: np.ndarray
    name: str = "GLR"

    def _standard(self, r: np.ndarray, i: int) -> np.ndarray:
        return (r[:, self.channels[i]] - self.mu0[i]) / self.sigma[i]

    def prepare(self, r: np.ndarray) -> list[np.ndarray]:
        """The record's prefix maxima per channel (:func:`~fdcontrol.detection.glr.prefix_maxima`),
        to count alarms at many thresholds without recomputing (G1)."""
        return [prefix_maxima(g, self._standard(r, i)) for i, g in enumerate(self.signatures)]

    def maxima(self, r) -> np.ndarray:
        prepared = r if isinstance(r, list) else self.prepare(r)
        return np.array([float(p[-1].max()) for p in prepared])

    def alarms(self, r, h) -> list[list[int]]:
        """Alarm samples per channel; ``r`` a record or its :meth:`prepare`."""
        prepared = r if isinstance(r, list) else self.prepare(r)
        h = np.broadcast_to(np.asarray(h, dtype=float), (len(self.channels),))
        return [
            glr_alarms(g, None, float(h[i]), prefix=p)
            for i, (g, p) in enumerate(zip(self.signatures, prepared, strict=True))
        ]


def _counts(detector, runs: Sequence[np.ndarray], h) -> np.ndarray:
    """Total alarms per channel over ``runs``."""
    return np.sum([[len(a) for a in detector.alarms(r, h)] for r in runs], axis=0)


def threshold_at_point(detector, runs: Sequence[np.ndarray], allowed: float) -> np.ndarray:
    """Per channel the smallest ``h`` (bisection, 2^-30 of the bracket) at which the
    detector raises at most ``allowed`` alarms over ``runs``; the bracket starts at the
    largest run maximum (no alarm at all) and 0.

    Each step counts alarms only on the runs whose statistic, never restarted, reaches the
    step's ``h`` on some channel: up to its first alarm the restarted statistic is the
    unrestarted one, so a run that stays below ``h`` raises none there (the counts, hence
    ``h``, are those of counting every run)."""
    maxima = np.array([detector.maxima(r) for r in runs])
    high = maxima.max(axis=0) * (1 + 1e-9) + 1e-12
    low = np.zeros_like(high)
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (low + high)
        live = [r for r, m in zip(runs, maxima, strict=True) if np.any(m >= mid)]
        counts = _counts(detector, live, mid) if live else np.zeros(len(mid))
        ok = counts <= allowed
        low, high = np.where(ok, low, mid), np.where(ok, mid, high)
    return high


@dataclass(frozen=True)
class RangeThresholds:
    """Thresholds over the points: ``h`` (per channel) and each point's own."""

    h: np.ndarray
    per_point: dict
    false_alarm_rate: float
    runs_per_point: int


def calibrate_over_points(
    detector,
    runs_by_point: Mapping[object, Sequence[np.ndarray]],
    false_alarm_rate: float,
    run_hours: float,
) -> RangeThresholds:
    """One threshold set for all points: per channel the largest of the points' thresholds
    for at most ``false_alarm_rate`` alarms/h/channel over their calibration runs (each of
    ``run_hours`` monitored hours)."""
    if not (np.isfinite(false_alarm_rate) and false_alarm_rate > 0):
        raise ParameterError(f"`false_alarm_rate` = {false_alarm_rate!r}: need finite > 0")
    per_point = {}
    sizes = {len(v) for v in runs_by_point.values()}
    if not runs_by_point or 0 in sizes:
        raise ParameterError("`runs_by_point` needs at least one run at every point")
    for point, runs in runs_by_point.items():
        allowed = false_alarm_rate * len(runs) * run_hours
        prepared = [detector.prepare(r) for r in runs]
        per_point[point] = threshold_at_point(detector, prepared, allowed)
        del prepared
    h = np.max(np.array(list(per_point.values())), axis=0)
    return RangeThresholds(h, per_point, false_alarm_rate, max(sizes))


@dataclass(frozen=True)
class PointValidation:
    """Held-out false-alarm rates of one point, per channel, and the any-channel rate."""

    point: object
    rates: list[RateEstimate]
    any_channel: RateEstimate

    @property
    def worst(self) -> RateEstimate:
        return max(self.rates, key=lambda e: e.rate)


def validate(
    detector, h, runs_by_point: Mapping[object, Sequence[np.ndarray]], run_hours: float
) -> list[PointValidation]:
    """Alarm rates at ``h`` on held-out runs at each point."""
    out = []
    for point, runs in runs_by_point.items():
        counts = np.array([[len(a) for a in detector.alarms(r, h)] for r in runs])
        rates = [run_rate(col, run_hours) for col in counts.T]
        out.append(PointValidation(point, rates, run_rate(counts.sum(axis=1), run_hours)))
    return out


def delays(detector, h, runs: Sequence[np.ndarray], onset: int) -> tuple[list[int], int]:
    """Samples from ``onset`` to the first alarm of any channel at or after it in each run,
    and the number of runs without one (missed)."""
    found, missed = [], 0
    for r in runs:
        after = [s for a in detector.alarms(r, h) for s in a if s >= onset]
        if after:
            found.append(min(after) - onset)
        else:
            missed += 1
    return found, missed


def run_hours_of(samples: int, warmup: int, dt: float) -> float:
    """Monitored hours of a run of ``samples`` with ``warmup`` unmonitored ones."""
    return (samples - warmup) * dt / HOUR
