"""A design from a spec file: ``fdcontrol design SPEC.toml --out DIR`` (``docs/design-spec.md``).

The spec (TOML) names the plant (a builder function ``"module:function"`` returning a
:class:`~fdcontrol.systems.plant.Plant`, or an ``.npz`` / ``.mat`` file of its matrices),
the operating points (one plant, or breakpoints of a measured parameter the builder takes
as a keyword: a scheduled design), the sample rate, the weights of the weighted H∞ design
(:func:`~fdcontrol.weighted.plant.weighted_plant`) and the goals
(:mod:`fdcontrol.goals`) every operating point must meet. :func:`run_spec` designs one
controller per point (:func:`~fdcontrol.weighted.design.synthesize_weighted`, in the plant's
state coordinates when scheduled), certifies every goal on every point and on the check
points between them (:class:`~fdcontrol.tuning.evaluate.GoalOnPlant`, the tuner's
independent certificate), and writes ``controller.json``, ``design.json``, ``REPORT.md``
and ``poles.png`` (matplotlib, when installed).

A weight or a goal's weight is a number, a list of numbers (one per channel) or a
``"module:function"`` called without arguments. The spec's builders and weights are Python
code the user names: the spec is trusted like a script.
"""

from __future__ import annotations

import importlib
import itertools
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fdcontrol.controller_file import save_controller
from fdcontrol.errors import ParameterError
from fdcontrol.synthesis.delivery import signals, with_free_gains
from fdcontrol.synthesis.problem import Problem
from fdcontrol.systems.plant import Plant
from fdcontrol.tuning import ControllerPoles, Gain, Poles, Variance
from fdcontrol.tuning.evaluate import GoalOnPlant, SignalNames
from fdcontrol.tuning.loops import ControllerMatrices, close
from fdcontrol.tuning.schedule import ScheduledController
from fdcontrol.weighted.design import synthesize_weighted
from fdcontrol.weighted.plant import weighted_plant

#: Plant matrices read from an ``.npz`` / ``.mat`` file (missing ones are zero).
MATRICES = ("A", "B", "Bd", "Bf", "C", "D", "Dd", "Df", "Cz", "Dz", "Dzd")
#: Goal kinds of the spec and their classes.
GOALS = {"gain": Gain, "variance": Variance, "poles": Poles, "controller_poles": ControllerPoles}


class SpecError(ParameterError):
    """A spec file that cannot be read or used; the message names the key."""


@dataclass(frozen=True)
class Spec:
    """A parsed spec (module docstring); ``folder`` is where relative paths start."""

    name: str
    plant: dict[str, Any]
    operating: dict[str, Any] | None
    dt: float | None
    weights: dict[str, Any]
    goals: list[dict[str, Any]]
    folder: Path
    tune: TuneOptions | None = None


@dataclass(frozen=True)
class TuneOptions:
    """``[tune]``: after its weighted design, each breakpoint is tuned by
    :func:`fdcontrol.tune` against the spec's goals on the plants at ``θ − spread``, ``θ`` and
    ``θ + spread`` (the parameter's measurement accuracy, in its unit: the runtime may run the
    breakpoint's controller on any plant in that band), ``iterations`` SCP iterations at
    most."""

    spread: float
    iterations: int = 30


def _section(doc: dict, key: str, where: str, required: bool = True) -> dict | None:
    value = doc.get(key)
    if value is None:
        if required:
            raise SpecError(f"{where}: missing [{key}]")
        return None
    if not isinstance(value, dict):
        raise SpecError(f"{where}: [{key}] must be a table, got {type(value).__name__}")
    return value


