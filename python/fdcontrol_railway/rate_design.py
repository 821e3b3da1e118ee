"""The controller ``fdcontrol reproduce`` ships: the runtime design made for the sample rate
it runs at (1 kHz), and the options of every runtime design, in one place.

The runtime design (:func:`fdcontrol_railway.reproduce.design_step`) solves LMI (12) in
continuous time with :data:`RUNTIME_OPTIONS`. The controller that is simulated, saved to
``controller_paper.json`` and replayed is :func:`design_for_rate` at :data:`RUNTIME_RATE_HZ`:
the same options for ``plant.discretize(dt)``, the discrete analogue of LMI (12)
(:mod:`fdcontrol.synthesis.time_base`), certified by the discrete H∞ norm. The sample-rate table
(:mod:`fdcontrol_railway.studies.rates`) makes its designs for the other rates by the same function.

Options of :data:`RUNTIME_OPTIONS` that the discrete synthesis does not accept yet are listed
in :data:`NOT_IN_DISCRETE`; every design for a rate leaves them out, and the report says so.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fdcontrol.errors import TimebaseError
from fdcontrol.synthesis.design import Design
from fdcontrol.synthesis.options import SynthesisOptions
from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol_railway.readings import LMI_OPTIONS
from fdcontrol_railway.report import INTERNAL, Section

#: Runtime designs: minimum closed-loop decay rate (1/s).
ALPHA = 0.1
#: Runtime designs: largest closed-loop pole magnitude (rad/s).
RHO = 100.0
#: The rate the shipped controller is designed for and runs at (Hz).
RUNTIME_RATE_HZ = 1000.0
#: Options of the runtime designs: the paper's LMI (12) through cvxpy/Clarabel with 1 %
#: back-off (:data:`~fdcontrol_railway.readings.LMI_OPTIONS`), the pole region ``ALPHA``,
#: ``RHO``, a stable observer on measured data (Lemma 3.2) and the feasibility solve.
RUNTIME_OPTIONS: dict[str, Any] = {
    "alpha": ALPHA,
    "rho": RHO,
    "b_u": "stabilizing",
    "conditioning": "feasibility",
    **LMI_OPTIONS,
}
#: Options of :data:`RUNTIME_OPTIONS` the discrete synthesis does not take yet (``synthesize``
#: refuses them for a discrete plant); the designs for a rate leave them out.
NOT_IN_DISCRETE: tuple[str, ...] = ()


def rate_options() -> dict:
    """The options of a design for a rate: :data:`RUNTIME_OPTIONS` less :data:`NOT_IN_DISCRETE`."""
    return {k: v for k, v in RUNTIME_OPTIONS.items() if k not in NOT_IN_DISCRETE}


def design_for_rate(plant, dt: float) -> Design:
    """``synthesize(plant.discretize(dt), options=SynthesisOptions(**rate_options()))``: the
    runtime design for a controller sampled every ``dt`` seconds (continuous ``plant``)."""
    return synthesize(plant.discretize(dt), options=SynthesisOptions(**rate_options()))


@dataclass
class RateDesignSection(Section):
    """The shipped controller, designed for ``rate_hz`` (``report.json`` key ``rate_design``).

    γ values are per-sample discrete H∞ norms (the loop with ``plant.discretize(dt)``);
    spectral radii are ``max |z|``; rates in 1/s and rad/s are ``log |z| / dt`` equivalents.
    """

    rate_hz: float
    dt: float
    options: dict
    left_out: list[str]
    gamma_min: float | None
    gamma: float
    gamma_verified: float
    certified: bool
    hinf_zd: float
    hinf_zf: float
    hinf_e: float
    closed_loop_spectral_radius: float
    closed_loop_decay_rate: float
    controller_fastest_mode: float
    controller_spectral_radius: float
    observer_spectral_radius: float
    b_u_max_abs: float
    cond_i_minus_xy: float
    seconds: float
    design: Design = field(repr=False, metadata=INTERNAL)

    def markdown(self) -> list[str]:
        """The section of ``REPORT.md``."""
        left = (
            f" Left out (the discrete synthesis does not take them yet): "
            f"{', '.join(self.left_out)}."
            if self.left_out
            else ""
        )
        observer = (
            "stable"
            if self.observer_spectral_radius < 1
            else "**unstable**: stable inside this loop, but run on recorded (u, y) alone it "
            "diverges"
        )
        return [
            f"## The controller that runs: designed for {self.rate_hz:g} Hz",
            "",
            f"`synthesize(plant.discretize({self.dt:g}), {_options_text(self.options)})`, the "
            f"discrete analogue of LMI (12), certified by the discrete H∞ norm.{left} It is "
            "the controller of the simulation, the figures, `controller_paper.json`, "
            f"`sensors.csv`, the replay and the sensor-fault evaluation, and the "
            f"{self.rate_hz:g} Hz row of the sample-rate table (the same object).",
            "",
            "| quantity | value |",
            "|---|---|",
            f"| γ_min / γ (bound) / γ verified (per sample) | {_g(self.gamma_min)} / "
            f"{_g(self.gamma)} / {_g(self.gamma_verified)} |",
            f"| ‖T_zd‖∞, ‖T_zf‖∞, ‖[T_ed T_ef]‖∞ | {_g(self.hinf_zd)}, {_g(self.hinf_zf)}, "
            f"{_g(self.hinf_e)} |",
            f"| closed loop: spectral radius, decay rate | "
            f"{self.closed_loop_spectral_radius:.7f}, {_g(self.closed_loop_decay_rate)} 1/s |",
            f"| controller Â + B̂u Ĉ: fastest mode, spectral radius | "
            f"{_g(self.controller_fastest_mode)} rad/s, {self.controller_spectral_radius:.6g}"
            f"{_compensator(self.controller_spectral_radius)} |",
            f"| observer Â: spectral radius | {self.observer_spectral_radius:.6g} ({observer}) |",
            f"| max abs(B̂u), cond(I − XY) | {_g(self.b_u_max_abs)}, "
            f"{_g(self.cond_i_minus_xy, 3)} |",
            f"| synthesis time | {self.seconds:.1f} s |",
            "",
        ]


def _compensator(radius: float) -> str:
    """A note when the controller alone (its own ``u`` fed back) is unstable."""
    return (
        ""
        if radius < 1
        else " (an unstable compensator: the loop is stable, the controller alone is not)"
    )


def _g(value, digits: int = 4) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def _options_text(options: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in options.items())


def rate_design_section(design: Design, seconds: float) -> RateDesignSection:
    """The section of a design for a rate (``design.dt`` set) made in ``seconds``."""
    cert, controller, dt = design.certificate, design.controller, design.dt
    if dt is None:
        raise TimebaseError("a design for a rate is made in discrete time (design.dt set)")
    radius = float(np.max(np.abs(cert.poles)))
    return RateDesignSection(
        rate_hz=1.0 / dt,
        dt=dt,
        options=rate_options(),
        left_out=list(NOT_IN_DISCRETE),
        gamma_min=design.gamma_min,
        gamma=design.gamma,
        gamma_verified=design.gamma_verified,
        certified=design.certified,
        hinf_zd=cert.hinf_zd,
        hinf_zf=cert.hinf_zf,
        hinf_e=cert.hinf_e,
        closed_loop_spectral_radius=radius,
        closed_loop_decay_rate=float(-np.log(radius) / dt),
        controller_fastest_mode=design.fastest_mode,
        controller_spectral_radius=float(np.max(np.abs(design.controller_poles))),
        observer_spectral_radius=float(np.max(np.abs(np.linalg.eigvals(controller.a)))),
        b_u_max_abs=float(np.max(np.abs(controller.b_u))),
        cond_i_minus_xy=design.diagnostics.reconstruction.cond_i_minus_xy,
        seconds=seconds,
        design=design,
    )


def rate_design_step(
    plant, progress: Callable[[str], None], rate_hz: float = RUNTIME_RATE_HZ
) -> RateDesignSection:
    """``fdcontrol reproduce``'s step: :func:`design_for_rate` at ``rate_hz`` (Hz)."""
    t0 = time.perf_counter()
    design = design_for_rate(plant, 1.0 / rate_hz)
    progress("    " + design.summary().replace("\n", "\n    "))
    return rate_design_section(design, time.perf_counter() - t0)
