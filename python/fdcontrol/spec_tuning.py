"""The controllers of a spec's operating points (``docs/design-spec.md``): the weighted
designs, ``[tune]``'s tuning of each breakpoint in worker processes, and the schedule.

:func:`weighted_point` is one operating point's weighted H∞ design
(:func:`~fdcontrol.weighted.design.synthesize_weighted`; scheduled, in the plant's state
coordinates with the free gains of an observer of the commands, :func:`observer_free_gains`).
With ``[tune]`` each breakpoint's weighted design is tuned by :func:`fdcontrol.tune`
(:func:`tuned_point`), every breakpoint in a fresh ``python -m fdcontrol.tune_worker``
process (:func:`tuned_points`). :func:`design_with_tuning` schedules the breakpoints'
controllers (:class:`~fdcontrol.tuning.schedule.ScheduledController`) and returns what the
tuning did (:class:`PointTuning`, tabulated by :func:`tuning_table`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from fdcontrol._cpus import usable_cpus
from fdcontrol.spec_file import (
    Spec,
    SpecError,
    TuneOptions,
    build_plant,
    goals_of,
    weighted_plant_of,
)
from fdcontrol.synthesis.delivery import with_free_gains
from fdcontrol.tuning.schedule import ScheduledController
from fdcontrol.weighted.design import synthesize_weighted


def _scheduled_point(spec: Spec, theta: float):
    """The weighted design of a breakpoint in the plant's coordinates with an observer's
    free gains (:func:`observer_free_gains`), and the augmented plant (at ``dt``) its state
    lives in."""
    weighted = weighted_plant_of(spec, theta)
    k = synthesize_weighted(weighted, dt=spec.dt, coordinates="plant").controller
    augmented = weighted.augmented
    model = augmented if spec.dt is None else augmented.discretize(spec.dt)
    return observer_free_gains(k, model), model


def weighted_point(spec: Spec, theta: float | None):
    """The weighted design of one operating point (module docstring); in the plant's
    coordinates (a scheduled spec) with the free gains of an observer of the commands
    (:func:`observer_free_gains`)."""
    if spec.operating is None or theta is None:
        weighted = weighted_plant_of(spec, theta)
        return synthesize_weighted(weighted, dt=spec.dt, coordinates="balanced").controller
    return _scheduled_point(spec, theta)[0]


def observer_free_gains(k, augmented):
    """``k`` (a controller in the coordinates of the augmented plant ``augmented``, in its
    time domain) with the free gains of Lemma 3.2 that make it an observer of the commands:
    ``B̂u = B_u − L D``, ``D̂ru = −R D`` (``B_u``, ``D`` the augmented plant's input matrix
    and feedthrough of ``u``; ``L = (B̄y − B_u D̂)(I − D D̂)⁻¹`` and ``R = D̄ry (I − D D̂)⁻¹``
    the observer and residual gains the map ``y → [u; r]`` implies). The closed loop is
    unchanged; run open loop, the recorded commands then drive the state as the plant's.
    The fault-free residual is then independent of which controller produced the commands
    exactly when the map is an observer's (``Â = A − L C``, ``Ĉr = −R C``); a weighted H∞
    design is one up to its worst-case estimate, a tuned design only approximately (the
    railway's, measured: docs/replay.md)."""
    from fdcontrol.runtime.controller import io_controller

    nu = k.nu
    b_u, d = augmented.B2[:, :nu], augmented.D22[:, :nu]
    a_bar, b_bar, c_bar, d_bar = k.io_matrices()
    d_hat, d_ry = d_bar[:nu], d_bar[nu:]
    inverse = np.linalg.inv(np.eye(d.shape[0]) - d @ d_hat)
    observer = (b_bar - b_u @ d_hat) @ inverse
    mapping = io_controller(
        a=a_bar, b_y=b_bar, c=c_bar[:nu], d=d_hat, c_r=c_bar[nu:], d_ry=d_ry, dt=k.dt
    )
    return with_free_gains(mapping, b_u - observer @ d, -(d_ry @ inverse) @ d)


@dataclass(frozen=True)
class PointTuning:
    """What ``[tune]`` did at the breakpoint ``theta``: per goal ``(label, worst value over
    the three plants at the start, after tuning, bound)``, the SCP iterations, why they
    stopped and the seconds."""

    theta: float
    spread: float
    rows: list[tuple[str, float, float, float | None]]
    iterations: int
    stop_reason: str
    seconds: float


def tuned_point(spec: Spec, theta: float) -> tuple[Any, PointTuning]:
    """The controller of the breakpoint ``theta``: its weighted design tuned by
    :func:`fdcontrol.tune` against the spec's goals on the plants at ``θ − spread``, ``θ``,
    ``θ + spread`` (:class:`TuneOptions`), and what the tuning did."""
    from fdcontrol.tuning.tuner import tune

    options = spec.tune
    if options is None:
        raise SpecError(f"{spec.name}: the spec has no [tune]")
    start, model = _scheduled_point(spec, theta)
    offsets = (-options.spread, 0.0, options.spread) if options.spread > 0 else (0.0,)
    plants = [build_plant(spec, theta + o) for o in offsets]
    result = tune(
        plants,
        goals_of(spec),
        dt=spec.dt,
        start=start,
        max_iterations=options.iterations,
        require_certified=False,
    )

    def worst(reports, label: str) -> float:
        return max(r.value for r in reports if r.goal == label)

    # the bound as the certificate states it (a pole goal's own field may be 0 for "inside")
    bounds = {r.goal: r.bound for r in result.reports}
    rows = [
        (
            g.label,
            worst(result.start_reports, g.label),
            worst(result.reports, g.label),
            bounds[g.label],
        )
        for g in result.goals
    ]
    record = PointTuning(
        theta,
        options.spread,
        rows,
        len(result.history),
        result.stop_reason,
        result.seconds,
    )
    # the tuner delivers the map y -> [u; r] (free gains zero); the observer's free gains
    # leave that map and every closed loop unchanged and make the controller, run open
    # loop, an observer of the recorded commands
    return observer_free_gains(result.controller, model), record


def tuned_matrices(spec: Spec, theta: float):
    """:func:`tuned_point` for a worker process (:mod:`fdcontrol.tune_worker`): the
    controller as its eight matrices (a runtime controller does not pickle)."""
    controller, record = tuned_point(spec, theta)
    return controller.matrices(), record


#: Lines of a failed worker's standard error that its :class:`SpecError` quotes: the last
#: traceback (at most :data:`TRACEBACK_LINES`, its end), or without one the last
#: :data:`STDERR_LINES`.
STDERR_LINES = 20
TRACEBACK_LINES = 200
#: Seconds a worker past its timeout is given to write its stack (:mod:`faulthandler`)
#: before it is killed.
STACK_SECONDS = 1.0


def _tuned_in_worker(spec: Spec, theta: float):
    """:func:`tuned_matrices` in a fresh ``python -m fdcontrol.tune_worker`` process (no
    ``fork`` of this one, no re-import of the caller's ``__main__``), killed after the
    ``[tune]`` ``timeout`` (:class:`~fdcontrol.spec_file.TuneOptions`)."""
    import pickle
    import subprocess

    timeout = TuneOptions.timeout if spec.tune is None else spec.tune.timeout
    with _start_worker() as worker:
        try:
            out, err = worker.communicate(pickle.dumps((spec, theta)), timeout=timeout)
        except subprocess.TimeoutExpired:
            stack = _tail(_stop(worker))
            raise SpecError(
                f"{spec.name}: tuning the breakpoint {theta:g} took longer than the [tune] "
                f"`timeout` of {timeout:g} s; its worker process was killed. The end of its "
                f"standard error (its stack at the timeout):\n{stack}"
            ) from None
    if worker.returncode != 0:
        raise SpecError(
            f"{spec.name}: tuning the breakpoint {theta:g} failed in its worker process "
            f"(exit status {worker.returncode}). The end of its standard error:\n{_tail(err)}"
        )
    try:
        return pickle.loads(out)
    except Exception as exc:
        raise SpecError(
            f"{spec.name}: the worker tuning the breakpoint {theta:g} returned no result "
            f"({type(exc).__name__}: {exc})"
        ) from None


def _start_worker():
    """A fresh ``python -m fdcontrol.tune_worker`` (:class:`subprocess.Popen`, its standard
    streams piped)."""
    import os
    import subprocess

    # the caller's import path (a spec's builder may live beside its script); the rest of
    # the environment (BLAS thread settings among it) is this process's
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    pipe = subprocess.PIPE
    command = [sys.executable, "-m", "fdcontrol.tune_worker"]
    return subprocess.Popen(command, stdin=pipe, stdout=pipe, stderr=pipe, env=env)


def _stop(worker) -> bytes:
    """Kill ``worker`` (a :class:`subprocess.Popen` past its timeout, its output being
    collected), first asking for its stack (``SIGUSR1``, :mod:`fdcontrol.tune_worker`'s
    :mod:`faulthandler`, where the system has the signal): all it wrote on stderr."""
    import signal
    import subprocess

    if hasattr(signal, "SIGUSR1"):
        worker.send_signal(signal.SIGUSR1)
        try:
            return worker.communicate(timeout=STACK_SECONDS)[1]  # it ended meanwhile
        except subprocess.TimeoutExpired:
            pass
    worker.kill()
    try:
        return worker.communicate(timeout=STACK_SECONDS)[1]
    except subprocess.TimeoutExpired as exc:  # a process it started holds the pipes
        return exc.stderr or b""


def _tail(stderr: bytes) -> str:
    """The end of a worker's standard error: from its last traceback's first line (at most
    :data:`TRACEBACK_LINES` lines), else its last :data:`STDERR_LINES` lines."""
    lines = stderr.decode(errors="replace").rstrip().splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith("Traceback (most recent")]
    start = max(starts[-1], len(lines) - TRACEBACK_LINES) if starts else -STDERR_LINES
    return "\n".join(lines[start:]) or "(nothing)"