def load_spec(path: str | Path) -> Spec:
    """Read and check the spec at ``path``.

    Raises
    ------
    SpecError
        The file is not TOML, or a key is missing or of the wrong kind (named).
    """
    path = Path(path)
    toml = importlib.import_module("tomllib" if sys.version_info >= (3, 11) else "tomli")
    try:
        doc = toml.loads(path.read_text(encoding="utf-8"))
    except toml.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not a TOML file ({exc})") from None
    where = str(path)
    plant = _section(doc, "plant", where) or {}
    if ("builder" in plant) == ("file" in plant):
        raise SpecError(f"{where}: [plant] needs exactly one of `builder`, `file`")
    operating = _section(doc, "operating", where, required=False)
    if operating is not None:
        for key in ("parameter", "breakpoints"):
            if key not in operating:
                raise SpecError(f"{where}: [operating] needs `{key}`")
        points = operating["breakpoints"]
        if not (
            isinstance(points, list)
            and points
            and all(isinstance(p, int | float) for p in points)
            and all(b > a for a, b in itertools.pairwise(points))
        ):
            raise SpecError(f"{where}: [operating] `breakpoints` must be increasing numbers")
        if "builder" not in plant:
            raise SpecError(f"{where}: [operating] needs a [plant] `builder` (the parameter)")
    design = _section(doc, "design", where, required=False) or {}
    dt = design.get("dt")
    if dt is not None and not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise SpecError(f"{where}: [design] `dt` must be a positive number of seconds")
    weights = _section(doc, "weights", where, required=False) or {}
    unknown = set(weights) - {"z", "u", "e", "d", "f", "noise"}
    if unknown:
        raise SpecError(f"{where}: [weights] has unknown keys {sorted(unknown)}")
    goals = doc.get("goals", [])
    if not isinstance(goals, list) or not all(isinstance(g, dict) for g in goals):
        raise SpecError(f"{where}: `goals` must be an array of tables ([[goals]])")
    for i, goal in enumerate(goals):
        if goal.get("kind") not in GOALS:
            raise SpecError(f"{where}: goals[{i}] `kind` must be one of {sorted(GOALS)}")
    return Spec(
        name=str(doc.get("name", path.stem)),
        plant=plant,
        operating=operating,
        dt=None if dt is None else float(dt),
        weights=weights,
        goals=goals,
        folder=path.resolve().parent,
        tune=_tune_options(_section(doc, "tune", where, required=False), operating, goals, where),
    )


def _tune_options(table: dict | None, operating, goals: list, where: str) -> TuneOptions | None:
    """The checked ``[tune]`` table (:class:`TuneOptions`), or ``None`` without one."""
    if table is None:
        return None
    unknown = set(table) - {"spread", "iterations"}
    if unknown:
        raise SpecError(f"{where}: [tune] has unknown keys {sorted(unknown)}")
    if operating is None:
        raise SpecError(f"{where}: [tune] needs [operating] (the spread is of its parameter)")
    if not goals:
        raise SpecError(f"{where}: [tune] needs [[goals]] to tune against")
    if "spread" not in table:
        raise SpecError(f"{where}: [tune] is missing `spread`")
    spread, iterations = table["spread"], table.get("iterations", 30)
    number = isinstance(spread, int | float) and not isinstance(spread, bool)
    if not (number and math.isfinite(spread) and spread >= 0):
        raise SpecError(f"{where}: [tune] `spread` must be a number >= 0, got {spread!r}")
    if not (isinstance(iterations, int) and not isinstance(iterations, bool) and iterations >= 1):
        raise SpecError(f"{where}: [tune] `iterations` must be an integer >= 1, got {iterations!r}")
    return TuneOptions(float(spread), iterations)


def resolve(reference: str, where: str) -> Callable[..., Any]:
    """The function named ``"module:function"``."""
    module, _, name = reference.partition(":")
    if not module or not name:
        raise SpecError(f"{where}: {reference!r} is not of the form 'module:function'")
    try:
        function = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise SpecError(f"{where}: cannot load {reference!r} ({exc})") from None
    if not callable(function):
        raise SpecError(f"{where}: {reference!r} is not callable")
    return function


