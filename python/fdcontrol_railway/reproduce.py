"""``fdcontrol reproduce``: the paper's Section IV example end to end.

Before any long step, :func:`preflight` checks the horizon, that the output folder is
writable and that matplotlib imports (else it fails at once), and looks for
``fdcontrol-replay`` (without it the replay check is skipped, with a warning). Then the
steps, each one function returning one section of the report
(:mod:`fdcontrol_railway.report`), each timed and reported through ``progress``:

1. plants (:func:`plants_step`): :func:`~fdcontrol_railway.vehicle.paper_plant` (literal
   reading) and the physical-parameter :func:`~fdcontrol_railway.vehicle.vehicle_plant`;
2. γ for every reading of the print (:func:`gamma_step`, :mod:`fdcontrol_railway.readings`),
   each certified;
3. the runtime design (:func:`design_step`), in continuous time: the same LMI with the
   closed-loop poles confined to ``Re λ <= -ALPHA`` and ``|λ| <= RHO`` (the literal design has
   controller modes far beyond any sample rate and a nearly marginal closed-loop pole, see
   ``REPORT.md``), and ``b_u="stabilizing"`` so that the observer is stable on measured data
   (Lemma 3.2); the options are :data:`~fdcontrol_railway.rate_design.RUNTIME_OPTIONS`;
   then the controller that runs, the same design made for 1 kHz
   (:func:`~fdcontrol_railway.rate_design.rate_design_step`: discrete LMI (12) on
   ``plant.discretize(1e-3)``, certified per sample);
4. the sampled-data loop of the continuous plant and that 1 kHz controller: its stability,
   and three simulations through the Rust runtime (:func:`simulation_step`): the paper's fault
   scenario on the stochastic track, the same track without faults, and the passive vehicle
   (``u = 0``); a fourth fault-free run on an independent track calibrates the residual
   evaluator; the ride comfort of the runs (:func:`ride_section`);
5. the runtime's per-sample CUSUM on each residual (:func:`detection_step`), ``mu0`` and
   ``sigma`` from the calibration run, ``k`` from the smallest fault to detect, ``h`` from a
   false-alarm target; how closely each residual tracks its fault (:func:`tracking_section`);
6. the controller file (the 1 kHz design, discrete form only), the sensor CSV, the
   in-process residuals and the figures (:func:`outputs_step`);
7. the replay of the saved controller by ``fdcontrol-replay`` (:func:`replay_step`);
8. after the weighted-design step, the front-rear delay study
   (:func:`~fdcontrol_railway.studies.delay.delay_study`), then the operating-range step and
   the short sensor-fault evaluation at 1 kHz with the same controller
   (:func:`~fdcontrol_railway.studies.evaluation.evaluation_step`): CUSUM threshold calibrated by
   Monte Carlo, delays for bias faults of 1, 3 and 10 mm;
9. the sample-rate table (:mod:`fdcontrol_railway.studies.rates`), its 1 kHz design the one of
   step 3.

``report.json`` is rewritten after every step, with ``status`` saying which steps completed;
if a step fails, it records which one and why, and :class:`StepError` (an
:class:`~fdcontrol.errors.FdcontrolError`) says so in one line. ``REPORT.md`` is written last.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np

from fdcontrol._core import __version__
from fdcontrol.analysis.sampled_loop import SAMPLES_RULE, choose_sample_time
from fdcontrol.errors import FdcontrolError, ParameterError
from fdcontrol.systems import faults
from fdcontrol.systems.simulation import time_rms
from fdcontrol_railway import figures, track
from fdcontrol_railway.deployable_detection import REPRODUCE_RUNS, DetectionRuns
from fdcontrol_railway.deployable_detection import detection_step as range_detection_step
from fdcontrol_railway.paper_detection import detection_step
from fdcontrol_railway.rate_design import (
    ALPHA,
    RHO,
    RUNTIME_OPTIONS,
    RUNTIME_RATE_HZ,
    RateDesignSection,
    rate_design_step,
)
from fdcontrol_railway.readings import LMI_OPTIONS, PAPER_GAMMA0, READINGS, gamma_table
from fdcontrol_railway.report import (
    DesignSection,
    DetectionSection,
    FaultStep,
    GammaSection,
    OutputsSection,
    PlantsSection,
    ReplaySection,
    ReportSections,
    RideSection,
    SimulationSection,
    Step,
    TrackingInterval,
    TrackingSection,
    TrackInput,
    VehicleGamma,
    write_markdown,
)
from fdcontrol_railway.studies.evaluation import evaluation_step
from fdcontrol_railway.vehicle import SEMI_SPACING, paper_plant, vehicle_plant

__all__ = [
    "Preflight",
    "Reproduction",
    "ReproductionError",
    "Step",
    "StepError",
    "find_replay_binary",
    "preflight",
    "reproduce",
]

#: Residual tracking is judged from this long after each fault event (s).
SETTLING = 0.1
#: How to get the replay binary, for the warning and the report.
REPLAY_HINT = "build it with `cargo build --release -p fdcontrol-cli`, or set FDCONTROL_REPLAY"


class ReproductionError(FdcontrolError):
    """``fdcontrol reproduce`` cannot start (preflight) or cannot go on; one-line message."""


class StepError(ReproductionError):
    """A step of the reproduction raised; ``report.json`` holds the steps that completed.

    ``step`` is the step's name, ``reason`` one line on why, ``report_path`` the
    ``report.json`` written (``None`` if it could not be written).
    """

    def __init__(self, number: int, step: str, reason: str, report_path: Path | None):
        self.number, self.step, self.reason, self.report_path = number, step, reason, report_path
        kept = (
            f"; the finished steps are in {report_path}"
            if report_path is not None
            else "; report.json could not be written"
        )
        super().__init__(f"step {number} ({step}) failed: {reason}{kept}")


@dataclass
class Reproduction:
    """Everything ``fdcontrol reproduce`` computed, and where it wrote it."""

    out_dir: Path
    sections: ReportSections
    files: dict[str, Path]

    @property
    def report(self) -> dict:
        """The content of ``report.json``."""
        return self.sections.as_dict()

    @property
    def steps(self) -> list[Step]:
        """The completed steps with their durations."""
        return self.sections.steps


@dataclass
class Preflight:
    """What :func:`preflight` found: the output folder and the replay binary (or ``None``)."""

    out_dir: Path
    replay_binary: Path | None


#: The reproduction's logger; ``fdcontrol reproduce`` shows its INFO records on stderr.
logger = logging.getLogger(__name__)


def _log_progress(message: str) -> None:
    """The default ``progress``: one INFO record per line on :data:`logger`."""
    logger.info(message)


def describe_exception(exc: BaseException) -> str:
    """One line on why ``exc`` stopped a step, with the fix where there is one."""
    if isinstance(exc, ImportError):
        name = (exc.name or "").split(".")[0]
        if name == "matplotlib":
            return figures.MATPLOTLIB_MISSING
        return f"cannot import {name} ({exc}): pip install {name}" if name else str(exc)
    if isinstance(exc, OSError):
        where = f": {exc.filename}" if exc.filename else ""
        return f"{exc.strerror or exc}{where}"
    if isinstance(exc, FdcontrolError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def preflight(out_dir: str | Path, duration: float) -> Preflight:
    """Check, in well under a second, what the late steps need before the long ones run.

    Raises :class:`~fdcontrol.errors.ParameterError` for a horizon under 7 s and
    :class:`ReproductionError` when the output folder (created) is not writable or matplotlib
    (the figures) does not import. A missing ``fdcontrol-replay`` is not an error: the
    replay check is then skipped.
    """
    import tempfile

    if not duration >= 7.0:
        raise ParameterError(
            f"`duration` = {duration} is invalid: need >= 7 s to see both faults (2 s and 6 s)"
        )
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out, prefix=".fdcontrol-write-check-"):
            pass
    except OSError as exc:
        raise ReproductionError(
            f"the output folder {out} is not writable: {exc.strerror or exc}"
        ) from exc
    try:
        figures.require_matplotlib()
    except ImportError as exc:
        raise ReproductionError(describe_exception(exc)) from exc
    return Preflight(out_dir=out, replay_binary=find_replay_binary())


class _Run:
    """The sections of one run, its steps, and ``report.json`` rewritten after each step."""

    def __init__(self, out: Path, sections: ReportSections, progress: Callable[[str], None]):
        self.out, self.sections, self.progress = out, sections, progress
        self.json_path = out / "report.json"

    def save(self) -> None:
        """Write ``report.json`` with every section computed so far."""
        text = json.dumps(self.sections.as_dict(), indent=2, default=_json_default)
        self.json_path.write_text(text)

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        """Announce, time and record one step; save ``report.json`` after it, failed or not."""
        number = len(self.sections.steps) + 1
        self.progress(f"[{number}] {name} ...")
        t0 = time.perf_counter()
        try:
            yield
            seconds = time.perf_counter() - t0
            self.sections.steps.append(Step(name, seconds))
            self.sections.status.completed_steps.append(name)
            self.save()
        except Exception as exc:
            self._fail(number, name, exc)
            raise  # not reached: _fail raises StepError
        self.progress(f"    done in {seconds:.1f} s")

    def _fail(self, number: int, name: str, exc: Exception) -> NoReturn:
        if self.sections.status.completed_steps[-1:] == [name]:  # only the save failed
            self.sections.steps.pop()
            self.sections.status.completed_steps.pop()
        reason = describe_exception(exc)
        self.sections.status.failed_step, self.sections.status.error = name, reason
        try:
            self.save()
            saved = self.json_path
        except Exception:  # the step's own failure is the one to report
            saved = None
        raise StepError(number, name, reason, saved) from exc

    def finish(self, files: dict[str, Path]) -> dict[str, Path]:
        """Write ``REPORT.md`` and the final ``report.json``; all the files written."""
        files = {**files, "report.json": self.json_path}
        markdown = self.out / "REPORT.md"
        self.sections.status.complete = True
        try:
            write_markdown(markdown, self.sections, files)
            self.save()
        except Exception as exc:
            self.sections.status.complete = False
            self._fail(len(self.sections.steps) + 1, "writing REPORT.md", exc)
        return {**files, "REPORT.md": markdown}


def reproduce(
    out_dir: str | Path = "results",
    seed: int = 0,
    *,
    duration: float = 10.0,
    all_readings: bool = True,
    progress: Callable[[str], None] = _log_progress,
    rates: tuple[float, ...] | None = None,
    detection_runs: DetectionRuns = REPRODUCE_RUNS,
) -> Reproduction:
    """Run the reproduction and write its outputs into ``out_dir``.

    Parameters
    ----------
    out_dir
        Output folder (created).
    seed
        Seed of the track input of the scenario runs (the calibration run uses ``seed + 1``).
    duration
        Simulated time per run (s); at least 7 s so that both faults (2 s, 6 s) are seen.
    all_readings
        Compute γ for all twelve readings of the print (``False``: the literal one only).
    progress
        Called with one line of text per step, per row of the γ table as it is computed, and
        with a ``warning:`` line when the replay check will be skipped. Default: INFO records
        on the logger ``fdcontrol_railway.reproduce`` (the CLI shows them on stderr).
    rates
        Sample rates (Hz) of the sample-rate table (:mod:`fdcontrol_railway.studies.rates`);
        ``None``: all of :data:`fdcontrol_railway.studies.rates.RATES_HZ`, ``()``: no table.
    detection_runs
        Run counts of the deployable controller's detection study
        (:mod:`fdcontrol_railway.deployable_detection`).

    Raises
    ------
    ReproductionError
        Before any step, when the run could not finish (see :func:`preflight`).
    StepError
        When a step fails; ``report.json`` then holds the completed steps and the failure.
    """
    checked = preflight(out_dir, duration)
    if checked.replay_binary is None:
        progress(
            f"warning: fdcontrol-replay not found, the replay check will be skipped ({REPLAY_HINT})"
        )
    run = _Run(checked.out_dir, ReportSections(__version__, seed), progress)
    s = run.sections
    with run.step("plants: paper_plant() and vehicle_plant()"):
        s.plants = plants_step()
    with run.step("γ of each reading of the print (LMI (12), certified)"):
        s.gamma = gamma_step(s.plants, all_readings, progress)
    with run.step(f"runtime design (α = {ALPHA} 1/s, ρ = {RHO} rad/s)"):
        s.design = design_step(s.plants, progress)
    with run.step(f"the runtime design for {RUNTIME_RATE_HZ:g} Hz (discrete LMI (12))"):
        s.rate_design = rate_design_step(s.plants.plant, progress)
    with run.step("sampled-data loop at the design's rate: stability, simulations (Rust)"):
        s.simulation = simulation_step(s.plants, s.design, s.rate_design, duration, seed)
        s.ride = ride_section(s.plants, s.simulation)
    with run.step("residual evaluation (CUSUM)"):
        s.detection = detection_step(s.simulation)
        s.tracking = tracking_section(s.simulation)
    with run.step("figures, controller file, sensor CSV, reports"):
        s.outputs = outputs_step(run.out, s.plants, s.rate_design, s.simulation, s.detection)
    with run.step("replay of the saved controller with fdcontrol-replay"):
        s.replay = replay_step(checked.replay_binary, s.outputs, s.simulation, s.detection)
        progress("    " + s.replay.summary)
    with run.step("weighted design: sensor noise, effort, Wk comfort, low-pass on e"):
        from fdcontrol_railway.weighting import weighted_step

        s.weighted = weighted_step(run.out, s.design.design.controller)
    with run.step("front-rear delay in the H∞ model: delayed-input norm, Padé design"):
        from fdcontrol_railway.studies.delay import delay_study

        s.track_delay = delay_study()
    with run.step("robustness over load and speed: nominal and multi-model designs"):
        from fdcontrol_railway.studies.operating_range import operating_range

        s.operating_range = operating_range(run.out)
    with run.step("design plots: singular values, controller magnitude, pole map"):
        from fdcontrol_railway.design_figures import plots_step

        s.plots = plots_step(run.out, s.plants, s.design)
    with run.step("sensor faults: Monte-Carlo CUSUM threshold, detection delays (1 kHz)"):
        s.evaluation = evaluation_step(
            run.out, s.plants.plant, s.rate_design.design.controller, progress
        )
    with run.step("deployable controller: 1 kHz ECU, scheduled on the load, checked"):
        from fdcontrol_railway.deployable_report import deployable_step

        s.deployable = deployable_step(s.rate_design.design.controller)
    with run.step("detection of the deployable controller over the range: whitened CUSUM"):
        s.deployable.detection = range_detection_step(
            run.out, s.deployable, s.evaluation, runs=detection_runs, seed=seed
        )
    with run.step("sample rates: continuous design + ZOH vs a design for each rate"):
        s.rates = rates_section(s.plants, s.design, s.rate_design, duration, seed, progress, rates)
    files = dict(s.outputs.files)
    if s.replay.output is not None:
        files["replay"] = s.replay.output
    files["weighted_fig"] = Path(s.weighted.figure)
    files["operating_range_fig"] = Path(s.operating_range.figure)
    files.update(s.plots.files)
    files["controller"] = s.deployable.detection.files["controller"]
    files = run.finish(files)
    return Reproduction(out_dir=run.out, sections=s, files=files)


def rates_section(plants, design, rate_design, duration, seed, progress, rates):
    """The sample-rate table (:func:`fdcontrol_railway.studies.rates.rates_step`), ``None``
    for none; at the rate of ``rate_design`` its design is used (designed once)."""
    from fdcontrol_railway.studies.rates import RATES_HZ, rates_step

    rates = RATES_HZ if rates is None else tuple(rates)
    if not rates:
        return None
    made = {rate_design.rate_hz: rate_design.design}
    return rates_step(plants.plant, design.design, duration, seed, progress, rates, made)


# --------------------------------------------------------------------------- steps 1-3


def plants_step() -> PlantsSection:
    """Step 1: the literal plant and the physical-parameter vehicle."""
    plant = paper_plant()
    return PlantsSection(
        name=plant.name,
        n=plant.n,
        nu=plant.nu,
        nd=plant.nd,
        nf=plant.nf,
        ny=plant.ny,
        nz=plant.nz,
        stabilizable=plant.is_stabilizable(),
        detectable=plant.is_detectable(),
        rank_d21=int(np.linalg.matrix_rank(np.hstack([plant.Dd, plant.Df]))),
        regulated_names=list(plant.regulated_names),
        plant=plant,
        vehicle=vehicle_plant(),
    )


def gamma_step(
    plants: PlantsSection, all_readings: bool, progress: Callable[[str], None]
) -> GammaSection:
    """Step 2: γ of each reading of the print (or the literal one only) and of the vehicle."""
    from fdcontrol.synthesis.options import SynthesisOptions
    from fdcontrol.synthesis.synthesize import synthesize

    def row_done(index: int, count: int, row) -> None:
        verdict = f"γ verified {row.gamma_verified:.4g}" if row.certified else "no certified design"
        progress(f"    reading {index}/{count} {row.reading}: {verdict} ({row.seconds:.1f} s)")

    rows = gamma_table(READINGS if all_readings else READINGS[:1], on_row=row_done)
    vehicle = synthesize(plants.vehicle, options=SynthesisOptions(**LMI_OPTIONS))
    literal = rows[0]
    progress(
        f"    literal reading: γ_min = {literal.gamma_min:.4g}, certified γ = "
        f"{literal.gamma_verified:.4g} (paper: γ0 = {PAPER_GAMMA0})"
        if literal.certified
        else f"    literal reading: no certified design ({literal.error})"
    )
    return GammaSection(
        rows=rows,
        paper=PAPER_GAMMA0,
        vehicle=VehicleGamma(vehicle.gamma_min, vehicle.gamma_verified, vehicle.certified),
    )


def design_step(plants: PlantsSection, progress: Callable[[str], None]) -> DesignSection:
    """Step 3: the runtime design, poles in ``Re λ <= -ALPHA``, ``|λ| <= RHO``."""
    from fdcontrol.synthesis.options import SynthesisOptions
    from fdcontrol.synthesis.synthesize import synthesize

    design = synthesize(plants.plant, options=SynthesisOptions(**RUNTIME_OPTIONS))
    controller, cert = design.controller, design.certificate
    progress("    " + design.summary().replace("\n", "\n    "))
    return DesignSection(
        alpha=ALPHA,
        rho=RHO,
        gamma_min=design.gamma_min,
        gamma=design.gamma,
        gamma_verified=design.gamma_verified,
        certified=design.certified,
        hinf_zd=cert.hinf_zd,
        hinf_zf=cert.hinf_zf,
        hinf_e=cert.hinf_e,
        closed_loop_max_real_pole=cert.max_real_part,
        closed_loop_fastest_pole=float(np.max(np.abs(cert.poles))),
        controller_fastest_mode=controller.fastest_mode(),
        controller_max_real_pole=float(np.max(controller.poles().real)),
        observer_max_real_pole=float(np.max(np.linalg.eigvals(controller.a).real)),
        b_u_max_abs=float(np.max(np.abs(controller.b_u))),
        shifted_fastest_mode=design.diagnostics.shifted_controller.fastest_mode(),
        loop_shift_margin=design.diagnostics.loop_shift_margin,
        cond_i_minus_xy=design.diagnostics.reconstruction.cond_i_minus_xy,
        solver=design.options.solver,
        status=design.diagnostics.status,
        seconds=design.diagnostics.timings["total"],
        design=design,
    )


# --------------------------------------------------------------------------- step 4


def simulation_step(
    plants: PlantsSection,
    design: DesignSection,
    rate_design: RateDesignSection,
    duration: float,
    seed: int,
) -> SimulationSection:
    """Step 4: the sampled-data loop of the continuous plant and the controller designed for
    its rate (``rate_design``): stability check and the four runs at its ``dt``.

    The loop's transition matrix is that of the discrete closed loop the design was certified
    on (``plant.discretize(dt)`` holds ``u``, ``d``, ``f`` as the runtime does), so its
    spectral radius is the certificate's. The ZOH rule's sample time for the continuous
    ``design`` is reported beside it."""
    from fdcontrol.systems.simulation import simulate, simulate_open_loop

    plant, controller, dt = plants.plant, rate_design.design.controller, rate_design.dt
    radius = rate_design.closed_loop_spectral_radius
    if not radius < 1.0:
        raise FdcontrolError(
            f"the sampled-data loop at dt = {dt:g} s is unstable (spectral radius {radius})"
        )
    continuous_fastest = max(design.design.fastest_mode, design.closed_loop_fastest_pole)
    n = round(duration / dt)
    t = np.arange(n) * dt
    d = track.track_velocity(n, dt, seed=seed)
    f = faults.paper_scenario(t)
    no_f = np.zeros_like(f)
    return SimulationSection(
        dt=dt,
        controller=f"designed for {rate_design.rate_hz:g} Hz (discrete LMI (12))",
        fastest_mode=rate_design.controller_fastest_mode,
        sampled_loop_spectral_radius=radius,
        zoh_rule_dt=choose_sample_time(continuous_fastest),
        zoh_rule=f"largest dt of the 1-2-5 series with fastest_mode * dt <= {SAMPLES_RULE}, "
        "and at most 1 ms",
        zoh_rule_fastest_mode=continuous_fastest,
        duration=n * dt,
        samples=n,
        track=_track_input(dt),
        faults={
            "f3": FaultStep(faults.PAPER_F3_TIME, faults.PAPER_F3_MAGNITUDE),
            "f4": FaultStep(faults.PAPER_F4_TIME, faults.PAPER_F4_MAGNITUDE),
        },
        t=t,
        f=f,
        faulty=simulate(plant, controller, d, f, dt),
        clean=simulate(plant, controller, d, no_f, dt),
        calib=simulate(plant, controller, track.track_velocity(n, dt, seed=seed + 1), no_f, dt),
        passive=simulate_open_loop(plant, d, np.zeros((n, plant.nu)), f, dt),
    )


def _track_input(dt: float) -> TrackInput:
    """The track input's parameters at sample time ``dt`` (s)."""
    return TrackInput(
        speed=track.TRAIN_SPEED,
        roughness=track.TRACK_ROUGHNESS,
        density=track.velocity_density(),
        sample_std=math.sqrt(track.sample_variance(track.velocity_density(), dt)),
        rear_delay=track.realised_delay(dt, speed=track.TRAIN_SPEED, semi_spacing=SEMI_SPACING),
    )


