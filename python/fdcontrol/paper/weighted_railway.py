"""The railway example redone as an engineer would: sensor noise, effort, Wk comfort, a
low-pass weight on the fault-estimation error (:func:`weighted_railway_design`).

Weights (all inputs normalised to unit one-sided density, 1/√Hz):

* ``W_d = √S₁ I``: the paper's track velocity density ``S₁ = 2π² A_r v`` at each bogie
  (front and rear treated as independent in the H∞ design: the worst case over their
  correlation; the RMS figures use the exact delay);
* sensor noise (``W_n``, appended to ``d``), :data:`ACCELEROMETER_NOISE` and
  :data:`DEFLECTION_NOISE`;
* ``W_z = Wk_band / A_REF`` on the three body accelerations: the a-v transition and upward
  step of ISO 2631-1 Wk (:func:`fdcontrol.model.comfort.wk_comfort_band`) over the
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

from fdcontrol.design.weighted import WeightedPlant, weighted_plant
from fdcontrol.design.weighted_design import synthesize_weighted
from fdcontrol.design.weights import Weight, as_weight, makeweight
from fdcontrol.model.comfort import wk_comfort_band
from fdcontrol.model.plant import Plant
from fdcontrol.paper import track
from fdcontrol.paper.practical import (
    Limits,
    Scenario,
    practical,
    scenario_run,
    with_sensor_noise,
)
from fdcontrol.paper.railway import paper_plant
from fdcontrol.paper.weighted_report import FIGURE, WeightedRow, WeightedSection, time_figure
from fdcontrol.runtime.observer import ObserverController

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
WEIGHT_PARAMETERS = {"A_REF": A_REF, "F_REF": F_REF, "E_REF": E_REF, "E_BAND_HZ": E_BAND,
                     "E_HF": E_HF, "F_SIZE": F_SIZE}  # fmt: skip


def sensor_noise() -> tuple[float, ...]:
    """Noise densities of ``y = [Z3l'', Z3r'', Zl, Zr]``: two accelerometers, two LVDTs."""
    return (ACCELEROMETER_NOISE, ACCELEROMETER_NOISE, DEFLECTION_NOISE, DEFLECTION_NOISE)


def comfort_weight() -> Weight:
    """``Wk_band / A_REF`` (one channel; repeated on each body acceleration)."""
    wk = as_weight(wk_comfort_band(), "W_z")
    return Weight(wk.A, wk.B, wk.C / A_REF, wk.D / A_REF, "W_z")


def error_weight() -> Weight:
    """``W_e``: ``1/E_REF`` below ``E_BAND`` Hz, ``1/E_HF`` above, ``1/(5 E_REF)`` at the band."""
    return makeweight(1 / E_REF, 2 * math.pi * E_BAND, 1 / E_HF, magnitude=1 / (5 * E_REF),
                      name="W_e")  # fmt: skip


def railway_weighted_plant(plant: Plant, speed: float = track.TRAIN_SPEED) -> WeightedPlant:
    """The weighted railway plant of the module docstring at train speed ``speed`` (m/s)."""
    density = track.velocity_density(speed, track.TRACK_ROUGHNESS)
    return weighted_plant(
        plant,
        z=comfort_weight(),
        u=1.0 / F_REF,
        e=error_weight(),
        d=math.sqrt(density),
        f=F_SIZE,
        noise=list(sensor_noise()),
    )


def weighted_row(plant: Plant, c_rows: str, scenario: Scenario, limits: Limits) -> WeightedRow:
    """Design, certify and evaluate the weighted design of ``plant``; its scenario run (the
    peaks' simulation) is kept in ``row.run``."""
    wp = railway_weighted_plant(plant, scenario.speed)
    design = synthesize_weighted(wp)
    norms = {f"{r}<-{c}": v for (r, c), v in design.channel_norms().items()}
    run = time_responses(plant, {"weighted": design.controller}, scenario)["weighted"]
    return WeightedRow(
        c_rows=c_rows, states=wp.augmented.A.shape[0], gamma=design.gamma,
        gamma_opt=design.gamma_opt, gamma_verified=design.gamma_verified,
        certified=design.certified, channel_norms=norms,
        controller_states=design.controller.n,
        controller_fastest_mode=design.controller.fastest_mode(),
        seconds=design.timings["total"],
        practical=practical(plant, design.controller, scenario, limits, run), design=design,
        run=run,
    )  # fmt: skip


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
        literal=None if literal is None else practical(printed, literal, scenario, limits,
                                                       runs["paper-literal"]),
        passive=practical(printed, None, scenario, limits, runs["passive"]),
        printed_vs_kinematic_gamma=rows[1].gamma_verified / rows[0].gamma_verified - 1.0,
        runs=runs,
    )  # fmt: skip


def time_responses(plant: Plant, controllers: dict[str, ObserverController | None],
                   scenario: Scenario) -> dict[str, dict[str, np.ndarray] | None]:  # fmt: skip
    """:func:`~fdcontrol.paper.practical.scenario_run` of each controller (``None``: passive)
    on ``plant`` with the scenario's sensor noise: same track, same noise samples."""
    p = with_sensor_noise(plant, scenario.noise) if scenario.noise else plant
    return {name: scenario_run(p, k, scenario) for name, k in controllers.items()}


def weighted_step(out_dir: Path, literal_controller) -> WeightedSection:
    """The reproduction's weighted step: both designs, the practical quantities, and the
    figure drawn from the same scenario runs (each loop simulated once)."""
    section = weighted_railway_design(literal_controller)
    section.figure = str(time_figure(Path(out_dir) / FIGURE, section.runs))
    return section
