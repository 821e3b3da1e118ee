"""The railway application's ``fdcontrol`` subcommands: ``reproduce``, ``evaluate``, ``study``,
``fleet simulate``.

Registered through the ``fdcontrol.commands`` entry point (:func:`register`); the heavy
modules are imported when a command runs, so ``fdcontrol --help`` works without the
``railway`` extra and a command run without it says which package to install.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import fdcontrol


def _cmd_reproduce(args: argparse.Namespace) -> int:
    """Run the paper's Section IV example end to end (see :mod:`fdcontrol_railway.reproduce`)."""
    from fdcontrol_railway.reproduce import reproduce

    result = reproduce(
        args.out, seed=args.seed, duration=args.duration, all_readings=not args.quick
    )
    _print_reproduction(result, args.seed)
    return 0


def _print_reproduction(result, seed: int) -> None:
    """The summary of a finished reproduction on stdout: γ0, design, detection, files."""
    s = result.sections
    literal, design, detection = s.gamma.literal, s.design, s.detection
    print(f"fdcontrol {fdcontrol.__version__}: reproduction of Section IV, seed {seed}")
    if literal.certified:
        print(
            f"  gamma0 (literal reading): LMI minimum {literal.gamma_min:.4g}, certified "
            f"{literal.gamma_verified:.4g}; paper {s.gamma.paper}"
        )
    else:
        print(f"  gamma0 (literal reading): no certified design: {literal.error}")
    print(f"  continuous runtime design: gamma verified {design.gamma_verified:.4g}")
    running = s.rate_design
    print(
        f"  controller that runs: designed for {running.rate_hz:g} Hz, gamma verified "
        f"{running.gamma_verified:.4g} per sample"
    )
    delays = ", ".join(
        f"{event} " + ("missed" if hit is None else f"{1e3 * hit.delay:.1f} ms")
        for event, hit in detection.first_alarm_after.items()
    )
    print(
        f"  detection delays: {delays}; false alarms without faults: "
        f"{detection.false_alarms_fault_free}"
    )
    print("  wrote:")
    for name, path in result.files.items():
        print(f"    {name:<20} {path}")
    steps = result.steps
    print(f"  time: {sum(st.seconds for st in steps):.1f} s in {len(steps)} steps")


def _cmd_study_sensors(args: argparse.Namespace) -> int:
    """The sensor-configuration study (see :mod:`fdcontrol_railway.studies.sensor_study`,
    ``docs/study.md``)."""
    from fdcontrol_railway.studies.sensor_study import StudyConfig, run_study
    from fdcontrol_railway.studies.sensor_study_report import write_study

    subsets = (
        None
        if args.subsets is None
        else tuple(
            tuple(name.strip() for name in group.split(",") if name.strip())
            for group in args.subsets
        )
    )
    config = StudyConfig(max_size=args.max_size, subsets=subsets, noise=not args.perfect_sensors)
    rows = run_study(
        config,
        args.out,
        scheduler=args.scheduler,
        n_workers=args.workers,
        retry_failed=args.retry_failed,
        progress=_progress_bar,
    )
    print(file=sys.stderr)
    paths = write_study(args.out, config, rows)
    counts = {s: sum(r.status == s for r in rows) for s in ("designed", "failed", "cannot work")}
    cached = sum(bool(r.result and r.result.cached) for r in rows)
    print(
        f"fdcontrol {fdcontrol.__version__}: sensor study, {len(rows)} rows: "
        + ", ".join(f"{v} {k}" for k, v in counts.items())
        + f" ({cached} from earlier runs)"
    )
    for name, path in paths.items():
        print(f"  {name:<9} {path}")
    return 0


def _progress_bar(done: int, total: int, result) -> None:
    """One self-overwriting line on stderr: bar, count, the last task and its outcome."""
    width = 30
    filled = int(width * done / total) if total else width
    what = ",".join(result.label.get("sensors", [])) + " " + str(result.label.get("hypothesis", ""))
    state = "cached" if result.cached else ("ok" if result.ok else "FAILED")
    sys.stderr.write(
        f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {what[:40]:<40} {state:<6}"
    )
    sys.stderr.flush()


