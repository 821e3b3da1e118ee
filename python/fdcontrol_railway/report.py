"""The report of ``fdcontrol reproduce``: its typed sections, ``report.json`` and ``REPORT.md``.

Each step of :func:`fdcontrol_railway.reproduce.reproduce` returns one section below;
:class:`ReportSections` holds them as they are computed. ``report.json`` is
:meth:`ReportSections.as_dict` (written after every step, so a failed run keeps what it
finished); ``REPORT.md`` (:func:`write_markdown`) renders every number beside the paper's,
and why they differ.

Fields with :data:`INTERNAL` metadata (the plants, the design, the simulated signals) are kept in
memory for the later steps and left out of ``report.json``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

from fdcontrol_railway.readings import GammaRow, markdown_table

if TYPE_CHECKING:
    import numpy as np

    from fdcontrol.synthesis.design import Design
    from fdcontrol.systems.plant import Plant
    from fdcontrol.systems.simulation import OpenLoopSimulation, Simulation


# --------------------------------------------------------------------------- sections


#: Metadata of a section field kept in memory for the later steps and not written to
#: ``report.json``: ``field(repr=False, metadata=INTERNAL)``.
INTERNAL = MappingProxyType({"internal": True})


def plain(value: Any) -> Any:
    """JSON-ready form of ``value``: dataclasses become dicts (internal fields left out)."""
    if is_dataclass(value) and not isinstance(value, type):
        as_dict = getattr(value, "as_dict", None)
        return as_dict() if as_dict is not None else _fields_dict(value)
    if isinstance(value, dict):
        return {key: plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [plain(item) for item in value]
    if isinstance(value, Path):
        return str(value)
    return value


def _fields_dict(section: Any) -> dict:
    return {
        f.name: plain(getattr(section, f.name))
        for f in fields(section)
        if not f.metadata.get("internal")
    }


class Section:
    """Base of the sections: :meth:`as_dict` gives the fields that go to ``report.json``."""

    def as_dict(self) -> dict:
        """JSON-ready dictionary of the non-internal fields, in declaration order."""
        return _fields_dict(self)


class MarkdownSection(Protocol):
    """A section of a study module that writes its own part of ``REPORT.md``."""

    def as_dict(self) -> dict: ...
    def markdown(self) -> list[str]: ...


@dataclass
class PlantsSection(Section):
    """Step 1: the literal plant's dimensions and structure (``report.json`` key ``plant``)."""

    name: str
    n: int
    nu: int
    nd: int
    nf: int
    ny: int
    nz: int
    stabilizable: bool
    detectable: bool
    rank_d21: int
    regulated_names: list[str]
    plant: Plant = field(repr=False, metadata=INTERNAL)
    vehicle: Plant = field(repr=False, metadata=INTERNAL)


@dataclass
class VehicleGamma(Section):
    """γ of the physical-parameter vehicle (``report.json`` key ``vehicle_plant``)."""

    gamma_min: float | None
    gamma_verified: float | None
    certified: bool


@dataclass
class GammaSection(Section):
    """Step 2: γ of each reading of the print, each certified, and of the vehicle."""

    rows: list[GammaRow]
    paper: float
    vehicle: VehicleGamma

    def as_dict(self) -> dict:
        """Keys ``gamma_table``, ``gamma_paper``, ``vehicle_plant`` of ``report.json``."""
        return {
            "gamma_table": [row.as_dict() for row in self.rows],
            "gamma_paper": self.paper,
            "vehicle_plant": self.vehicle.as_dict(),
        }

    @property
    def literal(self) -> GammaRow:
        """The row of the literal reading (the first)."""
        return self.rows[0]


@dataclass
class DesignSection(Section):
    """Step 3: the runtime design with its pole region (key ``design``); 1/s and rad/s."""

    alpha: float
    rho: float
    gamma_min: float | None
    gamma: float
    gamma_verified: float
    certified: bool
    hinf_zd: float
    hinf_zf: float
    hinf_e: float
    closed_loop_max_real_pole: float
    closed_loop_fastest_pole: float
    controller_fastest_mode: float
    controller_max_real_pole: float
    observer_max_real_pole: float
    b_u_max_abs: float
    shifted_fastest_mode: float
    loop_shift_margin: float
    cond_i_minus_xy: float
    solver: str
    status: Any
    seconds: float
    design: Design = field(repr=False, metadata=INTERNAL)


