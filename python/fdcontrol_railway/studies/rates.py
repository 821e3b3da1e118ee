"""The sample-rate table of ``fdcontrol reproduce``: the runtime design run through ZOH against
a design made for the rate, at 200 Hz … 5 kHz.

For each rate ``1/dt`` two controllers are compared on the paper plant:

* **continuous + ZOH**: the runtime design of the reproduction (continuous LMI (12), ``α``,
  ``ρ``) discretised by ZOH at ``dt``, as the runtime runs it;
* **discrete design**: :func:`fdcontrol_railway.rate_design.design_for_rate`, the runtime
  design's options for ``plant.discretize(dt)`` (the discrete analogue of LMI (12),
  :mod:`fdcontrol.synthesis.time_base`, poles in ``|z| <= e^{-α dt}``). At the runtime rate it
  is the shipped controller itself, passed in (designed once).

Each row gives the discrete γ (the per-sample ``‖T_inf‖∞`` of the loop with
``plant.discretize(dt)``, certified independently: by ``synthesize`` for a discrete design,
by :func:`~fdcontrol.analysis.certify.certify` for the ZOH one), the sampled-data norm of the
continuous plant with the sampled controller, as certified bounds by lifting
(:func:`fdcontrol.analysis.sampled_data.sampled_data_norm`, relative width ``1e-6``; the
table shows the upper bound), the sampled loop's spectral radius, and, in the paper's
scenario (track input, faults f3 at 2 s and f4 at 6 s, the reproduction's seed), the RMS body
accelerations (m/s²) and the RMS residual error ``r - f`` (m) after :data:`SETTLING` s.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from fdcontrol.analysis.certify import certify
from fdcontrol.analysis.sampled_data import sampled_data_norm
from fdcontrol.errors import FdcontrolError
from fdcontrol.runtime.observer import continuous
from fdcontrol.synthesis.design import Design
from fdcontrol.systems import faults
from fdcontrol.systems.simulation import simulate, time_rms
from fdcontrol_railway import track
from fdcontrol_railway.rate_design import NOT_IN_DISCRETE, design_for_rate, rate_options
from fdcontrol_railway.report import INTERNAL, Section

#: The sample rates of the table (Hz).
RATES_HZ = (200.0, 500.0, 1000.0, 2000.0, 5000.0)
#: Oversampling factor ``N`` of the fast-sampling estimate that seeds the bounds' bisection.
OVERSAMPLING = 2
#: Seconds after the start left out of the residual error (the observer's transient).
SETTLING = 0.1


@dataclass
class RateRow(Section):
    """One controller at one rate (see the module docstring); ``error`` when it failed."""

    rate_hz: float
    dt: float
    controller: str
    gamma_discrete: float | None = None
    sampled_data_norm: float | None = None  # the certified upper bound
    sampled_data_lower: float | None = None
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
    options: dict
    left_out: list[str]
    oversampling: int
    regulated_names: list[str]
    rows: list[RateRow]
    seconds: float
    designs: dict = field(default_factory=dict, repr=False, metadata=INTERNAL)

    def markdown(self) -> list[str]:
        """The section of ``REPORT.md``."""
        head = (
            "| rate | controller | discrete γ | sampled-data norm (upper bound) | "
            "spectral radius | "
            "RMS body accel. (m/s²) | RMS r − f (m) | fastest mode (rad/s) |"
        )
        rows = [_markdown_row(r) for r in self.rows]
        return [
            "## Sample rates: continuous design + ZOH against a design for the rate",
            "",
            f"Discrete γ: per-sample ‖T_inf‖∞ with `plant.discretize(dt)`; sampled-data norm: "
            f"continuous plant and sampled controller, upper end of certified bounds by "
            f"lifting, 1e-6 wide (`fdcontrol.analysis.sampled_data`); discrete designs: "
            f"`design_for_rate` "
            f"({', '.join(f'{k}={v!r}' for k, v in self.options.items())}; α as "
            f"|z| <= e^(-α dt), ρ as |z − 1| <= ρ dt){_left_out(self.left_out)}. Paper "
            f"scenario; body accelerations "
            f"{', '.join(self.regulated_names)}. Computed in {self.seconds:.1f} s.",
            "",
            head,
            "|" + "---|" * 8,
            *rows,
            "",
        ]


def _left_out(names: list[str]) -> str:
    if not names:
        return ""
    return f", without {', '.join(names)} (not taken by the discrete synthesis yet)"


def _g(value, digits: int = 4) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def _markdown_row(r: RateRow) -> str:
    if r.error is not None:
        return f"| {r.rate_hz:g} Hz | {r.controller} | failed: {r.error} |||||||"
    accel = ", ".join(_g(v, 3) for v in r.rms_body_acceleration or [])
    resid = ", ".join(_g(v, 3) for v in r.rms_residual_error or [])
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


def evaluate(
    plant, controller, label: str, dt: float, scenario, fastest: float, gamma_discrete: float
) -> RateRow:
    """One row: sampled-data norm, stability and the scenario's RMS values beside the
    certified per-sample ``gamma_discrete``."""
    t, d, f = scenario
    sd = sampled_data_norm(plant, controller, dt, oversampling=OVERSAMPLING)
    row = RateRow(
        rate_hz=1.0 / dt,
        dt=dt,
        controller=label,
        gamma_discrete=gamma_discrete,
        sampled_data_norm=sd.upper,
        sampled_data_lower=sd.lower,
        spectral_radius=sd.spectral_radius,
        stable=bool(sd.spectral_radius < 1.0),
        controller_fastest_mode=fastest,
    )
    if not row.stable:
        return row
    sim = simulate(plant, controller, d, f, dt)
    after = t >= SETTLING
    row.rms_body_acceleration = time_rms(sim.z).tolist()
    row.rms_residual_error = time_rms(sim.r[after] - f[after]).tolist()
    return row


def zoh_row(plant, runtime_design: Design, dt: float, scenario) -> RateRow:
    """The continuous ``runtime_design`` through ZOH at ``dt``, certified per sample."""
    zoh = continuous(runtime_design.controller, "the ZOH row").discretize(dt)
    gamma = certify(plant.discretize(dt), zoh).gamma_verified
    return evaluate(
        plant, zoh, "continuous + ZOH", dt, scenario, runtime_design.fastest_mode, gamma
    )


def discrete_row(plant, dt: float, scenario, design: Design | None = None):
    """The design for the rate (``design``, or :func:`design_for_rate`) and its row; a row
    with ``error`` and no design when the synthesis failed."""
    if design is None:
        try:
            design = design_for_rate(plant, dt)
        except FdcontrolError as exc:
            message = str(exc).splitlines()[0]
            return RateRow(
                rate_hz=1.0 / dt, dt=dt, controller="discrete design", error=message
            ), None
    row = evaluate(
        plant,
        design.controller,
        "discrete design",
        dt,
        scenario,
        design.fastest_mode,
        design.gamma_verified,
    )
    row.design_seconds = design.diagnostics.timings["total"]
    return row, design


def rates_step(
    plant,
    runtime_design: Design,
    duration: float,
    seed: int,
    progress: Callable[[str], None],
    rates: tuple[float, ...] = RATES_HZ,
    designs: Mapping[float, Design] | None = None,
) -> RatesSection:
    """The table for ``rates`` (Hz): the continuous ``runtime_design`` through ZOH and a
    discrete design at each rate, in the scenario of ``duration`` s with track ``seed``.
    ``designs`` holds designs for a rate already made, by rate (Hz); they are used as they
    are (the shipped controller is not designed twice)."""
    t0 = time.perf_counter()
    rows, made = [], dict(designs or {})
    for rate in rates:
        dt = 1.0 / rate
        scenario = _scenario(dt, duration, seed)
        rows.append(zoh_row(plant, runtime_design, dt, scenario))
        row, made[rate] = discrete_row(plant, dt, scenario, made.get(rate))
        rows.append(row)
        progress(
            f"    {rate:g} Hz: discrete γ {_g(rows[-2].gamma_discrete)} (ZOH) vs "
            f"{_g(row.gamma_discrete)} (designed), sampled-data {_g(rows[-2].sampled_data_norm)}"
            f" vs {_g(row.sampled_data_norm)}"
        )
    return RatesSection(
        alpha=rate_options()["alpha"],
        options=rate_options(),
        left_out=list(NOT_IN_DISCRETE),
        oversampling=OVERSAMPLING,
        regulated_names=list(plant.regulated_names),
        rows=rows,
        seconds=time.perf_counter() - t0,
        designs=made,
    )
