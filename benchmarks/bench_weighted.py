"""Benchmark: the weighted railway design (24 states) designed and certified, beside baselines.

Run: ``python benchmarks/bench_weighted.py [--repeat 3] [--slicot-timeout 120]``.

Rows, all in this process (SLICOT in a spawned child with a time limit, timed inside it):

* ``synthesize_weighted``: Riccati γ-iteration, central controller, loop shift and the
  independent certificate of the weighted loop (the target is ≤ 5 s);
* ``certify_weighted`` alone (one H∞ norm of the 48-state weighted loop);
* ``hinfsyn (SB10AD)``: python-control's SLICOT synthesis on the same loop-shifted
  generalized plant, its controller certified by the same routine;
* ``synthesize (paper plant)``: the project's default design of the unweighted, literal
  paper plant (10 states), the baseline the weighted design replaces.

Nothing is asserted; timings are this machine's, on 2 shared cores. Best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from fdcontrol.errors import FdcontrolError
from fdcontrol.synthesis.delivery import with_free_gains
from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol.weighted.design import certify_weighted, synthesize_weighted
from fdcontrol_railway import paper_plant
from fdcontrol_railway.weighting import railway_weighted_plant

sys.path.insert(0, str(Path(__file__).resolve().parent))
from slicot_peer import hinfsyn_in_child


def best_of(repeat: int, run):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = run()
        times.append(time.perf_counter() - t0)
    return min(times), out


def slicot_row(wp, timeout: float, ours: float) -> str:
    """SB10AD on the loop-shifted plant; its controller is for y₀ = y − D u, certified on the
    loop-shifted augmented plant (the loop shift is exact, so the norm is the true one)."""
    aug = wp.augmented
    nu = wp.plant.nu
    res = hinfsyn_in_child(aug.generalized(), nu, timeout)
    if isinstance(res, str):
        return f"| hinfsyn (SB10AD), same plant | | | | {res} |"
    secs, gam, k = res
    controller = with_free_gains(k, np.zeros((k.n, nu)), np.zeros((aug.nf, nu)))
    shifted = type(aug)(**{**aug.__dict__, "D22": np.zeros_like(aug.D22)})
    try:
        cert = certify_weighted(shifted, controller)
        norm = f"{cert.gamma_verified:.6g}" if cert.stable else "unstable"
    except FdcontrolError as exc:
        norm = f"failed ({type(exc).__name__})"
    return f"| hinfsyn (SB10AD), same plant | {secs:.3f} | {gam:.6g} | {norm} | {secs / ours:.3g} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--slicot-timeout", type=float, default=120.0)
    args = parser.parse_args()
    wp = railway_weighted_plant(paper_plant("printed"))
    ours, design = best_of(args.repeat, lambda: synthesize_weighted(wp))
    cert_s, _ = best_of(args.repeat, lambda: certify_weighted(wp.augmented, design.controller))
    aug = wp.augmented
    print(
        f"weighted railway plant: {aug.A.shape[0]} states, {aug.B1.shape[1]} exogenous "
        f"inputs, {aug.C1.shape[0]} regulated outputs"
    )
    print("| method | seconds | γ | certified ‖loop‖∞ | time / synthesize_weighted |")
    print("|---|---|---|---|---|")
    print(
        f"| synthesize_weighted (design + certificate) | {ours:.3f} | {design.gamma:.6g} | "
        f"{design.gamma_verified:.6g} | 1 |"
    )
    print(f"| certify_weighted alone | {cert_s:.3f} | | | {cert_s / ours:.3g} |")
    print(slicot_row(wp, args.slicot_timeout, ours), flush=True)
    base_s, base = best_of(1, lambda: synthesize(paper_plant()))
    print(
        f"| synthesize (literal paper plant, 10 states) | {base_s:.3f} | {base.gamma:.6g} | "
        f"{base.gamma_verified:.6g} (T_inf, unweighted) | {base_s / ours:.3g} |"
    )
    print(f"timings of the weighted design: {design.timings}")


if __name__ == "__main__":
    main()
