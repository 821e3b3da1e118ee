"""Benchmark of the tuner (``fdcontrol.tune``) beside today's engine, in one run.

Run: ``python benchmarks/bench_tune.py [--only stable compleib family] [--max-n 12]``.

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

Nothing is asserted; the machine may be shared, so read ratios of one run.
"""

from __future__ import annotations

import argparse
import sys
import time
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", default=["stable", "compleib", "family"])
    parser.add_argument("--max-n", type=int, default=12)
    args = parser.parse_args()
    if "stable" in args.only:
        stable_compensator()
    if "compleib" in args.only:
        compleib_rows(args.max_n)
    if "family" in args.only:
        railway_family()


if __name__ == "__main__":
    main()
