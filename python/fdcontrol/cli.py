"""The ``fdcontrol`` command line."""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys

import numpy as np

import fdcontrol


def _cmd_version(_args: argparse.Namespace) -> int:
    print(f"fdcontrol {fdcontrol.__version__}")
    return 0


def _cmd_zoh_example(_args: argparse.Namespace) -> int:
    """Discretises a lightly damped oscillator (ω = 2π rad/s, ζ = 0.05) at dt = 0.01 s."""
    omega, zeta, dt = 2.0 * np.pi, 0.05, 0.01
    a = np.array([[0.0, 1.0], [-(omega**2), -2.0 * zeta * omega]])
    b = np.array([[0.0], [1.0]])
    ad, bd = fdcontrol.c2d_zoh(a, b, dt)
    print(f"fdcontrol {fdcontrol.__version__}: ZOH of x' = A x + B u at dt = {dt} s")
    with np.printoptions(precision=6, suppress=True):
        print("A =", a, sep="\n")
        print("B =", b, sep="\n")
        print("Ad = e^(A dt) =", ad, sep="\n")
        print("Bd =", bd, sep="\n")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    """Run the paper's Section IV example end to end (see :mod:`fdcontrol.paper.reproduce`)."""
    from fdcontrol.paper.reproduce import reproduce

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


def _cmd_replay(argv: list[str]) -> int:
    """``fdcontrol replay ARGS``: ``fdcontrol-replay ARGS`` run in this process.

    The replay is the Rust library of ``fdcontrol-replay`` bound into ``fdcontrol._core``: the
    same options, messages, output and exit statuses (0, 1 I/O, 2 bad input, 130/143 on
    SIGINT/SIGTERM), the GIL released while it runs.
    """
    from fdcontrol import _core

    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            stream.flush()
    closed = (sys.__stdin__ is None, sys.__stdout__ is None, sys.__stderr__ is None)
    return _core.replay_main(["fdcontrol-replay", *argv], closed)


def _cmd_study_sensors(args: argparse.Namespace) -> int:
    """The sensor-configuration study (see :mod:`fdcontrol.paper.study`, ``docs/study.md``)."""
    from fdcontrol.paper.study import StudyConfig, run_study
    from fdcontrol.paper.study_report import write_study

    subsets = (
        None
        if args.subsets is None
        else tuple(
            tuple(name.strip() for name in group.split(",") if name.strip())
            for group in args.subsets
        )
    )
    config = StudyConfig(max_size=args.max_size, subsets=subsets, noise=not args.perfect_sensors)
    rows = run_study(config, args.out, scheduler=args.scheduler, n_workers=args.workers,
                     retry_failed=args.retry_failed, progress=_progress_bar)  # fmt: skip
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
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} "
                     f"{what[:40]:<40} {state:<6}")  # fmt: skip
    sys.stderr.flush()


def _add_study(sub) -> None:
    study = sub.add_parser("study", help="design studies (sweeps on Dask)")
    kinds = study.add_subparsers(dest="study", required=True)
    sens = kinds.add_parser("sensors", help="which sensors? subsets x fault hypotheses")
    sens.add_argument("--max-size", type=int, default=3,
                      help="all subsets of up to K candidate sensors (default 3; the paper's "
                      "four are always included)")  # fmt: skip
    sens.add_argument(
        "--subsets",
        nargs="+",
        metavar="S1,S2,...",
        help="study these subsets instead (comma-separated sensor names)",
    )
    sens.add_argument(
        "--perfect-sensors", action="store_true", help="no sensor noise (the paper's assumption)"
    )
    sens.add_argument("--out", default="study", help="output folder (default: study/)")
    sens.add_argument("--scheduler", default="local",
                      help="'local' (embedded LocalCluster, default), 'serial', or the "
                      "address tcp://host:port of a running Dask scheduler")  # fmt: skip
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


def _cmd_evaluate(args: argparse.Namespace) -> int:
    """Detection performance on sensor faults (see :mod:`fdcontrol.paper.evaluation`)."""
    from fdcontrol.paper import evaluation

    if args.controller is not None:
        setup = evaluation.setup_from_file(args.controller, dt=args.dt)
    else:
        from fdcontrol.paper.railway import paper_plant
        from fdcontrol.paper.rate_design import design_for_rate

        print(f"synthesising the runtime design for dt = {args.dt:g} s (as fdcontrol reproduce "
              "does for 1 ms)", file=sys.stderr)  # fmt: skip
        plant = paper_plant()
        setup = evaluation.Setup(plant, design_for_rate(plant, args.dt).controller, dt=args.dt)
    result = evaluation.evaluate(
        setup, args.out, false_alarm_rate=args.false_alarm_rate, min_fault=args.min_fault,
        short=args.short, seed=args.seed,
    )  # fmt: skip
    print(f"fdcontrol {fdcontrol.__version__}: evaluation in {result['seconds']:.1f} s; wrote")
    for name, path in result["files"].items():
        print(f"    {name:<20} {path}")
    return 0


