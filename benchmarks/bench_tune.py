"""Benchmark of the tuner (``fdcontrol.tune``) beside today's engine, in one run.

Run: ``python benchmarks/bench_tune.py [--only stable compleib family residual] [--max-n 12]
[--residual-extents 'every point' 'nominal point']``.

1. **Stable compensator**: the paper's runtime problem (α = 0.1, ρ = 100) at 1 kHz. Today's
   design for the rate (``design_for_rate``) is an unstable compensator; the tuner with
   ``ControllerPoles(max_radius=1)`` and the region as a ``Poles`` goal, started from that
   design and from the zero-order hold of the continuous runtime design, gives a certified
   stable compensator; printed: γ of each, the controller spectral radius, the ratio to the
   unconstrained γ.
2. **COMPleib**: one ``Gain`` objective over the whole T_inf on each problem of
   ``benchmarks/compleib`` up to ``--max-n`` states: the tuner's certified γ against
   ``synthesize``'s (it starts from that design, so it can only match or improve), ratio.
3. **A 16-point railway family**: the weighted railway plant at 4 loads × 4 speeds, one
   controller minimising the worst weighted norm: seconds, worst γ, against today's
   multi-model design (``synthesize_multimodel``) on the same plants.
4. **A hard bound on the residual channel** (issue 25, done-when item 2): on the operating
   grid of ``fdcontrol reproduce``'s robustness step (loads 0-40 % x speeds 30, 55, 70 m/s,
   15 points, the nominal point empty at 55 m/s among them), the tuner minimising the
   worst weighted-loop norm with ``Gain(("d", "f"), ("e",), bound=B)`` hard on every point,
   ``B`` = 1.2 x the nominal design's gain of that channel at the nominal point (and again
   with the sensor noise ``v`` in the channel), started from today's multi-model and nominal
   designs; the same with the bound hard on the nominal point only (``plants=(nominal,)``,
   the issue's "keeps the nominal residual error within 1.2x"; ``--residual-extents``);
   beside those two, made and measured as the robustness step makes and measures them
   (:mod:`fdcontrol_railway.studies.operating_range`): the fault-free residual error RMS at
   the nominal point (``grid_point``) and the worst certified weighted-loop γ over the grid
   (``certify_weighted``, the step's "γ worst"; 0.3332 in docs/weighted-design.md).
5. **A trade-off sweep** of that nominal-point bound (``fdcontrol.tuning.tradeoff``): from
   1.2 x the nominal design's value up to the multi-model design's in geometric steps, each
   tuning started from the previous one's controller, the first from the nominal design
   (``--tradeoff-steps``, ``--tradeoff-iterations``); ``--tradeoff-from multimodel``: the
   other way, tightening from the multi-model design.

Nothing is asserted; the machine may be shared, so read ratios of one run.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import compleib
from fdcontrol import SynthesisOptions, synthesize
from fdcontrol.errors import FdcontrolError
from fdcontrol.tuning import ControllerPoles, Gain, Poles, TuningError, tune
from fdcontrol.weighted.multimodel import synthesize_multimodel
from fdcontrol_railway import paper_plant
from fdcontrol_railway.rate_design import RUNTIME_OPTIONS, design_for_rate
from fdcontrol_railway.vehicle import loaded_plant
from fdcontrol_railway.weighting import railway_weighted_plant

WHOLE = Gain(("d", "f"), ("z", "e"), name="T_inf")


def stable_compensator() -> None:
    print("## 1. Stable compensator at 1 kHz (paper runtime problem, α = 0.1, ρ = 100)\n")
    plant = paper_plant()
    t0 = time.perf_counter()
    rate = design_for_rate(plant, 1e-3)
    t_rate = time.perf_counter() - t0
    continuous = synthesize(plant, options=SynthesisOptions(**RUNTIME_OPTIONS))
    held = continuous.controller.discretize(1e-3)
    goals = [WHOLE, ControllerPoles(max_radius=1.0), Poles(alpha=0.1, rho=100.0)]
    t0 = time.perf_counter()
    try:
        tuned = tune(plant, goals, dt=1e-3, start=[rate.controller, held])
    except TuningError as exc:
        tuned = exc.best
        print(f"not certified: {exc}")
    t_tune = time.perf_counter() - t0
    radius = float(np.max(np.abs(np.linalg.eigvals(tuned.controller.io_matrices()[0]))))
    print("| controller | γ per sample | controller spectral radius | certified | s |")
    print("|---|---|---|---|---|")
    print(
        f"| today: designed for 1 kHz | {rate.gamma_verified:.5f} | "
        f"{np.max(np.abs(rate.controller_poles)):.4f} | {rate.certified} | {t_rate:.1f} |"
    )
    print(
        f"| today: continuous design, ZOH | "
        f"{_gain_of(plant, held):.5f} | "
        f"{np.max(np.abs(held.poles())):.6f} | - | - |"
    )
    print(
        f"| tuned, ControllerPoles(max_radius=1) | {tuned.worst(0):.5f} | {radius:.6f} | "
        f"{tuned.certified} | {t_tune:.1f} |"
    )
    print(f"\nγ tuned / γ unconstrained design = {tuned.worst(0) / rate.gamma_verified:.4f}\n")


def _gain_of(plant, controller) -> float:
    from fdcontrol.analysis.certify import certify

    return certify(plant.discretize(controller.dt), controller).gamma_verified


def compleib_rows(max_n: int) -> None:
    print("## 2. One Gain goal reproduces synthesize's γ (COMPleib)\n")
    print("| problem | n | synthesize γ | tune γ | ratio | tune s |")
    print("|---|---|---|---|---|---|")
    ratios = []
    for name in compleib.names():
        plant = compleib.load_plant(name)
        if plant.n > max_n:
            continue
        try:
            design = synthesize(plant, require_certified=False)
        except FdcontrolError as exc:
            print(f"| {name} | {plant.n} | failed ({type(exc).__name__}) | - | - | - |")
            continue
        if not design.certified:
            print(f"| {name} | {plant.n} | not certified | - | - | - |")
            continue
        t0 = time.perf_counter()
        try:
            tuned = tune(plant, [WHOLE], start=design.controller)
            value = tuned.worst(0)
        except FdcontrolError as exc:
            print(f"| {name} | {plant.n} | {design.gamma_verified:.5g} | failed: {exc} | - | - |")
            continue
        seconds = time.perf_counter() - t0
        ratio = value / design.gamma_verified
        ratios.append(ratio)
        print(
            f"| {name} | {plant.n} | {design.gamma_verified:.6g} | {value:.6g} | "
            f"{ratio:.4f} | {seconds:.2f} |"
        )
    if ratios:
        print(f"\n{len(ratios)} problems: ratio max {max(ratios):.4f}, min {min(ratios):.4f}\n")


def railway_family() -> None:
    print("## 3. A 16-point railway family (4 loads x 4 speeds), one controller\n")
    loads, speeds = (0.0, 0.133, 0.267, 0.4), (30.0, 43.3, 56.7, 70.0)
    plants = [railway_weighted_plant(loaded_plant(L), v) for L in loads for v in speeds]
    t0 = time.perf_counter()
    mm = synthesize_multimodel(plants, max_iterations=15)
    t_mm = time.perf_counter() - t0
    everything = Gain(("d", "v", "f"), ("z", "u", "e"), name="weighted loop")
    t0 = time.perf_counter()
    tuned = tune(plants, [everything], start=mm.controller, max_iterations=30)
    t_tune = time.perf_counter() - t0
    t0 = time.perf_counter()
    cold = tune(plants, [everything], max_iterations=30)
    t_cold = time.perf_counter() - t0
    print("| design | worst γ over 16 points | s |")
    print("|---|---|---|")
    print(f"| today: synthesize_multimodel (15 iterations) | {mm.worst_gamma:.5f} | {t_mm:.1f} |")
    print(f"| tune, from the multi-model design | {tuned.worst(0):.5f} | {t_tune:.1f} |")
    print(f"| tune, from the nominal design | {cold.worst(0):.5f} | {t_cold:.1f} |")
    print()


def _block_gain(aug, controller, groups) -> float:
    """H∞ norm (Hamiltonian) of ``W_e e`` from the input ``groups`` of the weighted loop,
    from the signal equations (:func:`~fdcontrol.weighted.design.weighted_loop`), not the
    tuner's own loop."""
    from fdcontrol.analysis.norms import hinf_peak
    from fdcontrol.weighted.design import weighted_loop

    loop = weighted_loop(aug, controller)
    rows = aug.rows("e")
    cols = np.r_[tuple(aug.columns(g) for g in groups)]
    return hinf_peak(loop.A, loop.B[:, cols], loop.C[rows], loop.D[rows][:, cols]).norm


