"""The sample-rate table of ``fdcontrol reproduce``: the runtime design run through ZOH against
a design made for the rate, at 200 Hz … 5 kHz.

For each rate ``1/dt`` two controllers are compared on the paper plant:

* **continuous + ZOH**: the runtime design of the reproduction (continuous LMI (12), ``α``,
  ``ρ``) discretised by ZOH at ``dt``, as the runtime runs it;
* **discrete design**: ``synthesize(plant.discretize(dt), alpha=α)``, the discrete analogue
  of LMI (12) (:mod:`fdcontrol.design.discrete`), poles in ``|z| <= e^{-α dt}``.

Each row gives the discrete γ (the per-sample ``‖T_inf‖∞`` of the loop with
``plant.discretize(dt)``, certified independently), the sampled-data norm of the continuous
plant with the sampled controller (:func:`fdcontrol.model.lifting.sampled_data_norm`,
oversampling :data:`OVERSAMPLING`), the sampled loop's spectral radius, and, in the paper's
scenario (track input, faults f3 at 2 s and f4 at 6 s, the reproduction's seed), the RMS body
accelerations (m/s²) and the RMS residual error ``r - f`` (m) after :data:`SETTLING` s.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fdcontrol.design.certify import certify
from fdcontrol.design.synthesis import synthesize
from fdcontrol.errors import FdcontrolError
from fdcontrol.model import faults
from fdcontrol.model.lifting import sampled_data_norm
from fdcontrol.model.simulation import simulate, time_rms
from fdcontrol.paper import track
from fdcontrol.paper.report import INTERNAL, Section

#: The sample rates of the table (Hz).
RATES_HZ = (200.0, 500.0, 1000.0, 2000.0, 5000.0)
#: Oversampling factor ``N`` of the sampled-data norm in the table.
OVERSAMPLING = 8
#: Options of the discrete designs (besides ``alpha``): LMI, 1 % back-off, feasibility
#: conditioning (the runtime design's).
DISCRETE_OPTIONS = {"backoff": 0.01, "conditioning": "feasibility"}
#: Seconds after the start left out of the residual error (the observer's transient).
SETTLING = 0.1


@dataclass
class RateRow(Section):
    """One controller at one rate (see the module docstring); ``error`` when it failed."""

    rate_hz: float
    dt: float
    controller: str
    gamma_discrete: float | None = None
    sampled_data_norm: float | None = None
    spectral_radius: float | None = None
    stable: bool | None = None
    rms_body_acceleration: list[float] | None = None
    rms_residual_error: list[float] | None = None
    controller_fastest_mode: float | None = None
    design_seconds: float | None = None
    error: str | None = None


@dataclass
class RatesSection(Section):
    """The sample-rate table (``report.json`` key ``sample_rates``)."""

    alpha: float
    oversampling: int
    regulated_names: list[str]
    rows: list[RateRow]
    seconds: float
    designs: dict = field(default_factory=dict, repr=False, metadata=INTERNAL)

    def markdown(self) -> list[str]:
        """The section of ``REPORT.md``."""
        head = ("| rate | controller | discrete γ | sampled-data norm | spectral radius | "
                "RMS body accel. (m/s²) | RMS r − f (m) | fastest mode (rad/s) |")  # fmt: skip
        rows = [_markdown_row(r) for r in self.rows]
        return [
            "## Sample rates: continuous design + ZOH against a design for the rate",
            "",
            f"Discrete γ: per-sample ‖T_inf‖∞ with `plant.discretize(dt)`; sampled-data norm: "
            f"continuous plant and sampled controller, fast sampling N = {self.oversampling} "
            f"(`fdcontrol.model.lifting`); discrete designs with α = {self.alpha} 1/s "
            f"(|z| <= e^(-α dt)). Paper scenario; body accelerations "
            f"{', '.join(self.regulated_names)}. Computed in {self.seconds:.1f} s.",
            "",
            head,
            "|" + "---|" * 8,
            *rows,
            "",
        ]


def _g(value, digits: int = 4) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def _markdown_row(r: RateRow) -> str:
    if r.error is not None:
        return f"| {r.rate_hz:g} Hz | {r.controller} | failed: {r.error} |||||||"
    accel = ", ".join(_g(v, 3) for v in r.rms_body_acceleration)
    resid = ", ".join(_g(v, 3) for v in r.rms_residual_error)
    return (
        f"| {r.rate_hz:g} Hz | {r.controller} | {_g(r.gamma_discrete)} | "
        f"{_g(r.sampled_data_norm)} | {_g(r.spectral_radius, 7)} | {accel} | {resid} | "
        f"{_g(r.controller_fastest_mode, 3)} |"
    )


def _scenario(dt: float, duration: float, seed: int):
    """Track input, faults and times of the paper's scenario at ``dt`` (s)."""
    n = round(duration / dt)
    t = np.arange(n) * dt
    return t, track.track_velocity(n, dt, seed=seed), faults.paper_scenario(t)


