"""The railway example redone as an engineer would: sensor noise, effort, Wk comfort, a
low-pass weight on the fault-estimation error (:func:`weighted_railway_design`).

Weights (all inputs normalised to unit one-sided density, 1/√Hz):

* ``W_d = √S₁ I``: the paper's track velocity density ``S₁ = 2π² A_r v`` at each bogie,
  front and rear as independent inputs (the default); or, with ``delay=True``, one track
  input ``d₀`` and ``W_d = √S₁ [1; P_N(s)]``, ``P_N`` the Padé model of the front-rear
  delay ``2 l / v`` (:func:`track_delay_weight`, 24 + N states). The RMS figures always use
  the exact delay, and :func:`delayed_weighted_norm` gives the H∞ norm of a weighted loop
  with the exact delay;
* sensor noise (``W_n``, appended to ``d``), :data:`ACCELEROMETER_NOISE` and
  :data:`DEFLECTION_NOISE`;
* ``W_z = Wk_band / A_REF`` on the three body accelerations: the a-v transition and upward
  step of ISO 2631-1 Wk (:func:`fdcontrol.analysis.comfort.wk_comfort_band`) over the
  comfort reference ``A_REF``;
* ``W_u = 1 / F_REF`` per actuator (static effort weight);
* ``W_e = makeweight(1/E_REF, 2π·E_BAND, 1/E_HF)`` on ``e = r − f``: accurate to ``E_REF``
  below ``E_BAND`` Hz, relaxed to ``E_HF`` at high frequency;
* ``W_f = F_SIZE``: faults of the deflection sensors of a few millimetres.

10 plant states + 12 Wk + 2 ``W_e`` = 24 states.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fdcontrol.analysis.comfort import wk_comfort_band
from fdcontrol.analysis.delayed_norm import DelayedNorm, delayed_input_norm
from fdcontrol.analysis.norms import freqresp
from fdcontrol.runtime.observer import ObserverController, continuous
from fdcontrol.systems.pade import pade_delay, pade_order
from fdcontrol.systems.plant import Plant
from fdcontrol.weighted.design import synthesize_weighted, weighted_loop
from fdcontrol.weighted.plant import AugmentedPlant, WeightedPlant, weighted_plant
from fdcontrol.weighted.weights import Weight, as_weight, makeweight
from fdcontrol_railway import track
from fdcontrol_railway.practical import (
    Limits,
    Scenario,
    practical,
    scenario_run,
    with_sensor_noise,
)
from fdcontrol_railway.studies.weighted_report import (
    FIGURE,
    WeightedRow,
    WeightedSection,
    time_figure,
)
from fdcontrol_railway.vehicle import paper_plant

#: Accelerometer noise, (m/s²)/√Hz: 25 µg/√Hz, the noise density of a MEMS accelerometer of
#: the Analog Devices ADXL355 class (datasheet: 22.5 µg/√Hz at ±2 g), rounded up.
ACCELEROMETER_NOISE = 2.5e-4
#: Deflection-sensor noise, m/√Hz: an LVDT of ±100 mm range resolving 0.01 % of full scale
#: (10 µm rms) over a 10 Hz band, 10 µm/√10 Hz ≈ 3e-6 m/√Hz.
DEFLECTION_NOISE = 3e-6
#: Comfort reference (m/s², Wk-weighted): ISO 2631-1 Annex C, "not uncomfortable" below it.
A_REF = 0.315
#: Effort reference per actuator (N): W_u = 1/F_REF.
F_REF = 5000.0
#: Fault-estimation accuracy asked below E_BAND (m), and the band (Hz); relaxed to E_HF (m).
E_REF, E_BAND, E_HF = 1e-3, 0.5, 0.1
#: Fault size scale (m).
F_SIZE = 5e-3
#: The weight parameters above, as reported.
WEIGHT_PARAMETERS = {
    "A_REF": A_REF,
    "F_REF": F_REF,
    "E_REF": E_REF,
    "E_BAND_HZ": E_BAND,
    "E_HF": E_HF,
    "F_SIZE": F_SIZE,
}


def sensor_noise() -> tuple[float, ...]:
    """Noise densities of ``y = [Z3l'', Z3r'', Zl, Zr]``: two accelerometers, two LVDTs."""
    return (ACCELEROMETER_NOISE, ACCELEROMETER_NOISE, DEFLECTION_NOISE, DEFLECTION_NOISE)


def comfort_weight() -> Weight:
    """``Wk_band / A_REF`` (one channel; repeated on each body acceleration)."""
    wk = as_weight(wk_comfort_band(), "W_z")
    return Weight(wk.A, wk.B, wk.C / A_REF, wk.D / A_REF, "W_z")


def error_weight() -> Weight:
    """``W_e``: ``1/E_REF`` below ``E_BAND`` Hz, ``1/E_HF`` above, ``1/(5 E_REF)`` at the band."""
    return makeweight(
        1 / E_REF, 2 * math.pi * E_BAND, 1 / E_HF, magnitude=1 / (5 * E_REF), name="W_e"
    )


#: Phase-error tolerance (rad) of the Padé delay model over :func:`track_band`: at the band
#: edge the rear channel's response is then within 10 % (``|1 − e^{jε}| ≈ ε``) of the exact
#: delay's, where the weighted track response is itself down to TRACK_BAND_FRACTION of its
#: peak (so within 1 % of the peak); the error shrinks as ``(ωτ)^{2N+1}`` below the edge.
DELAY_PHASE_TOLERANCE = 0.1
#: The track band ends where the passive vehicle's weighted track response falls below this
#: fraction of its peak (W_d is white, so the band is the vehicle's, seen through the weights).
TRACK_BAND_FRACTION = 0.1


def railway_weighted_plant(
    plant: Plant,
    speed: float = track.TRAIN_SPEED,
    *,
    delay: bool = False,
    delay_order: int | None = None,
) -> WeightedPlant:
    """The weighted railway plant of the module docstring at train speed ``speed`` (m/s):
    front and rear track inputs independent, or with ``delay`` one track input and the
    rear's delay as a Padé model (``delay_order`` states; default the order
    :func:`track_delay_weight` chooses)."""
    density = track.velocity_density(speed, track.TRACK_ROUGHNESS)
    track_weight: Weight | float
    if delay:
        track_weight = track_delay_weight(plant, speed, delay_order)
    else:
        track_weight = math.sqrt(density)
    return weighted_plant(
        plant,
        z=comfort_weight(),
        u=1.0 / F_REF,
        e=error_weight(),
        d=track_weight,
        f=F_SIZE,
        noise=list(sensor_noise()),
    )


def track_band(plant: Plant, speed: float = track.TRAIN_SPEED) -> float:
    """The track band (rad/s): the highest frequency of a 0.01 .. 1e5 rad/s grid (200 per
    decade) where ``σ̄(W_z T_zd W_d)`` of the passive ``plant`` (independent inputs, ``u = 0``)
    is at least :data:`TRACK_BAND_FRACTION` of its peak; 86 rad/s (13.7 Hz) for the printed
    plant, at every speed (``W_d`` scales with ``√v``)."""
    g = railway_weighted_plant(plant, speed).augmented
    cols = g.columns("d")
    omega = np.geomspace(1e-2, 1e5, 1401)
    gain = np.linalg.norm(freqresp(g.A, g.B1[:, cols], g.C1, g.D11[:, cols], omega), 2, axis=(1, 2))
    return float(omega[gain >= TRACK_BAND_FRACTION * np.max(gain)][-1])


def track_delay_weight(
    plant: Plant, speed: float = track.TRAIN_SPEED, order: int | None = None
) -> Weight:
    """``W_d = √S₁ [1; P_N(s)]`` (one input, the front track velocity; outputs front and
    rear), ``P_N`` the ``[N/N]`` Padé model of ``e^{−s·2l/v}``
    (:func:`fdcontrol.systems.pade.pade_delay`); ``N`` = ``order`` or the smallest order whose
    phase error is within :data:`DELAY_PHASE_TOLERANCE` over :func:`track_band`."""
    tau = track.front_rear_delay(speed)
    if order is None:
        order = pade_order(tau, track_band(plant, speed), DELAY_PHASE_TOLERANCE)
    a, b, c, d = pade_delay(tau, order)
    root = math.sqrt(track.velocity_density(speed, track.TRACK_ROUGHNESS))
    c_out = root * np.vstack([np.zeros((1, a.shape[0])), c])
    return Weight(a, b, c_out, root * np.vstack([[1.0], d]), "W_d")


def delayed_weighted_norm(
    aug: AugmentedPlant, controller: ObserverController, speed: float
) -> DelayedNorm:
    """The H∞ norm of the weighted loop of ``controller`` on ``aug`` (a
    :func:`railway_weighted_plant` with independent track inputs at ``speed``) with the rear
    track input the front one delayed by exactly ``2 l / v``
    (:func:`fdcontrol.analysis.delayed_norm.delayed_input_norm`)."""
    loop = weighted_loop(aug, controller)
    front, rear = range(aug.columns("d").start, aug.columns("d").stop)
    return delayed_input_norm(
        loop.A, loop.B, loop.C, loop.D, lead=front, lag=rear, delay=track.front_rear_delay(speed)
    )


def weighted_row(plant: Plant, c_rows: str, scenario: Scenario, limits: Limits) -> WeightedRow:
    """Design, certify and evaluate the weighted design of ``plant``; its scenario run (the
    peaks' simulation) is kept in ``row.run``."""
    wp = railway_weighted_plant(plant, scenario.speed)
    design = synthesize_weighted(wp)
    k = continuous(design.controller, "the railway's weighted design")
    norms = {f"{r}<-{c}": v for (r, c), v in design.channel_norms().items()}
    run = time_responses(plant, {"weighted": k}, scenario)["weighted"]
    return WeightedRow(
        c_rows=c_rows,
        states=wp.augmented.A.shape[0],
        gamma=design.gamma,
        gamma_opt=design.gamma_opt,
        gamma_verified=design.gamma_verified,
        certified=design.certified,
        channel_norms=norms,
        controller_states=design.controller.n,
        controller_fastest_mode=design.controller.fastest_mode(),
        seconds=design.timings["total"],
        practical=practical(plant, k, scenario, limits, run),
        design=design,
        run=run,
    )


def weighted_railway_design(
    literal: ObserverController | None = None,
    *,
    scenario: Scenario | None = None,
    limits: Limits | None = None,
) -> WeightedSection:
    """The weighted design for the printed and the kinematic acceleration rows, with the
    practical quantities of both, of ``literal`` (the paper-literal design, if given) and of
    the passive vehicle, all on the printed plant with the sensor noise of
    :func:`sensor_noise`. Each loop's scenario run (for the peaks and the time-response
    figure) is made once: ``section.runs`` holds passive, literal and the printed-row
    weighted design's."""
    scenario = scenario or Scenario(noise=sensor_noise())
    limits = limits or Limits()
    printed = paper_plant("printed")
    rows = [weighted_row(paper_plant(c), c, scenario, limits) for c in ("printed", "kinematic")]
    runs = time_responses(printed, {"passive": None, "paper-literal": literal}, scenario)
    runs["weighted"] = rows[0].run
    return WeightedSection(
        noise=list(scenario.noise),
        weights=dict(WEIGHT_PARAMETERS),
        limits={"force_N": limits.force, "stroke_m": limits.stroke},
        designs=rows,
        literal=None
        if literal is None
        else practical(printed, literal, scenario, limits, runs["paper-literal"]),
        passive=practical(printed, None, scenario, limits, runs["passive"]),
        printed_vs_kinematic_gamma=rows[1].gamma_verified / rows[0].gamma_verified - 1.0,
        runs=runs,
    )


def time_responses(
    plant: Plant, controllers: dict[str, ObserverController | None], scenario: Scenario
) -> dict[str, dict[str, np.ndarray] | None]:
    """:func:`~fdcontrol_railway.practical.scenario_run` of each controller (``None``: passive)
    on ``plant`` with the scenario's sensor noise: same track, same noise samples."""
    p = with_sensor_noise(plant, scenario.noise) if scenario.noise else plant
    return {name: scenario_run(p, k, scenario) for name, k in controllers.items()}


def weighted_step(out_dir: Path, literal_controller) -> WeightedSection:
    """The reproduction's weighted step: both designs, the practical quantities, and the
    figure drawn from the same scenario runs (each loop simulated once)."""
    section = weighted_railway_design(literal_controller)
    section.figure = str(time_figure(Path(out_dir) / FIGURE, section.runs))
    return section
