"""The railway vehicle of Section IV: side-view (bounce and pitch) model with active secondary
suspension, two deflection-sensor faults and ride-quality regulated outputs.

Two constructors give the same 10-state plant:

- :func:`paper_plant` types in the matrices printed in Section IV, digit for digit;
- :func:`vehicle_plant` builds them from physical parameters (:class:`VehicleParams`), whose
  defaults are solved from the print. ``docs/railway-model.md`` has the derivation.

State, eq. (14):
``x = [Z3c', θ', Z1l', Z1r', Z3l−Z1l, Z3r−Z1r, Z2l−Z1l, Z2r−Z1r, Z1l−Z0l, Z1r−Z0r]`` with
``Z3c`` the body centre bounce (m), ``θ`` the body pitch (rad), ``Z1l``/``Z1r`` the front
(left) / rear (right) bogie bounce (m), ``Z3l = Z3c − l θ`` / ``Z3r = Z3c + l θ`` the body
bounce above the bogies, ``Z2`` the node between the airspring stiffness and its series
stiffness/damping, ``Z0`` the track height under each bogie (m).

Inputs, eq. (15): ``u = [Ul, Ur]`` actuator forces between bogie and body (N; a positive force
pushes the bogie up and the body down), ``d = [Z0l', Z0r']`` vertical track velocities (m/s).
Left is the front bogie: the rear (right) one sees the same track ``2 l / v`` seconds later
(:mod:`fdcontrol_railway.track`). Positive pitch ``θ`` raises the rear end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from fdcontrol.errors import ParameterError
from fdcontrol.systems.plant import Plant

#: Bogie semi-spacing ``l`` of the paper's vehicle (m): the ``9.5`` printed in rows 5-6 of A.
SEMI_SPACING = 9.5

STATE_NAMES = (
    "Z3c'",
    "theta'",
    "Z1l'",
    "Z1r'",
    "Z3l-Z1l",
    "Z3r-Z1r",
    "Z2l-Z1l",
    "Z2r-Z1r",
    "Z1l-Z0l",
    "Z1r-Z0r",
)
STATE_UNITS = ("m/s", "rad/s", "m/s", "m/s", "m", "m", "m", "m", "m", "m")
INPUT_NAMES = ("Ul", "Ur")
INPUT_UNITS = ("N", "N")
DISTURBANCE_NAMES = ("Z0l'", "Z0r'")
DISTURBANCE_UNITS = ("m/s", "m/s")
OUTPUT_NAMES = ("Z3l''", "Z3r''", "Zl", "Zr")
OUTPUT_UNITS = ("m/s^2", "m/s^2", "m", "m")
REGULATED_NAMES = ("Z3c''", "Z3l''", "Z3r''")
REGULATED_UNITS = ("m/s^2", "m/s^2", "m/s^2")
FAULT_NAMES = ("f3", "f4")
FAULT_UNITS = ("m", "m")

# ---------------------------------------------------------------- Section IV, as printed
_A_PRINTED = (
    (0, 0, 0, 0, -26.7368, -26.7368, 26.7368, 26.7368, 0, 0),
    (0, 0, 0, 0, 4.1784, -4.1784, -4.1784, 4.1784, 0, 0),
    (0, 0, -40.592, 0, 406.4, 0, -406.4, 0, -3948, 0),
    (0, 0, 0, -40.592, 0, 406.4, 0, -406.4, 0, -3948),
    (1, -9.5, -1, 0, 0, 0, 0, 0, 0, 0),
    (1, 9.5, 0, -1, 0, 0, 0, 0, 0, 0),
    (0, 0, 0, 0, 15.8478, 0, -23.7716, 0, 0, 0),
    (0, 0, 0, 0, 0, 15.8478, 0, -23.7716, 0, 0),
    (0, 0, 1, 0, 0, 0, 0, 0, 0, 0),
    (0, 0, 0, 1, 0, 0, 0, 0, 0, 0),
)
_B_SCALE = 0.001
_B_PRINTED = (
    (-0.0263, -0.0263),
    (0.0041, -0.0041),
    (0.4000, 0),
    (0, 0.4000),
    (0, 0),
    (0, 0),
    (0, 0),
    (0, 0),
    (0, 0),
    (0, 0),
)
_BD_PRINTED = (
    (0, 0),
    (0, 0),
    (40.5920, 0),
    (0, 40.5920),
    (0, 0),
    (0, 0),
    (0, 0),
    (0, 0),
    (-1.0000, 0),
    (0, -1.0000),
)
_C_PRINTED = (
    (0, 0, 0, 0, -66.43, 12.96, 66.43, -12.96, 0, 0),
    (0, 0, 0, 0, 12.96, -66.43, -12.96, 66.43, 0, 0),
    (0, 0, 0, 0, 1, 0, 0, 0, 0, 0),
    (0, 0, 0, 0, 0, 1, 0, 0, 0, 0),
)
_D_SCALE = 1.0e-4
_D_PRINTED = ((-0.65, 0.13), (0.13, -0.65), (0, 0), (0, 0))
_DF_PRINTED_T = ((0, 0, 1, 0), (0, 0, 0, 1))  # printed as Df^T


def paper_plant(c_rows: str = "printed") -> Plant:
    """The railway vehicle of Section IV with the matrices exactly as printed.

    Parameters
    ----------
    c_rows : {"printed", "kinematic"}
        Which acceleration rows (sensors 1-2, ``Z3l''`` and ``Z3r''``) to use in ``C`` and
        ``D``, and hence in ``Cz``, ``Dz``:

        - ``"printed"``: ``C``, ``D`` as printed (4 and 2 significant digits);
        - ``"kinematic"``: the exact kinematic relation ``Z3l'' = Z3c'' − l θ''`` and
          ``Z3r'' = Z3c'' + l θ''`` applied to the printed ``A``, ``B``, ``Bd`` with
          ``l = 9.5 m``: ``C[0] = A[0] − l A[1]``, ``C[1] = A[0] + l A[1]``, likewise ``D``
          from ``B`` and ``Dd`` from ``Bd`` (which stays 0).

        The two differ only by the print's rounding (``C``: 0.0016 in −66.4316 and 0.002 in
        12.958; ``D``: 0.0025e-4 in −0.6525e-4 and 0.0035e-4 in 0.1265e-4).

    Returns
    -------
    Plant
        ``n = 10, nu = 2, nd = 2, nf = 2, ny = 4, nz = 3``. Measurements ``y = [Z3l'', Z3r'',
        Zl, Zr]`` (m/s², m/s², m, m); faults ``f = [f3, f4]`` (m) on the deflection sensors
        ``Zl = Z3l − Z1l``, ``Zr = Z3r − Z1r`` (``Bf = 0``, ``Df`` as printed); regulated
        ``z = [Z3c'', Z3l'', Z3r'']`` taken "from the output equation": ``Cz = [A[0]; C[0];
        C[1]]``, ``Dz = [B[0]; D[0]; D[1]]``, ``Dzd = [Bd[0]; Dd[0]; Dd[1]] = 0``.

    Raises
    ------
    ParameterError
        ``c_rows`` is neither ``"printed"`` nor ``"kinematic"``.
    """
    a = np.array(_A_PRINTED, dtype=float)
    b = _B_SCALE * np.array(_B_PRINTED, dtype=float)
    bd = np.array(_BD_PRINTED, dtype=float)
    c = np.array(_C_PRINTED, dtype=float)
    d = _D_SCALE * np.array(_D_PRINTED, dtype=float)
    dd = np.zeros((4, 2))
    if c_rows == "kinematic":
        c[:2] = _kinematic_rows(a, SEMI_SPACING)
        d[:2] = _kinematic_rows(b, SEMI_SPACING)
        dd[:2] = _kinematic_rows(bd, SEMI_SPACING)
    elif c_rows != "printed":
        raise ParameterError(f"`c_rows` must be 'printed' or 'kinematic', got {c_rows!r}")
    return _assemble(a, b, bd, c, d, dd, name=f"railway vehicle, Section IV ({c_rows} C rows)")


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the side-view railway vehicle (SI units).

    The defaults are solved from the matrices printed in Section IV (each printed coefficient
    is a ratio of these parameters) and rounded to 6 significant digits; see
    ``docs/railway-model.md`` for the derivation and how closely they reproduce the print.

    Attributes
    ----------
    body_mass : float
        Body mass ``mb`` (kg). Solved from ``ks/mb = 26.7368``.
    body_pitch_inertia : float
        Body pitch moment of inertia ``Iy`` about its centre (kg m²). Solved from
        ``ks·l/Iy = 4.1784``.
    bogie_mass : float
        Mass ``mg`` of each bogie (kg). Solved from ``1/mg = 0.4000e-3``.
    semi_spacing : float
        Half the distance between the bogie centres, ``l`` (m); printed ``9.5``.
    primary_stiffness : float
        Primary (wheelset-to-bogie, lumped per bogie) stiffness ``kp`` (N/m). Solved from
        ``kp/mg = 3948``.
    primary_damping : float
        Primary damping ``cp`` (N s/m). Solved from ``cp/mg = 40.592``.
    secondary_stiffness : float
        Airspring stiffness ``ks`` between body and the node ``Z2`` (N/m). Solved from
        ``ks/mg = 406.4``.
    series_stiffness : float
        Airspring series (reservoir) stiffness ``kr`` between ``Z2`` and the bogie, in
        parallel with ``cr`` (N/m). Solved from ``(ks + kr)/cr = 23.7716``.
    series_damping : float
        Airspring series damping ``cr`` between ``Z2`` and the bogie (N s/m). Solved from
        ``ks/cr = 15.8478``.
    actuator_arm : float or None
        Distance of each actuator from the body centre (m); ``None`` (default) places the
        actuators over the bogie centres, at ``semi_spacing``. The actuator force ``U``
        pushes the bogie up and the body down (``B[0] = −1/mb``, ``B[2] = +1/mg``).
    """

    body_mass: float = 38000.1
    body_pitch_inertia: float = 2.30998e6
    bogie_mass: float = 2500.0
    semi_spacing: float = SEMI_SPACING
    primary_stiffness: float = 9.87e6
    primary_damping: float = 101480.0
    secondary_stiffness: float = 1.016e6
    series_stiffness: float = 507994.0
    series_damping: float = 64109.8
    actuator_arm: float | None = None

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name == "actuator_arm" and value is None:
                continue
            if not isinstance(value, (int, float, np.floating, np.integer)) or isinstance(
                value, bool
            ):
                raise ParameterError(f"`{item.name}` must be a number, got {value!r}")
            low_ok = value >= 0 if item.name == "actuator_arm" else value > 0
            if not (math.isfinite(value) and low_ok):
                bound = ">= 0" if item.name == "actuator_arm" else "> 0"
                raise ParameterError(f"`{item.name}` must be finite and {bound}, got {value!r}")

    @property
    def arm(self) -> float:
        """The actuator arm in metres (``semi_spacing`` when ``actuator_arm`` is ``None``)."""
        return self.semi_spacing if self.actuator_arm is None else float(self.actuator_arm)