def ride_section(plants: PlantsSection, sim: SimulationSection) -> RideSection:
    """RMS body accelerations (m/s²) active vs passive."""
    return RideSection(
        names=list(plants.plant.regulated_names),
        rms_active_faulty=time_rms(sim.faulty.z).tolist(),
        rms_active_fault_free=time_rms(sim.clean.z).tolist(),
        rms_passive=time_rms(sim.passive.z).tolist(),
    )


# --------------------------------------------------------------------------- step 5


def tracking_section(sim: SimulationSection) -> TrackingSection:
    """How closely each residual follows the fault vector after each event (m)."""
    t, r, f = sim.t, sim.faulty.r, sim.f
    events = [0.0, faults.PAPER_F3_TIME, faults.PAPER_F4_TIME, float(t[-1]) + t[1]]
    intervals = []
    for start, stop in itertools.pairwise(events):
        mask = (t >= start + SETTLING) & (t < stop)
        err = r[mask] - f[mask]
        intervals.append(
            TrackingInterval(
                start=start + SETTLING,
                stop=stop,
                max_abs_error=[float(v) for v in np.max(np.abs(err), axis=0)],
                rms_error=time_rms(err).tolist(),
            )
        )
    return TrackingSection(settling=SETTLING, intervals=intervals)


# --------------------------------------------------------------------------- steps 6-7
def _save_csv(path: Path, columns: list[np.ndarray], header: list[str]) -> Path:
    np.savetxt(
        path,
        np.column_stack(columns),
        delimiter=",",
        header=",".join(header),
        comments="",
        fmt="%.17g",
    )
    return path


