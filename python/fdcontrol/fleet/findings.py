"""What a fleet's alarms say: persistent faults (*findings*) and the false-alarm rate outside
them. Which fault input (sensor) the findings point at, and which injected faults of a
``truth.json`` they found, is :mod:`fdcontrol.fleet.attribution`'s.

A CUSUM with reset keeps alarming while a fault persists (its statistic climbs back over
``h`` within the detection delay after every reset), while false alarms of a calibrated
detector are rare and scattered. A *finding* of a channel is a burst of at least
``min_alarms`` alarms, each within ``gap`` seconds of the previous one; its onset is the
onset estimate of its first alarm (Page's: the last time that statistic was zero), else that
alarm's time. Every alarm outside the findings is a false alarm; the exposure of a channel
is its replayed hours less the time from each of its findings' first alarm to the end of the
partition (the fault is taken to persist). Rates are alarms per hour per channel.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Finding", "FleetFindings", "burst_findings", "find"]

#: Alarms of a burst that make it a finding.
MIN_ALARMS = 20
#: Largest gap between two alarms of one burst (s).
GAP = 5.0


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


@dataclass
class FleetFindings:
    """The findings, and the false alarms outside them, of a fleet's alarms."""

    findings: list[Finding]
    false_alarms: int
    exposure_hours: float
    per_vehicle: dict[str, tuple[int, float]]
    per_channel: dict[str, tuple[int, float]]

    @property
    def false_alarm_rate(self) -> float:
        return self.false_alarms / self.exposure_hours if self.exposure_hours > 0 else math.nan

    def rate_estimate(self, confidence: float = 0.95):
        """The rate with a t interval from the vehicles' rates (independent vehicles), as
        :func:`fdcontrol.detection.calibration.run_rate` does with runs of equal length;
        the exact Poisson interval when there are no false alarms or one vehicle."""
        import scipy.stats

        from fdcontrol.detection.calibration import RateEstimate, poisson_rate

        counts = np.array([c for c, _ in self.per_vehicle.values()], dtype=float)
        hours = np.array([h for _, h in self.per_vehicle.values()], dtype=float)
        if not hours.sum() > 0:  # no partition replayed: no exposure, no rate
            return RateEstimate(0, 0.0, math.nan, math.nan, math.nan, confidence)
        if counts.sum() == 0 or counts.size < 2:
            return poisson_rate(int(counts.sum()), float(hours.sum()), confidence)
        rates = counts / hours
        rate = counts.sum() / hours.sum()
        se = rates.std(ddof=1) / math.sqrt(rates.size)
        half = scipy.stats.t.ppf(0.5 + confidence / 2, rates.size - 1) * se
        return RateEstimate(
            int(counts.sum()),
            float(hours.sum()),
            rate,
            max(rate - half, 0.0),
            rate + half,
            confidence,
        )


def find(out: Path, partitions: list[dict], *, min_alarms: int = MIN_ALARMS, gap: float = GAP):
    """The findings of the run in ``out``: ``partitions`` are the rows of
    ``partitions.parquet``; each ok partition's alarms are read from its own file (one
    partition in memory at a time)."""
    import pyarrow.parquet as pq

    findings, false_alarms, exposure = [], 0, 0.0
    per_vehicle: dict[str, tuple[int, float]] = {}
    per_channel: dict[str, tuple[int, float]] = {}
    for p in partitions:
        if p["status"] != "ok":
            continue
        hours = p["hours"] or 0.0
        path = out / "partitions" / f"vehicle={p['vehicle']}" / f"date={p['date']}"
        table = pq.read_table(path / "alarms.parquet", columns=["channel", "t", "onset_t"])
        channels = json.loads(p["alarms_by_channel"])
        names = np.array(table.column("channel").to_pylist(), dtype=object)
        t = table.column("t").to_numpy()
        onset = table.column("onset_t").to_numpy(zero_copy_only=False)
        fa, exp = 0, 0.0
        for channel in channels:
            sel = names == channel
            ct, co = t[sel], onset[sel]
            bursts = burst_findings(ct, co, min_alarms=min_alarms, gap=gap)
            in_burst = np.zeros(ct.size, dtype=bool)
            lost = 0.0
            for a, b in bursts:
                in_burst[a : b + 1] = True
                findings.append(
                    Finding(
                        p["vehicle"],
                        p["date"],
                        channel,
                        float(co[a]) if np.isfinite(co[a]) else float(ct[a]),
                        float(ct[a]),
                        float(ct[b]),
                        b - a + 1,
                    )
                )
            if bursts:
                lost = p["t_last"] - float(ct[bursts[0][0]])
            here = (int((~in_burst).sum()), max(hours - lost / 3600.0, 0.0))
            fa, exp = fa + here[0], exp + here[1]
            count, h = per_channel.get(channel, (0, 0.0))
            per_channel[channel] = (count + here[0], h + here[1])
        false_alarms += fa
        exposure += exp
        count, h = per_vehicle.get(p["vehicle"], (0, 0.0))
        per_vehicle[p["vehicle"]] = (count + fa, h + exp)
    return FleetFindings(findings, false_alarms, exposure, per_vehicle, per_channel)