def vehicle_plant(params: VehicleParams | None = None) -> Plant:
    """The Section IV vehicle built from physical parameters.

    Same states, inputs, sensors, faults and regulated outputs as :func:`paper_plant`; the
    acceleration rows of ``C``, ``D`` are the exact kinematic ones,
    ``Z3l'' = Z3c'' − l θ''`` and ``Z3r'' = Z3c'' + l θ''``.

    Parameters
    ----------
    params
        Vehicle parameters; default :class:`VehicleParams` () (solved from the print).

    Returns
    -------
    Plant
        The plant of eqs. (1)-(3) for the vehicle (see ``docs/railway-model.md`` for the
        equations of motion).
    """
    p = VehicleParams() if params is None else params
    if not isinstance(p, VehicleParams):
        raise ParameterError(f"`params` must be a VehicleParams, got {type(p).__name__}")
    mb, iy, mg, ls = p.body_mass, p.body_pitch_inertia, p.bogie_mass, p.semi_spacing
    kp, cp, ks = p.primary_stiffness, p.primary_damping, p.secondary_stiffness
    kr, cr, la = p.series_stiffness, p.series_damping, p.arm

    a = np.zeros((10, 10))
    b = np.zeros((10, 2))
    bd = np.zeros((10, 2))
    # secondary force on the body at side i: -ks (Z3i - Z2i) = -ks (x[4+i] - x[6+i])
    for i, sign in ((0, -1.0), (1, 1.0)):  # left (front) at -l, right (rear) at +l
        defl, node, vel, prim = 4 + i, 6 + i, 2 + i, 8 + i
        # body bounce: mb Z3c'' = sum_i [-ks (Z3i - Z2i) - Ui]
        a[0, defl] += -ks / mb
        a[0, node] += ks / mb
        b[0, i] = -1.0 / mb
        # body pitch: Iy θ'' = sum_i sign_i [l (-ks (Z3i - Z2i)) + la (-Ui)], sign_i = ∓1
        a[1, defl] += -sign * ls * ks / iy
        a[1, node] += sign * ls * ks / iy
        b[1, i] = -sign * la / iy
        # bogie: mg Z1i'' = ks (Z3i - Z2i) + Ui - kp (Z1i - Z0i) - cp (Z1i' - Z0i')
        a[vel, vel] = -cp / mg
        a[vel, defl] = ks / mg
        a[vel, node] = -ks / mg
        a[vel, prim] = -kp / mg
        b[vel, i] = 1.0 / mg
        bd[vel, i] = cp / mg
        # kinematics: (Z3i - Z1i)' = Z3c' + sign_i l θ' - Z1i'
        a[defl, 0] = 1.0
        a[defl, 1] = sign * ls
        a[defl, vel] = -1.0
        # massless node: ks (Z3i - Z2i) = kr (Z2i - Z1i) + cr (Z2i - Z1i)'
        a[node, defl] = ks / cr
        a[node, node] = -(ks + kr) / cr
        # primary deflection: (Z1i - Z0i)' = Z1i' - Z0i'
        a[prim, vel] = 1.0
        bd[prim, i] = -1.0

    c = np.zeros((4, 10))
    d = np.zeros((4, 2))
    dd = np.zeros((4, 2))
    c[:2] = _kinematic_rows(a, ls)
    d[:2] = _kinematic_rows(b, ls)
    dd[:2] = _kinematic_rows(bd, ls)
    c[2, 4] = 1.0
    c[3, 5] = 1.0
    return _assemble(a, b, bd, c, d, dd, name="railway vehicle (physical parameters)")


