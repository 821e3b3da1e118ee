"""The railway model a supplier would design the shipped controller for.

Beyond the paper's model (:mod:`fdcontrol_railway.vehicle`), :func:`ecu_plant` adds:

* **actuators**: each force is a first-order lag ``Ḟ = (u − F)/τ`` of its command ``u`` (N),
  bandwidth :data:`ACTUATOR_BANDWIDTH_HZ` (τ = :data:`ACTUATOR_TAU`); the vehicle sees the
  force ``F`` (two more states, the last ones), so no measurement depends on the command
  directly. The electro-mechanical actuators of active secondary suspensions are modelled
  this way in R. M. Goodall and T. X. Mei, "Active suspensions", ch. 11 of S. Iwnicki (ed.),
  *Handbook of Railway Vehicle Dynamics* (CRC, 2006), and in the survey of B. Fu, R. L.
  Giossi, R. Persson, S. Stichel, S. Bruni and R. Goodall, "Active suspension in railway
  vehicles: a literature survey", *Railway Engineering Science* 28 (2020); the 10 Hz
  bandwidth is our assumption within that class (not a datasheet), which is why every design
  is checked for lags from 0 to 20 ms. In simulation the force saturates at
  :data:`FORCE_LIMIT` (:mod:`fdcontrol_railway.ecu_check`);
* **sensor noise** on every sensor (:func:`fdcontrol_railway.weighting.sensor_noise`), unit-
  density white inputs appended to ``d``;
* **the track at a speed**: the two track velocities scaled by ``√S₁(v)`` (unit-density
  inputs; the rear one is the front one delayed by ``2 l / v``, treated as independent in
  the design model and exact in the checks);
* **the load**: body mass and pitch inertia times ``1 + load``
  (:func:`~fdcontrol_railway.vehicle.loaded_plant`), which the ECU reads from the air-spring
  pressure to within :data:`LOAD_ACCURACY`;
* **regulated outputs** for the goals: the three body accelerations, the two actuator forces
  (``F_l``, ``F_r``, N) and the two secondary suspension strokes (``stroke_l``, ``stroke_r``,
  m); the faults are the two deflection-sensor faults of the paper (``f3``, ``f4``, m).
"""

from __future__ import annotations

import math

import numpy as np

from fdcontrol.systems.plant import Plant
from fdcontrol_railway import track
from fdcontrol_railway.practical import with_sensor_noise
from fdcontrol_railway.vehicle import STATE_NAMES, VehicleParams, loaded_plant
from fdcontrol_railway.weighting import sensor_noise

#: Actuator bandwidth (Hz) of the model (module docstring) and its time constant (s).
ACTUATOR_BANDWIDTH_HZ = 10.0
ACTUATOR_TAU = 1.0 / (2.0 * math.pi * ACTUATOR_BANDWIDTH_HZ)
#: Force limit of each actuator in simulation (N): ±10 kN.
FORCE_LIMIT = 10_000.0
#: The load estimate from the air-spring pressure: within ±3 % of the tare body mass (the
#: pressure of a levelled air spring is proportional to the load it carries; 3 % covers a
#: 1 % pressure transducer and the spread of the spring's effective area).
LOAD_ACCURACY = 0.03
#: Secondary suspension strokes: the states ``Z3l-Z1l``, ``Z3r-Z1r`` of the vehicle.
STROKE_STATES = (STATE_NAMES.index("Z3l-Z1l"), STATE_NAMES.index("Z3r-Z1r"))
#: The ECU's sample time (s).
ECU_DT = 1e-3


