"""Benchmark: the tuner's convex step (``fdcontrol.tuning.tuner._qp``) with Clarabel's default
linear solver against :data:`fdcontrol.synthesis.conic.QP_SETTINGS`, in one run.

Run: ``python benchmarks/bench_tune_step.py [--iterations 2] [--repeat 3]``.

The QPs are the ones the deployable railway design solves (``specs/railway.toml``'s
``[tune]`` at the breakpoint +10 %, its first ``--iterations`` steps, captured as the tuner
builds them: ~900 controller entries, ~200 dense cuts). Each is solved again by the tuner's
own ``_qp`` (cvxpy + Clarabel) with the default settings (every thread, the automatic direct
solver) and with ``QP_SETTINGS`` (one thread, QDLDL); printed: seconds of each (best of
``--repeat``), the ratio, and the difference of the two solutions. Nothing is asserted; the
machine may be shared, so read the ratio of one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import fdcontrol.tuning.tuner as tuner
from fdcontrol.spec_file import TuneOptions
from fdcontrol.spec_tuning import tuned_point
from fdcontrol.synthesis.conic import QP_SETTINGS
from fdcontrol_railway.deployable import railway_spec


def captured_steps(iterations: int) -> list[tuple]:
    """The arguments of every convex step of a short railway tuning."""
    steps = []
    solve = tuner._qp

    def spy(cuts, scales, radius, setup):
        steps.append((cuts, scales, radius, setup))
        return solve(cuts, scales, radius, setup)

    tuner._qp = spy
    try:
        spec = dataclasses.replace(railway_spec(), tune=TuneOptions(0.03, iterations))
        tuned_point(spec, 0.10)
    finally:
        tuner._qp = solve
    return steps


def solve_step(step: tuple, options: dict) -> np.ndarray:
    """``tuner._qp`` on a captured step with the Clarabel settings ``options``."""
    saved = tuner.QP_SETTINGS
    tuner.QP_SETTINGS = options
    try:
        return tuner._qp(*step)[0]
    finally:
        tuner.QP_SETTINGS = saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    steps = captured_steps(args.iterations)
    print("| step | variables | cuts | default s | QP_SETTINGS s | ratio | max abs Δ difference |")
    print("|---|---|---|---|---|---|---|")
    for i, step in enumerate(steps):
        cuts, scales = step[0], step[1]
        timings, solutions = {}, {}
        for name, options in (("default", {}), ("qp", QP_SETTINGS)):
            best = np.inf
            for _ in range(args.repeat):
                start = time.perf_counter()
                solutions[name] = solve_step(step, options)
                best = min(best, time.perf_counter() - start)
            timings[name] = best
        diff = float(np.max(np.abs(solutions["default"] - solutions["qp"])))
        print(
            f"| {i} | {scales.size} | {len(cuts[0]) + len(cuts[1])} | {timings['default']:.3f} "
            f"| {timings['qp']:.3f} | {timings['default'] / timings['qp']:.2f}x | {diff:.2e} |"
        )


if __name__ == "__main__":
    main()