#: The candidate sensors of the railway vehicle with their units, for the help of ``study
#: sensors`` (``fdcontrol_railway.sensors.CANDIDATES``, which is not imported here: it pulls
#: in the synthesis; a test keeps the two equal).
SENSOR_NAMES = (
    ("Z3l''", "m/s^2"),
    ("Z3r''", "m/s^2"),
    ("Zl", "m"),
    ("Zr", "m"),
    ("Z3c''", "m/s^2"),
    ("theta'", "rad/s"),
    ("Z1l''", "m/s^2"),
    ("Z1r''", "m/s^2"),
    ("Zl'", "m/s"),
    ("Zr'", "m/s"),
)
#: The railway plant the commands use (``vehicle.paper_plant``): sensors, actuators, faults.
RAILWAY_PLANT = (
    "the railway vehicle of Section IV (sensors Z3l'', Z3r'' body accelerations in m/s^2 and "
    "Zl, Zr suspension deflections in m; actuators Ul, Ur in N; faults f3, f4 on Zl, Zr)"
)


def _cmd_study_isolation(args: argparse.Namespace) -> int:
    """The isolation study (see :mod:`fdcontrol_railway.studies.isolation`,
    ``docs/isolation.md``)."""
    from fdcontrol_railway.studies import isolation, isolation_report

    controller = _study_controller(args.controller, args.dt)
    runs = isolation.Runs(
        runs_per_fault=args.runs,
        validation_runs=args.validation_runs,
        seed=args.seed,
        workers=args.workers or isolation.workers_default(),
    )
    loads, speeds = (
        ((isolation.NOMINAL[0],), (isolation.NOMINAL[1],))
        if args.nominal_only
        else (isolation.LOADS, isolation.SPEEDS)
    )
    result = isolation_report.run(
        controller,
        args.out,
        runs,
        loads=loads,
        speeds=speeds,
        progress=lambda line: print(line, file=sys.stderr),
    )
    print(f"fdcontrol {fdcontrol.__version__}: isolation study in {result['seconds']:.0f} s")
    for line in isolation_report.markdown(result):
        print(line)
    return 0


def _study_controller(path, dt: float):
    """The sampled controller of a controller file, or the design ``fdcontrol reproduce``
    ships (``design_for_rate`` at ``dt``) when no file is given."""
    from fdcontrol.controller_file import load_controller
    from fdcontrol.errors import ParameterError
    from fdcontrol.runtime import DiscreteController

    if path is None:
        from fdcontrol_railway.rate_design import design_for_rate
        from fdcontrol_railway.vehicle import paper_plant

        print(f"synthesising the runtime design for dt = {dt:g} s", file=sys.stderr)
        return design_for_rate(paper_plant(), dt).controller
    file = load_controller(path)
    if file.discrete is not None and abs(file.discrete.dt - dt) <= 1e-9 * dt:
        return DiscreteController(**file.discrete.matrices(), dt=file.discrete.dt)
    if file.continuous is None:
        runs_at = None if file.discrete is None else file.discrete.dt
        raise ParameterError(f"`--dt` = {dt!r}: {path} runs at dt = {runs_at!r} s only")
    return file.continuous.discretize(dt)