#: The residual channels bounded in section 4: the issue's (track and faults) and the same
#: with the sensor noise, which drives most of the nominal design's residual error.
RESIDUAL_CHANNELS = (("d", "f"), ("d", "v", "f"))
#: Where section 4's bound is hard: on every point of the grid, or on the nominal point only
#: (``Gain(..., plants=(nominal,))``, systune's ``Models``; the issue's "keeps the nominal
#: residual error within 1.2x").
RESIDUAL_EXTENTS = ("every point", "nominal point")


def _tuned_row(plants, nominal, multimodel, channel, bound, home, extent, max_iterations):
    chosen = None if extent == "every point" else (home,)
    goals = [
        Gain(("d", "v", "f"), ("z", "u", "e"), name="weighted loop"),
        Gain(channel, ("e",), bound=bound, name="residual", plants=chosen),
    ]
    t0 = time.perf_counter()
    try:
        tuned = tune(plants, goals, start=[multimodel, nominal], max_iterations=max_iterations)
        failure = ""
    except TuningError as exc:
        tuned, failure = exc.best, str(exc)
    seconds = time.perf_counter() - t0
    accepted = sum(h.accepted for h in tuned.history)
    note = (
        f"tune, bound on ({', '.join(channel)}) -> e at {extent}: {len(tuned.history)} "
        f"iterations ({accepted} accepted), stopped: {tuned.stop_reason}"
        + (f"; {failure}" if failure else "")
    )
    name = (
        f"tune, {len(plants)} points, ‖W_e T_e,({','.join(channel)})‖∞ <= {bound:.4g} at {extent}"
    )
    return (name, tuned.controller, "yes" if tuned.certified else "NO", seconds), note


