"""The supplier's check of a railway controller at the ECU rate, independent of its design.

For a discrete controller (``y`` → ``[u; r]``, :meth:`~fdcontrol.runtime.controller.
Controller.io_matrices`), plain or scheduled on the measured load
(:class:`~fdcontrol.tuning.schedule.ScheduledController`), at operating points that are not
on any design grid:

* **the controller alone**: its spectral radius at every measured load;
* **every closed loop**: the plant :func:`~fdcontrol_railway.ecu.ecu_plant` at the true load
  and an actuator lag ``τ`` (0-20 ms), discretised here by ``scipy.signal.cont2discrete``
  (ZOH, not the runtime's discretisation), the controller at the *measured* load (true load
  ± :data:`~fdcontrol_railway.ecu.LOAD_ACCURACY`), the loop closed by hand (the algebraic
  loop through the accelerometers' feedthrough solved when ``τ = 0``): spectral radius;
* **RMS values** of the fault-free residual error ``e = r`` (m), the actuator forces (N), the
  strokes (m) and the Wk-weighted body accelerations (m/s², ISO 2631-1 gain) on the track at
  a speed plus sensor noise: integrals over ``[0, π/h]`` of the discrete loop's response
  ``H(e^{jωh})`` with the rear track input the front one delayed by exactly ``2 l / v``
  (the design models them as independent) and white sensor noise; every input held over a
  sample (one-sided unit densities, sample variance ``1/(2h)``);
* **saturation**: a time-domain run of the same loop with the force commands clipped at
  :data:`~fdcontrol_railway.ecu.FORCE_LIMIT` on a generated track (exact delay) and noise;
* **parameter spread** (:func:`spread_check`): the suspension's stiffnesses and dampings
  (:data:`SPREAD_PARAMETERS`) each ± :data:`SPREAD` and all together, the controller
  designed for the nominal vehicle.

Nothing here uses the tuner, the synthesis or the runtime's loop code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.signal

from fdcontrol.analysis.comfort import wk_gain
from fdcontrol.errors import ParameterError
from fdcontrol.runtime.controller import Controller
from fdcontrol.tuning.schedule import ScheduledController
from fdcontrol_railway import track
from fdcontrol_railway.ecu import ACTUATOR_TAU, FORCE_LIMIT, LOAD_ACCURACY, ecu_plant
from fdcontrol_railway.practical import frequency_grid
from fdcontrol_railway.vehicle import VehicleParams

#: Check points: loads (fraction of tare) off the design grid, speeds (m/s), actuator lags (s).
CHECK_LOADS = (-0.10, 0.0, 0.05, 0.2, 0.25, 0.4, 0.45, 0.50)
CHECK_SPEEDS = (30.0, 50.0, 70.0)
CHECK_LAGS = (0.0, 1e-3, 5e-3, 10e-3, ACTUATOR_TAU, 20e-3)
#: Errors of the measured load (the air-spring estimate) tried at every point.
LOAD_ERRORS = (-LOAD_ACCURACY, 0.0, LOAD_ACCURACY)
#: The suspension parameters spread by :func:`spread_check`, and the relative spread: ±20 %
#: covers air-spring stiffness with the pressure (load) and temperature, and damper and
#: rubber ageing (our assumption for the check, not a supplier's tolerance).
SPREAD_PARAMETERS = (
    "primary_stiffness",
    "primary_damping",
    "secondary_stiffness",
    "series_stiffness",
    "series_damping",
)
SPREAD = 0.2
#: Regulated outputs of :func:`ecu_plant`: accelerations, forces, strokes.
ACCELERATIONS, FORCES, STROKES = slice(0, 3), slice(3, 5), slice(5, 7)


@dataclass(frozen=True)
class Loop:
    """The discrete closed loop from ``d`` (track front, rear, 4 sensor noises) to
    ``[z; u; r]``: ``x⁺ = A x + B d``, ``[z; u; r] = C x + D d``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    nz: int
    nu: int


@dataclass(frozen=True)
class PointCheck:
    """One operating point: true load, speed (m/s), lag (s), the load the ECU measured, the
    loop's spectral radius and (stable loops) the RMS values."""

    load: float
    speed: float
    tau: float
    measured_load: float
    loop_radius: float
    residual_error_rms: tuple[float, ...] = ()
    force_rms: tuple[float, ...] = ()
    stroke_rms: tuple[float, ...] = ()
    comfort_rms: tuple[float, ...] = ()

    @property
    def stable(self) -> bool:
        return self.loop_radius < 1.0