def loaded_plant(load: float, params: VehicleParams | None = None) -> Plant:
    """The physical-parameter vehicle (``params``, default :class:`VehicleParams` ()) with body
    mass and pitch inertia times ``1 + load``.

    The one meaning of a load in this project (the operating range of
    :mod:`fdcontrol_railway.studies.operating_range` and the mismatch study of
    :mod:`fdcontrol_railway.studies.evaluation`): ``load`` is the added body mass as a fraction
    of the tare 38 t (``0.4`` = +40 %, about 200 passengers of 75 kg; ``-0.2`` = 20 % lighter), and
    the pitch inertia scales alike (passengers spread along the body, so the radius of
    gyration is unchanged).

    Raises
    ------
    ParameterError
        ``load`` is not a finite number ``> -1``.
    """
    if isinstance(load, bool) or not isinstance(load, (int, float, np.integer, np.floating)):
        raise ParameterError(f"`load` must be a number, got {load!r}")
    if not (math.isfinite(load) and load > -1.0):
        raise ParameterError(f"`load` must be finite and > -1 (a fraction of tare), got {load!r}")
    p = VehicleParams() if params is None else params
    scale = 1.0 + float(load)
    return vehicle_plant(
        replace(p, body_mass=p.body_mass * scale, body_pitch_inertia=p.body_pitch_inertia * scale)
    )