@dataclass
class TrackInput(Section):
    """The stochastic track of the runs: m/s, m, (m/s)²/Hz, m/s, s."""

    speed: float
    roughness: float
    density: float
    sample_std: float
    rear_delay: float


@dataclass
class FaultStep(Section):
    """One fault of the paper's scenario: onset time (s) and magnitude (m)."""

    time: float
    magnitude: float


@dataclass
class SimulationSection(Section):
    """Step 4: the sampled-data loop of the controller that runs (key ``simulation``): its
    sample time (s), controller, fastest mode (rad/s), spectral radius and the runs; beside
    it the sample time the ZOH rule asks for the continuous design, with the rule and that
    design's fastest mode."""

    dt: float
    controller: str
    fastest_mode: float
    sampled_loop_spectral_radius: float
    zoh_rule_dt: float
    zoh_rule: str
    zoh_rule_fastest_mode: float
    duration: float
    samples: int
    track: TrackInput
    faults: dict[str, FaultStep]
    t: np.ndarray = field(repr=False, metadata=INTERNAL)
    f: np.ndarray = field(repr=False, metadata=INTERNAL)
    faulty: Simulation = field(repr=False, metadata=INTERNAL)
    clean: Simulation = field(repr=False, metadata=INTERNAL)
    calib: Simulation = field(repr=False, metadata=INTERNAL)
    passive: OpenLoopSimulation = field(repr=False, metadata=INTERNAL)


@dataclass
class RideSection(Section):
    """Step 4: RMS body accelerations (m/s²), active against passive (key ``ride``)."""

    names: list[str]
    rms_active_faulty: list[float]
    rms_active_fault_free: list[float]
    rms_passive: list[float]


@dataclass
class Alarm(Section):
    """One CUSUM alarm: residual channel, direction, sample index, times (s)."""

    channel: int
    direction: str
    sample: int
    time: float
    onset_time: float | None


@dataclass
class FirstAlarm(Section):
    """The first alarm on a fault's channel after its onset; times in s."""

    channel: int
    direction: str
    expected_direction: str
    alarm_time: float
    delay: float


@dataclass
class DetectionSection(Section):
    """Step 5: the CUSUM's tuning and alarms (key ``detection``); residuals in m."""

    min_fault: float
    false_alarm_target_seconds: float
    arl0_samples: float
    h_floor: float
    mu0: list[float]
    sigma: list[float]
    k: list[float]
    h: list[float]
    correlation_time_seconds: float
    dt: float
    textbook_k: float
    textbook_h: float
    textbook_false_alarms_fault_free: int
    false_alarms_fault_free: int
    alarms_before_first_fault: int
    alarms_before_own_fault: int
    first_alarm_after: dict[str, FirstAlarm | None]
    alarm_count_faulty: int
    alarms_faulty_first: list[Alarm]
    alarms: list[Alarm] = field(repr=False, metadata=INTERNAL)


@dataclass
class TrackingInterval(Section):
    """Residual minus fault (m) over ``[start, stop)`` (s)."""

    start: float
    stop: float
    max_abs_error: list[float]
    rms_error: list[float]

    def as_dict(self) -> dict:
        """``from``, ``to``, ``max_abs_error``, ``rms_error``."""
        return {
            "from": self.start,
            "to": self.stop,
            "max_abs_error": self.max_abs_error,
            "rms_error": self.rms_error,
        }


@dataclass
class TrackingSection(Section):
    """Step 5: how closely each residual follows its fault (key ``residual_tracking``)."""

    settling: float
    intervals: list[TrackingInterval]


@dataclass
class OutputsSection(Section):
    """Step 6: the figures, controller file and CSVs written (key ``files``)."""

    files: dict[str, Path]

    def as_dict(self) -> dict:
        """Name to path."""
        return {name: str(path) for name, path in self.files.items()}


