"""Robustness over the operating range: body load and train speed (:func:`operating_range`).

The vehicle body mass varies with load from empty to crush-laden: :data:`LOADS` adds 0 to
40 % to the tare body mass of :class:`~fdcontrol_railway.vehicle.VehicleParams` (38 t; +40 %
is about 200 passengers of 75 kg), with the pitch inertia scaled alike (passengers spread
along the body; :func:`~fdcontrol_railway.vehicle.loaded_plant`, re-exported here). The speed
changes the track input (density ``2π² A_r v``) and the front-rear delay ``2 l / v``:
:data:`SPEEDS`. For a controller, each grid point gets

* certified closed-loop stability and γ: the independent H∞ norm of the weighted loop at
  that load with the track weight of that speed (:func:`~fdcontrol.weighted.design.
  certify_weighted`), front and rear track inputs independent;
* ``gamma_delayed``: the norm of the same loop with the rear track input the front one
  delayed by ``2 l / v`` (:func:`~fdcontrol_railway.weighting.delayed_weighted_norm`,
  a refined sweep: attained, so a lower bound, cross-checked by Padé models), the loop the
  vehicle really has; it may exceed γ by up to √2;
* ride comfort: the Wk-weighted RMS acceleration at the body centre and above the bogies
  (exact delay, :mod:`fdcontrol_railway.practical`);
* residual accuracy: the fault-free RMS residual error (m) and the static fault-tracking
  error ``max |T_rf(0) − I|``.

Three designs are compared: the nominal weighted design (empty body, 55 m/s) and two
multi-model designs (:mod:`fdcontrol.weighted.multimodel`) for :func:`design_vertices`, the
nominal point and every load at the highest speed (whose track weight bounds the lower
speeds' in the H∞ sense): one minimising the worst vertex alone, one keeping the nominal γ
within :data:`TRADEOFF_SLACK` of its optimum. The grid is a
sweep (:mod:`fdcontrol.sweep`): in-process by default, on Dask when asked.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fdcontrol.errors import SynthesisError
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.sweep import SweepTask, run_sweep
from fdcontrol.weighted.design import certify_weighted, synthesize_weighted
from fdcontrol.weighted.multimodel import MultiModelDesign, synthesize_multimodel
from fdcontrol_railway import track
from fdcontrol_railway.practical import Scenario, output_system, rms_values, with_sensor_noise
from fdcontrol_railway.report import INTERNAL, Section
from fdcontrol_railway.vehicle import loaded_plant
from fdcontrol_railway.weighting import (
    delayed_weighted_norm,
    railway_weighted_plant,
    sensor_noise,
)

#: Added body mass, fraction of tare: empty to crush-laden.
LOADS = (0.0, 0.1, 0.2, 0.3, 0.4)
#: Train speeds (m/s).
SPEEDS = (30.0, 55.0, 70.0)
#: The trade-off design's nominal slack β: ‖T_nominal‖∞ <= (1 + β) γ_opt.
TRADEOFF_SLACK = 0.2
#: Iterations of each multi-model design (the reproduce budget).
MULTIMODEL_ITERATIONS = 15
#: File name of the heat-map figure.
FIGURE = "operating_range.png"


@dataclass
class GridPoint(Section):
    """One (load, speed) point of one design (``report.json``: ``operating_range.*[]``)."""

    load: float
    speed: float
    stable: bool
    gamma: float
    comfort_wk_rms: list[float]
    residual_error_rms: list[float]
    static_tracking_error: float
    gamma_delayed: float


def grid_point(controller: ObserverController, load: float, speed: float) -> GridPoint:
    """Evaluate ``controller`` at one load (fraction) and speed (m/s)."""
    plant = loaded_plant(load)
    aug = railway_weighted_plant(plant, speed).augmented
    cert = certify_weighted(aug, controller)
    delayed = delayed_weighted_norm(aug, controller, speed)
    scenario = Scenario(speed=speed, noise=sensor_noise())
    p = with_sensor_noise(plant, scenario.noise)
    system = output_system(p, controller)
    comfort = rms_values(p, system, scenario, slice(0, p.nz), comfort=True)
    first_r = p.nz + p.nu + 2
    residual = rms_values(p, system, scenario, slice(first_r, None))
    a, b, c, d = system
    t_rf = c[first_r:] @ np.linalg.solve(-a, b[:, p.nd :]) + d[first_r:, p.nd :]
    return GridPoint(
        load=load,
        speed=speed,
        stable=cert.stable,
        gamma=cert.gamma_verified,
        comfort_wk_rms=comfort.tolist(),
        residual_error_rms=residual.tolist(),
        static_tracking_error=float(np.max(np.abs(t_rf - np.eye(p.nf)))),
        gamma_delayed=delayed.norm,
    )


@dataclass
class DesignRange(Section):
    """One design over the grid: its own γ bound, nominal and worst-case values."""

    name: str
    design_gamma: float
    nominal_gamma: float
    worst_gamma: float
    worst_point: list[float]
    nominal_comfort: float
    worst_comfort: float
    all_stable: bool
    seconds: float
    points: list[GridPoint]
    nominal_gamma_delayed: float
    worst_gamma_delayed: float
    worst_point_delayed: list[float]


@dataclass
class OperatingRangeSection(Section):
    """Nominal and multi-model designs over (load, speed) (key ``operating_range``)."""

    loads: list[float]
    speeds: list[float]
    nominal: DesignRange
    multimodel: DesignRange
    tradeoff: DesignRange
    tradeoff_slack: float
    multimodel_history: list[list[float]]
    figure: str = ""
    controllers: dict = field(default_factory=dict, repr=False, metadata=INTERNAL)

    def markdown(self) -> list[str]:
        """The section of ``REPORT.md``."""
        from fdcontrol_railway.studies.operating_report import operating_markdown

        return operating_markdown(self)


def point_summary(controller: ObserverController, load: float, speed: float) -> dict:
    """:func:`grid_point` as a JSON summary: the task function of the sweep."""
    return grid_point(controller, load, speed).as_dict()


def evaluate_grid(controller: ObserverController, scheduler: object = "serial") -> list[GridPoint]:
    """:func:`grid_point` at every (load, speed) of the grid, by
    :func:`fdcontrol.sweep.run_sweep` (``scheduler``: ``"serial"``, ``"local"`` for a
    Dask ``LocalCluster``, a scheduler address or a ``distributed.Client``).

    Raises
    ------
    SynthesisError
        A grid point failed (its error is in the message).
    """
    tasks = [
        SweepTask(args=(controller, load, speed), label={"load": load, "speed": speed})
        for load in LOADS
        for speed in SPEEDS
    ]
    results = run_sweep(point_summary, tasks, scheduler=scheduler)
    failed = [r for r in results if not r.ok]
    if failed:
        raise SynthesisError(f"grid point {failed[0].label} failed: {failed[0].error}")
    points = []
    for r in results:
        if not isinstance(r.value, dict):
            raise SynthesisError(f"grid point {r.label} returned no summary: {r.value!r}")
        points.append(GridPoint(**r.value))
    return points


def design_range(
    name: str, controller, design_gamma: float, seconds: float, scheduler: object = "serial"
) -> DesignRange:
    """Evaluate ``controller`` on the whole grid; nominal point: empty body at 55 m/s."""
    points = evaluate_grid(controller, scheduler)
    nominal = next(p for p in points if p.load == 0.0 and p.speed == track.TRAIN_SPEED)
    worst = max(points, key=lambda p: p.gamma)
    worst_delayed = max(points, key=lambda p: p.gamma_delayed)
    return DesignRange(
        name=name,
        design_gamma=design_gamma,
        nominal_gamma=nominal.gamma,
        worst_gamma=worst.gamma,
        worst_point=[worst.load, worst.speed],
        nominal_comfort=nominal.comfort_wk_rms[0],
        worst_comfort=max(p.comfort_wk_rms[0] for p in points),
        all_stable=all(p.stable for p in points),
        seconds=seconds,
        points=points,
        nominal_gamma_delayed=nominal.gamma_delayed,
        worst_gamma_delayed=worst_delayed.gamma_delayed,
        worst_point_delayed=[worst_delayed.load, worst_delayed.speed],
    )


def design_vertices() -> list:
    """The multi-model vertices: the nominal point (empty, 55 m/s) first, then every load
    of :data:`LOADS` at the highest speed."""
    points = [(0.0, track.TRAIN_SPEED)] + [(x, max(SPEEDS)) for x in LOADS]
    return [railway_weighted_plant(loaded_plant(x), v) for x, v in points]


def multimodel_range(name: str, design: MultiModelDesign, scheduler: object) -> DesignRange:
    """:func:`design_range` of a multi-model design (its bound: the worst vertex γ)."""
    return design_range(name, design.controller, design.worst_gamma, design.seconds, scheduler)


def operating_range(
    out_dir: Path | None = None, scheduler: object = "serial"
) -> OperatingRangeSection:
    """The three designs over the grid (and the heat map in ``out_dir`` if given); the grid
    runs on ``scheduler`` (see :func:`evaluate_grid`)."""
    nominal = synthesize_weighted(railway_weighted_plant(loaded_plant(0.0)))
    vertices = design_vertices()
    robust = synthesize_multimodel(vertices, max_iterations=MULTIMODEL_ITERATIONS)
    traded = synthesize_multimodel(
        vertices, nominal_slack=TRADEOFF_SLACK, max_iterations=MULTIMODEL_ITERATIONS
    )
    section = OperatingRangeSection(
        loads=list(LOADS),
        speeds=list(SPEEDS),
        nominal=design_range(
            "nominal (empty, 55 m/s)",
            nominal.controller,
            nominal.gamma,
            nominal.timings["total"],
            scheduler,
        ),
        multimodel=multimodel_range("multi-model (worst vertex)", robust, scheduler),
        tradeoff=multimodel_range(
            f"multi-model (nominal <= {1 + TRADEOFF_SLACK:g} γ_opt)", traded, scheduler
        ),
        tradeoff_slack=TRADEOFF_SLACK,
        multimodel_history=[[h.worst_gamma, h.nominal_gamma] for h in robust.history if h.accepted],
        controllers={
            "nominal": nominal.controller,
            "multimodel": robust.controller,
            "tradeoff": traded.controller,
        },
    )
    if out_dir is not None:
        from fdcontrol_railway.studies.operating_report import heat_map

        section.figure = str(heat_map(Path(out_dir) / FIGURE, section))
    return section
