"""Benchmark: the scheduled controller's cost per sample beside the unscheduled step, one run.

Run: ``python benchmarks/bench_scheduled.py [--samples 1000000] [--repeats 5] [--breakpoints 9]``.

Each size (the paper's n = 10, nu = 2, ny = 4, nr = 2, and a railway-sized n = 40, nu = 4,
ny = 8, nr = 4) gets a schedule of random stable ZOH controllers (dt = 1 ms) over
``--breakpoints`` breakpoints in [0, 0.4]. In one process, interleaved, the best of
``--repeats`` batch calls over the same white-noise input (the GIL released, no per-sample
Python) of:

- ``plain``: ``DiscreteController.run`` of the first breakpoint's controller (the baseline);
- ``at a breakpoint``: the schedule with θ on a breakpoint (the breakpoint's fused step);
- ``clamped``: θ beyond the last breakpoint (the same step, plus the clamp count);
- ``constant θ``: θ fixed between two breakpoints (interpolated once, then two stages);
- ``varying θ``: a new θ every sample, a random walk over the range (one interpolation
  per sample: the worst case);

and prints ns per sample and the ratio to ``plain``. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fdcontrol.runtime import ScheduledDiscreteController
from fdcontrol.runtime.observer import ObserverController

DT = 1e-3
SIZES = {"paper (10, 2, 4, 2)": (10, 2, 4, 2), "railway-sized (40, 4, 8, 4)": (40, 4, 8, 4)}


def random_controller(rng: np.random.Generator, dims) -> ObserverController:
    n, nu, ny, nr = dims
    a = rng.standard_normal((n, n))
    b_u = rng.standard_normal((n, nu))
    c = rng.standard_normal((nu, n)) / np.sqrt(n)
    shift = np.max(np.linalg.eigvals(a + b_u @ c).real) + 1.0
    return ObserverController(
        a=a - shift * np.eye(n),
        b_u=b_u,
        b_y=rng.standard_normal((n, ny)),
        c=c,
        d=rng.standard_normal((nu, ny)),
        c_r=rng.standard_normal((nr, n)),
        d_ru=rng.standard_normal((nr, nu)),
        d_ry=rng.standard_normal((nr, ny)),
    )


def best(run, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--breakpoints", type=int, default=9)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(
        f"{args.samples} samples, best of {args.repeats}, {args.breakpoints} breakpoints, "
        f"dt = {DT} s"
    )
    print(f"{'size':<28} {'variant':<18} {'ns/sample':>10} {'vs plain':>9}")
    for label, dims in SIZES.items():
        b = np.linspace(0.0, 0.4, args.breakpoints)
        ks = [random_controller(rng, dims).discretize(DT) for _ in b]
        sched = ScheduledDiscreteController(b, ks)
        y = rng.standard_normal((args.samples, dims[2]))
        walk = np.clip(np.abs(0.2 + np.cumsum(rng.normal(0, 0.002, args.samples))), 0.0, 0.4)
        thetas = {
            "at a breakpoint": np.full(args.samples, b[0]),
            "clamped": np.full(args.samples, 1.0),
            "constant θ": np.full(args.samples, 0.5 * (b[0] + b[1])),
            "varying θ": walk,
        }
        variants = {"plain": lambda k=ks[0], y=y: k.run(y)}
        for name, theta in thetas.items():
            variants[name] = lambda theta=theta, s=sched, y=y: s.run(y, theta)
        for run in variants.values():  # warm up
            run()
        seconds = {name: [] for name in variants}
        for _ in range(args.repeats):
            for name, run in variants.items():
                seconds[name].append(best(run, 1))
        base = min(seconds["plain"])
        for name, times in seconds.items():
            t = min(times)
            print(f"{label:<28} {name:<18} {1e9 * t / args.samples:>10.1f} {t / base:>8.2f}x")


if __name__ == "__main__":
    main()