def _kinematic_rows(rows: np.ndarray, arm: float) -> np.ndarray:
    """``[r0 − l r1; r0 + l r1]``: from bounce/pitch rows to the body points above the bogies."""
    return np.vstack([rows[0] - arm * rows[1], rows[0] + arm * rows[1]])


def _assemble(a, b, bd, c, d, dd, *, name: str) -> Plant:
    df = np.array(_DF_PRINTED_T, dtype=float).T
    return Plant(
        A=a,
        B=b,
        Bd=bd,
        Bf=np.zeros((10, 2)),
        C=c,
        D=d,
        Dd=dd,
        Df=df,
        Cz=np.vstack([a[:1], c[:2]]),
        Dz=np.vstack([b[:1], d[:2]]),
        Dzd=np.vstack([bd[:1], dd[:2]]),
        name=name,
        state_names=STATE_NAMES,
        state_units=STATE_UNITS,
        input_names=INPUT_NAMES,
        input_units=INPUT_UNITS,
        disturbance_names=DISTURBANCE_NAMES,
        disturbance_units=DISTURBANCE_UNITS,
        fault_names=FAULT_NAMES,
        fault_units=FAULT_UNITS,
        output_names=OUTPUT_NAMES,
        output_units=OUTPUT_UNITS,
        regulated_names=REGULATED_NAMES,
        regulated_units=REGULATED_UNITS,
    )
