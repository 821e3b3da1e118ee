"""How γ grows as the closed-loop poles are confined (decay rate α, disc radius ρ).

Run: ``python benchmarks/gamma_vs_rho.py [--alpha 0.1] [--rho 1e4 3e3 1e3 300 100 50]``.
For each region: the LMI minimum γ, the certified design's γ, its closed-loop pole extremes,
the controller's fastest mode, and the spectral radius of the sampled-data loop at 1 kHz
(plant under ZOH + the ZOH-discretised controller; stable when < 1). Prints Markdown. The
designs are LMI (12) by the reproduction's reference formulation
(``fdcontrol_railway.readings.LMI_OPTIONS``: cvxpy, Clarabel, 1 % back-off), the method of
``docs/reproduction.md``'s tables, not ``synthesize``'s default path.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fdcontrol.analysis.sampled_loop import spectral_radius
from fdcontrol.errors import SynthesisError
from fdcontrol.synthesis.options import SynthesisOptions
from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol_railway.readings import LMI_OPTIONS
from fdcontrol_railway.vehicle import paper_plant


def row(plant, alpha, rho, dt_runtime) -> str:
    t0 = time.perf_counter()
    try:
        d = synthesize(plant, options=SynthesisOptions(**LMI_OPTIONS, alpha=alpha, rho=rho))
    except SynthesisError as exc:
        wall = time.perf_counter() - t0
        return f"| {alpha} | {rho} | failed: {str(exc)[:70]} | | | | | | | {wall:.1f} |"
    poles = d.closed_loop_poles
    k_poles = d.controller_poles
    sr = spectral_radius(plant, d.controller, dt_runtime)
    radius = f"{sr:.9f}" if sr < 1e3 else f"{sr:.3g}"
    return (
        f"| {alpha if alpha is not None else '—'} | {rho if rho is not None else '∞'} "
        f"| {d.gamma_min:.4g} | {d.gamma_verified:.4g} | {np.max(np.abs(poles)):.4g} "
        f"| {-np.max(poles.real):.3g} | {d.fastest_mode:.4g} | {np.max(k_poles.real):.3g} "
        f"| {radius}{' (unstable)' if sr >= 1 else ''} | {time.perf_counter() - t0:.1f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--alpha", type=float, default=None)
    parser.add_argument("--rho", type=float, nargs="*", default=[None, 1e4, 3e3, 1e3, 300, 100, 50])
    parser.add_argument("--dt", type=float, default=1e-3, help="runtime sample time (s)")
    args = parser.parse_args()
    plant = paper_plant()
    print(
        f"| α (1/s) | ρ (rad/s) | γ_min | γ verified | max abs(λ_cl) | min decay -Re λ_cl "
        f"| controller fastest mode (rad/s) | controller max Re λ | spectral radius at "
        f"dt = {args.dt:g} s | time (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for rho in args.rho:
        print(row(plant, args.alpha, rho, args.dt), flush=True)


if __name__ == "__main__":
    main()
