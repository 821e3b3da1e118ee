"""What a fleet's alarms say: persistent faults (*findings*) and the false-alarm rate outside
them, per vehicle and for the fleet, with the interval of
:func:`fdcontrol.detection.calibration.run_rate`. Which fault input (sensor) the findings
point at, and which injected faults of a ``truth.json`` they found, is
:mod:`fdcontrol.fleet.attribution`'s.

A CUSUM with reset keeps alarming while a fault persists (its statistic climbs back over
``h`` within the detection delay after every reset), while false alarms of a calibrated
detector are rare and scattered. A *finding* of a channel is a burst of at least
``min_alarms`` alarms, each within ``gap`` seconds of the previous one; its onset is the
onset estimate of its first alarm (Page's: the last time that statistic was zero), else that
alarm's time. A channel is *exposed* from the partition's first row to its first finding's
first alarm (to the last row when it has none: a fault is taken to persist); its false alarms
are its alarms in that time. Rates are alarms per hour per channel.

The intervals are Fay and Feuer's for clustered counts (``run_rate``: the count's variance
from the spread of independent runs' counts). For the fleet the runs are the vehicles (each
with its own load and speed, as each calibration run drew its own); for one vehicle they are
:data:`SEGMENT`-second pieces of its exposure (the calibration's run length, long against the
residuals' correlation time), the count of a piece summed over its channels (alarms of two
channels at once count as one cluster). ``run_rate`` takes runs of one length: runs of unequal
exposure (a partition's last piece, the pieces after a channel's finding, vehicles of unequal
hours) are given their mean exposure, so the rate is exactly the count over the exposure and
the interval is wider by the spread the unequal exposures add to the counts.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Finding", "FleetFindings", "burst_findings", "find", "segment_counts"]

#: Alarms of a burst that make it a finding.
MIN_ALARMS = 20
#: Largest gap between two alarms of one burst (s).
GAP = 5.0
#: Length of the pieces of a vehicle's exposure that are the runs of its interval (s).
SEGMENT = 60.0


@dataclass(frozen=True)
class Finding:
    """A persistent fault of one residual channel of one partition; times in seconds since
    00:00 UTC of ``date``."""

    vehicle: str
    date: str
    channel: str
    onset: float
    first_alarm: float
    last_alarm: float
    alarms: int


def burst_findings(
    t: np.ndarray, onset_t: np.ndarray, *, min_alarms: int = MIN_ALARMS, gap: float = GAP
) -> list[tuple[int, int]]:
    """``(first, last)`` alarm indices of each burst of ``t`` (sorted alarm times, s) of at
    least ``min_alarms`` alarms with gaps of at most ``gap`` seconds."""
    if t.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(t) > gap)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [t.size - 1]])
    return [(int(a), int(b)) for a, b in zip(starts, ends, strict=True) if b - a + 1 >= min_alarms]


def segment_counts(
    t0: float, t1: float, alarms: list[np.ndarray], ends: list[float], segment: float = SEGMENT
) -> tuple[np.ndarray, np.ndarray]:
    """The runs of a partition spanning ``[t0, t1]`` (s): pieces of ``segment`` seconds from
    ``t0`` (the last one shorter); per piece the false alarms (``alarms``: each channel's
    alarm times, s, all before its exposure's end) and the exposure in channel-hours (channel
    ``c`` exposed until ``ends[c]``). Pieces without exposure are left out."""
    if not t1 > t0:
        return np.zeros(0, dtype=int), np.zeros(0)
    n = math.ceil((t1 - t0) / segment)
    a = t0 + segment * np.arange(n)
    b = np.minimum(a + segment, t1)
    exposure = np.zeros(n)
    counts = np.zeros(n, dtype=int)
    for times, end in zip(alarms, ends, strict=True):
        exposure += np.clip(np.minimum(b, end) - a, 0.0, None) / 3600.0
        index = np.clip(np.floor((times - t0) / segment).astype(int), 0, n - 1)
        counts += np.bincount(index, minlength=n)
    keep = exposure > 0
    return counts[keep], exposure[keep]


def _estimate(counts, exposures, confidence: float):
    """``run_rate`` of runs with ``counts`` over ``exposures`` (hours each; the mean given to
    every run, module docstring); no exposure gives a NaN rate."""
    from fdcontrol.detection.calibration import RateEstimate, run_rate

    counts, exposures = np.asarray(counts), np.asarray(exposures, dtype=float)
    if counts.size == 0 or not exposures.sum() > 0:
        return RateEstimate(int(counts.sum()), 0.0, math.nan, math.nan, math.nan, confidence)
    return run_rate(counts, float(exposures.mean()), confidence)


@dataclass
class FleetFindings:
    """The findings, and the false alarms outside them, of a fleet's alarms; ``segments``
    holds each vehicle's runs (counts, exposures in channel-hours, :func:`segment_counts`)."""

    findings: list[Finding]
    false_alarms: int
    exposure_hours: float
    per_vehicle: dict[str, tuple[int, float]]
    per_channel: dict[str, tuple[int, float]]
    segments: dict[str, tuple[np.ndarray, np.ndarray]]

    @property
    def false_alarm_rate(self) -> float:
        return self.false_alarms / self.exposure_hours if self.exposure_hours > 0 else math.nan

    def vehicle_estimate(self, vehicle: str, confidence: float = 0.95):
        """``vehicle``'s rate (per hour per channel) with the interval of ``run_rate`` on its
        :data:`SEGMENT`-second runs."""
        counts, exposures = self.segments[vehicle]
        return _estimate(counts, exposures, confidence)

    def rate_estimate(self, confidence: float = 0.95):
        """The fleet's rate (per hour per channel) with the interval of ``run_rate`` on the
        vehicles as runs; with one vehicle, that vehicle's."""
        exposed = [v for v, (_, h) in self.per_vehicle.items() if h > 0]
        if len(exposed) == 1:
            return self.vehicle_estimate(exposed[0], confidence)
        counts = [self.per_vehicle[v][0] for v in exposed]
        return _estimate(counts, [self.per_vehicle[v][1] for v in exposed], confidence)


