"""The front-rear delay in the H∞ model (:func:`delay_study`, ``fdcontrol reproduce`` key
``track_delay``).

The rear bogie sees the front's track ``τ = 2 l / v`` later, so the track is one input,
not two. The weighted designs of :mod:`fdcontrol_railway.weighting` treat front and
rear as independent inputs; their certified γ is the norm of ``[T_f T_r]``, which neither
equals nor bounds the norm of the real map ``T_f + T_r e^{−sτ}`` (it can be up to √2
smaller). This study, at the design speed on the printed plant:

* gives both norms of the independent-input design: γ (level set) and the delayed-input
  norm (:func:`~fdcontrol_railway.weighting.delayed_weighted_norm`, a refined sweep),
  with the Padé level-set norms of orders :data:`PADE_ORDERS` converging to the latter;
* designs again with the Padé delay model in the design model (one track input,
  :func:`~fdcontrol_railway.weighting.railway_weighted_plant` ``delay=True``) and
  compares the two designs' γ, delayed-input norm, comfort, force, stroke and residual error
  (:mod:`fdcontrol_railway.practical`, exact delay).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdcontrol.analysis.delayed_norm import pade_input_norm
from fdcontrol.systems.pade import pade_phase_error
from fdcontrol.weighted.design import certify_weighted, synthesize_weighted, weighted_loop
from fdcontrol_railway import track
from fdcontrol_railway.practical import Limits, Scenario, practical
from fdcontrol_railway.report import Section
from fdcontrol_railway.vehicle import paper_plant
from fdcontrol_railway.weighting import (
    DELAY_PHASE_TOLERANCE,
    delayed_weighted_norm,
    railway_weighted_plant,
    sensor_noise,
    track_band,
)

#: Orders of the Padé cross-check of the delayed-input norm.
PADE_ORDERS = (1, 2, 4, 8, 16, 32)


@dataclass
class DelayDesignRow(Section):
    """One design evaluated with the exact delay (``track_delay.designs[]``)."""

    name: str
    model_states: int
    controller_states: int
    design_gamma: float
    gamma_independent: float
    gamma_delayed: float
    delayed_frequency: float
    sweep_evaluations: int
    tail_bound: float
    comfort_wk_rms: list[float]
    force_rms: list[float]
    stroke_rms: list[float]
    residual_error_rms: list[float]
    seconds: float


@dataclass
class DelaySection(Section):
    """The delay study (key ``track_delay``)."""

    speed: float
    delay: float
    track_band_hz: float
    phase_tolerance: float
    pade_order: int
    pade_max_phase_error: float
    pade_convergence: list[list[float]]
    designs: list[DelayDesignRow]

    def markdown(self) -> list[str]:
        """The section of ``REPORT.md``."""
        return delay_markdown(self)


def design_row(name: str, plant, design, speed: float, scenario: Scenario) -> DelayDesignRow:
    """``design`` evaluated on the independent-input model and with the exact delay."""
    aug = railway_weighted_plant(plant, speed).augmented
    independent = certify_weighted(aug, design.controller)
    delayed = delayed_weighted_norm(aug, design.controller, speed)
    q = practical(plant, design.controller, scenario, Limits())
    return DelayDesignRow(
        name=name,
        model_states=design.weighted.augmented.A.shape[0],
        controller_states=design.controller.n,
        design_gamma=design.gamma,
        gamma_independent=independent.gamma_verified,
        gamma_delayed=delayed.norm,
        delayed_frequency=delayed.frequency,
        sweep_evaluations=delayed.evaluations,
        tail_bound=delayed.tail_bound,
        comfort_wk_rms=q.comfort_wk_rms,
        force_rms=q.force_rms,
        stroke_rms=q.stroke_rms,
        residual_error_rms=q.residual_error_rms,
        seconds=design.timings["total"],
    )


def delay_study(speed: float = track.TRAIN_SPEED, c_rows: str = "printed") -> DelaySection:
    """The study of the module docstring at ``speed`` (m/s) on ``paper_plant(c_rows)``."""
    plant = paper_plant(c_rows)
    scenario = Scenario(speed=speed, noise=sensor_noise(), duration=1.0)
    tau = track.front_rear_delay(speed)
    band = track_band(plant, speed)
    independent = synthesize_weighted(railway_weighted_plant(plant, speed))
    delayed_model = railway_weighted_plant(plant, speed, delay=True)
    order = delayed_model.weights["W_d"].n
    with_delay = synthesize_weighted(delayed_model)
    loop = weighted_loop(independent.weighted.augmented, independent.controller)
    convergence = [
        [
            float(n),
            pade_input_norm(loop.A, loop.B, loop.C, loop.D, lead=0, lag=1, delay=tau, order=n),
        ]
        for n in PADE_ORDERS
    ]
    grid = np.linspace(0.0, band, 2001)
    return DelaySection(
        speed=speed,
        delay=tau,
        track_band_hz=band / (2 * np.pi),
        phase_tolerance=DELAY_PHASE_TOLERANCE,
        pade_order=order,
        pade_max_phase_error=float(np.max(pade_phase_error(tau, order, grid))),
        pade_convergence=convergence,
        designs=[
            design_row("independent inputs", plant, independent, speed, scenario),
            design_row(f"Padé delay (N = {order})", plant, with_delay, speed, scenario),
        ],
    )


def _g(value, digits: int = 4) -> str:
    return f"{value:.{digits}g}"


def delay_markdown(s: DelaySection) -> list[str]:
    """``## The front-rear delay in the H∞ model``."""
    first = s.designs[0]
    lines = [
        "## The front-rear delay in the H∞ model",
        "",
        f"At {s.speed:g} m/s the rear bogie sees the front's track τ = 2l/v = {s.delay:.4g} s "
        "later. γ (independent inputs) is the certified norm with front and rear as two "
        "inputs; the delayed-input norm is sup_ω σ̄(T_f + T_r e^(−jωτ), ...) by a refined "
        f"sweep ({first.sweep_evaluations} frequencies; above the sweep σ̄ ≤ "
        f"{_g(first.tail_bound, 3)}), the norm of the loop with the real, single track input. "
        "Padé level-set norms of the independent-input design's loop, by order N (∞: the "
        "sweep):",
        "",
        "| N | " + " | ".join(f"{n:g}" for n, _ in s.pade_convergence) + " | ∞ |",
        "|---|" + "---|" * (len(s.pade_convergence) + 1),
        "| norm | "
        + " | ".join(_g(v, 6) for _, v in s.pade_convergence)
        + f" | {_g(first.gamma_delayed, 6)} |",
        "",
        f"The design with the delay in its model uses one track input and a Padé model of "
        f"order N = {s.pade_order}: the smallest whose phase error stays within "
        f"{s.phase_tolerance:g} rad (here {s.pade_max_phase_error:.2g}) over the track band, "
        f"0 – {s.track_band_hz:.3g} Hz (where the passive weighted track response is at "
        "least 10 % of its peak). Practical quantities with the exact delay, track and noise:",
        "",
        "| design | model / controller states | design γ | γ independent inputs | "
        "delayed-input norm (at rad/s) | comfort centre/front/rear (m/s²) | force RMS (N) | "
        "stroke RMS (mm) | residual RMS (mm) | design s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for d in s.designs:
        lines.append(
            f"| {d.name} | {d.model_states} / {d.controller_states} | {_g(d.design_gamma)} | "
            f"{_g(d.gamma_independent)} | {_g(d.gamma_delayed)} ({d.delayed_frequency:.3g}) | "
            f"{' / '.join(_g(v, 3) for v in d.comfort_wk_rms)} | "
            f"{' / '.join(_g(v, 3) for v in d.force_rms)} | "
            f"{' / '.join(_g(1e3 * v, 3) for v in d.stroke_rms)} | "
            f"{' / '.join(_g(1e3 * v, 3) for v in d.residual_error_rms)} | {d.seconds:.2f} |"
        )
    return [*lines, ""]