def outputs_step(
    out: Path,
    plants: PlantsSection,
    design: RateDesignSection,
    sim: SimulationSection,
    detection: DetectionSection,
) -> OutputsSection:
    """Step 6: the controller file (``design``, made for ``sim.dt``: its discrete form only),
    the CSVs (which need no matplotlib), then the figures of the sampled-data runs."""
    plant, faulty, t = plants.plant, sim.faulty, sim.t
    d = detection
    cusum = [
        {
            "mu0": d.mu0[i],
            "sigma": d.sigma[i],
            "k": d.k[i],
            "h": d.h[i],
            "reset": False,
            "head_start": 0.0,
        }
        for i in range(plant.nf)
    ]
    controller = out / "controller_paper.json"
    design.design.save(controller, cusum=cusum)
    sensors = _save_csv(
        out / "sensors.csv", [t, faulty.y, faulty.u], ["t", *plant.output_names, *plant.input_names]
    )
    inprocess = _save_csv(
        out / "residuals_inprocess.csv",
        [t, faulty.u, faulty.r],
        ["t", *plant.input_names, *(f"r_{n}" for n in plant.fault_names)],
    )
    fig3, fig4 = out / "fig3_regulated_outputs.png", out / "fig4_residuals.png"
    figures.regulated_outputs(
        fig3,
        t,
        faulty.z,
        sim.passive.z,
        plant.regulated_names,
        plant.regulated_units,
        fault_times=(faults.PAPER_F3_TIME, faults.PAPER_F4_TIME),
    )
    alarm_times = [[a.time for a in d.alarms if a.channel == i] for i in range(plant.nf)]
    figures.residuals(fig4, t, faulty.r, sim.f, plant.fault_names, plant.fault_units, alarm_times)
    return OutputsSection(
        files={
            "fig3": fig3,
            "fig4": fig4,
            "controller_paper": controller,
            "sensors": sensors,
            "residuals_inprocess": inprocess,
        }
    )


