"""A design spec file (``docs/design-spec.md``) read and checked, and what it names built.

:func:`load_spec` reads the TOML spec into a :class:`Spec` (every key checked, a bad one
named in a :class:`SpecError`); :func:`build_plant` builds its plant at an operating point
(a builder function ``"module:function"`` returning a :class:`~fdcontrol.systems.plant.Plant`,
or an ``.npz`` / ``.mat`` file of its matrices), :func:`goals_of` its goals
(:mod:`fdcontrol.goals`) and :func:`weighted_plant_of` its weighted plant
(:func:`~fdcontrol.weighted.plant.weighted_plant`). The designs are
:mod:`fdcontrol.spec_tuning`'s, the command :mod:`fdcontrol.design_spec`'s.

A weight or a goal's weight is a number, a list of numbers (one per channel) or a
``"module:function"`` called without arguments. The spec's builders and weights are Python
code the user names: the spec is trusted like a script.
"""

from __future__ import annotations

import importlib
import itertools
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fdcontrol.errors import ParameterError
from fdcontrol.systems.plant import Plant
from fdcontrol.tuning import ControllerPoles, Gain, Poles, Variance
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
    most, ``timeout`` seconds at most for a breakpoint's worker process
    (:func:`fdcontrol.spec_tuning.tuned_points` kills it then)."""

    spread: float
    iterations: int = 30
    timeout: float = 3600.0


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
    unknown = set(table) - {"spread", "iterations", "timeout"}
    if unknown:
        raise SpecError(f"{where}: [tune] has unknown keys {sorted(unknown)}")
    if operating is None:
        raise SpecError(f"{where}: [tune] needs [operating] (the spread is of its parameter)")
    if not goals:
        raise SpecError(f"{where}: [tune] needs [[goals]] to tune against")
    if "spread" not in table:
        raise SpecError(f"{where}: [tune] is missing `spread`")
    spread, iterations = table["spread"], table.get("iterations", 30)
    timeout = table.get("timeout", TuneOptions.timeout)
    if not (_is_number(spread) and math.isfinite(spread) and spread >= 0):
        raise SpecError(f"{where}: [tune] `spread` must be a number >= 0, got {spread!r}")
    if not (isinstance(iterations, int) and not isinstance(iterations, bool) and iterations >= 1):
        raise SpecError(f"{where}: [tune] `iterations` must be an integer >= 1, got {iterations!r}")
    if not (_is_number(timeout) and math.isfinite(timeout) and timeout > 0):
        raise SpecError(
            f"{where}: [tune] `timeout` must be a number of seconds > 0, got {timeout!r}"
        )
    return TuneOptions(float(spread), iterations, float(timeout))


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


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


def weighted_plant_of(spec: Spec, theta: float | None):
    """The weighted plant of the operating point ``theta`` (``None``: not scheduled)."""
    weights = {k: _weight(v, f"[weights].{k}") for k, v in spec.weights.items()}
    return weighted_plant(build_plant(spec, theta), **weights)
