"""Benchmark: the discrete certificate of the 1 kHz paper loop, blocks one by one vs. together.

Run: ``python benchmarks/bench_certify.py [--repeat 5]``.

The loop is the reproduction's runtime design (synthesised first, about 20 s) through ZOH at
1 kHz on ``paper_plant().discretize(1e-3)``, the rate table's 1 kHz "continuous + ZOH" row.
In one process it times

- ``baseline``: the closed-loop poles and :func:`~fdcontrol.analysis.discrete_norms.dhinf_peak`
  of each of the four blocks of ``T_inf`` alone (each call finds the spectral radius,
  ``cond(I ± A)`` and the Cayley map of the same ``A`` again), as ``certify`` did;
- ``certify``: :func:`fdcontrol.analysis.certify.certify`, which maps ``A`` once for all blocks
  (:func:`~fdcontrol.analysis.discrete_norms.dhinf_peaks`);

checks that the norms agree, and prints the best of ``--repeat`` wall times and the ratio.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fdcontrol.analysis.certify import BLOCKS, certify
from fdcontrol.analysis.discrete_norms import dhinf_peak
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol_railway.reproduce import design_step, plants_step

DT = 1e-3


def best_seconds(f, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def block_by_block(plant, controller) -> list[float]:
    loop = closed_loop(plant, controller)
    loop.poles()
    return [dhinf_peak(*loop.block(o, i), dt=DT).norm for o, i in BLOCKS]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    plants = plants_step()
    controller = design_step(plants, lambda _m: None).design.controller.discretize(DT)
    plant = plants.plant.discretize(DT)
    base, norms = best_seconds(lambda: block_by_block(plant, controller), args.repeat)
    new, cert = best_seconds(lambda: certify(plant, controller), args.repeat)
    ours = [cert.gamma_verified, cert.hinf_zd, cert.hinf_zf, cert.hinf_e]
    worst = max(abs(a / b - 1) for a, b in zip(ours, norms, strict=True))
    n = closed_loop(plant, controller).A.shape[0]
    print(f"discrete certificate, 1 kHz paper loop ({n} states), best of {args.repeat}")
    print(f"{'path':<16} {'seconds':>9} {'ratio':>7}")
    print(f"{'block by block':<16} {base:9.4f} {1.0:7.2f}")
    print(f"{'certify':<16} {new:9.4f} {new / base:7.2f}")
    print(f"norms agree to {worst:.1e} (relative); gamma {cert.gamma_verified:.6g}")


if __name__ == "__main__":
    main()