@dataclass
class ReplaySection(Section):
    """Step 7: the saved controller replayed by ``fdcontrol-replay`` (key ``replay``).

    Fields that do not apply (the replay did not run, or failed) are ``None`` and left out.
    """

    ran: bool
    ok: bool | None = None
    command: list[str] | None = None
    max_abs_u_difference: float | None = None
    max_abs_r_difference: float | None = None
    alarm_rows_replay: list[int] | None = None
    alarm_rows_inprocess: list[int] | None = None
    summary: str = ""
    output: Path | None = field(default=None, repr=False, metadata=INTERNAL)

    def as_dict(self) -> dict:
        """The fields that apply."""
        return {key: value for key, value in _fields_dict(self).items() if value is not None}


@dataclass
class Step:
    """One timed step of the pipeline, for the progress display and the report."""

    name: str
    seconds: float


@dataclass
class RunStatus(Section):
    """Which steps completed and, if the run stopped, which step failed and why."""

    complete: bool = False
    completed_steps: list[str] = field(default_factory=list)
    failed_step: str | None = None
    error: str | None = None


#: Attribute of :class:`ReportSections` and the ``report.json`` key it goes to (``None``:
#: the section gives several keys).
_KEYS = (
    ("plants", "plant"),
    ("gamma", None),
    ("design", "design"),
    ("rate_design", "rate_design"),
    ("simulation", "simulation"),
    ("ride", "ride"),
    ("detection", "detection"),
    ("tracking", "residual_tracking"),
    ("outputs", "files"),
    ("replay", "replay"),
    ("weighted", "weighted"),
    ("track_delay", "track_delay"),
    ("operating_range", "operating_range"),
    ("plots", "design_plots"),
    ("evaluation", "sensor_faults"),
    ("deployable", "deployable"),
    ("rates", "sample_rates"),
)


@dataclass
class ReportSections:
    """The sections computed so far (``None`` until their step has run)."""

    fdcontrol_version: str
    seed: int
    plants: PlantsSection | None = None
    gamma: GammaSection | None = None
    design: DesignSection | None = None
    #: The controller that runs (:class:`fdcontrol_railway.rate_design.RateDesignSection`).
    rate_design: MarkdownSection | None = None
    simulation: SimulationSection | None = None
    ride: RideSection | None = None
    detection: DetectionSection | None = None
    tracking: TrackingSection | None = None
    outputs: OutputsSection | None = None
    replay: ReplaySection | None = None
    weighted: Any = None
    #: The front-rear delay study (:class:`fdcontrol_railway.studies.delay.DelaySection`).
    track_delay: Any = None
    operating_range: Any = None
    plots: Any = None
    evaluation: Any = None
    #: The deployable controller (:class:`fdcontrol_railway.deployable_report.DeployableSection`).
    deployable: Any = None
    #: The sample-rate table (:class:`fdcontrol_railway.studies.rates.RatesSection`).
    rates: MarkdownSection | None = None
    steps: list[Step] = field(default_factory=list)
    status: RunStatus = field(default_factory=RunStatus)

    def as_dict(self) -> dict:
        """The content of ``report.json``: the sections present, then steps and status."""
        out: dict = {"fdcontrol_version": self.fdcontrol_version, "seed": self.seed}
        for attribute, key in _KEYS:
            section = getattr(self, attribute)
            if section is None:
                continue
            if key is None:
                out.update(section.as_dict())
            else:
                out[key] = section.as_dict()
        out["steps"] = plain(self.steps)
        out["status"] = self.status.as_dict()
        return out


# --------------------------------------------------------------------------- REPORT.md


def _g(value, digits: int = 4) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def _literal_sentence(literal: GammaRow, paper: float) -> str:
    """Whether the literal reading reproduces the paper's γ0."""
    if literal.certified and abs(literal.number("gamma_min") - paper) > 0.01 * paper:
        return (
            f"**Not reproduced.** On the matrices exactly as printed, LMI (12) has minimum "
            f"γ ≈ {_g(literal.gamma_min)}, and the reconstructed controller's independently "
            f"computed ‖T_inf‖∞ on the true plant is {_g(literal.gamma_verified)}, against the "
            f"paper's {paper}. We did not tune anything toward the paper's number."
        )
    if literal.certified:
        return (
            f"Reproduced within 1 %: γ_min = {_g(literal.gamma_min)}, certified controller "
            f"{_g(literal.gamma_verified)}."
        )
    return f"The literal reading gave no certified design: {literal.error}"


