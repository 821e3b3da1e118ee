"""ZOH of a controller with many measurements: the state-sized exponential against the full
one (issue 19).

``_core.discretize`` forms ``Bd = Γ B`` from the ``2n x 2n`` exponential of
``[[A, I], [0, 0]] dt`` when there are more inputs ``m`` than states ``n``: ``O(n³ + n²·m)``.
The baseline is the textbook form, scipy's exponential of the whole ``(n + m)``-order
``[[A, B], [0, 0]] dt`` (what the runtime did before), timed in the same run on the same
systems; the last column is the largest difference between the two ``Bd``. The second table
times the exponential at the budget's order (``_core.MAX_EXPM_ORDER``) to back the
documented "seconds" (the ZOH of 512 states and more inputs).

    python benchmarks/bench_zoh.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.linalg

from fdcontrol import _core


def _best(func, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - start)
    return best


def _full(a: np.ndarray, b: np.ndarray, dt: float) -> np.ndarray:
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a * dt, b * dt
    return scipy.linalg.expm(aug)[:n, n:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes")
    quick = parser.parse_args().quick
    rng = np.random.default_rng(0)
    n, dt = 10, 1e-3
    a = rng.standard_normal((n, n)) - 3 * np.eye(n)
    print(f"ZOH of n = {n} states, m inputs, dt = {dt} s (best of 3; baseline once above 1000)")
    print(f"{'m':>6} {'fdcontrol s':>12} {'full expm s':>12} {'ratio':>8} {'max |dBd|':>10}")
    for m in (10, 100, 1000) if quick else (10, 100, 1000, 4000):
        b = rng.standard_normal((n, m))
        ours = _best(lambda b=b: _core.discretize(a, b, dt, "zoh"), 3)
        full = _best(lambda b=b: _full(a, b, dt), 3 if m <= 1000 else 1)
        diff = np.abs(_core.discretize(a, b, dt, "zoh")[1] - _full(a, b, dt)).max()
        print(f"{m:>6} {ours:>12.2e} {full:>12.2e} {full / ours:>8.0f} {diff:>10.1e}")
    order = 256 if quick else _core.MAX_EXPM_ORDER
    states = order // 2
    a = rng.standard_normal((states, states)) / np.sqrt(states)
    b = rng.standard_normal((states, states + 1))
    seconds = _best(lambda: _core.discretize(a, b, dt, "zoh"), 1)
    print(f"\nexponential of order {order} ({states} states, {states + 1} inputs): {seconds:.2f} s")


if __name__ == "__main__":
    main()