def frozen(controller: Controller | ScheduledController, measured_load: float) -> Controller:
    """The controller the ECU runs when it measures ``measured_load``."""
    if isinstance(controller, ScheduledController):
        return controller.at(measured_load)
    return controller


def sample_time(controller: Controller) -> float:
    """The controller's sample time (s); a continuous controller is refused."""
    if controller.dt is None:
        raise ParameterError("the ECU check needs a discrete controller (its `dt` is None)")
    return float(controller.dt)


def discrete_loop(
    load: float,
    speed: float,
    tau: float,
    controller: Controller,
    params: VehicleParams | None = None,
) -> Loop:
    """The loop of the module docstring at one operating point (``controller`` frozen;
    ``params`` the vehicle's parameters, default the paper's)."""
    h = sample_time(controller)
    plant = ecu_plant(load, speed, tau, params)
    nu, ny = plant.nu, plant.ny
    c = np.vstack([plant.C, plant.Cz])
    d = np.block([[plant.D, plant.Dd], [plant.Dz, plant.Dzd]])
    ad, bd, _, _, _ = scipy.signal.cont2discrete(
        (plant.A, np.hstack([plant.B, plant.Bd]), c, d), h, method="zoh"
    )
    b_u, b_w = bd[:, :nu], bd[:, nu:]
    ak, bk, ck, dk = controller.io_matrices()
    if bk.shape[1] != ny or ck.shape[0] < nu:
        raise ParameterError(
            f"controller maps {bk.shape[1]} measurements to {ck.shape[0]} outputs; the ECU "
            f"plant has {ny} measurements and {nu} inputs"
        )
    # u = Ck_u xk + Dk_u (C x + D u + Dd w): solve for u (the algebraic loop when D != 0)
    solve = np.linalg.inv(np.eye(nu) - dk[:nu] @ plant.D)
    u_x = solve @ dk[:nu] @ plant.C
    u_k = solve @ ck[:nu]
    u_w = solve @ dk[:nu] @ plant.Dd
    y_x, y_k, y_w = plant.C + plant.D @ u_x, plant.D @ u_k, plant.Dd + plant.D @ u_w
    a = np.block([[ad + b_u @ u_x, b_u @ u_k], [bk @ y_x, ak + bk @ y_k]])
    b = np.vstack([b_w + b_u @ u_w, bk @ y_w])
    z_x, z_k, z_w = plant.Cz + plant.Dz @ u_x, plant.Dz @ u_k, plant.Dzd + plant.Dz @ u_w
    r_x, r_k, r_w = dk[nu:] @ y_x, ck[nu:] + dk[nu:] @ y_k, dk[nu:] @ y_w
    out_c = np.vstack([np.hstack([z_x, z_k]), np.hstack([u_x, u_k]), np.hstack([r_x, r_k])])
    out_d = np.vstack([z_w, u_w, r_w])
    return Loop(a, b, out_c, out_d, plant.nz, nu)


def _frequency_response(loop: Loop, z: np.ndarray) -> np.ndarray:
    """``C (zI − A)⁻¹ B + D`` at every ``z``, shape ``(len(z), p, m)``: one complex Schur
    form ``A = U T Uᴴ`` (unitary), then back substitution in ``zI − T`` for all ``z`` at once."""
    t, u = scipy.linalg.schur(loop.A, output="complex")
    bt, cu = u.conj().T @ loop.B, loop.C @ u
    n = t.shape[0]
    x = np.zeros((z.size, n, bt.shape[1]), dtype=complex)
    for i in range(n - 1, -1, -1):
        rest = np.einsum("j,fjm->fm", t[i, i + 1 :], x[:, i + 1 :, :])
        x[:, i, :] = (bt[i][None, :] + rest) / (z - t[i, i])[:, None]
    return np.einsum("pj,fjm->fpm", cu, x) + loop.D[None, :, :]