def _spread_paragraph(certified: list[GammaRow], plant: PlantsSection) -> list[str]:
    """How far the certified γ spreads over the readings, and why."""
    if len(certified) <= 1:
        return []
    low = min(certified, key=lambda r: r.number("gamma_verified"))
    high = max(certified, key=lambda r: r.number("gamma_verified"))
    factor = high.number("gamma_verified") / low.number("gamma_verified")
    return [
        "",
        f"Across the readings below the certified γ ranges from {_g(low.gamma_verified)} "
        f"({low.reading}) to {_g(high.gamma_verified)} ({high.reading}), a factor "
        f"{factor:.3g}. The problem is singular: "
        f"D_21 = [D_d D_f] has rank {plant.rank_d21} for {plant.ny} sensors (no "
        f"measurement noise on the others), and z = [{', '.join(plant.regulated_names)}] "
        "has no control-effort or deflection channel, so γ0 hinges on details below the "
        "print's precision (how consistent the rounded acceleration rows are with the rigid "
        "body, whether D enters z).",
    ]


def _loop_shift_paragraph(certified: list[GammaRow]) -> list[str]:
    """The loop-shift rows against their 'D = 0 in y' twins, when they agree."""
    by_label = {r.reading: r for r in certified}
    twins = [
        (r, by_label.get(r.reading.replace("D kept (loop shift)", "D = 0 in y")))
        for r in certified
        if "D kept" in r.reading
    ]
    pairs = [(a, b) for a, b in twins if b is not None]
    if not pairs:
        return []
    same_min = all(a.gamma_min == b.gamma_min for a, b in pairs)
    worst = max(
        abs(a.number("gamma_verified") - b.number("gamma_verified")) / a.number("gamma_verified")
        for a, b in pairs
    )
    if not (same_min and worst < 1e-6):
        return []
    return [
        "",
        "The rows 'D kept (loop shift)' and 'D = 0 in y' agree, as they must: the loop "
        "shift designs for exactly the plant with D = 0 in y (identical γ_min) and maps "
        "the controller back exactly, so the true closed loop is the designed one "
        f"(verified norms equal to {worst:.1g} relative).",
    ]


def _below_minimum_paragraph(certified: list[GammaRow]) -> list[str]:
    """Rows whose certified norm lies below the solver's γ_min."""
    below = [
        r
        for r in certified
        if r.gamma_min is not None and r.number("gamma_verified") < r.gamma_min * (1 - 1e-3)
    ]
    if not below:
        return []
    return [
        "",
        "In " + "; ".join(r.reading for r in below) + " the verified norm of the delivered "
        "controller lies below the solver's γ_min: there the LMI minimum is ill-determined "
        "(only an infimum approached along ill-conditioned solutions), and the certified "
        "value is the trustworthy one.",
    ]


def _gamma_discussion(rows: list[GammaRow], paper: float, plant: PlantsSection) -> list[str]:
    """The paragraph under the γ0 table, from this run's numbers."""
    certified = [r for r in rows if r.certified]
    return [
        _literal_sentence(rows[0], paper),
        *_spread_paragraph(certified, plant),
        *_loop_shift_paragraph(certified),
        *_below_minimum_paragraph(certified),
    ]


def _backoff(rows: list[GammaRow]) -> str:
    ratios = {
        round(r.number("gamma") / r.gamma_min - 1, 6) for r in rows if r.certified and r.gamma_min
    }
    return ", ".join(f"{100 * x:g} %" for x in sorted(ratios)) or "no"


