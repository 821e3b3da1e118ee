"""The deployable-controller step of ``fdcontrol reproduce``: design, checks, files, report.

:func:`deployable_step` designs the scheduled controller and the unscheduled alternative
(:mod:`fdcontrol_railway.deployable`), certifies the scheduled one with the tuner's goals on
every plant of the family, checks all three controllers (the paper's 1 kHz design too)
with :func:`fdcontrol_railway.ecu_check.ecu_check`. The next step,
:mod:`fdcontrol_railway.deployable_detection`, writes it as ``controller.json`` with the
whitened residual and the calibrated CUSUM folded in (so that a failure there leaves no
controller file without its detection; ``controller_paper.json``, written by the
reproduction's outputs step, is the paper-literal 1 kHz design).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

from fdcontrol.spec_tuning import tuning_table
from fdcontrol_railway import deployable, ecu_check
from fdcontrol_railway.report import INTERNAL, MarkdownSection, Section

#: The done-when limits of issue 26 (RMS, fault-free, track at speed plus sensor noise).
RESIDUAL_ERROR_LIMIT = 2e-4
FORCE_LIMIT_RMS = 3000.0


@dataclass
class CheckRow(Section):
    """One controller under :func:`~fdcontrol_railway.ecu_check.ecu_check` (worst values over
    every point; ``inf`` where a loop is unstable)."""

    controller: str
    controller_radius: float
    unstable_loops: int
    loops: int
    worst_loop_radius: float
    residual_error_rms_exact_load: float
    residual_error_rms_measured_load: float
    force_rms: float
    comfort_wk_rms: float
    stroke_rms: float
    peak_command: float | None
    clipped_fraction: float | None

    @classmethod
    def of(cls, name: str, check: ecu_check.EcuCheck) -> CheckRow:
        exact = [p for p in check.performance if p.measured_load == p.load]
        stable = all(p.stable for p in check.performance)
        error_exact = max(max(p.residual_error_rms) for p in exact) if stable else math.inf
        loops = check.stability + check.performance
        sat = check.saturation
        return cls(
            controller=name,
            controller_radius=check.controller_radius,
            unstable_loops=sum(not p.stable for p in loops),
            loops=len(loops),
            worst_loop_radius=check.worst_loop_radius,
            residual_error_rms_exact_load=error_exact,
            residual_error_rms_measured_load=check.worst("residual_error_rms"),
            force_rms=check.worst("force_rms"),
            comfort_wk_rms=check.worst("comfort_rms"),
            stroke_rms=check.worst("stroke_rms"),
            peak_command=None if sat is None else sat.peak_command,
            clipped_fraction=None if sat is None else sat.clipped_fraction,
        )


@dataclass
class SpreadRow(Section):
    """One change of the suspension's parameters (:func:`~fdcontrol_railway.ecu_check.
    spread_check`) for the shipped controller: worst values over the check's loads."""

    change: str
    unstable_loops: int
    loops: int
    worst_loop_radius: float
    residual_error_rms: float
    force_rms: float

    @classmethod
    def rows(cls, checks) -> list[SpreadRow]:
        """The rows of :func:`~fdcontrol_railway.ecu_check.spread_check`'s pairs, grouped by
        change (the loads merged)."""
        groups: dict[str, list] = {}
        for change, _load, point in checks:
            groups.setdefault(change, []).append(point)
        out = []
        for change, points in groups.items():
            stable = all(p.stable for p in points)
            out.append(
                cls(
                    change=change,
                    unstable_loops=sum(not p.stable for p in points),
                    loops=len(points),
                    worst_loop_radius=max(p.loop_radius for p in points),
                    residual_error_rms=(
                        max(max(p.residual_error_rms) for p in points) if stable else math.inf
                    ),
                    force_rms=max(max(p.force_rms) for p in points) if stable else math.inf,
                )
            )
        return out


@dataclass
class TuningRow(Section):
    """One goal at one breakpoint under the spec's ``[tune]``: its worst value over the plants
    at the breakpoint's load and ± the spread, for the weighted design and after tuning."""

    load: float
    goal: str
    weighted: float
    tuned: float
    bound: float | None
    iterations: int
    stop_reason: str

    @classmethod
    def rows(cls, tuning) -> list[TuningRow]:
        """The rows of :class:`fdcontrol.spec_tuning.PointTuning` records."""
        return [
            cls(t.theta, goal, before, after, bound, t.iterations, t.stop_reason)
            for t in tuning
            for goal, before, after, bound in t.rows
        ]


@dataclass
class DeployableSection(Section):
    """The deployable controller: its schedule, the tuner's certificates, the checks."""

    breakpoints: list[float]
    order: int
    design_seconds: float
    certificates_total: int
    certificates_holding: int
    certificates_failing: list[str]
    check_loads: list[float]
    check_speeds: list[float]
    check_lags_ms: list[float]
    load_errors: list[float]
    rows: list[CheckRow]
    ships: str
    why: str
    controller_file: str
    paper_controller_file: str
    check_seconds: float
    spread: list[SpreadRow]
    spread_seconds: float
    spread_loads: list[float]
    spread_speed: float
    tuning: list[TuningRow] = field(default_factory=list)
    tuning_spread: float = 0.0
    #: The next step's detection over the range
    #: (:class:`fdcontrol_railway.deployable_detection.DeployableDetectionSection`).
    detection: MarkdownSection | None = None
    controller: object = field(default=None, repr=False, metadata=INTERNAL)

    def markdown(self) -> list[str]:
        def mm(x: float) -> str:
            return "unstable" if math.isinf(x) else f"{1e3 * x:.3f}"

        def num(x: float | None, fmt: str) -> str:
            if x is None:
                return "—"
            return "unstable" if math.isinf(x) else format(x, fmt)

        lines = [
            "## The deployable controller (1 kHz ECU, scheduled on the measured load)",
            "",
            "<!-- measured: fdcontrol reproduce -->",
            f"`{self.controller_file}` is the deployable controller; "
            f"`{self.paper_controller_file}` is the paper-literal 1 kHz design of the "
            "reproduction above. The deployable one: one discrete weighted H∞ design per "
            f"breakpoint of the measured load {self.breakpoints} (order {self.order}), on the "
            "plant with 10 Hz actuators, sensor noise and the track at speed, each tuned by "
            "`fdcontrol.tune` against the spec's goals on the plants at its load and "
            f"± {self.tuning_spread:g} (the load estimate's accuracy; table below), "
            f"interpolated between breakpoints ({self.design_seconds:.1f} s). The tuner's goals "
            f"certify on {self.certificates_holding} of {self.certificates_total} "
            "(goal, plant) pairs"
            + (
                f"; failing: {', '.join(self.certificates_failing)}."
                if self.certificates_failing
                else "."
            ),
            "",
            "Independent check (`fdcontrol_railway.ecu_check`, not the design's code): loads "
            f"{self.check_loads} (none a breakpoint), speeds {self.check_speeds} m/s, "
            f"actuator lags {self.check_lags_ms} ms, measured load off by {self.load_errors}; "
            "RMS on the track plus sensor noise with the exact front-rear delay. "
            f"Limits: residual error ≤ {1e3 * RESIDUAL_ERROR_LIMIT:g} mm, force ≤ "
            f"{FORCE_LIMIT_RMS:g} N ({self.check_seconds:.0f} s).",
            "",
            "| controller | controller alone, max \\|z\\| | unstable loops | worst loop \\|z\\| | "
            "residual error RMS, exact load (mm) | residual error RMS, load ±3 % (mm) | "
            "force RMS (N) | comfort Wk RMS (m/s²) | stroke RMS (mm) | peak command, 20 s (N) |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            lines.append(
                f"| {r.controller} | {r.controller_radius:.7f} | {r.unstable_loops} of "
                f"{r.loops} | {r.worst_loop_radius:.7g} | {mm(r.residual_error_rms_exact_load)}"
                f" | {mm(r.residual_error_rms_measured_load)} | {num(r.force_rms, '.0f')} | "
                f"{num(r.comfort_wk_rms, '.3f')} | {mm(r.stroke_rms)} | "
                f"{num(r.peak_command, '.0f')} |"
            )
        lines += ["", f"**Ships: {self.ships}.** {self.why}", ""]
        lines += _tuning_lines(self.tuning, self.tuning_spread)
        within = sum(r.residual_error_rms <= RESIDUAL_ERROR_LIMIT for r in self.spread)
        lines += [
            "Parameter spread (`ecu_check.spread_check`): the shipped controller on vehicles "
            "whose suspension stiffnesses and dampings are off the design's values, at loads "
            f"{self.spread_loads} (known exactly), {self.spread_speed:g} m/s, the model's lag "
            f"({self.spread_seconds:.0f} s). Residual error within the limit of "
            f"{1e3 * RESIDUAL_ERROR_LIMIT:g} mm for {within} of {len(self.spread)} changes:",
            "",
            "| change | unstable loops | worst loop \\|z\\| | residual error RMS (mm) | "
            "force RMS (N) |",
            "|---|---|---|---|---|",
        ]
        for spread in self.spread:
            lines.append(
                f"| {spread.change} | {spread.unstable_loops} of {spread.loops} | "
                f"{spread.worst_loop_radius:.7g} | {mm(spread.residual_error_rms)} | "
                f"{num(spread.force_rms, '.0f')} |"
            )
        lines.append("")
        return lines + (self.detection.markdown() if self.detection is not None else [])


def _tuning_lines(rows: list[TuningRow], spread: float) -> list[str]:
    """The tuning table: each goal's worst value over a breakpoint's three plants."""
    if not rows:
        return []
    table = [(r.load, r.goal, r.weighted, r.tuned, r.bound, r.iterations) for r in rows]
    return [
        "The tuning (`specs/railway.toml` `[tune]`): each goal's worst value over the plants "
        f"at the breakpoint's load and ± {spread:g} (design speed), weighted design → tuned "
        "(the tuner's certificates on the three plants):",
        "",
        *tuning_table("load", table),
        "",
    ]


def _certificates(controller) -> tuple[int, int, list[str]]:
    """The tuner's certificates at the breakpoints and midway between them."""
    points = deployable.BREAKPOINTS
    loads = sorted({*points, *((a + b) / 2 for a, b in itertools.pairwise(points))})
    rows = deployable.certify(controller, loads)
    failing = [f"{r.goal} at load {r.load:+.2f}, {r.speed:g} m/s" for r in rows if not r.holds]
    return len(rows), sum(r.holds for r in rows), failing


def deployable_step(paper_controller) -> DeployableSection:
    """Design, certify and check the deployable controller (``paper_controller``: the
    reproduction's 1 kHz paper design, checked beside it).
    The scheduled controller ships when its worst residual error over the check is no worse
    than the unscheduled one's, else the unscheduled (simpler) one."""
    scheduled, tuning, scheduled_seconds = deployable.scheduled_design()
    start = time.perf_counter()
    unscheduled = deployable.unscheduled_controller()
    design_seconds = scheduled_seconds + time.perf_counter() - start
    total, holding, failing = _certificates(scheduled)
    start = time.perf_counter()
    paper = CheckRow.of("paper design (1 kHz, LMI (12))", ecu_check.ecu_check(paper_controller))
    flat = CheckRow.of(
        f"unscheduled (one design at load {deployable.UNSCHEDULED_LOAD:+.2f})",
        ecu_check.ecu_check(unscheduled),
    )
    sched = CheckRow.of("scheduled on the measured load", ecu_check.ecu_check(scheduled))
    schedule_pays = sched.residual_error_rms_measured_load <= flat.residual_error_rms_measured_load
    shipped = scheduled if schedule_pays else unscheduled
    check_seconds = time.perf_counter() - start
    start = time.perf_counter()
    spread_loads, spread_speed = (0.0, 0.45), ecu_check.CHECK_SPEEDS[-1]
    spread = SpreadRow.rows(ecu_check.spread_check(shipped, loads=spread_loads, speed=spread_speed))
    spread_seconds = time.perf_counter() - start
    why = (
        f"Worst residual error {1e3 * sched.residual_error_rms_measured_load:.3f} mm scheduled "
        f"against {1e3 * flat.residual_error_rms_measured_load:.3f} mm unscheduled over the "
        "same points (the residual error grows with the mismatch between the design's load "
        "and the true one)."
    )
    return DeployableSection(
        breakpoints=list(deployable.BREAKPOINTS),
        order=scheduled.controllers[0].n,
        design_seconds=design_seconds,
        certificates_total=total,
        certificates_holding=holding,
        certificates_failing=failing,
        check_loads=list(ecu_check.CHECK_LOADS),
        check_speeds=list(ecu_check.CHECK_SPEEDS),
        check_lags_ms=[round(1e3 * t, 2) for t in ecu_check.CHECK_LAGS],
        load_errors=list(ecu_check.LOAD_ERRORS),
        rows=[paper, flat, sched],
        ships="the scheduled controller" if schedule_pays else "the unscheduled controller",
        why=why,
        controller_file="controller.json",
        paper_controller_file="controller_paper.json",
        check_seconds=check_seconds,
        spread=spread,
        spread_seconds=spread_seconds,
        spread_loads=list(spread_loads),
        spread_speed=spread_speed,
        tuning=TuningRow.rows(tuning),
        tuning_spread=tuning[0].spread if tuning else 0.0,
        controller=shipped,
    )