def tuned_points(spec: Spec, points: tuple[float, ...], workers: int | None = None):
    """:func:`tuned_point` at every breakpoint, each in a worker process
    (:func:`_tuned_in_worker`, killed after the ``[tune]`` ``timeout``), ``workers`` at a
    time (default one per usable CPU, :func:`~fdcontrol._cpus.usable_cpus`, at most one per
    point); ``workers=0``: in this process, one after the other and without a timeout:
    ``(controllers, records)``. A failing breakpoint raises :class:`SpecError` and cancels
    the breakpoints not started yet."""
    import concurrent.futures

    from fdcontrol.runtime.controller import controller

    workers = min(len(points), usable_cpus()) if workers is None else workers
    if workers <= 0:
        done = [tuned_point(spec, p) for p in points]
        return [c for c, _ in done], [r for _, r in done]
    with concurrent.futures.ThreadPoolExecutor(workers) as pool:
        futures = [pool.submit(_tuned_in_worker, spec, p) for p in points]
        try:
            results = [f.result() for f in futures]
        except BaseException:
            for f in futures:
                f.cancel()
            raise
    return [controller(m, spec.dt) for m, _ in results], [r for _, r in results]


def design_point(spec: Spec, theta: float | None):
    """The controller of one operating point: the weighted design, tuned when the spec has
    ``[tune]`` (:func:`tuned_point`)."""
    if spec.tune is None or theta is None:
        return weighted_point(spec, theta)
    return tuned_point(spec, theta)[0]