def _runtime_intro(literal: GammaRow, design: DesignSection) -> list[str]:
    """Why the simulated controller is not the literal one, and what its free gain did."""
    lines = []
    if literal.certified:
        lines.append(
            f"The literal reading's design has its fastest controller mode at "
            f"{_g(literal.controller_fastest_mode, 3)} rad/s and its slowest closed-loop pole "
            f"at Re λ = {_g(literal.closed_loop_max_real_pole, 3)} 1/s. Before the loop shift "
            f"(the controller for y₀ = y − D u) its fastest mode is "
            f"{_g(literal.shifted_fastest_mode, 3)} rad/s: the smallest singular value of "
            f"I + D̂₀ D is {_g(literal.loop_shift_margin, 3)}, and the nearly ill-posed "
            "algebraic loop between the controller's feedthrough and the actuators' direct "
            "effect on the accelerometers is what speeds the true controller up."
        )
        lines.append("")
    if design.b_u_max_abs == 0.0:
        gain = (
            "B̂u = 0 was kept: Ā is already Hurwitz (max Re λ = "
            f"{_g(design.controller_max_real_pole, 3)} 1/s), so the observer is stable "
            "on measured data as it is."
        )
    else:
        gain = (
            f"The free gain B̂u of Lemma 3.2 moves the observer's slowest pole from Re λ = "
            f"{_g(design.controller_max_real_pole, 3)} to "
            f"{_g(design.observer_max_real_pole, 3)} 1/s, so that it is stable on measured "
            "data without changing the closed loop."
        )
    lines.append(
        f"The runtime design confines the closed-loop poles to Re λ ≤ "
        f"−{design.alpha} 1/s and |λ| ≤ {design.rho:g} rad/s (Chilali–Gahinet regions "
        f"in the same LMI). {gain} It is designed and certified in continuous time; the "
        "controller that runs is the same design made for the runtime's sample rate (next "
        "section), and this one is what the sample-rate table runs through ZOH."
    )
    return lines


def _cusum_paragraph(det: DetectionSection) -> list[str]:
    """How the CUSUM was tuned, with the comparison against the textbook tuning."""
    tau = det.correlation_time_seconds
    floored = [h == det.h_floor for h in det.h]
    h_words = (
        f"(floored at {det.h_floor:g}, where Siegmund's ARL at h = {det.h_floor:g} "
        "already exceeds the target)"
        if any(floored)
        else ""
    )
    return [
        "The runtime's two-sided CUSUM runs on every sample of each residual, standardised "
        "by mu0, sigma from an independent fault-free run (different track seed): "
        f"sigma = {', '.join(_g(v, 3) for v in det.sigma)} m. Drift "
        f"k = MIN_FAULT / (2 sigma) = {', '.join(_g(v, 3) for v in det.k)} (tuned to a "
        f"{det.min_fault * 100:g} cm sensor fault); threshold "
        f"h = {', '.join(_g(v, 3) for v in det.h)} from a false-alarm target of one per "
        f"{det.false_alarm_target_seconds:g} s per channel by Siegmund's approximation "
        f"{h_words}. No reset: one alarm per upward crossing of h.",
        "",
        "Siegmund's approximation assumes independent samples; the fault-free residual "
        f"decorrelates in about {tau * 1e3:.3g} ms = {tau / det.dt:.0f} samples. With the "
        f"textbook k = {det.textbook_k} (and h = {_g(det.textbook_h, 3)} from the same "
        "target) the fault-free run raises "
        f"{det.textbook_false_alarms_fault_free} false alarms (with reset).",
    ]


def _header(report: ReportSections) -> list[str]:
    return [
        "# Reproduction of Section IV (Li, Zolotas, Jaimoukha, Grigoriadis)",
        "",
        f"fdcontrol {report.fdcontrol_version}, seed {report.seed}. Every number here was "
        "computed by this run; `report.json` holds them all.",
        "",
    ]


def _gamma_markdown(gamma: GammaSection, plant: PlantsSection) -> list[str]:
    """``## γ0``: the literal reading beside the paper, the discussion, the table."""
    rows, literal = gamma.rows, gamma.literal
    return [
        "## γ0",
        "",
        "| quantity | paper | fdcontrol |",
        "|---|---|---|",
        f"| γ0, literal reading (printed matrices, D by loop shift, proper controller) "
        f"| {gamma.paper} | LMI minimum {_g(literal.gamma_min)}; certified "
        f"controller {_g(literal.gamma_verified)} |",
        "",
        *_gamma_discussion(rows, gamma.paper, plant),
        "",
        markdown_table(rows),
        "",
        f"Physical-parameter vehicle (`vehicle_plant()`): γ_min "
        f"{_g(gamma.vehicle.gamma_min)}, certified {_g(gamma.vehicle.gamma_verified)}.",
        "",
        f"γ_min: minimum of LMI (12) from {literal.solver}; γ (bound): the delivered design "
        f"({_backoff(rows)} back-off); γ verified: H∞ norm of T_inf (9) of the closed loop of "
        "the true plant and the reconstructed controller, by the Hamiltonian level-set method. "
        "Only certified rows are results.",
        "",
    ]


