"""Benchmark: pole-region LMI designs, the Schur-complement IPM against main's paths.

Run: ``python benchmarks/bench_region.py [--repeat 3] [--sizes 20] [--alpha 0.1] [--rho 100]``.

The paper plant's α/ρ design (``Re λ <= -α``, ``|λ| <= ρ``, the runtime design's region) is
synthesised end to end (``synthesize``: rebalance, γ minimisation in the region, back-off,
reconstruction, certificate) by

* ``main cvxpy``: the runtime design's options (``fdcontrol_railway.rate_design.
  RUNTIME_OPTIONS``: cvxpy/Clarabel, 1 % back-off, feasibility conditioning), the path the
  issue measured at 4.9-9 s;
* ``main conic``: the same options on the direct Clarabel formulation, with
  ``conic.REGION_IPM = False``, which is main's code path of ``conic.solve_lmi12``;
* ``Schur IPM``: the same options with ``conic.REGION_IPM = True`` (this branch: the region
  solves by :mod:`fdcontrol.synthesis.sdp`, the back-off warm-started from the γ
  minimisation's iterates);

and the same three with ``synthesize``'s default back-off and conditioning (``"auto"``,
``"xy-bound"``). Each design runs ``--repeat`` times with the assembly cache cleared; the
table gives the median wall time, the solve steps' seconds and iterations (from the
attempts of the last run), γ_min, γ, the certificate's γ, the closed-loop pole extremes and
the ratio of the baseline's median to this row's. ``--sizes`` adds random plants of
``bench_synthesis.py`` (region ``α = 0.1``, ``ρ = 10``) designed once by the two conic paths
(main's Clarabel solves limited to ``--time-limit`` seconds each; cvxpy left out). Nothing
is asserted; the machine may be shared (its load average is printed), so read the ratios
of one run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from fdcontrol.errors import SynthesisError
from fdcontrol.synthesis import conic
from fdcontrol.synthesis.options import SynthesisOptions
from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol_railway.rate_design import RUNTIME_OPTIONS
from fdcontrol_railway.vehicle import paper_plant

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_synthesis import random_plant

#: (label, options over the region, conic.REGION_IPM) per path.
PATHS = (
    ("main cvxpy", {"backend": "cvxpy"}, False),
    ("main conic (Clarabel)", {"backend": "conic"}, False),
    ("Schur IPM (this branch)", {"backend": "conic"}, True),
)


def load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def design(plant, options: dict, ipm: bool) -> dict:
    """One design with the assembly cache cleared: seconds, and what the table shows."""
    conic.clear_cache()
    conic.REGION_IPM = ipm
    t0 = time.perf_counter()
    try:
        d = synthesize(plant, options=SynthesisOptions(**options))
    except SynthesisError as exc:
        return {"wall": time.perf_counter() - t0, "error": str(exc).splitlines()[0][:60]}
    finally:
        conic.REGION_IPM = True
    wall = time.perf_counter() - t0
    poles = d.closed_loop_poles
    steps = [
        f"{a.seconds:.2f}{'' if a.outcome == 'solved' else '✗'}" for a in d.diagnostics.attempts
    ]
    return {
        "wall": wall,
        "steps": " + ".join(steps),
        "iters": d.diagnostics.iterations,
        "gamma_min": d.gamma_min,
        "gamma": d.gamma,
        "verified": d.gamma_verified,
        "certified": d.certified,
        "max_re": float(np.max(poles.real)),
        "max_abs": float(np.max(np.abs(poles))),
        "error": "",
    }


def row(label: str, runs: list[dict], base: float | None) -> str:
    wall = statistics.median(r["wall"] for r in runs)
    r = runs[-1]
    ratio = f"{base / wall:.1f}x" if base else "1 (baseline)"
    if r["error"]:
        return f"| {label} | {wall:.2f} | failed: {r['error']} | | | | | | | {ratio} |"
    cert = f"{r['verified']:.5g}" + ("" if r["certified"] else " (NOT certified)")
    return (
        f"| {label} | {wall:.2f} | {r['steps']} | {r['iters']} | {r['gamma_min']:.5g} "
        f"| {r['gamma']:.5g} | {cert} | {r['max_re']:.4g} | {r['max_abs']:.4g} | {ratio} |"
    )


HEADER = (
    "| path | wall (s, median) | attempts (s; ✗ failed) | iterations | γ_min | γ | certified γ "
    "| max Re λ_cl | max abs(λ_cl) | speed-up vs baseline |\n" + "|---" * 10 + "|"
)


def table(plant, region: dict, extra: dict, repeat: int, limit: float | None, paths=PATHS) -> None:
    print(HEADER)
    base = None
    for label, over, ipm in paths:
        options = {**region, **extra, **over}
        if limit is not None and not ipm and over["backend"] == "conic":
            options["solver_options"] = {"time_limit": limit}
        runs = [design(plant, options, ipm) for _ in range(repeat)]
        print(row(label, runs, base), flush=True)
        if base is None:
            base = statistics.median(r["wall"] for r in runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--alpha", type=float, default=0.1)
    parser.add_argument("--rho", type=float, default=100.0)
    parser.add_argument("--sizes", type=int, nargs="*", default=[])
    parser.add_argument("--time-limit", type=float, default=600.0)
    args = parser.parse_args()
    runtime = {k: v for k, v in RUNTIME_OPTIONS.items() if k not in ("alpha", "rho")}
    region = {"alpha": args.alpha, "rho": args.rho}
    plant = paper_plant()
    print(f"load average before: {load()}\n")
    print(f"Paper plant, α = {args.alpha:g} 1/s, ρ = {args.rho:g} rad/s, runtime options\n")
    table(plant, region, {**runtime, "method": "lmi"}, args.repeat, None)
    print(f"\nload average: {load()}\n")
    print("Paper plant, same region, synthesize's default back-off and conditioning\n")
    table(plant, region, {"method": "lmi"}, args.repeat, None)
    print(f"\nload average: {load()}")
    for n in args.sizes:
        print(f"\nRandom plant n = {n} (seed 1), α = 0.1, ρ = 10, runtime options\n")
        extra = {**runtime, "method": "lmi", "backend": "conic"}
        region_n = {"alpha": 0.1, "rho": 10.0}
        table(random_plant(n, 1), region_n, extra, 1, args.time_limit, PATHS[1:])
        print(f"\nload average: {load()}")


if __name__ == "__main__":
    main()
