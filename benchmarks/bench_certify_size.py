"""Benchmark: the continuous certificate of closed loops of 20-120 states, main's against
today's, in one run.

Run: ``python benchmarks/bench_certify_size.py [--sizes 10 20 30 40 50 60] [--repeat 2]
[--baseline-rev 2eb3a2f] [--no-ill-conditioned]``.

Loops: ``bench_riccati.random_plant(n)`` (regular, a few unstable modes) with its Riccati
central controller at ``1.001 γ_opt`` (:func:`fdcontrol.synthesis.riccati.solve_riccati`),
``2n`` states; and (unless ``--no-ill-conditioned``) the random 60-state plant of
``bench_synthesis.random_plant(60, seed=60)``, whose Riccati controllers at ``(1 + δ) γ_opt``
(γ_opt ≈ 6.3e5) give 120-state loops with ``‖A‖`` up to 1e6 and poles below 5e3, where double
precision determines the norm only to 1e-3..1e-2.

- ``main``: the certificate as main computed it: :func:`~fdcontrol.systems.closed_loop.closed_loop`,
  its poles and main's ``hinf_peak`` of each of the four blocks, ``analysis/norms.py`` read from
  git at ``--baseline-rev`` (:mod:`main_baseline`) and imported beside the installed package;
- ``new``: :func:`fdcontrol.analysis.certify.certify` (one Schur form for the four blocks,
  plain evaluations by triangular solves, accurate ones by iterative refinement, BLAS on one
  thread inside).

Each row runs under two thread settings: the BLAS default (two threads on this machine; the
new certificate limits itself to one) and one thread for both (``threadpoolctl``), which
isolates the algorithm. Columns: best of ``--repeat`` wall times (a first run above
``--long`` seconds is not repeated), ratio main/new, the largest relative difference of the
four norms, the new certificate's ``uncertainty`` and whether it certifies ``γ`` (the
controller's level). Nothing is asserted.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_riccati
import bench_synthesis
from fdcontrol.analysis.certify import BLOCKS, certify
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.synthesis.riccati import solve_riccati
from fdcontrol.systems.closed_loop import closed_loop
from main_baseline import BASELINE_REV, module_at


def loops(sizes, ill_conditioned: bool) -> list[tuple[str, object, ObserverController, float]]:
    """``(label, plant, controller, γ)`` of each benchmark loop."""
    out = []
    for n in sizes:
        plant = bench_riccati.random_plant(n, n)
        sol = solve_riccati(bench_riccati.lmi_plant(plant))
        out.append((f"riccati n={n}", plant, bench_riccati.observer(sol.controller), sol.gamma))
    if ill_conditioned:
        plant = bench_synthesis.random_plant(60, seed=60)
        problem = bench_riccati.lmi_plant(plant)
        gamma_opt = solve_riccati(problem).gamma_opt
        for delta in (1e-3, 1e-2):
            sol = solve_riccati(problem, gamma=(1 + delta) * gamma_opt)
            label = f"synthesis n=60 δ={delta:g}"
            out.append((label, plant, bench_riccati.observer(sol.controller), sol.gamma))
    return out


def baseline_certificate(main_norms, plant, controller) -> list[float]:
    """The four norms as main's ``certify`` computed them (poles included in the time)."""
    loop = closed_loop(plant, controller)
    loop.poles()
    return [main_norms.hinf_peak(*loop.block(o, i)).norm for o, i in BLOCKS]


def best(f, f_args: tuple, repeat: int, long: float):
    """``(best seconds, last value)`` of ``repeat`` calls ``f(*f_args)`` (one call if the
    first exceeds ``long`` seconds)."""
    seconds, value = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        value = f(*f_args)
        seconds = min(seconds, time.perf_counter() - t0)
        if seconds > long:
            break
    return seconds, value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[10, 20, 30, 40, 50, 60])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--long", type=float, default=30.0, help="s; longer runs not repeated")
    parser.add_argument("--baseline-rev", default=BASELINE_REV)
    parser.add_argument("--no-ill-conditioned", action="store_true")
    args = parser.parse_args()
    main_norms = module_at("python/fdcontrol/analysis/norms.py", args.baseline_rev)
    print(f"baseline: analysis/norms.py at {args.baseline_rev}")
    print(
        "| loop | states | BLAS threads | main s | new s | main/new | max rel diff "
        "| uncertainty | certifies γ |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    timing = (args.repeat, args.long)
    for label, plant, k, gamma in loops(args.sizes, not args.no_ill_conditioned):
        n = plant.n + k.a.shape[0]
        for threads in ("default", "1"):
            limit = threadpool_limits(limits=1, user_api="blas") if threads == "1" else None
            try:
                old_s, old = best(baseline_certificate, (main_norms, plant, k), *timing)
                new_s, cert = best(certify, (plant, k), *timing)
            finally:
                if limit is not None:
                    limit.restore_original_limits()
            ours = [cert.gamma_verified, cert.hinf_zd, cert.hinf_zf, cert.hinf_e]
            diff = max(
                abs(a / b - 1) if np.isfinite(a * b) else np.inf
                for a, b in zip(ours, old, strict=True)
            )
            print(
                f"| {label} | {n} | {threads} | {old_s:.3f} | {new_s:.3f} | "
                f"{old_s / new_s:.1f} | {diff:.1e} | {cert.uncertainty:.1e} | "
                f"{cert.within(gamma)} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
