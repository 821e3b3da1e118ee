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


def _cmd_design(args: argparse.Namespace) -> int:
    from fdcontrol.design_spec import run_spec

    result = run_spec(args.spec, args.out)
    for name, path in result.files.items():
        print(f"{name}: {path}")
    verdict = "every goal holds" if result.all_hold else "a goal does NOT hold (REPORT.md)"
    print(f"{len(result.certificates)} operating points, {verdict} ({result.seconds:.1f} s)")
    return 0 if result.all_hold else 1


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
    return _core.replay_main(["fdcontrol replay", *argv], closed)


#: What ``fdcontrol --help`` says of the package: plain text (the package docstring is
#: written for Sphinx, with roles and notes on the import layers).
DESCRIPTION = (
    "fdcontrol: observer-based H-infinity controllers that detect their own faults. Design in "
    "Python (fdcontrol.Plant, fdcontrol.synthesize: the controller and its fault-estimating "
    "residual, certified by an independent H-infinity norm); run in Rust: 'fdcontrol replay' "
    "steps a controller file over a sensor CSV. The railway application adds its commands "
    "(reproduce, study, evaluate) when installed."
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``fdcontrol`` with all its subcommands."""
    parser = argparse.ArgumentParser(prog="fdcontrol", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"fdcontrol {fdcontrol.__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("version", help="print the installed version").set_defaults(func=_cmd_version)
    sub.add_parser("zoh-example", help="discretise an example oscillator").set_defaults(
        func=_cmd_zoh_example
    )
    design = sub.add_parser(
        "design",
        help="design a controller from a spec file (docs/design-spec.md): controller.json, "
        "design.json, REPORT.md with every goal's certificate, poles.png",
    )
    design.add_argument("spec", help="the spec (TOML)")
    design.add_argument("--out", required=True, help="output folder (created)")
    design.set_defaults(func=_cmd_design)
    # Listed for --help only: main() hands everything after `replay` to the replay.
    sub.add_parser(
        "replay",
        add_help=False,
        help="replay a sensor CSV through a controller file (fdcontrol-replay's options: "
        "fdcontrol replay --help)",
    )
    for register in _command_plugins():
        register(sub)
    return parser


#: Entry-point group of the packages that add subcommands to ``fdcontrol`` (the railway
#: application adds ``reproduce``, ``evaluate`` and ``study``): each entry point is a function
#: ``register(subparsers)``.
COMMAND_GROUP = "fdcontrol.commands"


def _command_plugins() -> list:
    """The ``register`` functions of the installed :data:`COMMAND_GROUP` entry points."""
    from importlib.metadata import entry_points

    return [ep.load() for ep in sorted(entry_points(group=COMMAND_GROUP), key=lambda e: e.name)]


class _CliHandler(logging.StreamHandler):
    """The handler :func:`configure_logging` adds (which a second call replaces)."""


def configure_logging(stream=None) -> logging.Handler:
    """Show the INFO records of the library and of the command plugins (the progress of
    ``fdcontrol reproduce``) on ``stream`` (default stderr), one message per line; returns the
    handler added to the loggers of :data:`LOGGERS` (a second call replaces it rather than
    doubling the lines)."""
    handler = _CliHandler(sys.stderr if stream is None else stream)
    handler.setFormatter(logging.Formatter("%(message)s"))
    for name in LOGGERS:
        root = logging.getLogger(name)
        for old in [h for h in root.handlers if isinstance(h, _CliHandler)]:
            root.removeHandler(old)
        root.addHandler(handler)
        root.setLevel(logging.INFO)
    return handler


#: The loggers whose records the command shows: the library's and the railway application's.
LOGGERS = ("fdcontrol", "fdcontrol_railway")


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
        print(
            f"error: cannot import {top or 'a module'} ({_one_line(str(exc))}){hint}",
            file=sys.stderr,
        )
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
    apis = [
        api
        for api, names in BLAS_THREAD_VARIABLES.items()
        if not any(name in os.environ for name in names)
    ]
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