def _weight(value: Any, where: str) -> Any:
    """A weight of the spec: a number, a list (numbers or references), or a reference."""
    if isinstance(value, str):
        return resolve(value, where)()
    if isinstance(value, list):
        return [_weight(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, int | float):
        return float(value)
    raise SpecError(f"{where}: a weight is a number, a list or 'module:function'")


def _plant_file(path: Path, where: str) -> Plant:
    if not path.is_file():
        raise SpecError(f"{where}: no file {path}")
    if path.suffix == ".npz":
        with np.load(path) as data:
            found = {k: np.asarray(data[k], dtype=float) for k in MATRICES if k in data}
    elif path.suffix == ".mat":
        import scipy.io

        data = scipy.io.loadmat(path)
        found = {k: np.asarray(data[k], dtype=float) for k in MATRICES if k in data}
    else:
        raise SpecError(f"{where}: {path.name}: a plant file is .npz or .mat")
    missing = [k for k in ("A", "B", "C") if k not in found]
    if missing:
        raise SpecError(f"{where}: {path.name} lacks {missing}")
    n, nu, ny = found["A"].shape[0], found["B"].shape[1], found["C"].shape[0]
    nd = found.get("Bd", np.zeros((n, 0))).shape[1]
    nf = found.get("Bf", np.zeros((n, 0))).shape[1]
    nz = found.get("Cz", np.zeros((0, n))).shape[0]
    shapes = {
        "Bd": (n, nd),
        "Bf": (n, nf),
        "D": (ny, nu),
        "Dd": (ny, nd),
        "Df": (ny, nf),
        "Cz": (nz, n),
        "Dz": (nz, nu),
        "Dzd": (nz, nd),
    }
    m = {k: found.get(k, np.zeros(shape)) for k, shape in shapes.items()}
    return Plant(
        A=found["A"],
        B=found["B"],
        Bd=m["Bd"],
        Bf=m["Bf"],
        C=found["C"],
        D=m["D"],
        Dd=m["Dd"],
        Df=m["Df"],
        Cz=m["Cz"],
        Dz=m["Dz"],
        Dzd=m["Dzd"],
        name=path.stem,
    )


def build_plant(spec: Spec, theta: float | None) -> Plant:
    """The plant of ``spec`` at the parameter value ``theta`` (``None``: not scheduled)."""
    where = f"{spec.name}: [plant]"
    if "file" in spec.plant:
        return _plant_file(spec.folder / str(spec.plant["file"]), where)
    builder = resolve(str(spec.plant["builder"]), where)
    arguments = dict(spec.plant.get("arguments", {}))
    if theta is not None and spec.operating is not None:
        arguments[str(spec.operating["parameter"])] = theta
    plant = builder(**arguments)
    if not isinstance(plant, Plant):
        raise SpecError(f"{where}: the builder returned {type(plant).__name__}, not a Plant")
    return plant


def goals_of(spec: Spec) -> list:
    """The goal objects of the spec's ``[[goals]]``."""
    goals = []
    for i, table in enumerate(spec.goals):
        options = {k: v for k, v in table.items() if k != "kind"}
        if "weight" in options:
            options["weight"] = _weight(options["weight"], f"goals[{i}].weight")
        try:
            goals.append(GOALS[table["kind"]](**options))
        except TypeError as exc:
            raise SpecError(f"{spec.name}: goals[{i}]: {exc}") from None
    return goals


def _weighted(spec: Spec, theta: float | None):
    """The weighted plant of one operating point."""
    weights = {k: _weight(v, f"[weights].{k}") for k, v in spec.weights.items()}
    return weighted_plant(build_plant(spec, theta), **weights)


def _scheduled_point(spec: Spec, theta: float):
    """The weighted design of a breakpoint in the plant's coordinates with an observer's
    free gains (:func:`observer_free_gains`), and the augmented plant (at ``dt``) its state
    lives in."""
    weighted = _weighted(spec, theta)
    k = synthesize_weighted(weighted, dt=spec.dt, coordinates="plant").controller
    augmented = weighted.augmented
    model = augmented if spec.dt is None else augmented.discretize(spec.dt)
    return observer_free_gains(k, model), model


def weighted_point(spec: Spec, theta: float | None):
    """The weighted design of one operating point (module docstring); in the plant's
    coordinates (a scheduled spec) with the free gains of an observer of the commands
    (:func:`observer_free_gains`)."""
    if spec.operating is None or theta is None:
        weighted = _weighted(spec, theta)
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


def _tuned_in_worker(spec: Spec, theta: float):
    """:func:`tuned_matrices` in a fresh ``python -m fdcontrol.tune_worker`` process (no
    ``fork`` of this one, no re-import of the caller's ``__main__``)."""
    import os
    import pickle
    import subprocess

    # the caller's import path (a spec's builder may live beside its script); the rest of
    # the environment (BLAS thread settings among it) is this process's
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    done = subprocess.run(
        [sys.executable, "-m", "fdcontrol.tune_worker"],
        input=pickle.dumps((spec, theta)),
        capture_output=True,
        env=env,
        check=False,
    )
    if done.returncode != 0:
        lines = done.stderr.decode(errors="replace").strip().splitlines() or ["no message"]
        raise SpecError(
            f"{spec.name}: tuning the breakpoint {theta:g} failed in its worker process "
            f"(exit status {done.returncode}): {lines[-1]}"
        )
    try:
        return pickle.loads(done.stdout)
    except Exception as exc:
        raise SpecError(
            f"{spec.name}: the worker tuning the breakpoint {theta:g} returned no result "
            f"({type(exc).__name__}: {exc})"
        ) from None


def tuned_points(spec: Spec, points: tuple[float, ...], workers: int | None = None):
    """:func:`tuned_point` at every breakpoint, ``workers`` at a time in worker processes
    (default one per core, at most one per point; 1: in this process):
    ``(controllers, records)``."""
    import concurrent.futures
    import os

    from fdcontrol.runtime.controller import controller

    workers = min(len(points), os.cpu_count() or 1) if workers is None else workers
    if workers <= 1:
        done = [tuned_point(spec, p) for p in points]
        return [c for c, _ in done], [r for _, r in done]
    with concurrent.futures.ThreadPoolExecutor(workers) as pool:
        results = list(pool.map(_tuned_in_worker, [spec] * len(points), points))
    return [controller(m, spec.dt) for m, _ in results], [r for _, r in results]


def design_point(spec: Spec, theta: float | None):
    """The controller of one operating point: the weighted design, tuned when the spec has
    ``[tune]`` (:func:`tuned_point`)."""
    if spec.tune is None or theta is None:
        return weighted_point(spec, theta)
    return tuned_point(spec, theta)[0]


@dataclass(frozen=True)
class PointCertificate:
    """Every goal at one operating point: ``(label, value, bound, holds)``; the loop's poles."""

    theta: float | None
    check: bool
    rows: list[tuple[str, float, float | None, bool]]
    poles: np.ndarray


def certify_point(spec: Spec, controller, theta: float | None, check: bool) -> PointCertificate:
    """The goals' certificates on the plant at ``theta`` (discretised at the spec's ``dt``)."""
    if isinstance(controller, ScheduledController):
        if theta is None:
            raise SpecError(f"{spec.name}: a scheduled controller is certified at a parameter")
        k = controller.at(theta)
    else:
        k = controller
    matrices = ControllerMatrices(*k.io_matrices())
    plant = build_plant(spec, theta)
    if spec.dt is not None:
        plant = plant.discretize(spec.dt)
    problem, names = Problem.from_plant(plant), SignalNames.of(plant)
    rows = []
    for goal in goals_of(spec):
        cert = GoalOnPlant(goal, problem, names, matrices.n).certify(matrices)
        rows.append((goal.label, float(cert.value), cert.bound, bool(cert.ok)))
    loop = close(GoalOnPlant(Poles(alpha=0.0), problem, names, matrices.n).map, matrices)
    return PointCertificate(theta, check, rows, np.linalg.eigvals(loop.A))


@dataclass(frozen=True)
class SpecResult:
    """The controller of a spec, its certificates and the files written."""

    controller: Any
    certificates: list[PointCertificate]
    seconds: float
    files: dict[str, Path]
    tuning: list[PointTuning] = field(default_factory=list)

    @property
    def all_hold(self) -> bool:
        return all(row[3] for c in self.certificates for row in c.rows)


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


def design_from_spec(spec: Spec):
    """The controller of ``spec`` (:func:`design_with_tuning` without the records)."""
    return design_with_tuning(spec)[0]


def check_points(spec: Spec) -> list[tuple[float | None, bool]]:
    """``(θ, is_check)``: the breakpoints, then the spec's ``check`` points (default: midway
    between breakpoints)."""
    if spec.operating is None:
        return [(None, False)]
    points = [float(p) for p in spec.operating["breakpoints"]]
    check = spec.operating.get("check", [(a + b) / 2 for a, b in itertools.pairwise(points)])
    out: list[tuple[float | None, bool]] = [(p, False) for p in points]
    return out + [(float(c), True) for c in check]


def run_spec(path: str | Path, out: str | Path) -> SpecResult:
    """Design, certify and write the outputs of the spec at ``path`` into ``out``."""
    spec = load_spec(path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    controller, tuning = design_with_tuning(spec)
    certificates = [certify_point(spec, controller, t, c) for t, c in check_points(spec)]
    seconds = time.perf_counter() - start
    plant = build_plant(spec, check_points(spec)[0][0])
    files = {"controller": out / "controller.json"}
    save_controller(
        files["controller"], controller, signals=signals(plant), provenance={"spec": str(path)}
    )
    result = SpecResult(controller, certificates, seconds, files, tuning)
    files["design"] = out / "design.json"
    files["design"].write_text(json.dumps(_as_json(spec, result), indent=2) + "\n")
    files["report"] = out / "REPORT.md"
    files["report"].write_text("\n".join(_markdown(spec, result)) + "\n")
    figure = _pole_figure(spec, result, out / "poles.png")
    if figure is not None:
        files["poles"] = figure
    return result


def _as_json(spec: Spec, result: SpecResult) -> dict:
    return {
        "name": spec.name,
        "dt": spec.dt,
        "seconds": result.seconds,
        "all_goals_hold": result.all_hold,
        "points": [
            {
                "theta": c.theta,
                "check": c.check,
                "goals": [
                    {"goal": g, "value": v if math.isfinite(v) else None, "bound": b, "holds": h}
                    for g, v, b, h in c.rows
                ],
            }
            for c in result.certificates
        ],
        "tuning": [
            {
                "theta": t.theta,
                "spread": t.spread,
                "iterations": t.iterations,
                "stop_reason": t.stop_reason,
                "seconds": t.seconds,
                "goals": [
                    {"goal": g, "start": a, "tuned": b, "bound": bound} for g, a, b, bound in t.rows
                ],
            }
            for t in result.tuning
        ],
    }


def _markdown(spec: Spec, result: SpecResult) -> list[str]:
    parameter = "—" if spec.operating is None else str(spec.operating["parameter"])
    lines = [
        f"# Design: {spec.name}",
        "",
        f"Sample time: {spec.dt if spec.dt is not None else 'continuous'}; "
        f"{len(result.certificates)} operating points; every goal "
        f"{'holds' if result.all_hold else 'does NOT hold'} at every point "
        f"({result.seconds:.1f} s). Certificates by independent norms on each plant "
        "(`fdcontrol.tuning.evaluate.GoalOnPlant`).",
        "",
        f"| {parameter} | point | goal | value | bound | holds |",
        "|---|---|---|---|---|---|",
    ]
    for c in result.certificates:
        theta = "—" if c.theta is None else f"{c.theta:g}"
        kind = "check" if c.check else "design"
        for goal, value, bound, holds in c.rows:
            b = "objective" if bound is None else f"{bound:.5g}"
            label = goal.replace("|", "\\|")  # a goal label may hold |z|
            verdict = "yes" if holds else "NO"
            lines.append(f"| {theta} | {kind} | {label} | {value:.5g} | {b} | {verdict} |")
    lines += _tuning_markdown(parameter, result.tuning)
    lines += ["", "Files: " + ", ".join(f"`{p.name}`" for p in result.files.values()), ""]
    return lines


def _tuning_markdown(parameter: str, tuning: list[PointTuning]) -> list[str]:
    """The ``[tune]`` records: each goal's worst value over θ and θ ± spread, before and
    after."""
    if not tuning:
        return []
    rows = [(t.theta, *row, t.iterations) for t in tuning for row in t.rows]
    return [
        "",
        f"Tuned (`fdcontrol.tune`, `[tune]`): each goal's worst value over the plants at the "
        f"breakpoint and ± {tuning[0].spread:g} of {parameter}, weighted design → tuned.",
        "",
        *tuning_table(parameter, rows),
    ]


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


def _pole_figure(spec: Spec, result: SpecResult, path: Path) -> Path | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, ax = plt.subplots(figsize=(5, 5))
    for c in result.certificates:
        label = "single point" if c.theta is None else f"θ = {c.theta:g}"
        ax.plot(c.poles.real, c.poles.imag, "x", ms=4, label=label)
    if spec.dt is not None:
        angle = np.linspace(0, 2 * np.pi, 400)
        ax.plot(np.cos(angle), np.sin(angle), "k--", lw=0.8)
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
    else:
        ax.axvline(0.0, color="k", ls="--", lw=0.8)
        ax.set_xlabel("Re s (1/s)")
        ax.set_ylabel("Im s (rad/s)")
    ax.set_title(f"closed-loop poles: {spec.name}")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
