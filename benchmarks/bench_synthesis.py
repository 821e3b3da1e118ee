"""Benchmark: synthesize + certify on the paper plant and on random plants, Clarabel vs SCS.

Run: ``python benchmarks/bench_synthesis.py [--sizes 10 20 40] [--solvers CLARABEL SCS]``.
Prints one row per (plant, solver): γ_min, γ, γ verified, certified, and seconds spent.
SCS is capped at ``--scs-max-iters`` iterations per solve (default 20000) to bound the run.
The target is the paper plant designed and certified in under 1 s; nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fdcontrol.design.synthesis import synthesize
from fdcontrol.errors import SynthesisError
from fdcontrol.model.plant import Plant
from fdcontrol.paper.railway import paper_plant


def random_plant(n: int, seed: int) -> Plant:
    """A random plant with a few unstable modes, 2 controls, 3 sensors, 2 sensor faults."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n)) / np.sqrt(n) - 0.3 * np.eye(n)
    plant = Plant(
        A=a,
        B=rng.standard_normal((n, 2)),
        Bd=rng.standard_normal((n, 2)),
        C=rng.standard_normal((3, n)),
        Dd=0.1 * rng.standard_normal((3, 2)),
        Cz=rng.standard_normal((2, n)),
        Dz=np.eye(2),
        Df=np.zeros((3, 0)),
        name=f"random n={n}",
    ).with_sensor_faults([0, 1])
    assert plant.is_stabilizable() and plant.is_detectable()
    return plant


def run_case(plant: Plant, solver: str, scs_max_iters: int) -> str:
    t0 = time.perf_counter()
    options = {"max_iters": scs_max_iters} if solver == "SCS" else None
    try:
        d = synthesize(plant, solver=solver, solver_options=options, require_certified=False)
    except SynthesisError as exc:
        wall = time.perf_counter() - t0
        return f"| {plant.name} | {solver} | failed: {str(exc)[:60]} | | | | {wall:.2f} |"
    wall = time.perf_counter() - t0
    return (
        f"| {plant.name} | {solver} | {d.gamma_min:.5g} | {d.gamma:.5g} | {d.gamma_verified:.5g} "
        f"| {'yes' if d.certified else 'NO'} | {wall:.2f} (solve {d.timings['solve']:.2f}, "
        f"{d.iterations} it) |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="*", default=[10, 20, 40])
    parser.add_argument("--solvers", nargs="*", default=["CLARABEL", "SCS"])
    parser.add_argument(
        "--scs-max-iters", type=int, default=20000, help="SCS iteration cap per solve"
    )
    args = parser.parse_args()
    plants = [paper_plant()] + [random_plant(n, seed=n) for n in args.sizes]
    print("| plant | solver | γ_min (LMI) | γ (back-off 1 %) | γ verified | certified | seconds |")
    print("|---|---|---|---|---|---|---|")
    for plant in plants:
        for solver in args.solvers:
            print(run_case(plant, solver, args.scs_max_iters), flush=True)


if __name__ == "__main__":
    main()
