"""Candidate sensors for the railway vehicle, derived from its model, and the plant of a set.

Each candidate measures a linear function of the state or of its derivative, named by the
vehicle's state names (:data:`fdcontrol_railway.vehicle.STATE_NAMES`): an accelerometer at the
body centre measures ``Z3c'' = d/dt Z3c'``, i.e. row 0 of ``[A B Bd]``; above the front bogie
``Z3l'' = d/dt (Z3c' − l θ')``; a pitch-rate gyro measures the state ``θ'``. So the rows of
``C``, ``D`` and ``Dd`` of every candidate come out of :func:`~fdcontrol_railway.vehicle.
vehicle_plant` for the given :class:`~fdcontrol_railway.vehicle.VehicleParams`, never typed.

Sensor noise: each sensor has a white-noise amplitude density ``noise`` (one-sided, in its
unit per √Hz). In the design it is an extra disturbance channel with weight
``noise / sqrt(S_track)`` on that sensor, ``S_track`` the one-sided density of the track
velocity (:func:`fdcontrol_railway.track.velocity_density`, (m/s)²/Hz): all disturbance
channels are then white of the same intensity, so the H∞ problem weighs track and noise as
they are. ``noise = 0`` is a perfect sensor (the paper's assumption).

The noise densities of the paper's accelerometers and deflection sensors are those of the
weighted design (:data:`~fdcontrol_railway.weighting.ACCELEROMETER_NOISE`,
:data:`~fdcontrol_railway.weighting.DEFLECTION_NOISE`, with their datasheet sources);
those of the other kinds, and all costs (relative to a body accelerometer = 1), are
indicative orders of magnitude: override them with :func:`candidates`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from fdcontrol.errors import InputError, ParameterError
from fdcontrol.systems.plant import Plant
from fdcontrol_railway import track
from fdcontrol_railway.practical import with_sensor_noise
from fdcontrol_railway.vehicle import STATE_NAMES, VehicleParams, vehicle_plant
from fdcontrol_railway.weighting import ACCELEROMETER_NOISE, DEFLECTION_NOISE

#: The paper's four sensors (Section IV), in the paper's order.
PAPER_SENSORS = ("Z3l''", "Z3r''", "Zl", "Zr")
#: The sensors whose faults the paper considers (f3, f4).
PAPER_FAULTS = ("Zl", "Zr")


@dataclass(frozen=True)
class CandidateSensor:
    """One sensor the vehicle could carry.

    Attributes
    ----------
    name, unit
        Measurement name and SI unit.
    kind, where
        What it is and where it sits (for reports).
    derivative
        ``{state name: weight}`` of the state derivative it measures (accelerometers,
        relative-velocity sensors); the weights may name ``"l"`` for ``± semi_spacing`` via
        :attr:`arm`.
    state
        ``{state name: weight}`` of the state it measures (gyro, deflection sensors).
    arm
        ``(state name, sign)``: adds ``sign · semi_spacing`` times that state's derivative
        (the lever arm of a body point above a bogie).
    noise
        White-noise amplitude density (unit/√Hz, one-sided), ``>= 0``.
    cost
        Indicative cost, relative to a body accelerometer (= 1), ``>= 0``.
    """

    name: str
    unit: str
    kind: str
    where: str
    derivative: tuple[tuple[str, float], ...] = ()
    state: tuple[tuple[str, float], ...] = ()
    arm: tuple[str, float] | None = None
    noise: float = 0.0
    cost: float = 1.0

    def __post_init__(self) -> None:
        for what in ("noise", "cost"):
            value = getattr(self, what)
            ok = isinstance(value, int | float | np.floating | np.integer)
            if isinstance(value, bool) or not ok or not (math.isfinite(value) and value >= 0):
                raise ParameterError(
                    f"sensor {self.name}: `{what}` must be a finite number >= 0, got {value!r}"
                )


_ACC, _GYRO, _LVDT, _VEL = (
    "accelerometer",
    "pitch-rate gyro",
    "deflection sensor",
    "relative-velocity sensor",
)

#: Bogie-frame accelerometers: a ±50 g class for the primary-suspension shocks, about four
#: times noisier than the body's ±2 g class (indicative).
BOGIE_ACCELEROMETER_NOISE = 4 * ACCELEROMETER_NOISE
#: Pitch-rate gyro, (rad/s)/√Hz: about 0.005 °/s/√Hz, a MEMS gyro (indicative).
GYRO_NOISE = 1e-4
#: Relative-velocity sensor across the secondary suspension, (m/s)/√Hz (indicative).
RELATIVE_VELOCITY_NOISE = 1e-4

#: The candidates: the paper's four and six more, with noise (unit/√Hz) and indicative cost.
CANDIDATES: tuple[CandidateSensor, ...] = (
    CandidateSensor(
        "Z3l''",
        "m/s^2",
        _ACC,
        "body, above the front bogie",
        derivative=(("Z3c'", 1.0),),
        arm=("theta'", -1.0),
        noise=ACCELEROMETER_NOISE,
        cost=1.0,
    ),
    CandidateSensor(
        "Z3r''",
        "m/s^2",
        _ACC,
        "body, above the rear bogie",
        derivative=(("Z3c'", 1.0),),
        arm=("theta'", 1.0),
        noise=ACCELEROMETER_NOISE,
        cost=1.0,
    ),
    CandidateSensor(
        "Zl",
        "m",
        _LVDT,
        "front secondary suspension",
        state=(("Z3l-Z1l", 1.0),),
        noise=DEFLECTION_NOISE,
        cost=0.8,
    ),
    CandidateSensor(
        "Zr",
        "m",
        _LVDT,
        "rear secondary suspension",
        state=(("Z3r-Z1r", 1.0),),
        noise=DEFLECTION_NOISE,
        cost=0.8,
    ),
    CandidateSensor(
        "Z3c''",
        "m/s^2",
        _ACC,
        "body centre",
        derivative=(("Z3c'", 1.0),),
        noise=ACCELEROMETER_NOISE,
        cost=1.0,
    ),
    CandidateSensor(
        "theta'", "rad/s", _GYRO, "body", state=(("theta'", 1.0),), noise=GYRO_NOISE, cost=2.5
    ),
    CandidateSensor(
        "Z1l''",
        "m/s^2",
        _ACC,
        "front bogie frame",
        derivative=(("Z1l'", 1.0),),
        noise=BOGIE_ACCELEROMETER_NOISE,
        cost=1.2,
    ),
    CandidateSensor(
        "Z1r''",
        "m/s^2",
        _ACC,
        "rear bogie frame",
        derivative=(("Z1r'", 1.0),),
        noise=BOGIE_ACCELEROMETER_NOISE,
        cost=1.2,
    ),
    CandidateSensor(
        "Zl'",
        "m/s",
        _VEL,
        "front secondary suspension",
        derivative=(("Z3l-Z1l", 1.0),),
        noise=RELATIVE_VELOCITY_NOISE,
        cost=1.5,
    ),
    CandidateSensor(
        "Zr'",
        "m/s",
        _VEL,
        "rear secondary suspension",
        derivative=(("Z3r-Z1r", 1.0),),
        noise=RELATIVE_VELOCITY_NOISE,
        cost=1.5,
    ),
)


def candidates(
    noise: Mapping[str, float] | None = None, cost: Mapping[str, float] | None = None
) -> tuple[CandidateSensor, ...]:
    """:data:`CANDIDATES` with some noise densities (unit/√Hz) or costs replaced.

    Raises
    ------
    InputError
        A name that is not a candidate.
    ParameterError
        A negative or non-finite value.
    """
    names = [s.name for s in CANDIDATES]
    for what, given in (("noise", noise), ("cost", cost)):
        unknown = sorted(set(given or {}) - set(names))
        if unknown:
            raise InputError(f"`{what}`: unknown sensor(s) {unknown}; candidates: {names}")
    return tuple(
        replace(s, noise=(noise or {}).get(s.name, s.noise), cost=(cost or {}).get(s.name, s.cost))
        for s in CANDIDATES
    )


def sensor_rows(
    sensors: Sequence[CandidateSensor], params: VehicleParams | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(C, D, Dd)`` rows of ``sensors`` from the vehicle model ``vehicle_plant(params)``."""
    base = vehicle_plant(params)
    ls = (VehicleParams() if params is None else params).semi_spacing
    rows = [_row(base, s, ls) for s in sensors]
    c, d, dd = (np.array([r[k] for r in rows]).reshape(len(rows), -1) for k in range(3))
    return c, d, dd