def loop_rms(
    loop: Loop, dt: float, delay: float, weighted_rows: slice = ACCELERATIONS
) -> np.ndarray:
    """RMS of every output of ``loop`` (module docstring) at sample time ``dt`` (s), input 1
    the input 0 delayed by ``delay`` (s), Wk applied to ``weighted_rows``."""
    omega = frequency_grid(dt)
    z = np.exp(1j * omega * dt)
    h = _frequency_response(loop, z)
    wk = np.zeros(omega.size)  # Wk has a double zero at 0 Hz
    wk[1:] = wk_gain(omega[1:] / (2 * math.pi))
    h[:, weighted_rows, :] *= wk[:, None, None]
    rail = h[:, :, 0] + h[:, :, 1] * np.exp(-1j * omega * delay)[:, None]
    power = np.abs(rail) ** 2 + np.sum(np.abs(h[:, :, 2:]) ** 2, axis=2)
    return np.sqrt(scipy.integrate.trapezoid(power, omega / (2 * math.pi), axis=0))


def check_point(
    controller: Controller | ScheduledController,
    load: float,
    speed: float,
    tau: float,
    load_error: float = 0.0,
    rms: bool = True,
    params: VehicleParams | None = None,
) -> PointCheck:
    """The check of one operating point (``rms=False``: stability only; ``params`` the
    vehicle's parameters, default the paper's)."""
    measured = load + load_error
    k = frozen(controller, measured)
    loop = discrete_loop(load, speed, tau, k, params)
    radius = float(np.max(np.abs(np.linalg.eigvals(loop.A))))
    if not (rms and radius < 1.0):
        return PointCheck(load, speed, tau, measured, radius)
    values = loop_rms(loop, sample_time(k), track.front_rear_delay(speed))
    nz, nu = loop.nz, loop.nu
    return PointCheck(
        load,
        speed,
        tau,
        measured,
        radius,
        residual_error_rms=tuple(values[nz + nu :]),
        force_rms=tuple(values[FORCES]),
        stroke_rms=tuple(values[STROKES]),
        comfort_rms=tuple(values[ACCELERATIONS]),
    )


def controller_radius(controller: Controller | ScheduledController, loads: Sequence[float]):
    """Largest spectral radius of the controller alone (``A_k`` of ``io_matrices``) over the
    measured ``loads``."""
    return max(
        float(np.max(np.abs(np.linalg.eigvals(frozen(controller, x).io_matrices()[0]))))
        for x in loads
    )


@dataclass(frozen=True)
class SaturationRun:
    """A time-domain run with the commands clipped at ``limit`` (N): peak command before the
    clip, the fraction of samples clipped, RMS force and residual error (with the clip)."""

    load: float
    speed: float
    tau: float
    seconds: float
    limit: float
    peak_command: float
    clipped_fraction: float
    force_rms: tuple[float, ...]
    residual_error_rms: tuple[float, ...]
    finite: bool


def saturation_run(
    controller: Controller | ScheduledController,
    load: float,
    speed: float,
    tau: float = ACTUATOR_TAU,
    seconds: float = 20.0,
    seed: int = 0,
    limit: float = FORCE_LIMIT,
) -> SaturationRun:
    """The loop of :func:`discrete_loop` simulated with the commands clipped (``tau > 0``:
    the measurements then do not depend on the command within a sample)."""
    if not tau > 0:
        raise ParameterError(f"`tau` = {tau!r}: the saturation run needs an actuator lag > 0")
    k = frozen(controller, load)
    h = sample_time(k)
    plant = ecu_plant(load, speed, tau)
    ad, bd, _, _, _ = scipy.signal.cont2discrete(
        (plant.A, np.hstack([plant.B, plant.Bd]), plant.C, np.hstack([plant.D, plant.Dd])),
        h,
        method="zoh",
    )
    nu = plant.nu
    b_u, b_w = bd[:, :nu], bd[:, nu:]
    ak, bk, ck, dk = k.io_matrices()
    steps = round(seconds / h)
    rail = track.track_velocity(steps, h, speed=speed, seed=seed)
    rail /= math.sqrt(track.velocity_density(speed))  # ecu_plant's inputs: unit density
    rng = np.random.default_rng(seed + 1)
    noise = math.sqrt(track.sample_variance(1.0, h)) * rng.standard_normal((steps, plant.ny))
    w = np.hstack([rail, noise])
    x, xk = np.zeros(plant.n), np.zeros(ak.shape[0])
    force_states = slice(plant.n - nu, plant.n)
    forces = np.zeros((steps, nu))
    residuals = np.zeros((steps, ck.shape[0] - nu))
    peak, clipped = 0.0, 0
    for i in range(steps):
        y = plant.C @ x + plant.Dd @ w[i]
        out = ck @ xk + dk @ y
        command = out[:nu]
        peak = max(peak, float(np.max(np.abs(command))))
        clipped += int(np.any(np.abs(command) > limit))
        u = np.clip(command, -limit, limit)
        forces[i] = x[force_states]
        residuals[i] = out[nu:]
        x = ad @ x + b_u @ u + b_w @ w[i]
        xk = ak @ xk + bk @ y
    finite = bool(np.all(np.isfinite(forces)) and np.all(np.isfinite(residuals)))
    return SaturationRun(
        load,
        speed,
        tau,
        seconds,
        limit,
        peak,
        clipped / steps,
        tuple(np.sqrt(np.mean(forces**2, axis=0))),
        tuple(np.sqrt(np.mean(residuals**2, axis=0))),
        finite,
    )