def _measure(plants, controller) -> tuple[np.ndarray, list]:
    """Sections 4 and 5's measures of a design, as the robustness step takes them: the
    fault-free residual error RMS at the nominal point (mm, front / rear; ``grid_point``) and
    its weighted-loop certificate on every plant of the grid (``certify_weighted``)."""
    from fdcontrol.weighted.design import certify_weighted
    from fdcontrol_railway import track
    from fdcontrol_railway.studies.operating_range import grid_point

    error = 1e3 * np.asarray(grid_point(controller, 0.0, track.TRAIN_SPEED).residual_error_rms)
    return error, [certify_weighted(p.augmented, controller) for p in plants]


@dataclass(frozen=True)
class _Grid:
    """Sections 4 and 5's operating grid and today's two designs on it, with their seconds
    and their measures (:func:`_measure`)."""

    points: list
    plants: list
    home: int
    nominal: object
    nominal_seconds: float
    multimodel: object
    multimodel_seconds: float
    nominal_measure: tuple
    multimodel_measure: tuple

    @property
    def base_error(self) -> float:
        """The nominal design's larger residual error RMS (mm): the ratios' base."""
        return float(np.max(self.nominal_measure[0]))

    @property
    def base_gamma(self) -> float:
        """Today's multi-model design's γ worst over the grid: the ratios' base."""
        return max(c.gamma_verified for c in self.multimodel_measure[1])


@functools.cache
def _grid() -> _Grid:
    """The robustness step's grid and its nominal and multi-model designs, made as
    :mod:`fdcontrol_railway.studies.operating_range` makes them (once for both sections)."""
    from fdcontrol.weighted.design import synthesize_weighted
    from fdcontrol_railway import track
    from fdcontrol_railway.studies.operating_range import (
        LOADS,
        MULTIMODEL_ITERATIONS,
        SPEEDS,
        design_vertices,
    )

    points = [(x, v) for x in LOADS for v in SPEEDS]
    plants = [railway_weighted_plant(loaded_plant(x), v) for x, v in points]
    t0 = time.perf_counter()
    nominal = synthesize_weighted(railway_weighted_plant(loaded_plant(0.0))).controller
    t_nominal = time.perf_counter() - t0
    t0 = time.perf_counter()
    multimodel = synthesize_multimodel(design_vertices(), max_iterations=MULTIMODEL_ITERATIONS)
    t_mm = time.perf_counter() - t0
    home = points.index((0.0, track.TRAIN_SPEED))
    measures = (_measure(plants, nominal), _measure(plants, multimodel.controller))
    return _Grid(points, plants, home, nominal, t_nominal, multimodel, t_mm, *measures)