def _row(base: Plant, s: CandidateSensor, ls: float) -> tuple[np.ndarray, ...]:
    """``C``, ``D``, ``Dd`` rows: derivative weights on ``[A B Bd]``, state weights on I."""
    c, d, dd = np.zeros(base.n), np.zeros(base.nu), np.zeros(base.nd)
    terms = list(s.derivative) + ([(s.arm[0], s.arm[1] * ls)] if s.arm else [])
    for state, weight in terms:
        i = _state_index(s, state)
        c, d, dd = c + weight * base.A[i], d + weight * base.B[i], dd + weight * base.Bd[i]
    for state, weight in s.state:
        c[_state_index(s, state)] += weight
    return c, d, dd


def _state_index(s: CandidateSensor, state: str) -> int:
    if state not in STATE_NAMES:
        raise InputError(f"sensor {s.name}: unknown state {state!r}; states: {STATE_NAMES}")
    return STATE_NAMES.index(state)


def subset_plant(
    sensors: Iterable[str],
    faults: Iterable[str] = PAPER_FAULTS,
    *,
    catalogue: Sequence[CandidateSensor] = CANDIDATES,
    params: VehicleParams | None = None,
    noise: bool = True,
) -> Plant:
    """The vehicle with the sensors ``sensors`` and additive faults on the sensors ``faults``.

    A fault may be on a sensor the set does not contain: it then reaches no measurement
    (``Df`` column zero), which :func:`fdcontrol.detection.structure.fault_structure` reports.
    With ``noise`` (default), each sensor of the set with ``noise > 0`` adds a disturbance
    channel ``n_<name>`` (see the module documentation); the track channels come first.

    Raises
    ------
    InputError
        Unknown, repeated or no sensors; unknown or repeated faults.
    """
    names = [s.name for s in catalogue]
    full, faults = _catalogue_plant(catalogue, params), list(faults)
    full = full.with_sensor_faults(faults) if faults else full
    plant = full.select_sensors(list(sensors))
    plant = plant.replace(name=f"railway vehicle with sensors {list(plant.output_names)}")
    if not noise:
        return plant
    chosen = [catalogue[names.index(n)] for n in plant.output_names]
    densities = [s.noise for s in chosen]
    return with_sensor_noise(
        plant, densities, reference_density=track.velocity_density(), unit="m/s"
    )


def _catalogue_plant(catalogue: Sequence[CandidateSensor], params) -> Plant:
    c, d, dd = sensor_rows(catalogue, params)
    base = vehicle_plant(params)
    return base.replace(
        C=c,
        D=d,
        Dd=dd,
        Df=np.zeros((len(catalogue), 0)),
        Bf=np.zeros((base.n, 0)),
        fault_names=(),
        fault_units=(),
        output_names=tuple(s.name for s in catalogue),
        output_units=tuple(s.unit for s in catalogue),
    )