@dataclass(frozen=True)
class EcuCheck:
    """Every point of the check and the worst values over them."""

    controller_radius: float
    stability: tuple[PointCheck, ...]
    performance: tuple[PointCheck, ...]
    saturation: SaturationRun | None

    @property
    def all_stable(self) -> bool:
        return all(p.stable for p in self.stability + self.performance)

    @property
    def worst_loop_radius(self) -> float:
        return max(p.loop_radius for p in self.stability + self.performance)

    def worst(self, field: str) -> float:
        """Largest RMS of ``field`` over the performance points (``inf`` if one is unstable)."""
        if not all(p.stable for p in self.performance):
            return math.inf
        return max(max(getattr(p, field)) for p in self.performance)


def ecu_check(
    controller: Controller | ScheduledController,
    *,
    loads: Sequence[float] = CHECK_LOADS,
    speeds: Sequence[float] = CHECK_SPEEDS,
    lags: Sequence[float] = CHECK_LAGS,
    load_errors: Sequence[float] = LOAD_ERRORS,
    saturation_seconds: float = 20.0,
) -> EcuCheck:
    """The whole check (module docstring): stability at every load × lag × load error (it
    does not depend on the speed); RMS values at every load × speed × load error with the
    model's lag; one saturation run at the heaviest load and highest speed."""
    stability = tuple(
        check_point(controller, load, speeds[0], tau, err, rms=False)
        for load in loads
        for tau in lags
        for err in load_errors
    )
    performance = tuple(
        check_point(controller, load, speed, ACTUATOR_TAU, err)
        for load in loads
        for speed in speeds
        for err in load_errors
    )
    measured = sorted({x + e for x in loads for e in load_errors})
    radius = controller_radius(controller, measured)
    saturation = None
    if saturation_seconds > 0 and all(p.stable for p in performance):
        saturation = saturation_run(controller, max(loads), max(speeds), seconds=saturation_seconds)
    return EcuCheck(radius, stability, performance, saturation)


def spread_params(changes: dict[str, float]) -> VehicleParams:
    """The paper's vehicle with each parameter of ``changes`` multiplied by its factor."""
    p = VehicleParams()
    return replace(p, **{name: getattr(p, name) * f for name, f in changes.items()})


def spread_check(
    controller: Controller | ScheduledController,
    *,
    loads: Sequence[float] = (0.0, 0.45),
    speed: float = CHECK_SPEEDS[-1],
    tau: float = ACTUATOR_TAU,
    spread: float = SPREAD,
) -> tuple[tuple[str, float, PointCheck], ...]:
    """The vehicle's suspension off its nominal values, the controller unchanged (it was
    designed for the nominal vehicle): each of :data:`SPREAD_PARAMETERS` times ``1 - spread``
    and ``1 + spread`` alone, then all of them together each way, at every load of
    ``loads`` (known exactly) and ``speed``, lag ``tau``. Returns ``(change, load, check)``
    triples, ``change`` naming the change (``"secondary_stiffness x0.8"``, ``"all x1.2"``).

    Raises
    ------
    ParameterError
        ``spread`` is not in ``(0, 1)``.
    """
    if not 0.0 < spread < 1.0:
        raise ParameterError(f"`spread` = {spread!r}: a relative spread in (0, 1)")
    cases: list[tuple[str, dict[str, float]]] = []
    for factor in (1.0 - spread, 1.0 + spread):
        cases += [(f"{name} x{factor:g}", {name: factor}) for name in SPREAD_PARAMETERS]
        cases.append((f"all x{factor:g}", dict.fromkeys(SPREAD_PARAMETERS, factor)))
    return tuple(
        (change, load, check_point(controller, load, speed, tau, params=spread_params(changes)))
        for change, changes in cases
        for load in loads
    )
