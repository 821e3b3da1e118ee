"""The detection step of ``fdcontrol reproduce`` for the deployable controller: the whitened
residual folded into the shipped schedule, one CUSUM threshold set calibrated over the
operating range, validated on held-out runs at every point, and the controller that ships
(``controller.json``) rewritten with it.

It is :func:`fdcontrol_railway.detection_range.study` on the shipped controller and the ECU
plant (:func:`fdcontrol_railway.ecu.ecu_plant`: 10 Hz actuators, track at speed, sensor
noise), with the two CUSUMs the runtime runs (the raw one on the fault estimates ``r_f3``,
``r_f4`` and the whitened one on their innovations ``w_f3``, ``w_f4``; the GLR comparison
stays in ``fdcontrol evaluate --range``) and fewer calibration runs than that command's
defaults (:data:`REPRODUCE_RUNS`): 0.5 h of fault-free data per grid point to calibrate (a
quarter of the ten expected exceedances of :func:`fdcontrol.detection.calibration.
runs_needed`, so the thresholds are noisier than ``fdcontrol evaluate --range``'s), 1 h per
point held out (400 runs of 9 s monitored), so that the 95 % upper bound of Fay and Feuer's
interval (:func:`fdcontrol.detection.calibration.run_rate`) proves ≤ 10 /h with up to three
alarms in different runs (3.7, 5.6, 7.2, 8.8 /h for 0-3; 10.2 /h for 4); with 0.5 h (200
runs) only a point without alarms proves it (7.4 /h; one alarm gives 11.1 /h).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fdcontrol.detection.calibration import run_rate
from fdcontrol.errors import ParameterError
from fdcontrol_railway import detection_range as dr
from fdcontrol_railway.deployable_isolation import IsolationStatement, isolation_statement
from fdcontrol_railway.deployable_report import (
    FORCE_LIMIT_RMS,
    RESIDUAL_ERROR_LIMIT,
    DeployableSection,
)
from fdcontrol_railway.ecu import ecu_plant
from fdcontrol_railway.report import INTERNAL, Section

#: The tests calibrated (both go into the controller file's ``cusum``).
TESTS = ("raw CUSUM", "whitened CUSUM")
#: The test the verdicts are about (the one issue 26 ships, docs/evaluation.md).
SHIPPED_TEST = "whitened CUSUM"
#: Biases of the delay table (m) and the done-when limits of issue 26 on their median delay (s).
DELAY_LIMITS = {0.001: 0.100, 0.003: 0.020}
#: Issue 26's false-alarm requirement (alarms/h/channel).
FALSE_ALARM_RATE = 10.0


@dataclass(frozen=True)
class DetectionRuns:
    """Sizes of the study: fault-free runs per grid point to calibrate on, held-out runs per
    point, faulty runs per (point, sensor, bias); every run 10 s at 1 kHz, 9 s monitored."""

    calibration: int = 200
    validation: int = 400
    faults: int = 20

    def __post_init__(self) -> None:
        for name in ("calibration", "validation", "faults"):
            value = getattr(self, name)
            if not (isinstance(value, int) and 1 <= value < 10_000):
                raise ParameterError(
                    f"`{name}` = {value!r} runs: need an integer in [1, 10000) (the study's "
                    "seed sets are disjoint below 10^4 runs)"
                )


#: The sizes ``fdcontrol reproduce`` runs.
REPRODUCE_RUNS = DetectionRuns()


@dataclass
class HeldOutRow(Section):
    """Held-out false alarms/h of the shipped test at one point: the highest channel's rate
    and its interval's lower end, and the highest 95 % upper bound of any channel (the
    intervals are per point and channel, not simultaneous)."""

    point: str
    on_grid: bool
    rate: float
    low: float
    high: float


@dataclass
class DelayRow(Section):
    """Delays of one bias on one deflection sensor at one point, shipped test (s): the median
    and 95th percentile over all runs, a missed run counting as an infinite delay (``None``
    when that percentile is a miss)."""

    point: str
    sensor: str
    bias: float
    median_delay: float | None
    p95_delay: float | None
    missed: int
    runs: int


@dataclass
class DeployableDetectionSection(Section):
    """The shipped controller's detection over the operating range."""

    test: str
    channels: list[str]
    k: list[float]
    h: list[float]
    raw_k: list[float]
    raw_h: list[float]
    false_alarm_rate: float
    calibrated_rate: float
    calibration_runs: int
    validation_runs: int
    fault_runs: int
    run_seconds: float
    held_out: list[HeldOutRow]
    delays: list[DelayRow]
    worst_rate: float
    worst_high: float
    points_proved: int
    #: The most alarms (each in its own run) with which a point's 95 % upper bound still
    #: proves the requirement, for ``validation_runs`` held-out runs (:func:`provable_alarms`).
    provable_alarms: int
    worst_median_delay: dict[str, float | None]
    controller_file: str
    seconds: float
    controller: object = field(default=None, repr=False, metadata=INTERNAL)
    files: dict[str, Path] = field(default_factory=dict, repr=False, metadata=INTERNAL)
    #: The sections the done-when table reads: the ECU check's and the paper controller's
    #: detection (step 10).
    check: DeployableSection | None = field(default=None, repr=False, metadata=INTERNAL)
    paper_detection: object = field(default=None, repr=False, metadata=INTERNAL)
    #: The structure of the 6 faults on both controllers' plants (the done-when table's
    #: isolation row; none: the row is left out).
    isolation: IsolationStatement | None = None

    def markdown(self) -> list[str]:
        def ms(x: float | None) -> str:
            return "missed" if x is None else f"{1e3 * x:.0f}"

        limits = ", ".join(
            f"≤ {1e3 * limit:g} ms for {1e3 * size:g} mm" for size, limit in DELAY_LIMITS.items()
        )
        lines = [
            "## Detection of the deployable controller over the operating range",
            "",
            "<!-- measured: fdcontrol reproduce -->",
            f"`{self.controller_file}` carries the detection that ships: the residuals "
            "`r_f3, r_f4` (fault estimates, m) and `w_f3, w_f4` (their normalised "
            "innovations, the exact innovations filter of the loop at +20 % / 50 m/s folded "
            "into the controller), with one CUSUM threshold set for the whole range "
            "(`fdcontrol_railway.deployable_detection`, `detection_range.study` on the ECU "
            f"plant). Calibrated for {self.calibrated_rate:g} alarms/h/channel on "
            f"{self.calibration_runs} fault-free runs of {self.run_seconds:g} s per grid "
            f"point; validated on {self.validation_runs} other runs per point, on the grid "
            f"and off it; {self.fault_runs} faulty runs per case ({self.seconds:.0f} s). "
            f"Requirement: ≤ {self.false_alarm_rate:g} false alarms/h/channel; median delay "
            f"{limits} (a missed run counts as an infinite delay). With "
            f"{self.validation_runs} held-out runs a point's 95 % upper bound is within the "
            f"requirement when it has at most {self.provable_alarms} alarms, each in its own "
            "run; the calibration runs are fewer than the ten "
            "expected exceedances `runs_needed` asks (`fdcontrol evaluate --range` runs "
            "that).",
            "",
            f"Shipped test: {self.test} on {', '.join(self.channels)}, k = "
            f"{', '.join(f'{v:.3g}' for v in self.k)} σ, h = "
            f"{', '.join(f'{v:.4g}' for v in self.h)} σ (the raw CUSUM on the estimates, "
            f"also in the file: k = {', '.join(f'{v:.3g}' for v in self.raw_k)} σ, h = "
            f"{', '.join(f'{v:.4g}' for v in self.raw_h)} σ). Worst held-out rate "
            f"{self.worst_rate:.3g} /h; the 95 % upper bound is within the requirement at "
            f"{self.points_proved} of {len(self.held_out)} points (worst "
            f"{self.worst_high:.3g} /h).",
            "",
            "| point | on grid | false alarms/h, worst channel [95 %] | "
            + " | ".join(
                f"{1e3 * s:g} mm: median delay (ms) Zl / Zr, P(miss)" for s in DELAY_LIMITS
            )
            + " |",
            "|---|---|---|" + "---|" * len(DELAY_LIMITS),
        ]
        for row in self.held_out:
            cells = []
            for size in DELAY_LIMITS:
                here = [d for d in self.delays if d.point == row.point and d.bias == size]
                missed = sum(d.missed for d in here) / sum(d.runs for d in here)
                cells.append(" / ".join(ms(d.median_delay) for d in here) + f", {missed:.2f}")
            lines.append(
                f"| {row.point} | {'yes' if row.on_grid else 'no'} | {row.rate:.3g} "
                f"[{row.low:.3g}, {row.high:.3g}] | " + " | ".join(cells) + " |"
            )
        lines.append("")
        if self.check is not None and self.paper_detection is not None:
            lines += done_when_markdown(self.check, self, self.paper_detection)
        return lines