def _design_markdown(literal: GammaRow, design: DesignSection) -> list[str]:
    """``## The runtime design``: why it differs from the literal one, and its numbers."""
    d = design
    return [
        "## The runtime design (continuous time)",
        "",
        *_runtime_intro(literal, d),
        "",
        "| quantity | value |",
        "|---|---|",
        f"| γ_min with the pole region | {_g(d.gamma_min)} |",
        f"| γ (bound) / γ verified | {_g(d.gamma)} / {_g(d.gamma_verified)} |",
        f"| ‖T_zd‖∞, ‖T_zf‖∞, ‖[T_ed T_ef]‖∞ | {_g(d.hinf_zd)}, {_g(d.hinf_zf)}, {_g(d.hinf_e)} |",
        f"| closed loop: max Re λ, max abs(λ) | {_g(d.closed_loop_max_real_pole)} 1/s, "
        f"{_g(d.closed_loop_fastest_pole)} rad/s |",
        f"| controller: fastest mode, max Re λ | {_g(d.controller_fastest_mode)} rad/s, "
        f"{_g(d.controller_max_real_pole)} 1/s |",
        f"| observer Â (with B̂u): max Re λ | {_g(d.observer_max_real_pole)} 1/s |",
        f"| cond(I − XY) | {_g(d.cond_i_minus_xy, 3)} |",
        f"| synthesis time | {d.seconds:.1f} s ({d.solver}) |",
        "",
    ]


def _simulation_markdown(sim: SimulationSection, ride: RideSection) -> list[str]:
    """``## Simulation (Figure 3)``: sampling, track, faults and the ride table."""
    f3, f4, tr = sim.faults["f3"], sim.faults["f4"], sim.track
    names = ride.names
    return [
        "## Simulation (Figure 3)",
        "",
        f"Sampled-data loop through the Rust runtime at dt = {sim.dt:g} s: the continuous "
        f"plant (exact ZOH of u, d, f over each sample) and the controller {sim.controller} "
        f"(fastest mode {_g(sim.fastest_mode)} rad/s), spectral radius "
        f"{sim.sampled_loop_spectral_radius:.9f} (stable), {sim.duration:g} s; the figures "
        "show its samples. (Run through ZOH, the continuous design would need dt = "
        f"{sim.zoh_rule_dt:g} s by the sample-time rule, {sim.zoh_rule}, for its fastest mode "
        f"{_g(sim.zoh_rule_fastest_mode)} rad/s.) Track: "
        f"white vertical velocity of one-sided density 2π²·Ar·v = "
        f"{_g(tr.density)} (m/s)²/Hz (v = {tr.speed} m/s, "
        f"Ar = {tr.roughness} m), i.e. sample standard deviation "
        f"{_g(tr.sample_std)} m/s at this dt; rear input delayed by "
        f"{tr.rear_delay:.6g} s. Faults: f3 = "
        f"{f3.magnitude:+g} m from {f3.time} s, "
        f"f4 = {f4.magnitude:+g} m from {f4.time} s "
        "(the paper calls f4 a negative unit step and gives no magnitude for the f3 jump"
        + ("; a unit jump is assumed)." if abs(f3.magnitude) == 1 else ")."),
        "",
        "| RMS (m/s²) | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
        "| passive (u = 0) | " + " | ".join(_g(v) for v in ride.rms_passive) + " |",
        "| active, no faults | " + " | ".join(_g(v) for v in ride.rms_active_fault_free) + " |",
        "| active, faults f3, f4 | " + " | ".join(_g(v) for v in ride.rms_active_faulty) + " |",
        "",
        "The paper states that the design 'does not significantly lose acceptable control "
        "performance when faults occur'; compare the last two rows (the paper gives no "
        "numbers). ![Figure 3](fig3_regulated_outputs.png)",
        "",
    ]


def _tracking_rows(tracking: TrackingSection) -> list[str]:
    return [
        f"| {item.start:.2f} – {item.stop:.2f} | "
        + ", ".join(_g(v, 3) for v in item.max_abs_error)
        + " | "
        + ", ".join(_g(v, 3) for v in item.rms_error)
        + " |"
        for item in tracking.intervals
    ]