def design_with_tuning(spec: Spec) -> tuple[Any, list[PointTuning]]:
    """The controller of ``spec`` (one design, or a schedule of one design per breakpoint)
    and what ``[tune]`` did at each breakpoint (empty without ``[tune]``)."""
    if spec.operating is None:
        return design_point(spec, None), []
    points = tuple(float(p) for p in spec.operating["breakpoints"])
    records: list[PointTuning] = []
    if spec.tune is None:
        controllers = [design_point(spec, p) for p in points]
    else:
        controllers, records = tuned_points(spec, points)
    schedule = ScheduledController(
        breakpoints=points,
        controllers=tuple(controllers),
        parameter=str(spec.operating["parameter"]),
        signal=str(spec.operating.get("signal", spec.operating["parameter"])),
        unit=str(spec.operating.get("unit", "")),
    )
    return schedule, records


def tuning_table(parameter: str, rows) -> list[str]:
    """A Markdown table of tuning records: rows ``(θ, goal, value before, after, bound,
    iterations)``, ``bound`` ``None`` for an objective."""
    lines = [
        f"| {parameter} | goal | weighted design | tuned | bound | iterations |",
        "|---|---|---|---|---|---|",
    ]
    for theta, goal, before, after, bound, iterations in rows:
        b = "objective" if bound is None else f"{bound:.5g}"
        label = goal.replace("|", "\\|")  # a goal label may hold |z|
        lines.append(f"| {theta:g} | {label} | {before:.5g} | {after:.5g} | {b} | {iterations} |")
    return lines
