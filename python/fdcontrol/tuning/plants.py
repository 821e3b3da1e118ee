"""What the tuner takes as plants, as problems with named signals, in the design's time domain.

A plant is a :class:`~fdcontrol.systems.plant.Plant` (1)-(3) (its problem T_inf (9), signal
groups ``d``, ``f`` / ``z``, ``e``), a :class:`~fdcontrol.weighted.plant.WeightedPlant` (the
augmented problem, groups ``d``, ``v`` (sensor noise), ``f`` / ``z``, ``u``, ``e``: the
weights inside) or a :class:`~fdcontrol.synthesis.problem.Problem` itself. A continuous one is
discretised by the zero-order hold for a discrete design; a discrete one must be at ``dt``.
A :class:`Family` gives the plants at points of a measured parameter: ``build(θ)`` returns
one plant or several (e.g. every speed at one load), all designed for with the controller at
``θ``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fdcontrol.errors import InputError, ParameterError
from fdcontrol.synthesis.problem import Problem
from fdcontrol.tuning.evaluate import SignalNames
from fdcontrol.weighted.plant import WeightedPlant


@dataclass(frozen=True)
class Family:
    """Plants along a measured scheduling parameter (module docstring): ``design`` are the
    points the controller is tuned at, ``check`` the points it is certified at besides them
    (a dense grid between); ``name`` and ``signal`` name the parameter and the measured signal
    it is read from (a column of a recorded stream), ``unit`` its unit; ``breakpoints`` the
    schedule's (default ``design``)."""

    build: Callable[[float], object]
    design: tuple[float, ...]
    check: tuple[float, ...] = ()
    name: str = "theta"
    signal: str = "theta"
    unit: str = ""
    breakpoints: tuple[float, ...] | None = None


@dataclass(frozen=True)
class DesignPlant:
    """One plant of the design: its problem in the design's time domain, its signal names,
    the parameter ``θ`` (``None`` without a family), and the plant as given."""

    problem: Problem
    names: SignalNames
    theta: float | None
    source: object


def design_plants(plants, dt: float | None) -> tuple[list[DesignPlant], Family | None]:
    """The plants of :func:`fdcontrol.tune`'s ``plants`` argument (module docstring).

    Raises
    ------
    InputError
        No plant, a plant of an unknown type, a discrete plant off ``dt``, or plants of
        different structure.
    """
    family = plants if isinstance(plants, Family) else None
    out: list[DesignPlant] = []
    if family is not None:
        if not family.design:
            raise InputError("`Family.design`: give at least one design point")
        for theta in family.design:
            out += at_point(family, float(theta), dt, len(out))
    else:
        raw = [plants] if _is_plant(plants) else list(plants)
        if not raw:
            raise InputError("`plants`: give at least one plant")
        out = [as_design_plant(p, dt, None, i) for i, p in enumerate(raw)]
    shapes = {(d.problem.dims, d.problem.nu) for d in out}
    if len(shapes) != 1:
        raise InputError(f"the plants must share their structure; got sizes {sorted(shapes)}")
    return out, family


def at_point(family: Family, theta: float, dt: float | None, first: int) -> list[DesignPlant]:
    """The family's plants at ``θ`` (one or several)."""
    built = family.build(theta)
    many = built if isinstance(built, list | tuple) else [built]
    return [as_design_plant(p, dt, theta, first + i) for i, p in enumerate(many)]


def _is_plant(value) -> bool:
    return isinstance(value, Problem | WeightedPlant) or hasattr(value, "Bf")


def as_design_plant(plant, dt: float | None, theta: float | None, index: int) -> DesignPlant:
    """One plant as a :class:`DesignPlant` (module docstring)."""
    problem: Problem
    if isinstance(plant, WeightedPlant):
        problem, names = plant.augmented, SignalNames.of_weighted(plant)
    elif isinstance(plant, Problem):
        problem, names = plant, SignalNames.of_problem(plant)
    elif hasattr(plant, "Bf") and hasattr(plant, "A"):
        problem, names = Problem.from_plant(plant), SignalNames.of(plant)
    else:
        raise InputError(
            f"plant {index} must be a Plant, a WeightedPlant or a Problem, got "
            f"{type(plant).__name__}"
        )
    return DesignPlant(_in_time_domain(problem, dt, index), names, theta, plant)


def _in_time_domain(problem: Problem, dt: float | None, index: int) -> Problem:
    if dt is None:
        if problem.form != "continuous":
            raise InputError(f"plant {index} is discrete (dt = {problem.dt} s): pass dt=")
        return problem
    if not (
        isinstance(dt, int | float) and not isinstance(dt, bool) and np.isfinite(dt) and dt > 0
    ):
        raise ParameterError(f"`dt` = {dt!r} is invalid: need a finite number > 0 (s)")
    if problem.form == "continuous":
        return problem.discretize(float(dt))
    if problem.form != "discrete" or abs(problem.sample_time() - dt) > 1e-12 * dt:
        raise InputError(
            f"plant {index} is {problem.form} at dt = {problem.dt} s, not at the design's {dt} s"
        )
    return problem