def _event_rows(det: DetectionSection) -> list[str]:
    rows = []
    for event, hit in det.first_alarm_after.items():
        if hit is None:
            rows.append(f"| {event} | none | — | — |")
        else:
            rows.append(
                f"| {event} | {hit.channel} ({hit.direction}, expected "
                f"{hit.expected_direction}) | {hit.alarm_time:.4f} | {hit.delay:.4f} |"
            )
    return rows


def _residuals_markdown(
    tracking: TrackingSection, det: DetectionSection, sim: SimulationSection
) -> list[str]:
    """``## Residuals and detection (Figure 4)``: tracking errors, CUSUM, alarms."""
    return [
        "## Residuals and detection (Figure 4)",
        "",
        f"Residual minus fault, after {tracking.settling} s of settling after each event "
        "(m; channels f3, f4):",
        "",
        "| interval (s) | max abs error | RMS error |",
        "|---|---|---|",
        *_tracking_rows(tracking),
        "",
        *_cusum_paragraph(det),
        "",
        "| event | alarm channel, direction | alarm time (s) | detection delay (s) |",
        "|---|---|---|---|",
        *_event_rows(det),
        "",
        f"False alarms: {det.false_alarms_fault_free} in the fault-free run, "
        f"{det.alarms_before_first_fault} before the first fault "
        f"({sim.faults['f3'].time} s) in the faulty run, "
        f"{det.alarms_before_own_fault} on a channel before its own fault (isolation). "
        "The paper says the "
        "residual 'can perfectly indicate occurring faults'. ![Figure 4](fig4_residuals.png)",
        "",
    ]


def _replay_markdown(replay: ReplaySection | None, files: dict[str, Path]) -> list[str]:
    """``## Replay``: the command to replay the saved controller, and this run's outcome."""
    lines = [
        "## Replay",
        "",
        "The saved controller replayed on the simulated sensor stream:",
        "",
        "```sh",
        "cargo build --release -p fdcontrol-cli",
        f"target/release/fdcontrol-replay --controller {files['controller_paper']} "
        f"--input {files['sensors']} --output replay.csv",
        "```",
        "",
    ]
    if replay is not None:
        lines += [replay.summary, ""]
    return lines


def _timings_and_files(steps: list[Step], files: dict[str, Path]) -> list[str]:
    return [
        "## Timings",
        "",
        "| step | seconds |",
        "|---|---|",
        *[f"| {s.name} | {s.seconds:.1f} |" for s in steps],
        "",
        "## Files",
        "",
        *[f"- `{name}`: {p}" for name, p in files.items()],
        "",
    ]


_S = TypeVar("_S")


def _computed(section: _S | None, name: str) -> _S:
    """A section that a complete run has computed: ``ValueError`` naming it otherwise."""
    if section is None:
        raise ValueError(f"REPORT.md is written for a complete run; section {name!r} is missing")
    return section


def write_markdown(path: Path, report: ReportSections, files: dict[str, Path]) -> Path:
    """Write ``REPORT.md`` of a complete run (every section computed) and return its path."""
    gamma = _computed(report.gamma, "gamma")
    simulation = _computed(report.simulation, "simulation")
    lines = [
        *_header(report),
        *_gamma_markdown(gamma, _computed(report.plants, "plants")),
        *_design_markdown(gamma.literal, _computed(report.design, "design")),
        *(report.rate_design.markdown() if report.rate_design is not None else []),
        *_simulation_markdown(simulation, _computed(report.ride, "ride")),
        *_residuals_markdown(
            _computed(report.tracking, "tracking"),
            _computed(report.detection, "detection"),
            simulation,
        ),
        *_replay_markdown(report.replay, files),
        *(report.weighted.markdown() if report.weighted is not None else []),
        *(report.track_delay.markdown() if report.track_delay is not None else []),
        *(report.operating_range.markdown() if report.operating_range is not None else []),
        *(report.plots.markdown() if report.plots is not None else []),
        *(report.evaluation.markdown() if report.evaluation is not None else []),
        *(report.deployable.markdown() if report.deployable is not None else []),
        *(report.rates.markdown() if report.rates is not None else []),
        *_timings_and_files(report.steps, files),
    ]
    path.write_text("\n".join(lines))
    return path
