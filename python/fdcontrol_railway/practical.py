"""What a suspension engineer reads first: comfort, actuator force, suspension stroke.

For the railway vehicle in closed loop with a controller (or passive, without one) on the
stochastic track of :mod:`fdcontrol_railway.track` plus white sensor noise, :func:`practical`
gives per channel

* ride comfort: the ISO 2631-1 Wk-weighted RMS body acceleration (m/s²,
  :mod:`fdcontrol.analysis.comfort`), at the body centre and above each bogie;
* RMS and peak actuator force (N) and suspension stroke, the body-bogie deflections
  ``Z3l − Z1l``, ``Z3r − Z1r`` (m), with the peaks checked against user limits;
* the RMS residual error without faults (``e = r``, m).

RMS values are integrals over frequency (trapezoidal, 400 points per decade) with the rear
input the front one delayed by exactly ``2 l / v``
(:func:`fdcontrol.analysis.comfort.delayed_pair_rms`), up to the Nyquist frequency of the
scenario's sample time (default 1 ms: 500 Hz, the sensors' anti-alias band; a controller
with a feedthrough passes white sensor noise to the force at every frequency, so the band
matters). Peaks are the largest absolute values over one sampled-data simulation of
``duration`` seconds (Rust runtime).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fdcontrol.analysis.comfort import delayed_pair_rms, spectral_rms, wk_gain
from fdcontrol.analysis.norms import freqresp
from fdcontrol.analysis.sampled_loop import spectral_radius
from fdcontrol.errors import ShapeError
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.closed_loop import closed_loop, loop_signals
from fdcontrol.systems.plant import Plant
from fdcontrol.systems.simulation import (
    OpenLoopSimulation,
    Simulation,
    simulate,
    simulate_open_loop,
)
from fdcontrol_railway import track
from fdcontrol_railway.report import Section

#: State indices of the suspension deflections ``Z3l − Z1l``, ``Z3r − Z1r`` (eq. (14)).
STROKE_STATES = (4, 5)
#: Frequency grid of the RMS integrals: points per decade, lowest frequency (Hz).
POINTS_PER_DECADE = 400
LOWEST_HZ = 1e-3


@dataclass(frozen=True)
class Limits:
    """User limits on peak values: actuator force (N) and suspension stroke (m)."""

    force: float = 20e3
    stroke: float = 0.04


@dataclass
class PracticalQuantities(Section):
    """Comfort (m/s²), force (N), stroke (m) and residual error (m), per channel."""

    comfort_wk_rms: list[float]
    force_rms: list[float]
    force_peak: list[float]
    stroke_rms: list[float]
    stroke_peak: list[float]
    residual_error_rms: list[float]
    force_within_limit: bool
    stroke_within_limit: bool


@dataclass(frozen=True)
class Scenario:
    """Track and sensors: speed (m/s), track roughness (m), sensor noise densities
    (unit/√Hz, one per sensor), sample time (s), simulated time (s), seed."""

    speed: float = track.TRAIN_SPEED
    roughness: float = track.TRACK_ROUGHNESS
    noise: tuple[float, ...] = ()
    dt: float = 1e-3
    duration: float = 10.0
    seed: int = 0


def with_sensor_noise(
    plant: Plant, densities: Sequence[float], *, reference_density: float = 1.0, unit: str = "1"
) -> Plant:
    """``plant`` with a noise channel ``n_<sensor>`` appended to ``d`` for each sensor whose
    noise density (one-sided, sensor unit/√Hz) is positive, of weight
    ``density / sqrt(reference_density)`` on that sensor: driven by white noise of density
    ``reference_density`` (``unit``²/Hz; default 1, the unit-density channels of
    :func:`rms_values` and :func:`scenario_run`) the sensor reads noise of its density."""
    values = np.asarray(densities, dtype=float)
    if values.shape != (plant.ny,):
        raise ShapeError(
            f"`densities` has shape {values.shape}: expected ({plant.ny},), one per sensor"
        )
    weights = values / math.sqrt(reference_density)
    rows = np.flatnonzero(weights > 0)
    if rows.size == 0:
        return plant
    w = np.zeros((plant.ny, rows.size))
    w[rows, np.arange(rows.size)] = weights[rows]
    return plant.replace(
        Bd=np.hstack([plant.Bd, np.zeros((plant.n, rows.size))]),
        Dd=np.hstack([plant.Dd, w]),
        Dzd=np.hstack([plant.Dzd, np.zeros((plant.nz, rows.size))]),
        disturbance_names=plant.disturbance_names
        + tuple(f"n_{plant.output_names[i]}" for i in rows),
        disturbance_units=plant.disturbance_units + (unit,) * rows.size,
    )


def output_system(plant: Plant, controller: ObserverController | None):
    """``(A, B, C, D)`` from ``[d; f]`` to ``[z; u; stroke; r]`` (``r`` absent when passive)."""
    nz, nu, n = plant.nz, plant.nu, plant.n
    stroke = np.eye(n)[list(STROKE_STATES)]
    if controller is None:
        w = np.hstack([plant.Bd, plant.Bf])
        c = np.vstack([plant.Cz, np.zeros((nu, n)), stroke])
        d = np.vstack(
            [np.hstack([plant.Dzd, np.zeros((nz, plant.nf))]), np.zeros((nu + 2, w.shape[1]))]
        )
        return plant.A, w, c, d
    loop = closed_loop(plant, controller)
    sig = loop_signals(plant, controller)
    nk = controller.n
    stroke_x = np.hstack([stroke, np.zeros((2, nk))])
    c = np.vstack([loop.C[:nz], sig.u_x, stroke_x, loop.C[nz:]])
    d = np.vstack([loop.D[:nz], sig.u_w, np.zeros((2, loop.B.shape[1])), loop.D[nz:]])
    d[nz + nu + 2 :, plant.nd :] += np.eye(plant.nf)  # r = e + f
    return loop.A, loop.B, c, d


def frequency_grid(dt: float) -> np.ndarray:
    """0 and a log grid from :data:`LOWEST_HZ` to the Nyquist frequency ``π/dt`` (rad/s)."""
    nyquist = math.pi / dt
    decades = math.log10(nyquist / (2 * math.pi * LOWEST_HZ))
    grid = np.geomspace(2 * math.pi * LOWEST_HZ, nyquist, int(decades * POINTS_PER_DECADE))
    return np.concatenate([[0.0], grid])


def rms_values(
    plant: Plant, system, scenario: Scenario, rows: slice, comfort: bool = False
) -> np.ndarray:
    """RMS of the outputs ``rows`` of ``system``, the track (a delayed pair, columns 0-1)
    and the unit-density sensor noise (columns ``2 .. nd-1``) independent; ``comfort``
    multiplies the integrand by ``|Wk(f)|²``."""
    a, b, c, d = system
    omega = frequency_grid(scenario.dt)
    responses = freqresp(a, b, c[rows], d[rows], omega)
    if comfort:
        wk = np.zeros(omega.size)  # Wk has a double zero at 0 Hz (band-limiting high-pass)
        wk[1:] = wk_gain(omega[1:] / (2 * math.pi))
        responses *= wk[:, None, None]
    density = track.velocity_density(scenario.speed, scenario.roughness)
    delay = track.front_rear_delay(scenario.speed)
    total = delayed_pair_rms(lambda _: responses[:, :, :2], density, delay, omega) ** 2
    if plant.nd > 2:
        total += spectral_rms(lambda _: responses[:, :, 2 : plant.nd], 1.0, omega) ** 2
    return np.sqrt(total)


def scenario_run(plant: Plant, controller, scenario: Scenario) -> dict[str, np.ndarray] | None:
    """One sampled-data run of the scenario on ``plant`` (with its noise columns, see
    :func:`with_sensor_noise`): ``t`` (s), ``z`` (m/s²), ``u`` (N), ``stroke`` (m); ``None``
    when the sampled-data loop at ``scenario.dt`` is unstable."""
    n = round(scenario.duration / scenario.dt)
    if controller is not None and not spectral_radius(plant, controller, scenario.dt) < 1:
        return None
    rng = np.random.default_rng(scenario.seed + 7)
    d = track.track_velocity(
        n, scenario.dt, speed=scenario.speed, roughness=scenario.roughness, seed=scenario.seed
    )
    sigma = math.sqrt(track.sample_variance(1.0, scenario.dt))
    d = np.hstack([d, sigma * rng.standard_normal((n, plant.nd - 2))])
    f = np.zeros((n, plant.nf))
    if controller is None:
        run: Simulation | OpenLoopSimulation = simulate_open_loop(
            plant, d, np.zeros((n, plant.nu)), f, scenario.dt
        )
        u = np.zeros((n, plant.nu))
    else:
        closed = simulate(plant, controller, d, f, scenario.dt)
        run, u = closed, closed.u
    return {"t": run.t, "z": run.z, "u": u, "stroke": run.x[:, list(STROKE_STATES)]}


#: Default of :func:`practical`'s ``run``: make the peaks' simulation there.
SIMULATE = object()


def practical(
    plant: Plant,
    controller: ObserverController | None,
    scenario: Scenario,
    limits: Limits | None = None,
    run=SIMULATE,
) -> PracticalQuantities:
    """The practical quantities of ``controller`` (``None``: passive) on the railway
    ``plant`` (:func:`~fdcontrol_railway.vehicle.paper_plant` or ``vehicle_plant``) with the
    sensor noise of ``scenario``; see the module docstring. ``run``: the peaks' simulation
    if already made (the result of :func:`scenario_run` for the same plant with the
    scenario's noise, controller and scenario, ``None`` included, e.g. for a figure);
    default :data:`SIMULATE`: simulated here."""
    limits = limits or Limits()
    p = with_sensor_noise(plant, scenario.noise) if scenario.noise else plant
    system = output_system(p, controller)
    nz, nu = p.nz, p.nu
    comfort = rms_values(p, system, scenario, slice(0, nz), comfort=True)
    rms = rms_values(p, system, scenario, slice(nz, None))
    if run is SIMULATE:
        run = scenario_run(p, controller, scenario)
    if run is None:  # the sampled-data loop is unstable at scenario.dt
        force_peak, stroke_peak = np.full(nu, np.inf), np.full(2, np.inf)
    else:
        force_peak = np.max(np.abs(run["u"]), axis=0)
        stroke_peak = np.max(np.abs(run["stroke"]), axis=0)
    return PracticalQuantities(
        comfort_wk_rms=comfort.tolist(),
        force_rms=rms[:nu].tolist(),
        force_peak=force_peak.tolist(),
        stroke_rms=rms[nu : nu + 2].tolist(),
        stroke_peak=stroke_peak.tolist(),
        residual_error_rms=rms[nu + 2 :].tolist(),
        force_within_limit=bool(np.all(force_peak <= limits.force)),
        stroke_within_limit=bool(np.all(stroke_peak <= limits.stroke)),
    )
