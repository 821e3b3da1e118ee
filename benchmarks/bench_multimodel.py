"""Benchmark: multi-model designs of the weighted railway vehicle (24 states) against the
nominal design, nominal and worst-case γ in one run.

Run: ``python benchmarks/bench_multimodel.py [--iterations 40] [--fine 41] [--small-gain]``.

Vertices: the nominal point (empty, 55 m/s) and every load of the operating grid at 70 m/s
(``fdcontrol_railway.studies.operating_range.design_vertices``). Rows: the nominal weighted design,
the multi-model design minimising the worst vertex, the one with the nominal cap
``(1 + β) γ_opt`` for a few β (each with its start's nominal / worst γ), and
(``--small-gain``) the small-gain segment design. Each
controller is certified (independent H∞ norm of the weighted loop) at every vertex and on a
fine load grid at 70 m/s (``--fine`` loads from +0 to +40 %), which also checks between the
vertices. Nothing is asserted; timings are this machine's, on 2 shared cores.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fdcontrol.weighted.design import certify_weighted, synthesize_weighted
from fdcontrol.weighted.multimodel import synthesize_multimodel
from fdcontrol.weighted.small_gain import synthesize_small_gain
from fdcontrol_railway.studies.operating_range import LOADS, SPEEDS, design_vertices, loaded_plant
from fdcontrol_railway.weighting import railway_weighted_plant


def fine_worst(controller, loads) -> tuple[float, float, bool]:
    """Worst certified γ over ``loads`` at the highest speed, its load, all stable."""
    certs = [
        certify_weighted(railway_weighted_plant(loaded_plant(x), max(SPEEDS)).augmented, controller)
        for x in loads
    ]
    k = int(np.argmax([c.gamma_verified for c in certs]))
    return certs[k].gamma_verified, float(loads[k]), all(c.stable for c in certs)


def row(name: str, seconds: float, controller, vertices, loads) -> str:
    certs = [certify_weighted(v.augmented, controller) for v in vertices]
    worst = max(c.gamma_verified for c in certs)
    fine, at, stable = fine_worst(controller, loads)
    return (
        f"| {name} | {seconds:.2f} | {certs[0].gamma_verified:.4f} | {worst:.4f} | "
        f"{fine:.4f} (+{100 * at:.0f} %) | {'yes' if stable else 'NO'} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--iterations", type=int, default=40)
    parser.add_argument("--fine", type=int, default=41)
    parser.add_argument("--small-gain", action="store_true")
    args = parser.parse_args()
    vertices = design_vertices()
    loads = np.linspace(LOADS[0], LOADS[-1], args.fine)
    states = vertices[0].augmented.A.shape[0]
    print(
        f"vertices: {len(vertices)} (nominal point + {len(LOADS)} loads at {max(SPEEDS):g} "
        f"m/s), {states} states each; fine grid {args.fine} loads"
    )
    print(
        "| design | seconds | γ nominal (empty, 55 m/s) | γ worst vertex | γ worst fine grid "
        "(70 m/s) | stable on fine grid |"
    )
    print("|---|---|---|---|---|---|")
    t0 = time.perf_counter()
    nominal = synthesize_weighted(vertices[0])
    base = time.perf_counter() - t0
    print(row("nominal weighted", base, nominal.controller, vertices, loads), flush=True)
    for beta in (None, 0.1, 0.2, 0.3):
        t0 = time.perf_counter()
        d = synthesize_multimodel(vertices, nominal_slack=beta, max_iterations=args.iterations)
        secs = time.perf_counter() - t0
        accepted = sum(h.accepted for h in d.history)
        name = (
            f"multi-model β={beta} (start {d.start_certificates[0].gamma_verified:.4f} / "
            f"{d.start_worst_gamma:.4f}; {len(d.history)} it., {accepted} accepted)"
        )
        print(row(name, secs, d.controller, vertices, loads), flush=True)
        if beta is None:
            path = [
                (round(h.worst_gamma, 4), round(h.nominal_gamma, 4))
                for h in d.history
                if h.accepted
            ]
            print(f"  worst/nominal of accepted iterates: {path}")
            print(f"  time / nominal design {secs / base:.3g}")
    if args.small_gain:
        t0 = time.perf_counter()
        seg = [railway_weighted_plant(loaded_plant(x), max(SPEEDS)) for x in (LOADS[0], LOADS[-1])]
        sg = synthesize_small_gain(seg)
        print(
            row(
                f"small-gain segment (bound {sg.gamma:.4f})",
                time.perf_counter() - t0,
                sg.controller,
                vertices,
                loads,
            )
        )


if __name__ == "__main__":
    main()