def find(out: Path, partitions: list[dict], *, min_alarms: int = MIN_ALARMS, gap: float = GAP):
    """The findings of the run in ``out``: ``partitions`` are the rows of
    ``partitions.parquet``; each ok partition's alarms are read from its own file (one
    partition in memory at a time)."""
    import pyarrow.parquet as pq

    findings: list[Finding] = []
    per_vehicle: dict[str, tuple[int, float]] = {}
    per_channel: dict[str, tuple[int, float]] = {}
    pieces: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for p in partitions:
        if p["status"] != "ok":
            continue
        t0, t1 = p["t_first"], p["t_last"]
        path = out / "partitions" / f"vehicle={p['vehicle']}" / f"date={p['date']}"
        table = pq.read_table(path / "alarms.parquet", columns=["channel", "t", "onset_t"])
        names = np.array(table.column("channel").to_pylist(), dtype=object)
        t = table.column("t").to_numpy()
        onset = table.column("onset_t").to_numpy(zero_copy_only=False)
        false_times, ends = [], []
        for channel in json.loads(p["alarms_by_channel"]):
            sel = names == channel
            ct, co = t[sel], onset[sel]
            bursts = burst_findings(ct, co, min_alarms=min_alarms, gap=gap)
            for a, b in bursts:
                first = float(co[a]) if np.isfinite(co[a]) else float(ct[a])
                findings.append(
                    Finding(
                        p["vehicle"],
                        p["date"],
                        channel,
                        first,
                        float(ct[a]),
                        float(ct[b]),
                        b - a + 1,
                    )
                )
            end = float(ct[bursts[0][0]]) if bursts else t1
            false_times.append(ct[ct < end] if bursts else ct)
            ends.append(end)
            count, hours = per_channel.get(channel, (0, 0.0))
            here = false_times[-1].size, max(end - t0, 0.0) / 3600.0
            per_channel[channel] = (count + here[0], hours + here[1])
        counts, exposures = segment_counts(t0, t1, false_times, ends) if ends else ((), ())
        pieces.setdefault(p["vehicle"], []).append((np.asarray(counts), np.asarray(exposures)))
        count, hours = per_vehicle.get(p["vehicle"], (0, 0.0))
        per_vehicle[p["vehicle"]] = (
            count + sum(x.size for x in false_times),
            hours + sum(max(e - t0, 0.0) for e in ends) / 3600.0,
        )
    segments = {
        v: (
            np.concatenate([c for c, _ in parts]).astype(int),
            np.concatenate([e for _, e in parts]).astype(float),
        )
        for v, parts in pieces.items()
    }
    false_alarms = sum(c for c, _ in per_vehicle.values())
    exposure = sum(h for _, h in per_vehicle.values())
    return FleetFindings(findings, false_alarms, exposure, per_vehicle, per_channel, segments)