def _seconds(found: list[int], missed: int, dt: float, q: float) -> float | None:
    """The ``q`` th percentile (s) of the delays ``found`` (samples) and ``missed`` infinite
    ones, ``None`` when it is a miss: numpy's (linear) percentile without misses, else the
    run's delay at or above the percentile (a delay is not interpolated towards a miss)."""
    if missed == 0:
        return float(np.percentile(found, q)) * dt if found else None
    value = float(np.percentile([*found, *[math.inf] * missed], q, method="higher"))
    return None if math.isinf(value) else value * dt


def detection_step(
    out: Path,
    check: DeployableSection,
    paper_detection=None,
    *,
    runs: DetectionRuns = REPRODUCE_RUNS,
    seed: int = 0,
    progress=None,
) -> DeployableDetectionSection:
    """Calibrate and validate the detection of the controller that ships (``check.controller``,
    the previous step's) over the range and write its detection controller to
    ``out / "controller.json"``; ``paper_detection``: step 10's section, for the done-when
    table (none without it)."""
    start = time.perf_counter()
    result = dr.study(
        check.controller,
        ecu_plant,
        test_names=TESTS,
        calibration_runs=runs.calibration,
        validation_runs=runs.validation,
        fault_runs=runs.faults,
        bias_sizes=tuple(DELAY_LIMITS),
        false_alarm_rate=FALSE_ALARM_RATE,
        seed=seed,
        progress=progress,
    )
    plant = ecu_plant(0.0, 55.0)
    path = dr.save_detection_controller(out / "controller.json", result, plant)
    seconds = time.perf_counter() - start
    dt = result["runs"].dt
    shipped, raw = result["tests"][SHIPPED_TEST], result["tests"]["raw CUSUM"]
    points = result["grid"] + result["off_grid"]
    held_out = []
    for point, validation in zip(points, result["held_out"][SHIPPED_TEST], strict=True):
        # the channel with the highest rate, and the highest upper bound of any channel
        worst = validation.worst
        high = max(e.high for e in validation.rates)
        held_out.append(
            HeldOutRow(str(point), point in result["grid"], worst.rate, worst.low, high)
        )
    names = list(plant.output_names)
    delays = []
    for (point, sensor, size), (found, missed) in result["delays"][SHIPPED_TEST].items():
        delays.append(
            DelayRow(
                point=str(point),
                sensor=names[sensor],
                bias=size,
                median_delay=_seconds(found, missed, dt, 50),
                p95_delay=_seconds(found, missed, dt, 95),
                missed=missed,
                runs=len(found) + missed,
            )
        )
    worst_delay: dict[str, float | None] = {}
    for size in DELAY_LIMITS:
        medians = [d.median_delay for d in delays if d.bias == size]
        worst_delay[f"{1e3 * size:g} mm"] = (
            None if any(m is None for m in medians) else max(m for m in medians if m is not None)
        )
    faults = [f"w_{f}" for f in list(plant.fault_names)[: len(shipped.channels)]]
    return DeployableDetectionSection(
        test=SHIPPED_TEST,
        channels=faults,
        k=[float(v) for v in shipped.k],
        h=[float(v) for v in result["thresholds"][SHIPPED_TEST].h],
        raw_k=[float(v) for v in raw.k],
        raw_h=[float(v) for v in result["thresholds"]["raw CUSUM"].h],
        false_alarm_rate=result["false_alarm_rate"],
        calibrated_rate=result["calibrated_rate"],
        calibration_runs=result["calibration_runs"],
        validation_runs=result["validation_runs"],
        fault_runs=result["fault_runs"],
        run_seconds=result["runs"].samples * dt,
        held_out=held_out,
        delays=delays,
        worst_rate=max(r.rate for r in held_out),
        worst_high=max(r.high for r in held_out),
        points_proved=sum(r.high <= FALSE_ALARM_RATE for r in held_out),
        provable_alarms=provable_alarms(
            result["validation_runs"], result["runs"].hours, FALSE_ALARM_RATE
        ),
        worst_median_delay=worst_delay,
        controller_file=path.name,
        seconds=seconds,
        controller=result["controller"],
        files={"controller": path},
        check=check,
        paper_detection=paper_detection,
        isolation=isolation_statement(),
    )


