"""``fdcontrol reproduce``: the paper's Section IV example end to end.

Steps (each timed and reported through ``progress``):

1. plants: :func:`~fdcontrol.paper.railway.paper_plant` (literal reading) and the
   physical-parameter :func:`~fdcontrol.paper.railway.vehicle_plant`;
2. γ for every reading of the print (:mod:`fdcontrol.paper.readings`), each certified;
3. the runtime design: the same LMI with the closed-loop poles confined to
   ``Re λ <= -ALPHA`` and ``|λ| <= RHO`` (the literal design has controller modes far beyond
   any sample rate and a nearly marginal closed-loop pole, see ``REPORT.md``), and
   ``b_u="stabilizing"`` so that the observer is stable on measured data (Lemma 3.2);
4. the sample time from the controller's fastest mode
   (:func:`fdcontrol.model.sampled.choose_sample_time`), a check that the sampled-data loop is
   stable, and three simulations through the Rust runtime: the paper's fault scenario on the
   stochastic track, the same track without faults, and the passive vehicle (``u = 0``); a
   fourth fault-free run on an independent track calibrates the residual evaluator;
5. the runtime's per-sample CUSUM on each residual, ``mu0`` and ``sigma`` from the calibration
   run, ``k`` from the smallest fault to detect, ``h`` from a false-alarm target;
6. figures, the controller file, the sensor CSV, ``report.json`` and ``REPORT.md``.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import fdcontrol
from fdcontrol.design.detection import arl0_two_sided, correlation_time, threshold_for_arl0
from fdcontrol.model import faults
from fdcontrol.model.sampled import SAMPLES_RULE, choose_sample_time, spectral_radius
from fdcontrol.paper import figures, track
from fdcontrol.paper.railway import SEMI_SPACING, paper_plant, vehicle_plant
from fdcontrol.paper.readings import PAPER_GAMMA0, READINGS, gamma_table

#: Runtime design: minimum closed-loop decay rate (1/s).
ALPHA = 0.1
#: Runtime design: largest closed-loop pole magnitude (rad/s).
RHO = 100.0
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
#: Residual tracking is judged from this long after each fault event (s).
SETTLING = 0.1


@dataclass
class Step:
    """One timed step of the pipeline, for the progress display and the report."""

    name: str
    seconds: float


@dataclass
class Reproduction:
    """Everything ``fdcontrol reproduce`` computed, and where it wrote it."""

    out_dir: Path
    report: dict
    files: dict[str, Path]
    steps: list[Step] = field(default_factory=list)


def _stderr_progress(message: str) -> None:
    import sys

    print(message, file=sys.stderr, flush=True)


class _Timer:
    """Context manager announcing a step and recording its duration."""

    def __init__(self, steps: list[Step], name: str, progress: Callable[[str], None]):
        self.steps, self.name, self.progress = steps, name, progress

    def __enter__(self):
        self.progress(f"[{len(self.steps) + 1}] {self.name} ...")
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        seconds = time.perf_counter() - self.t0
        self.steps.append(Step(self.name, seconds))
        if exc[0] is None:
            self.progress(f"    done in {seconds:.1f} s")
        return False


def reproduce(
    out_dir: str | Path = "results",
    seed: int = 0,
    *,
    duration: float = 10.0,
    all_readings: bool = True,
    progress: Callable[[str], None] = _stderr_progress,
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
        Called with one line of text per step.
    """
    from fdcontrol.design.synthesis import synthesize
    from fdcontrol.model.simulation import simulate, simulate_open_loop

    if not duration >= 7.0:
        raise fdcontrol.errors.ParameterError(
            f"`duration` = {duration} is invalid: need >= 7 s to see both faults (2 s and 6 s)"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    steps: list[Step] = []
    report: dict = {"fdcontrol_version": fdcontrol.__version__, "seed": seed}

    with _Timer(steps, "plants: paper_plant() and vehicle_plant()", progress):
        plant = paper_plant()
        vehicle = vehicle_plant()
        report["plant"] = {
            "name": plant.name,
            "n": plant.n, "nu": plant.nu, "nd": plant.nd, "nf": plant.nf,
            "ny": plant.ny, "nz": plant.nz,
            "stabilizable": plant.is_stabilizable(),
            "detectable": plant.is_detectable(),
            "rank_d21": int(np.linalg.matrix_rank(np.hstack([plant.Dd, plant.Df]))),
            "regulated_names": list(plant.regulated_names),
        }  # fmt: skip

    with _Timer(steps, "γ of each reading of the print (LMI (12), certified)", progress):
        rows = gamma_table(READINGS if all_readings else READINGS[:1])
        vehicle_design = synthesize(vehicle)
        report["gamma_table"] = [r.as_dict() for r in rows]
        report["gamma_paper"] = PAPER_GAMMA0
        report["vehicle_plant"] = {
            "gamma_min": vehicle_design.gamma_min,
            "gamma_verified": vehicle_design.gamma_verified,
            "certified": vehicle_design.certified,
        }
        literal = rows[0]
        progress(
            f"    literal reading: γ_min = {literal.gamma_min:.4g}, certified γ = "
            f"{literal.gamma_verified:.4g} (paper: γ0 = {PAPER_GAMMA0})"
            if literal.certified
            else f"    literal reading: no certified design ({literal.error})"
        )

    with _Timer(steps, f"runtime design (α = {ALPHA} 1/s, ρ = {RHO} rad/s)", progress):
        design = synthesize(
            plant, alpha=ALPHA, rho=RHO, b_u="stabilizing", conditioning="feasibility"
        )
        controller = design.controller
        cert = design.certificate
        report["design"] = {
            "alpha": ALPHA,
            "rho": RHO,
            "gamma_min": design.gamma_min,
            "gamma": design.gamma,
            "gamma_verified": design.gamma_verified,
            "certified": design.certified,
            "hinf_zd": cert.hinf_zd,
            "hinf_zf": cert.hinf_zf,
            "hinf_e": cert.hinf_e,
            "closed_loop_max_real_pole": cert.max_real_part,
            "closed_loop_fastest_pole": float(np.max(np.abs(cert.poles))),
            "controller_fastest_mode": controller.fastest_mode(),
            "controller_max_real_pole": float(np.max(controller.poles().real)),
            "observer_max_real_pole": float(np.max(np.linalg.eigvals(controller.a).real)),
            "b_u_max_abs": float(np.max(np.abs(controller.b_u))),
            "shifted_fastest_mode": design.shifted_controller.fastest_mode(),
            "loop_shift_margin": design.loop_shift_margin,
            "cond_i_minus_xy": design.reconstruction.cond_i_minus_xy,
            "solver": design.options.solver,
            "status": design.status,
            "seconds": design.timings["total"],
        }
        progress("    " + design.summary().replace("\n", "\n    "))

    with _Timer(steps, "sample time, sampled-data stability, simulations (Rust runtime)", progress):
        fastest = max(controller.fastest_mode(), float(np.max(np.abs(cert.poles))))
        dt = choose_sample_time(fastest)
        radius = spectral_radius(plant, controller, dt)
        if not radius < 1.0:
            raise fdcontrol.errors.FdcontrolError(
                f"the sampled-data loop at dt = {dt:g} s is unstable (spectral radius {radius})"
            )
        n = round(duration / dt)
        t = np.arange(n) * dt
        d = track.track_velocity(n, dt, seed=seed)
        d_cal = track.track_velocity(n, dt, seed=seed + 1)
        f = faults.paper_scenario(t)
        no_f = np.zeros_like(f)
        faulty = simulate(plant, controller, d, f, dt)
        clean = simulate(plant, controller, d, no_f, dt)
        calib = simulate(plant, controller, d_cal, no_f, dt)
        passive = simulate_open_loop(plant, d, np.zeros((n, plant.nu)), f, dt)
        report["simulation"] = {
            "dt": dt,
            "rule": f"largest dt of the 1-2-5 series with fastest_mode * dt <= {SAMPLES_RULE}, "
            "and at most 1 ms",
            "fastest_mode": fastest,
            "sampled_loop_spectral_radius": radius,
            "sampled_loop_spectral_radius_1khz": spectral_radius(plant, controller, 1e-3),
            "duration": n * dt,
            "samples": n,
            "track": {
                "speed": track.TRAIN_SPEED,
                "roughness": track.TRACK_ROUGHNESS,
                "density": track.velocity_density(),
                "sample_std": math.sqrt(track.sample_variance(track.velocity_density(), dt)),
                "rear_delay": track.realised_delay(
                    dt, speed=track.TRAIN_SPEED, semi_spacing=SEMI_SPACING
                ),
            },
            "faults": {
                "f3": {"time": faults.PAPER_F3_TIME, "magnitude": faults.PAPER_F3_MAGNITUDE},
                "f4": {"time": faults.PAPER_F4_TIME, "magnitude": faults.PAPER_F4_MAGNITUDE},
            },
        }
        report["ride"] = _ride(plant, faulty.z, clean.z, passive.z)

    with _Timer(steps, "residual evaluation (CUSUM)", progress):
        detection = _detection(calib.r, clean.r, faulty.r, dt)
        report["detection"] = detection["report"]
        report["residual_tracking"] = _tracking(t, faulty.r, f)

    with _Timer(steps, "figures, controller file, sensor CSV, reports", progress):
        files = _write_outputs(out, plant, design, dt, t, faulty, passive, f, detection, report)

    with _Timer(steps, "replay of the saved controller with fdcontrol-replay", progress):
        report["replay"] = _replay_check(files, faulty, detection["alarms"], dt)
        progress("    " + report["replay"]["summary"])

    report["steps"] = [{"name": s.name, "seconds": s.seconds} for s in steps]
    (out / "report.json").write_text(json.dumps(report, indent=2, default=_json_default))
    files["report.json"] = out / "report.json"
    from fdcontrol.paper.report import write_markdown

    files["REPORT.md"] = write_markdown(out / "REPORT.md", report, files)
    return Reproduction(out_dir=out, report=report, files=files, steps=steps)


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


def _replay_check(files: dict[str, Path], faulty, alarms: list[dict], dt: float) -> dict:
    """Replay the sensor CSV through the saved controller and compare with the in-process run."""
    import subprocess

    binary = find_replay_binary()
    if binary is None:
        return {
            "ran": False,
            "summary": "Replay not run: fdcontrol-replay not found (build it with "
            "`cargo build --release -p fdcontrol-cli`, or set FDCONTROL_REPLAY).",
        }
    output = files["controller"].parent / "replay.csv"
    command = [str(binary), "--controller", str(files["controller"]), "--input",
               str(files["sensors"]), "--output", str(output), "--quiet"]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        message = f"Replay failed (exit {done.returncode}): {done.stderr.strip()}"
        return {"ran": True, "ok": False, "command": command, "summary": message}
    table = np.genfromtxt(output, delimiter=",", names=True, deletechars="")
    nu, nr = faulty.u.shape[1], faulty.r.shape[1]
    names = table.dtype.names
    u = np.column_stack([table[n] for n in names[1 : 1 + nu]])
    r = np.column_stack([table[n] for n in names[1 + nu : 1 + nu + nr]])
    replay_alarm_rows = np.nonzero(table["alarm"] > 0)[0].tolist()
    inprocess_rows = sorted({a["sample"] for a in alarms})
    du = float(np.max(np.abs(u - faulty.u)))
    dr = float(np.max(np.abs(r - faulty.r)))
    same_alarms = replay_alarm_rows == inprocess_rows
    files["replay"] = output
    return {
        "ran": True,
        "ok": same_alarms and dr == 0.0 and du == 0.0,
        "command": command,
        "max_abs_u_difference": du,
        "max_abs_r_difference": dr,
        "alarm_rows_replay": replay_alarm_rows,
        "alarm_rows_inprocess": inprocess_rows,
        "summary": (
            f"Replay through {binary}: max |Δu| = {du:.3g}, max |Δr| = {dr:.3g} against the "
            f"in-process run; alarm rows {'identical' if same_alarms else 'DIFFERENT'} "
            f"({len(replay_alarm_rows)} alarms)."
        ),
    }


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _rms(x: np.ndarray) -> list[float]:
    return [float(v) for v in np.sqrt(np.mean(x**2, axis=0))]


def _ride(plant, z_faulty, z_clean, z_passive) -> dict:
    """RMS body accelerations (m/s²) active vs passive."""
    return {
        "names": list(plant.regulated_names),
        "rms_active_faulty": _rms(z_faulty),
        "rms_active_fault_free": _rms(z_clean),
        "rms_passive": _rms(z_passive),
    }


def _tracking(t: np.ndarray, r: np.ndarray, f: np.ndarray) -> dict:
    """How closely each residual follows the fault vector after each event (m)."""
    events = [0.0, faults.PAPER_F3_TIME, faults.PAPER_F4_TIME, float(t[-1]) + t[1]]
    out = []
    for start, stop in itertools.pairwise(events):
        mask = (t >= start + SETTLING) & (t < stop)
        err = r[mask] - f[mask]
        out.append(
            {
                "from": start + SETTLING,
                "to": stop,
                "max_abs_error": [float(v) for v in np.max(np.abs(err), axis=0)],
                "rms_error": _rms(err),
            }
        )
    return {"settling": SETTLING, "intervals": out}


def _detection(r_cal, r_clean, r_faulty, dt) -> dict:
    """Per-sample CUSUM on each residual (the runtime's, so a replay gives the same alarms).

    Without reset: one alarm per upward crossing of ``h`` by a statistic, so a persisting
    fault gives one alarm, not one per sample.

    ``mu0``, ``sigma`` per channel from the independent calibration run; drift
    ``k = MIN_FAULT / (2 sigma)`` (the classical choice for detecting a mean shift of
    ``MIN_FAULT``); ``h`` from the false-alarm target by Siegmund's approximation, floored
    at :data:`H_FLOOR` (used where that threshold already meets the target).
    """
    from fdcontrol.runtime import Cusum

    mu0 = r_cal.mean(axis=0)
    sigma = r_cal.std(axis=0, ddof=1)
    k = MIN_FAULT / (2.0 * sigma)
    arl0 = FALSE_ALARM_SECONDS / dt
    h = np.array([_threshold(ki, arl0) for ki in k])
    settings = {"mu0": mu0, "sigma": sigma, "k": k, "h": h}

    def alarms_of(r):
        cusum = Cusum(k=list(k), h=list(h), mu0=list(mu0), sigma=list(sigma), reset=False)
        return [
            {
                "channel": a.channel,
                "direction": a.direction,
                "sample": a.sample,
                "time": a.sample * dt,
                "onset_time": None if a.onset is None else a.onset * dt,
            }
            for a in cusum.run(r).alarms
        ]

    clean_alarms = alarms_of(r_clean)
    faulty_alarms = alarms_of(r_faulty)
    # The textbook tuning (k = 0.5, h from the same target assuming independent samples) on
    # the same fault-free run, to show what the residual's correlation does to it.
    h_textbook = threshold_for_arl0(TEXTBOOK_K, arl0)
    textbook = Cusum(k=TEXTBOOK_K, h=h_textbook, mu0=list(mu0), sigma=list(sigma), reset=True)
    textbook_false_alarms = len(textbook.run(r_clean).alarms)
    first = {}
    for event, channel, time_s, magnitude in (
        ("f3", 0, faults.PAPER_F3_TIME, faults.PAPER_F3_MAGNITUDE),
        ("f4", 1, faults.PAPER_F4_TIME, faults.PAPER_F4_MAGNITUDE),
    ):
        hits = [a for a in faulty_alarms if a["channel"] == channel and a["time"] >= time_s]
        first[event] = (
            {
                "channel": channel,
                "direction": hits[0]["direction"],
                "expected_direction": "up" if magnitude > 0 else "down",
                "alarm_time": hits[0]["time"],
                "delay": hits[0]["time"] - time_s,
            }
            if hits
            else None
        )
    wrong_channel = [
        a
        for a in faulty_alarms
        if (a["channel"] == 0 and a["time"] < faults.PAPER_F3_TIME)
        or (a["channel"] == 1 and a["time"] < faults.PAPER_F4_TIME)
    ]
    return {
        "report": {
            "min_fault": MIN_FAULT,
            "false_alarm_target_seconds": FALSE_ALARM_SECONDS,
            "arl0_samples": arl0,
            "h_floor": H_FLOOR,
            "mu0": [float(v) for v in mu0],
            "sigma": [float(v) for v in sigma],
            "k": [float(v) for v in k],
            "h": [float(v) for v in h],
            "correlation_time_seconds": correlation_time(r_cal) * dt,
            "dt": dt,
            "textbook_k": TEXTBOOK_K,
            "textbook_h": h_textbook,
            "textbook_false_alarms_fault_free": textbook_false_alarms,
            "false_alarms_fault_free": len(clean_alarms),
            "alarms_before_first_fault": sum(
                a["time"] < faults.PAPER_F3_TIME for a in faulty_alarms
            ),
            "alarms_before_own_fault": len(wrong_channel),
            "first_alarm_after": first,
            "alarm_count_faulty": len(faulty_alarms),
            "alarms_faulty_first": faulty_alarms[:20],
        },
        "settings": settings,
        "alarms": faulty_alarms,
    }


def _threshold(k: float, arl0: float) -> float:
    """``h`` for the false-alarm target, or :data:`H_FLOOR` when ``h = H_FLOOR`` meets it."""
    if arl0_two_sided(k, H_FLOOR) >= arl0:
        return H_FLOOR
    return threshold_for_arl0(k, arl0)


def _write_outputs(out, plant, design, dt, t, faulty, passive, f, detection, report):

    files = {}
    fig3 = out / "fig3_regulated_outputs.png"
    figures.regulated_outputs(
        fig3, t, faulty.z, passive.z, plant.regulated_names, plant.regulated_units,
        fault_times=(faults.PAPER_F3_TIME, faults.PAPER_F4_TIME),
    )  # fmt: skip
    files["fig3"] = fig3
    alarm_times = [
        [a["time"] for a in detection["alarms"] if a["channel"] == i] for i in range(plant.nf)
    ]
    fig4 = out / "fig4_residuals.png"
    figures.residuals(fig4, t, faulty.r, f, plant.fault_names, plant.fault_units, alarm_times)
    files["fig4"] = fig4

    settings = detection["settings"]
    controller_path = out / "controller.json"
    design.save(
        controller_path,
        discrete_dt=dt,
        cusum=[
            {
                "mu0": float(settings["mu0"][i]),
                "sigma": float(settings["sigma"][i]),
                "k": float(settings["k"][i]),
                "h": float(settings["h"][i]),
                "reset": False,
                "head_start": 0.0,
            }
            for i in range(plant.nf)
        ],
    )
    files["controller"] = controller_path

    sensors = out / "sensors.csv"
    header = ["t", *plant.output_names, *plant.input_names]
    table = np.column_stack([t, faulty.y, faulty.u])
    np.savetxt(sensors, table, delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    files["sensors"] = sensors

    inprocess = out / "residuals_inprocess.csv"
    np.savetxt(
        inprocess,
        np.column_stack([t, faulty.u, faulty.r]),
        delimiter=",",
        header=",".join(["t", *plant.input_names, *(f"r_{n}" for n in plant.fault_names)]),
        comments="",
        fmt="%.17g",
    )
    files["residuals_inprocess"] = inprocess
    report["files"] = {k: str(v) for k, v in files.items()}
    return files