def find_replay_binary() -> Path | None:
    """``fdcontrol-replay``: ``$FDCONTROL_REPLAY``, else on ``PATH``, else under ``./target``."""
    import os
    import shutil

    candidates = [os.environ.get("FDCONTROL_REPLAY"), shutil.which("fdcontrol-replay")]
    candidates += [f"target/{profile}/fdcontrol-replay" for profile in ("release", "debug")]
    for candidate in candidates:
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return Path(candidate)
    return None


def replay_step(
    binary: Path | None, outputs: OutputsSection, sim: SimulationSection, detection
) -> ReplaySection:
    """Step 7: replay the sensor CSV through the saved controller, compare with the run."""
    import subprocess

    if binary is None:
        return ReplaySection(
            ran=False, summary=f"Replay not run: fdcontrol-replay not found ({REPLAY_HINT})."
        )
    files, faulty = outputs.files, sim.faulty
    output = files["controller_paper"].parent / "replay.csv"
    command = [
        str(binary),
        "--controller",
        str(files["controller_paper"]),
        "--input",
        str(files["sensors"]),
        "--output",
        str(output),
        "--quiet",
    ]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        message = f"Replay failed (exit {done.returncode}): {done.stderr.strip()}"
        return ReplaySection(ran=True, ok=False, command=command, summary=message)
    table = np.genfromtxt(output, delimiter=",", names=True, deletechars="")
    nu, nr = faulty.u.shape[1], faulty.r.shape[1]
    names = table.dtype.names
    if names is None:
        message = f"Replay output {output} has no header row"
        return ReplaySection(ran=True, ok=False, command=command, summary=message)
    u = np.column_stack([table[n] for n in names[1 : 1 + nu]])
    r = np.column_stack([table[n] for n in names[1 + nu : 1 + nu + nr]])
    replay_rows = np.nonzero(table["alarm"] > 0)[0].tolist()
    inprocess_rows = sorted({a.sample for a in detection.alarms})
    du = float(np.max(np.abs(u - faulty.u)))
    dr = float(np.max(np.abs(r - faulty.r)))
    same = replay_rows == inprocess_rows
    return ReplaySection(
        ran=True,
        ok=same and dr == 0.0 and du == 0.0,
        command=command,
        max_abs_u_difference=du,
        max_abs_r_difference=dr,
        alarm_rows_replay=replay_rows,
        alarm_rows_inprocess=inprocess_rows,
        summary=(
            f"Replay through {binary}: max |Δu| = {du:.3g}, max |Δr| = {dr:.3g} against the "
            f"in-process run; alarm rows {'identical' if same else 'DIFFERENT'} "
            f"({len(replay_rows)} alarms)."
        ),
        output=output,
    )


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