def provable_alarms(runs: int, run_hours: float, rate: float) -> int:
    """The most alarms, one per run, in ``runs`` runs of ``run_hours`` whose 95 % upper bound
    (:func:`fdcontrol.detection.calibration.run_rate`) is at most ``rate`` per hour (−1:
    not even none)."""
    best = -1
    for alarms in range(runs + 1):
        counts = [1] * alarms + [0] * (runs - alarms)
        if run_rate(counts, run_hours).high > rate:
            break
        best = alarms
    return best


def done_when_markdown(
    deployable: DeployableSection, detection: DeployableDetectionSection, evaluation
) -> list[str]:
    """Issue 26's done-when figures for the paper controller and the shipped one side by
    side, from the sections of this run: ``deployable``
    (:class:`~fdcontrol_railway.deployable_report.DeployableSection`, the ECU check),
    ``detection`` (this module's) and ``evaluation`` (step 10, the paper controller's
    detection, calibrated and measured at the nominal point only)."""
    # rows: the paper design, the unscheduled alternative, the scheduled controller
    paper = deployable.rows[0]
    shipped = deployable.rows[1 if deployable.ships == "the unscheduled controller" else 2]

    def mm(x: float) -> str:
        return "unstable" if x == float("inf") else f"{1e3 * x:.3f}"

    def kn(x: float) -> str:
        return "unstable" if x == float("inf") else f"{x:.0f}"

    ev = evaluation.result
    val = ev["calibration"]["validated"]
    worst_val = max(val, key=lambda e: e["high"])

    def paper_delay(size: float) -> str:
        rows = [d for d in ev["detections"] if d["model"] == "bias" and d["size"] == size]
        medians = [d["median_delay"] for d in rows]
        if not rows:
            return "not measured"
        if any(m is None for m in medians):
            return "missed"
        missed = max(d["missed_probability"] for d in rows)
        return (
            f"{1e3 * max(medians):.0f} (nominal point; median of the detected runs, "
            f"P(miss) ≤ {missed:.2f})"
        )

    def ours_delay(size: float) -> str:
        worst = detection.worst_median_delay[f"{1e3 * size:g} mm"]
        return (
            "missed"
            if worst is None
            else f"{1e3 * worst:.0f} (worst of {len(detection.held_out)} points)"
        )

    rows = [
        (
            "controller alone: largest pole modulus per sample (< 1)",
            f"{paper.controller_radius:.7f}",
            f"{shipped.controller_radius:.7f}",
        ),
        (
            f"unstable closed loops (lags {deployable.check_lags_ms} ms, loads "
            f"{deployable.check_loads}, measured load off by {deployable.load_errors})",
            f"{paper.unstable_loops} of {paper.loops}",
            f"{shipped.unstable_loops} of {shipped.loops}",
        ),
        (
            f"residual error RMS, worst point, load ±3 % (≤ {1e3 * RESIDUAL_ERROR_LIMIT:g} mm)",
            mm(paper.residual_error_rms_measured_load),
            mm(shipped.residual_error_rms_measured_load),
        ),
        (
            f"actuator force RMS, worst point (≤ {FORCE_LIMIT_RMS:g} N)",
            kn(paper.force_rms),
            kn(shipped.force_rms),
        ),
        (
            "held-out false alarms/h/channel [95 %] "
            f"(≤ {detection.false_alarm_rate:g} at every point)",
            f"{worst_val['rate']:.3g} [{worst_val['low']:.3g}, {worst_val['high']:.3g}] "
            "(nominal point only; calibrated there)",
            f"worst {detection.worst_rate:.3g}, upper bound ≤ {detection.false_alarm_rate:g} at "
            f"{detection.points_proved} of {len(detection.held_out)} points (worst "
            f"{detection.worst_high:.3g})",
        ),
    ]
    rows += [
        (
            f"median delay, {1e3 * size:g} mm bias on Zl/Zr (≤ {1e3 * limit:g} ms)",
            paper_delay(size),
            ours_delay(size),
        )
        for size, limit in DELAY_LIMITS.items()
    ]
    if detection.isolation is not None:
        rows.append(
            (
                "single faults on the 6 sensors and actuators (5σ bias) attributed ≥ 95 %, or "
                "the structural reason why not",
                detection.isolation.paper_cell(),
                detection.isolation.deployable_cell(),
            )
        )
    lines = [
        "## Issue 26's figures: the paper controller and the deployable one",
        "",
        "<!-- measured: fdcontrol reproduce -->",
        "From the sections above (the ECU check and the detection step; the paper "
        "controller's detection is step 10's, on the plant without actuators, at the nominal "
        "point; the isolation row is the structure matrix of the six faults, computed by "
        "`fdcontrol_railway.deployable_isolation`). Not measured by this command: the "
        "attribution Monte Carlo of the six faults (`docs/isolation.md`, section 5, for the "
        "deployable controller) and the 1 h open-loop replay "
        "(`tests/test_replay_deployable.py`, `FDCONTROL_SLOW=1`).",
        "",
        "| figure | paper controller (`controller_paper.json`) | deployable "
        f"(`{detection.controller_file}`, {deployable.ships[4:]}) |",
        "|---|---|---|",
    ]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return [*lines, ""]


__all__ = [
    "REPRODUCE_RUNS",
    "DeployableDetectionSection",
    "DetectionRuns",
    "detection_step",
    "done_when_markdown",
]