def _add_evaluate(sub) -> None:
    ev = sub.add_parser("evaluate", help="detection delay and false alarms on sensor faults")
    ev.add_argument("--out", default="results", help="output folder (default: results/)")
    ev.add_argument("--controller", help="controller file (default: synthesise the design)")
    ev.add_argument("--dt", type=float, default=1e-3, help="sample time in s (default 1e-3)")
    ev.add_argument("--false-alarm-rate", type=float, default=10.0,
                    help="target alarms per hour per channel (default 10)")  # fmt: skip
    ev.add_argument("--min-fault", type=float, default=0.001,
                    help="bias the drift k is tuned to, in m (default 0.001)")  # fmt: skip
    ev.add_argument("--short", action="store_true", help="bias faults of 1, 3, 10 mm only")
    ev.add_argument("--seed", type=int, default=0, help="first seed of the runs (default 0)")
    ev.set_defaults(func=_cmd_evaluate)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``fdcontrol`` with all its subcommands."""
    parser = argparse.ArgumentParser(prog="fdcontrol", description=fdcontrol.__doc__)
    parser.add_argument("--version", action="version", version=f"fdcontrol {fdcontrol.__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("version", help="print the installed version").set_defaults(func=_cmd_version)
    sub.add_parser("zoh-example", help="discretise an example oscillator").set_defaults(
        func=_cmd_zoh_example
    )
    rep = sub.add_parser("reproduce", help="reproduce the paper's Section IV example")
    rep.add_argument("--out", default="results", help="output folder (default: results/)")
    rep.add_argument("--seed", type=int, default=0, help="seed of the track input (default 0)")
    rep.add_argument("--duration", type=float, default=10.0, help="simulated seconds (>= 7)")
    rep.add_argument("--quick", action="store_true", help="γ of the literal reading only")
    rep.set_defaults(func=_cmd_reproduce)
    # Listed for --help only: main() hands everything after `replay` to the replay.
    sub.add_parser(
        "replay",
        add_help=False,
        help="replay a sensor CSV through a controller file (fdcontrol-replay's options: "
        "fdcontrol replay --help)",
    )
    _add_study(sub)
    _add_evaluate(sub)
    return parser


def configure_logging(stream=None) -> logging.Handler:
    """Show the library's INFO records (the progress of ``fdcontrol reproduce``) on
    ``stream`` (default stderr), one message per line; returns the handler added to the
    ``fdcontrol`` logger (a second call replaces it rather than doubling the lines)."""
    root = logging.getLogger("fdcontrol")
    for old in [h for h in root.handlers if getattr(h, "_fdcontrol_cli", False)]:
        root.removeHandler(old)
    handler = logging.StreamHandler(sys.stderr if stream is None else stream)
    handler.setFormatter(logging.Formatter("%(message)s"))
    handler._fdcontrol_cli = True  # type: ignore[attr-defined]
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    return handler


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``fdcontrol`` console script; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["replay"]:
        return _cmd_replay(argv[1:])
    args = build_parser().parse_args(argv)
    configure_logging()
    try:
        return int(args.func(args))
    except fdcontrol.errors.FdcontrolError as exc:
        print(f"error: {_one_line(str(exc))}", file=sys.stderr)
    except ImportError as exc:
        top = (exc.name or "").split(".")[0]
        hint = f": pip install {top}" if top else ""
        print(f"error: cannot import {top or 'a module'} ({_one_line(str(exc))}){hint}",
              file=sys.stderr)  # fmt: skip
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        print(f"error: {_one_line(exc.strerror or str(exc))}{where}", file=sys.stderr)
    return 2


#: Thread-count variables of the BLAS and OpenMP runtimes that numpy and scipy may load, by
#: the threadpoolctl API each one sets; the ``fdcontrol`` command limits an API to one thread
#: when the user has set none of its variables (see :func:`console_main`).
BLAS_THREAD_VARIABLES = {
    "blas": ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"),
    "openmp": ("OMP_NUM_THREADS",),
}


def console_main() -> int:
    """The ``fdcontrol`` console script: :func:`main` with single-threaded BLAS.

    fdcontrol's matrices are small (tens of states): a multi-threaded BLAS gains nothing on
    them, and on a loaded machine its waiting threads made small SVDs and eigenproblems
    tens to hundreds of times slower. The console script has imported numpy and scipy (with
    this package) before this function runs, so their thread pools are limited at run time
    with ``threadpoolctl`` for the duration of the command: the BLAS pools unless
    ``OPENBLAS_NUM_THREADS`` or ``MKL_NUM_THREADS`` is set, the OpenMP pools unless
    ``OMP_NUM_THREADS`` is set (a value the user set is kept). ``fdcontrol replay`` (Rust,
    no BLAS) runs as it is.
    """
    argv = sys.argv[1:]
    apis = [api for api, names in BLAS_THREAD_VARIABLES.items()
            if not any(name in os.environ for name in names)]  # fmt: skip
    if not apis or argv[:1] == ["replay"]:
        return main(argv)
    from threadpoolctl import threadpool_limits

    with contextlib.ExitStack() as limits:
        for api in apis:
            limits.enter_context(threadpool_limits(limits=1, user_api=api))
        return main(argv)


def _one_line(message: str) -> str:
    """``message`` on one line (its lines joined with "; ")."""
    return "; ".join(line.strip() for line in message.splitlines() if line.strip())


if __name__ == "__main__":
    sys.exit(main())