def residual_bound(max_iterations: int, extents=RESIDUAL_EXTENTS) -> None:
    from fdcontrol_railway import track
    from fdcontrol_railway.studies.operating_range import (
        LOADS,
        MULTIMODEL_ITERATIONS,
        SPEEDS,
        design_vertices,
    )

    print("## 4. A hard bound on the residual channel (issue 25, item 2)\n")
    grid = _grid()
    plants, home, nominal, multimodel = grid.plants, grid.home, grid.nominal, grid.multimodel
    t_nominal, t_mm = grid.nominal_seconds, grid.multimodel_seconds
    rows = [
        ("today: nominal weighted design (empty, 55 m/s)", nominal, "-", t_nominal),
        (
            f"today: multi-model, {len(design_vertices())} vertices "
            f"({MULTIMODEL_ITERATIONS} iterations)",
            multimodel.controller,
            "-",
            t_mm,
        ),
    ]
    notes, cases = [], []
    for extent in extents:
        for channel in RESIDUAL_CHANNELS:
            bound = 1.2 * _block_gain(plants[home].augmented, nominal, channel)
            row, note = _tuned_row(
                plants, nominal, multimodel.controller, channel, bound, home, extent, max_iterations
            )
            rows.append(row)
            notes.append(note)
            cases.append((channel, extent))
    measured = []
    for index, (name, k, certified, seconds) in enumerate(rows):
        known = (grid.nominal_measure, grid.multimodel_measure)
        error, gamma = known[index] if index < len(known) else _measure(plants, k)
        gains = [[_block_gain(p.augmented, k, c) for p in plants] for c in RESIDUAL_CHANNELS]
        measured.append((name, error, gamma, gains, certified, seconds))
    base_error, base_gamma = grid.base_error, grid.base_gamma
    print(
        f"Grid: loads {', '.join(f'{x:g}' for x in LOADS)} x speeds "
        f"{', '.join(f'{v:g}' for v in SPEEDS)} m/s ({len(plants)} points, all of them design "
        "points of the tuner). Residual error: fault-free RMS of r - f at the nominal point "
        f"(empty, {track.TRAIN_SPEED:g} m/s; track with the exact front-rear delay + sensor "
        "noise; front / rear), ratio of the larger to the nominal design's. γ worst: the "
        "largest certified weighted-loop norm over the grid (the robustness step's "
        '"γ worst"). Gains ‖W_e T_e,(d,f)‖∞ and ‖W_e T_e,(d,v,f)‖∞ (v: sensor noise) at the '
        "nominal point / worst over the grid; each tuned design's bound is 1.2 x the "
        "nominal design's gain of its channel at the nominal point, hard on every point or on "
        "the nominal point only (as the row says).\n"
    )
    print(
        "| design | residual error RMS (mm) | / nominal design | gain (d,f)→e nominal / worst "
        "| gain (d,v,f)→e nominal / worst | γ worst | / today's multi-model | stable on the "
        "grid | certified | s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    verdicts = []
    for name, error, certs, gains, certified, seconds in measured:
        gamma = max(c.gamma_verified for c in certs)
        ratios = (float(np.max(error)) / base_error, gamma / base_gamma)
        verdicts.append(ratios)
        cells = " | ".join(f"{g[home]:.3g} / {max(g):.3g}" for g in gains)
        print(
            f"| {name} | {error[0]:.4g} / {error[1]:.4g} | {ratios[0]:.3f} | {cells} | "
            f"{gamma:.4f} | {ratios[1]:.3f} | {'yes' if all(c.stable for c in certs) else 'NO'} "
            f"| {certified} | {seconds:.1f} |"
        )
    print()
    for note, ((channel, extent), ratios) in zip(
        notes, zip(cases, verdicts[2:], strict=True), strict=True
    ):
        met = ratios[0] <= 1.2 and ratios[1] <= 1.1
        print(
            f"- {note}\n  item 2 with the bound on ({', '.join(channel)}) -> e at {extent} "
            "(residual error <= 1.2 x the nominal design's, γ worst <= 1.1 x today's "
            f"multi-model): {'met' if met else 'NOT met'} (ratios {ratios[0]:.3f}, "
            f"{ratios[1]:.3f})"
        )
    print()


def residual_tradeoff(max_iterations: int, steps: int, origin: str = "nominal") -> None:
    """Section 5: the nominal-point residual bound swept between item 2's (1.2 x the nominal
    design's) and today's multi-model design's value, ``fdcontrol.tuning.tradeoff``:
    loosening from the nominal design (``origin="nominal"``) or tightening from the
    multi-model design (``"multimodel"``)."""
    from fdcontrol.tuning import tradeoff

    print("## 5. A trade-off sweep of the nominal residual bound (issue 25, item 2)\n")
    grid = _grid()
    plants, home, nominal, multimodel = grid.plants, grid.home, grid.nominal, grid.multimodel
    channel = ("d", "f")
    target = 1.2 * _block_gain(plants[home].augmented, nominal, channel)
    first = _block_gain(plants[home].augmented, multimodel.controller, channel)
    # origin "nominal": from the tight end, where the nominal design meets the bound,
    # loosening, so every tuning starts from a controller that meets its bound; "multimodel":
    # tightening from the multi-model design, which misses the tight bounds 400-fold
    bounds = list(np.geomspace(target, first, steps))
    start = nominal
    if origin == "multimodel":
        bounds, start = bounds[::-1], multimodel.controller
    goals = [
        Gain(("d", "v", "f"), ("z", "u", "e"), name="weighted loop"),
        Gain(channel, ("e",), bound=first, name="residual", plants=(home,)),
    ]
    t0 = time.perf_counter()
    sweep = tradeoff(plants, goals, 1, bounds, start=start, max_iterations=max_iterations)
    seconds = time.perf_counter() - t0
    base_error, base_gamma = grid.base_error, grid.base_gamma
    print(
        f"Grid and measures as in section 4. Bound on ‖W_e T_e,(d,f)‖∞ at the nominal point "
        f"only, between 1.2 x the nominal design's ({target:.4g}) and today's multi-model "
        f"design's value ({first:.4g}) in {steps} geometric steps, in the order of the rows, "
        f"each tuning ({max_iterations} iterations) started from the previous one's controller "
        f"and the {origin} design; {seconds:.1f} s in all.\n"
    )
    print(
        "| bound | certified | gain at the nominal point | residual error RMS (mm) | "
        "/ nominal design | γ worst | / today's multi-model | stop |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for p in sweep:
        error, certs = _measure(plants, p.tuned.controller)
        gamma = max(c.gamma_verified for c in certs)
        print(
            f"| {p.bound:.4g} | {'yes' if p.certified else 'NO'} | {p.value:.4g} | "
            f"{error[0]:.4g} / {error[1]:.4g} | {float(np.max(error)) / base_error:.3f} | "
            f"{gamma:.4f} | {gamma / base_gamma:.3f} | {p.tuned.stop_reason} |"
        )
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--only", nargs="+", default=["stable", "compleib", "family", "residual", "tradeoff"]
    )
    parser.add_argument("--max-n", type=int, default=12)
    parser.add_argument("--residual-iterations", type=int, default=60)
    parser.add_argument(
        "--residual-extents", nargs="+", choices=RESIDUAL_EXTENTS, default=list(RESIDUAL_EXTENTS)
    )
    parser.add_argument("--tradeoff-iterations", type=int, default=20)
    parser.add_argument("--tradeoff-steps", type=int, default=6)
    parser.add_argument("--tradeoff-from", choices=("nominal", "multimodel"), default="nominal")
    args = parser.parse_args()
    if "stable" in args.only:
        stable_compensator()
    if "compleib" in args.only:
        compleib_rows(args.max_n)
    if "family" in args.only:
        railway_family()
    if "residual" in args.only:
        residual_bound(args.residual_iterations, tuple(args.residual_extents))
    if "tradeoff" in args.only:
        residual_tradeoff(args.tradeoff_iterations, args.tradeoff_steps, args.tradeoff_from)


if __name__ == "__main__":
    main()