def evaluate(plant, controller, label: str, dt: float, scenario, fastest: float) -> RateRow:
    """One row: discrete γ, sampled-data norm, stability and the scenario's RMS values."""
    t, d, f = scenario
    cert = certify(plant.discretize(dt), controller)
    sd = sampled_data_norm(plant, controller, dt, oversampling=OVERSAMPLING)
    row = RateRow(
        rate_hz=1.0 / dt, dt=dt, controller=label, gamma_discrete=cert.gamma_verified,
        sampled_data_norm=sd.norm, spectral_radius=sd.spectral_radius,
        stable=bool(sd.spectral_radius < 1.0), controller_fastest_mode=fastest,
    )  # fmt: skip
    if not row.stable:
        return row
    sim = simulate(plant, controller, d, f, dt)
    after = t >= SETTLING
    row.rms_body_acceleration = time_rms(sim.z).tolist()
    row.rms_residual_error = time_rms(sim.r[after] - f[after]).tolist()
    return row


def discrete_row(plant, alpha: float, dt: float, scenario) -> tuple[RateRow, object]:
    """The design for the rate and its row (a row with ``error`` when the design failed)."""
    t0 = time.perf_counter()
    try:
        design = synthesize(plant.discretize(dt), alpha=alpha, **DISCRETE_OPTIONS)
    except FdcontrolError as exc:
        message = str(exc).splitlines()[0]
        return RateRow(rate_hz=1.0 / dt, dt=dt, controller="discrete design", error=message), None
    seconds = time.perf_counter() - t0
    row = evaluate(plant, design.controller, "discrete design", dt, scenario, design.fastest_mode)
    row.design_seconds = seconds
    return row, design


def rates_step(
    plant,
    runtime_design,
    alpha: float,
    duration: float,
    seed: int,
    progress: Callable[[str], None],
    rates: tuple[float, ...] = RATES_HZ,
) -> RatesSection:
    """The table for ``rates`` (Hz): the continuous ``runtime_design`` through ZOH and a
    discrete design at each rate, in the scenario of ``duration`` s with track ``seed``."""
    t0 = time.perf_counter()
    rows, designs = [], {}
    controller = runtime_design.controller
    for rate in rates:
        dt = 1.0 / rate
        scenario = _scenario(dt, duration, seed)
        zoh = controller.discretize(dt)
        rows.append(evaluate(plant, zoh, "continuous + ZOH", dt, scenario,
                             runtime_design.fastest_mode))  # fmt: skip
        row, design = discrete_row(plant, alpha, dt, scenario)
        rows.append(row)
        designs[rate] = design
        progress(
            f"    {rate:g} Hz: discrete γ {_g(rows[-2].gamma_discrete)} (ZOH) vs "
            f"{_g(row.gamma_discrete)} (designed), sampled-data {_g(rows[-2].sampled_data_norm)}"
            f" vs {_g(row.sampled_data_norm)}"
        )
    return RatesSection(
        alpha=alpha, oversampling=OVERSAMPLING, regulated_names=list(plant.regulated_names),
        rows=rows, seconds=time.perf_counter() - t0, designs=designs,
    )  # fmt: skip
