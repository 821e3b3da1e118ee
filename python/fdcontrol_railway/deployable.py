"""The controller that ships: designed for the ECU at 1 kHz over load and speed.

The design is the spec ``specs/railway.toml`` (:data:`RAILWAY_SPEC`, run by
:func:`fdcontrol.design_spec.run_spec`, i.e. ``fdcontrol design``): one discrete weighted H∞
design per breakpoint of the measured load on :func:`~fdcontrol_railway.ecu.ecu_plant` (the
plant with actuator lag and sensor noise), the controllers in the plant's own state
coordinates so that their matrices interpolate, each then tuned by :func:`fdcontrol.tune`
against the spec's goals on the plants at its load and ±
:data:`~fdcontrol_railway.ecu.LOAD_ACCURACY` (the spec's ``[tune]``: the ECU runs a
breakpoint's controller on any true load within the air-spring estimate's accuracy, and the
weighted design's residual is accurate only on its own load), scheduled piecewise-linearly
on the load the ECU reads from the air-spring pressure
(:class:`~fdcontrol.tuning.schedule.ScheduledController`). The weights (in the spec): the
comfort weight on the three body accelerations, ``1/F_REF`` on the actuator forces, 100/m
on the strokes, ``3/F_REF`` on the force commands, :func:`~fdcontrol_railway.weighting.
error_weight` on the residual error.

The breakpoints cover the operating range 0-40 % with the check's margin (-10 % ... +50 %)
inside and none at a check point of :mod:`fdcontrol_railway.ecu_check`: the residual error
grows by about 6 mm RMS per unit of mismatch between the design's load and the true one, so
the schedule must reach every load the train can carry. The spec's goals are certified on
every plant of the family (:func:`certify`); :mod:`fdcontrol_railway.ecu_check` checks the
result independently.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from fdcontrol.runtime.controller import Controller
from fdcontrol.spec_file import Spec, goals_of, load_spec
from fdcontrol.spec_tuning import PointTuning, design_point, design_with_tuning, weighted_point
from fdcontrol.synthesis.problem import Problem
from fdcontrol.tuning.evaluate import GoalOnPlant, SignalNames
from fdcontrol.tuning.loops import ControllerMatrices
from fdcontrol.tuning.schedule import ScheduledController
from fdcontrol_railway.ecu import ecu_plant
from fdcontrol_railway.ecu_check import sample_time

#: The design spec of the deployable controller.
RAILWAY_SPEC = Path(__file__).parent / "specs" / "railway.toml"
#: The load of the unscheduled alternative (the middle of the range).
UNSCHEDULED_LOAD = 0.2
#: Speeds (m/s) the goals are certified at.
GOAL_SPEEDS = (30.0, 70.0)


def railway_spec() -> Spec:
    """The parsed :data:`RAILWAY_SPEC`."""
    return load_spec(RAILWAY_SPEC)


#: Measured-load breakpoints of the schedule (fraction of tare), from the spec.
BREAKPOINTS: tuple[float, ...] = tuple(railway_spec().operating["breakpoints"])  # type: ignore[index]


def design_at(load: float) -> Controller:
    """The spec's design at ``load``: the weighted design tuned over ``load`` ± the spread."""
    return design_point(railway_spec(), load)


def weighted_design_at(load: float) -> Controller:
    """The spec's discrete weighted design at ``load``, before tuning (seconds, not a minute)."""
    return weighted_point(railway_spec(), load)


@functools.cache
def scheduled_design() -> tuple[ScheduledController, tuple[PointTuning, ...], float]:
    """One design per breakpoint of the spec, scheduled on the measured load, what the tuning
    did at each breakpoint, and the seconds the design took (computed once per process: the
    tuning takes a minute or more; the schedule is immutable, its ``at`` a new controller
    each time)."""
    start = time.perf_counter()
    controller, tuning = design_with_tuning(railway_spec())
    return controller, tuple(tuning), time.perf_counter() - start


def scheduled_controller() -> ScheduledController:
    """The schedule of :func:`scheduled_design`."""
    return scheduled_design()[0]


def unscheduled_controller(load: float = UNSCHEDULED_LOAD) -> Controller:
    """The one design at ``load`` for the whole range (the alternative measured against): the
    weighted design, not tuned (a tuning for ± 3 % at one load does nothing for the 30 %
    mismatches this controller meets across the range)."""
    return weighted_design_at(load)


def tuner_goals() -> list:
    """The spec's goals: comfort (reported), residual error and force RMS (hard), a stable
    loop and a stable controller."""
    return goals_of(railway_spec())


@dataclass(frozen=True)
class Certificate:
    """One goal on one plant: its name, the certified value and bound, and whether it holds."""

    load: float
    speed: float
    goal: str
    value: float
    bound: float | None
    holds: bool


def certify(
    controller: Controller | ScheduledController,
    loads: Sequence[float],
    speeds: Sequence[float] = GOAL_SPEEDS,
) -> list[Certificate]:
    """The tuner's certificate (:class:`~fdcontrol.tuning.evaluate.GoalOnPlant`) of every goal
    of :func:`tuner_goals` on the ZOH ECU plant at every load and speed, the controller at
    that load."""
    rows = []
    for load in loads:
        k = controller.at(load) if isinstance(controller, ScheduledController) else controller
        matrices = ControllerMatrices(*k.io_matrices())
        for speed in speeds:
            plant = ecu_plant(load, speed).discretize(sample_time(k))
            problem, names = Problem.from_plant(plant), SignalNames.of(plant)
            for goal in tuner_goals():
                cert = GoalOnPlant(goal, problem, names, matrices.n).certify(matrices)
                rows.append(Certificate(load, speed, goal.label, cert.value, cert.bound, cert.ok))
    return rows