def with_actuators(plant: Plant, tau: float) -> Plant:
    """``plant`` driven through first-order actuators of time constant ``tau`` (s): new states
    ``F`` (the forces, last), inputs the force commands; ``tau = 0`` returns ``plant``."""
    if tau == 0:
        return plant
    if not (math.isfinite(tau) and tau > 0):
        raise ValueError(f"`tau` must be finite and >= 0 (s), got {tau!r}")
    n, nu = plant.n, plant.nu
    a = np.block([[plant.A, plant.B], [np.zeros((nu, n)), -np.eye(nu) / tau]])
    b = np.vstack([np.zeros((n, nu)), np.eye(nu) / tau])

    def pad(m: np.ndarray) -> np.ndarray:
        return np.vstack([m, np.zeros((nu, m.shape[1]))])

    return Plant(
        A=a,
        B=b,
        Bd=pad(plant.Bd),
        Bf=pad(plant.Bf),
        C=np.hstack([plant.C, plant.D]),
        D=np.zeros((plant.ny, nu)),
        Dd=plant.Dd,
        Df=plant.Df,
        Cz=np.hstack([plant.Cz, plant.Dz]),
        Dz=np.zeros((plant.nz, nu)),
        Dzd=plant.Dzd,
        name=f"{plant.name}, actuators τ = {1e3 * tau:g} ms",
        state_names=tuple(plant.state_names) + tuple(f"F_{u}" for u in plant.input_names),
        input_names=plant.input_names,
        input_units=plant.input_units,
        disturbance_names=plant.disturbance_names,
        disturbance_units=plant.disturbance_units,
        fault_names=plant.fault_names,
        fault_units=plant.fault_units,
        output_names=plant.output_names,
        output_units=plant.output_units,
        regulated_names=plant.regulated_names,
        regulated_units=plant.regulated_units,
    )


def with_goal_outputs(plant: Plant) -> Plant:
    """``plant`` (the vehicle without actuators) with the regulated outputs of the goals after
    its own: the force commands ``F_l, F_r`` (N) and the secondary strokes ``stroke_l,
    stroke_r`` (m)."""
    n, nu = plant.n, plant.nu
    forces_cz = np.zeros((nu, n))
    strokes_cz = np.eye(n)[list(STROKE_STATES)]
    return plant.replace(
        Cz=np.vstack([plant.Cz, forces_cz, strokes_cz]),
        Dz=np.vstack([plant.Dz, np.eye(nu), np.zeros((2, nu))]),
        Dzd=np.vstack([plant.Dzd, np.zeros((nu + 2, plant.nd))]),
        regulated_names=(*plant.regulated_names, "F_l", "F_r", "stroke_l", "stroke_r"),
        regulated_units=(*plant.regulated_units, "N", "N", "m", "m"),
    )


def ecu_plant(
    load: float = 0.0,
    speed: float = track.TRAIN_SPEED,
    tau: float = ACTUATOR_TAU,
    params: VehicleParams | None = None,
) -> Plant:
    """The design plant at ``load`` (fraction of tare), ``speed`` (m/s) and actuator lag
    ``tau`` (s): module docstring; ``params`` the vehicle's physical parameters (default the
    paper's, :class:`~fdcontrol_railway.vehicle.VehicleParams` ()). Inputs ``d``: the two
    track velocities (unit density) and the four sensor noises (unit density); regulated
    outputs: ``Z3c'', Z3l'', Z3r''`` (m/s²), ``F_l, F_r`` (N), ``stroke_l, stroke_r`` (m)."""
    base = loaded_plant(load, params)
    scale = math.sqrt(track.velocity_density(speed))
    base = base.replace(Bd=base.Bd * scale, Dd=base.Dd * scale, Dzd=base.Dzd * scale)
    base = with_sensor_noise(base, sensor_noise())
    plant = with_goal_outputs(base).replace(
        name=f"railway vehicle, load {100 * load:+.0f} %, {speed:g} m/s"
    )
    return with_actuators(plant, tau)


def ecu_vehicle(
    load: float = 0.0, tau: float = ACTUATOR_TAU, params: VehicleParams | None = None
) -> Plant:
    """The physics of :func:`ecu_plant` for a simulation at any speed profile: the vehicle at
    ``load`` (fraction of tare) behind actuators of lag ``tau`` (s), its inputs ``d`` the two
    physical track velocities (m/s, front then rear, unscaled: the speed enters through the
    track signal, e.g. :func:`~fdcontrol_railway.track.track_velocity_at`), no sensor-noise
    inputs (the simulation adds its own); regulated outputs as :func:`ecu_plant`'s."""
    plant = with_goal_outputs(loaded_plant(load, params)).replace(
        name=f"railway vehicle, load {100 * load:+.0f} %, physical track"
    )
    return with_actuators(plant, tau)
