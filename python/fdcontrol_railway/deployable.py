"""The controller that ships: designed for the ECU at 1 kHz over load and speed.

One discrete weighted H∞ design per breakpoint of the measured load
(:func:`design_at`: :func:`~fdcontrol.weighted.design.synthesize_weighted` at ``dt =``
:data:`~fdcontrol_railway.ecu.ECU_DT` on :func:`~fdcontrol_railway.ecu.ecu_plant`, the
plant with actuator lag and sensor noise), the controllers in the plant's own state
coordinates so that their matrices interpolate, scheduled piecewise-linearly on the load
the ECU reads from the air-spring pressure
(:class:`~fdcontrol.tuning.schedule.ScheduledController`). The weights:

* ``W_z``: the comfort weight (Wk band / A_REF) on the three body accelerations; the
  actuator forces by ``1/F_REF`` and the strokes by :data:`STROKE_WEIGHT` (1/m);
* ``W_u = EFFORT_WEIGHT / F_REF`` on the force commands (keeps the command's response to
  sensor noise, and with it the controller's own poles, bounded);
* ``W_e``: :func:`~fdcontrol_railway.weighting.error_weight` on the residual error.

:func:`tuner_goals` are the hard goals the tuner certifies on every plant of the family
(:func:`certify`); :mod:`fdcontrol_railway.ecu_check` checks the result independently.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from fdcontrol.runtime.controller import Controller
from fdcontrol.synthesis.problem import Problem
from fdcontrol.tuning import ControllerPoles, Poles, Variance
from fdcontrol.tuning.evaluate import GoalOnPlant, SignalNames
from fdcontrol.tuning.loops import ControllerMatrices
from fdcontrol.tuning.schedule import ScheduledController
from fdcontrol.weighted.design import synthesize_weighted
from fdcontrol.weighted.plant import weighted_plant
from fdcontrol_railway import track
from fdcontrol_railway.ecu import ECU_DT, ecu_plant
from fdcontrol_railway.weighting import F_REF, comfort_weight, error_weight

#: Measured-load breakpoints of the schedule (fraction of tare): the operating range 0-40 %
#: with the check's margin (-10 % ... +50 %) inside, none at a check point. Between
#: breakpoints 0.22 apart the interpolated controller's residual error stays within 10 % of
#: the designs' (``python -m fdcontrol_railway.deployable``); beyond the last one the
#: residual error grows by about 6 mm per unit of load mismatch.
BREAKPOINTS = (-0.12, 0.10, 0.32, 0.54)
#: The load of the unscheduled alternative (the middle of the range).
UNSCHEDULED_LOAD = 0.2
#: Weight on the strokes (1/m: 1 cm of stroke weighs as much as 1 in the comfort unit).
STROKE_WEIGHT = 100.0
#: Effort weight on the force commands, in units of 1/F_REF.
EFFORT_WEIGHT = 3.0
#: Hard goals (RMS, track at speed plus sensor noise): residual error (m), force (N).
RESIDUAL_ERROR_GOAL = 1.5e-4
FORCE_GOAL = 2500.0
#: Speeds (m/s) the goals are certified at.
GOAL_SPEEDS = (30.0, 70.0)


def design_at(load: float, speed: float = track.TRAIN_SPEED, dt: float = ECU_DT) -> Controller:
    """The discrete weighted design at ``load`` (module docstring)."""
    wk = comfort_weight()
    z_weights = [wk, wk, wk, 1 / F_REF, 1 / F_REF, STROKE_WEIGHT, STROKE_WEIGHT]
    plant = weighted_plant(
        ecu_plant(load, speed), z=z_weights, u=EFFORT_WEIGHT / F_REF, e=error_weight()
    )
    return synthesize_weighted(plant, dt=dt, coordinates="plant").controller


def scheduled_controller(breakpoints: Sequence[float] = BREAKPOINTS) -> ScheduledController:
    """One design per breakpoint, scheduled on the measured load."""
    controllers = tuple(design_at(load) for load in breakpoints)
    return ScheduledController(
        breakpoints=tuple(breakpoints),
        controllers=controllers,
        parameter="load",
        signal="load",
        unit="fraction of tare",
    )


def unscheduled_controller(load: float = UNSCHEDULED_LOAD) -> Controller:
    """The one design at ``load`` for the whole range (the alternative measured against)."""
    return design_at(load)


def tuner_goals() -> list:
    """The tuner's goals on every plant: comfort (reported), residual error and force RMS
    (hard), a stable loop and a stable controller."""
    wk = comfort_weight()
    return [
        Variance(("d",), ("Z3c''", "Z3l''", "Z3r''"), weight=wk, name="comfort"),
        Variance(("d",), ("e_f3",), bound=RESIDUAL_ERROR_GOAL, name="e_f3"),
        Variance(("d",), ("e_f4",), bound=RESIDUAL_ERROR_GOAL, name="e_f4"),
        Variance(("d",), ("F_l",), bound=FORCE_GOAL, name="F_l"),
        Variance(("d",), ("F_r",), bound=FORCE_GOAL, name="F_r"),
        Poles(alpha=0.0),
        ControllerPoles(max_radius=1.0),
    ]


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
            plant = ecu_plant(load, speed).discretize(float(k.dt))
            problem, names = Problem.from_plant(plant), SignalNames.of(plant)
            for goal in tuner_goals():
                cert = GoalOnPlant(goal, problem, names, matrices.n).certify(matrices)
                rows.append(Certificate(load, speed, goal.label, cert.value, cert.bound, cert.ok))
    return rows