def _add_study(sub) -> None:
    study = sub.add_parser(
        "study",
        help="design studies of the railway vehicle (sweeps on Dask)",
        description=f"Design studies of {RAILWAY_PLANT}, run as sweeps on Dask.",
    )
    kinds = study.add_subparsers(dest="study", required=True)
    sensors = ", ".join(f"{name} ({unit})" for name, unit in SENSOR_NAMES)
    sens = kinds.add_parser(
        "sensors",
        help="which sensors? subsets x fault hypotheses (railway vehicle)",
        description="Which sensors should the railway vehicle carry? For every subset of the "
        "candidate sensors and every fault hypothesis (the paper's deflection faults, or each "
        "sensor of the subset in turn), the structural check, an H∞ design, its certified "
        "norms and the ride comfort (RMS body acceleration, m/s^2; RMS actuator force, N). "
        f"Candidate sensors: {sensors}. Railway only: the plant is the railway vehicle.",
    )
    sens.add_argument(
        "--max-size",
        type=int,
        default=3,
        help="all subsets of up to K candidate sensors (default 3; the paper's "
        "four are always included)",
    )
    sens.add_argument(
        "--subsets",
        nargs="+",
        metavar="S1,S2,...",
        help="study these subsets instead: comma-separated candidate sensor names, e.g. "
        "Zl,Zr,Z3c'' (quote the primes in a shell)",
    )
    sens.add_argument(
        "--perfect-sensors", action="store_true", help="no sensor noise (the paper's assumption)"
    )
    sens.add_argument("--out", default="study", help="output folder (default: study/)")
    sens.add_argument(
        "--scheduler",
        default="local",
        help="'local' (embedded LocalCluster, default), 'serial', or the "
        "address tcp://host:port of a running Dask scheduler",
    )
    sens.add_argument(
        "--workers",
        type=int,
        default=None,
        help="workers of the embedded LocalCluster (default: one per core)",
    )
    sens.add_argument(
        "--retry-failed",
        action="store_true",
        help="run again the designs that failed in an earlier run",
    )
    sens.set_defaults(func=_cmd_study_sensors)
    iso = kinds.add_parser("isolation", help="isolation of single sensor and actuator faults")
    iso.add_argument("--controller", help="controller file (default: synthesise the design)")
    iso.add_argument("--dt", type=float, default=1e-3, help="sample time in s (default 1e-3)")
    iso.add_argument("--out", default="isolation", help="output folder (default: isolation/)")
    iso.add_argument("--runs", type=int, default=100, help="runs per fault and point (100)")
    iso.add_argument(
        "--validation-runs", type=int, default=200, help="fault-free held-out runs per point"
    )
    iso.add_argument("--nominal-only", action="store_true", help="the nominal point only")
    iso.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    iso.add_argument("--workers", type=int, default=None, help="threads (default: CPU count)")
    iso.set_defaults(func=_cmd_study_isolation)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    """Detection performance on sensor faults (see :mod:`fdcontrol_railway.studies.evaluation`)."""
    from fdcontrol_railway.studies import evaluation

    if args.range:
        return _evaluate_range(args)

    if args.controller is not None:
        setup = evaluation.setup_from_file(args.controller, dt=args.dt)
    else:
        from fdcontrol_railway.rate_design import design_for_rate
        from fdcontrol_railway.vehicle import paper_plant

        print(
            f"synthesising the runtime design for dt = {args.dt:g} s (as fdcontrol reproduce "
            "does for 1 ms)",
            file=sys.stderr,
        )
        plant = paper_plant()
        setup = evaluation.Setup(plant, design_for_rate(plant, args.dt).controller, dt=args.dt)
    result = evaluation.evaluate(
        setup,
        args.out,
        false_alarm_rate=args.false_alarm_rate,
        min_fault=args.min_fault,
        short=args.short,
        seed=args.seed,
    )
    print(f"fdcontrol {fdcontrol.__version__}: evaluation in {result['seconds']:.1f} s; wrote")
    for name, path in result["files"].items():
        print(f"    {name:<20} {path}")
    return 0


