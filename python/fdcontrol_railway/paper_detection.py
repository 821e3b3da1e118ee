"""Step 6 of ``fdcontrol reproduce``: the paper's detection, a two-sided CUSUM on the residual.

The thresholds follow the false-alarm target by Siegmund's rule
(:mod:`fdcontrol.detection.rules`), with the drift tuned to the smallest fault of interest;
the alarms come from the runtime's CUSUM (:class:`fdcontrol.runtime.Cusum`) on the simulated
residual, and the report lists the first alarm after each fault.
"""

from __future__ import annotations

import numpy as np

from fdcontrol.detection.rules import arl0_two_sided, correlation_time, threshold_for_arl0
from fdcontrol.systems import faults
from fdcontrol_railway.report import Alarm, DetectionSection, FirstAlarm, SimulationSection

#: Smallest deflection-sensor fault the CUSUM is tuned to detect (m): 1 cm, about the RMS
#: suspension deflection of the passive vehicle, 1 % of the paper's unit faults.
MIN_FAULT = 0.01
#: False-alarm target: mean time between false alarms of each residual channel (s).
FALSE_ALARM_SECONDS = 3600.0
#: Smallest threshold used (units of sigma): where Siegmund's ARL at h = H_FLOOR already
#: exceeds the target, h = H_FLOOR.
H_FLOOR = 1.0
#: The textbook drift (units of sigma), run for comparison on the fault-free residual.
TEXTBOOK_K = 0.5


def _threshold(k: float, arl0: float) -> float:
    """``h`` for the false-alarm target, or :data:`H_FLOOR` when ``h = H_FLOOR`` meets it."""
    if arl0_two_sided(k, H_FLOOR) >= arl0:
        return H_FLOOR
    return threshold_for_arl0(k, arl0)


def _alarms(r: np.ndarray, dt: float, mu0, sigma, k, h) -> list[Alarm]:
    """The runtime's CUSUM on residual ``r`` without reset: one alarm per upward crossing."""
    from fdcontrol.runtime import Cusum

    cusum = Cusum(k=list(k), h=list(h), mu0=list(mu0), sigma=list(sigma), reset=False)
    return [
        Alarm(
            channel=a.channel,
            direction=a.direction,
            sample=a.sample,
            time=a.sample * dt,
            onset_time=None if a.onset is None else a.onset * dt,
        )
        for a in cusum.run(r).alarms
    ]


def _first_alarms(alarms: list[Alarm]) -> dict[str, FirstAlarm | None]:
    """The first alarm on each fault's channel at or after its onset."""
    first: dict[str, FirstAlarm | None] = {}
    for event, channel, time_s, magnitude in (
        ("f3", 0, faults.PAPER_F3_TIME, faults.PAPER_F3_MAGNITUDE),
        ("f4", 1, faults.PAPER_F4_TIME, faults.PAPER_F4_MAGNITUDE),
    ):
        hits = [a for a in alarms if a.channel == channel and a.time >= time_s]
        first[event] = (
            FirstAlarm(
                channel=channel,
                direction=hits[0].direction,
                expected_direction="up" if magnitude > 0 else "down",
                alarm_time=hits[0].time,
                delay=hits[0].time - time_s,
            )
            if hits
            else None
        )
    return first


def detection_step(sim: SimulationSection) -> DetectionSection:
    """Step 5: per-sample CUSUM on each residual (the runtime's, so a replay gives the same
    alarms).

    ``mu0``, ``sigma`` per channel from the independent calibration run; drift
    ``k = MIN_FAULT / (2 sigma)`` (the classical choice for detecting a mean shift of
    ``MIN_FAULT``); ``h`` from the false-alarm target by Siegmund's approximation, floored
    at :data:`H_FLOOR` (used where that threshold already meets the target).
    """
    from fdcontrol.runtime import Cusum

    r_cal, dt = sim.calib.r, sim.dt
    mu0 = r_cal.mean(axis=0)
    sigma = r_cal.std(axis=0, ddof=1)
    k = MIN_FAULT / (2.0 * sigma)
    arl0 = FALSE_ALARM_SECONDS / dt
    h = np.array([_threshold(ki, arl0) for ki in k])
    clean_alarms = _alarms(sim.clean.r, dt, mu0, sigma, k, h)
    faulty_alarms = _alarms(sim.faulty.r, dt, mu0, sigma, k, h)
    # The textbook tuning (k = 0.5, h from the same target assuming independent samples) on
    # the same fault-free run, to show what the residual's correlation does to it.
    h_textbook = threshold_for_arl0(TEXTBOOK_K, arl0)
    textbook = Cusum(k=TEXTBOOK_K, h=h_textbook, mu0=list(mu0), sigma=list(sigma), reset=True)
    wrong_channel = [
        a
        for a in faulty_alarms
        if (a.channel == 0 and a.time < faults.PAPER_F3_TIME)
        or (a.channel == 1 and a.time < faults.PAPER_F4_TIME)
    ]
    return DetectionSection(
        min_fault=MIN_FAULT,
        false_alarm_target_seconds=FALSE_ALARM_SECONDS,
        arl0_samples=arl0,
        h_floor=H_FLOOR,
        mu0=[float(v) for v in mu0],
        sigma=[float(v) for v in sigma],
        k=[float(v) for v in k],
        h=[float(v) for v in h],
        correlation_time_seconds=correlation_time(r_cal) * dt,
        dt=dt,
        textbook_k=TEXTBOOK_K,
        textbook_h=h_textbook,
        textbook_false_alarms_fault_free=len(textbook.run(sim.clean.r).alarms),
        false_alarms_fault_free=len(clean_alarms),
        alarms_before_first_fault=sum(a.time < faults.PAPER_F3_TIME for a in faulty_alarms),
        alarms_before_own_fault=len(wrong_channel),
        first_alarm_after=_first_alarms(faulty_alarms),
        alarm_count_faulty=len(faulty_alarms),
        alarms_faulty_first=faulty_alarms[:20],
        alarms=faulty_alarms,
    )