def _evaluate_range(args: argparse.Namespace) -> int:
    """``fdcontrol evaluate --range``: :func:`fdcontrol_railway.detection_range.study` and the
    detection controller file."""
    import time
    from pathlib import Path

    from fdcontrol.tuning.schedule import ScheduledController
    from fdcontrol_railway import detection_range as dr
    from fdcontrol_railway.ecu import ecu_plant

    started = time.perf_counter()
    if args.controller is not None:
        dr.refuse_whitened(args.controller)
        controller = dr.as_controller(args.controller)
    else:
        from fdcontrol_railway.deployable import scheduled_controller

        print("designing the deployable controller (specs/railway.toml)", file=sys.stderr)
        controller = scheduled_controller()
    # a schedule on the load is the deployable controller's: the ECU plant (actuators, noise)
    scheduled = isinstance(controller, ScheduledController)
    plant_at = ecu_plant if scheduled else dr.operating_plant
    sizes: dict[str, Any] = (
        {"calibration_runs": 60, "validation_runs": 40, "fault_runs": 20} if args.short else {}
    )
    result = dr.study(
        controller,
        plant_at=plant_at,
        false_alarm_rate=args.false_alarm_rate,
        seed=args.seed,
        progress=lambda line: print(line, file=sys.stderr),
        **sizes,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = "\n".join(dr.tables(result)) + "\n"
    (out / "detection_range.md").write_text(text)
    path = dr.save_detection_controller(
        out / "controller_detection.json", result, plant_at(0.0, 55.0)
    )
    print(text)
    print(
        f"fdcontrol {fdcontrol.__version__}: range evaluation in "
        f"{time.perf_counter() - started:.1f} s; wrote {out / 'detection_range.md'}, {path}"
    )
    return 0


def _add_evaluate(sub) -> None:
    ev = sub.add_parser(
        "evaluate",
        help="detection delay and false alarms on sensor faults (railway vehicle)",
        description="Detection performance of a controller of the railway application: on "
        f"{RAILWAY_PLANT}, running on the stochastic track, calibrate the CUSUM thresholds "
        "for the false-alarm rate asked, then measure the detection delay (s) and the miss "
        "probability of sensor faults (bias, drift, gain, stuck, intermittent, noise on Zl "
        "and Zr). Railway only: a controller file must be one of this plant (ny = 4, nu = 2, "
        "nr = 2); for another plant, use fdcontrol.detection.calibration from Python. "
        "Writes evaluation.json, three figures and the controller file with its CUSUM.",
    )
    ev.add_argument("--out", default="results", help="output folder (default: results/)")
    ev.add_argument(
        "--controller",
        metavar="FILE",
        help="controller file of the railway vehicle (ny = 4, nu = 2, nr = 2); default: "
        "synthesise the runtime design for --dt",
    )
    ev.add_argument("--dt", type=float, default=1e-3, help="sample time, s (default 1e-3)")
    ev.add_argument(
        "--false-alarm-rate",
        type=float,
        default=10.0,
        metavar="PER_HOUR",
        help="target false alarms per hour per residual channel (default 10)",
    )
    ev.add_argument(
        "--min-fault",
        type=float,
        default=0.001,
        metavar="M",
        help="deflection-sensor bias (m) the CUSUM drift k is tuned to (default 0.001)",
    )
    ev.add_argument(
        "--short",
        action="store_true",
        help="bias faults of 1, 3, 10 mm on the deflection sensors Zl, Zr only",
    )
    ev.add_argument(
        "--range",
        action="store_true",
        help="detection over loads 0-40 %% and speeds 30-70 m/s: raw CUSUM, whitened CUSUM "
        "and GLR, one threshold set; writes controller_detection.json (--short: small runs). "
        "Default controller: the deployable one (results/controller.json's design, on the "
        "plant with actuators); a file without a schedule runs on the paper's vehicle",
    )
    ev.add_argument("--seed", type=int, default=0, help="first seed of the runs (default 0)")
    ev.set_defaults(func=_cmd_evaluate)


def register(sub) -> None:
    """Add ``reproduce``, ``study`` and ``evaluate`` to the ``fdcontrol`` subparsers ``sub``."""
    rep = sub.add_parser(
        "reproduce",
        help="reproduce the paper's Section IV example (railway)",
        description=f"Reproduce the example of Section IV, {RAILWAY_PLANT}, end to end.",
    )
    rep.add_argument("--out", default="results", help="output folder (default: results/)")
    rep.add_argument("--seed", type=int, default=0, help="seed of the track input (default 0)")
    rep.add_argument("--duration", type=float, default=10.0, help="simulated seconds (>= 7)")
    rep.add_argument("--quick", action="store_true", help="γ of the literal reading only")
    rep.set_defaults(func=_cmd_reproduce)
    _add_study(sub)
    _add_evaluate(sub)
    _add_fleet_simulate(sub)


def _cmd_fleet_simulate(args: argparse.Namespace) -> int:
    """``fdcontrol fleet simulate`` (see :mod:`fdcontrol_railway.fleet_sim`)."""
    from fdcontrol_railway.fleet_sim import FleetSpec, simulate_fleet

    faults = tuple(args.fault or ())
    if args.faulty is not None:
        faulty = args.faulty
    else:
        faulty = len(faults) if faults else 2
    spec = FleetSpec(
        vehicles=args.vehicles,
        hours=args.hours,
        faulty=faulty,
        seed=args.seed,
        date=args.date,
        false_alarm_rate=args.false_alarm_rate,
        faults=faults,
    )
    paths = simulate_fleet(
        spec,
        args.out,
        controller_file=args.controller,
        progress=lambda m: print(m, file=sys.stderr),
    )
    print(
        f"fdcontrol {fdcontrol.__version__}: fleet of {spec.vehicles} vehicles x "
        f"{spec.hours:g} h ({spec.faulty} with a fault); wrote"
    )
    for name, path in paths.items():
        print(f"    {name:<12} {path}")
    return 0


def _fault_argument(text: str):
    """``--fault``'s value as an injected fault; a bad one is argparse's error naming it."""
    from fdcontrol_railway.fleet_sim import parse_fault

    try:
        return parse_fault(text)
    except fdcontrol.errors.ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_fleet_simulate(sub) -> None:
    from fdcontrol.fleet.cli import fleet_subcommands

    p = fleet_subcommands(sub).add_parser(
        "simulate",
        help="synthetic railway fleet logs (Parquet), their controller file and truth table",
    )
    p.add_argument("--vehicles", type=int, default=8, help="vehicles (default 8)")
    p.add_argument("--hours", type=float, default=1.0, help="hours per vehicle (default 1)")
    p.add_argument(
        "--faulty",
        type=int,
        default=None,
        help="vehicles with an injected fault, drawn at random (default 2; with --fault, the "
        "faults' number)",
    )
    p.add_argument(
        "--fault",
        action="append",
        type=_fault_argument,
        metavar="VEHICLE:SENSOR:MODEL[:SIZE[:ONSET]]",
        help="inject this fault (repeatable, one per vehicle; then only these): VEHICLE vNN or "
        "NN, SENSOR Zl or Zr, MODEL bias, drift, gain or stuck, SIZE in m (bias), m/s (drift) "
        "or gain - 1 (default 0.004, 0.0005, 0.6; none for stuck), ONSET in s after the "
        "vehicle's first logged sample (default: drawn in 30-70 %% of the log); e.g. "
        "v03:Zl:bias:0.004:1200 or v07:Zr:drift::900",
    )
    p.add_argument("--out", required=True, help="folder of the logs, controller.json, truth.json")
    p.add_argument("--seed", type=int, default=0, help="seed of everything random (default 0)")
    p.add_argument("--date", default="2026-01-05", help="the logs' date (default 2026-01-05)")
    p.add_argument(
        "--false-alarm-rate",
        type=float,
        default=10.0,
        help="CUSUM calibration target, alarms/h/channel (default 10)",
    )
    p.add_argument(
        "--controller",
        metavar="FILE",
        help="controller file to run (a discrete form, or a schedule on `load`), its residuals "
        "as the file names them; default: the deployable controller (specs/railway.toml) with "
        "its whitened residuals r_f3, r_f4, w_f3, w_f4",
    )
    p.set_defaults(func=_cmd_fleet_simulate)
