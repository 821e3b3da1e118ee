"""Benchmark: 10^6 samples through the paper-sized controller from Python, against dlsim.

Run: ``python benchmarks/bench_runtime.py [--samples 1000000] [--no-rust]``.

The controller is a random stable one of the paper's size (n = 10 states, ny = 4 measurements,
nu = 2 controls, nr = 2 residuals, as ``synthesize(paper_plant())`` gives), ZOH-discretised at
dt = 1 ms, fed white noise. (The paper design itself is not stable from y to [u; r], as
observer-based controllers often are not: run open loop over 10^6 samples, any two correct
implementations drift apart, so it cannot serve for the agreement check; the cost per sample
does not depend on the values.) In one process it times ``DiscreteController.run`` (the Rust
batch call), a Python loop over ``DiscreteController.step``, ``Cusum.run`` on the residuals,
and ``scipy.signal.dlsim`` on the same discrete system and input, and checks that run and
dlsim agree. Unless ``--no-rust``, it then runs
``cargo bench -p fdcontrol-py --bench controller_run`` for the pure-Rust cost of the same batch
loop at the same size. Prints one table; nothing is asserted (targets: run at least
100x faster than dlsim, and within 2x of pure Rust).

``--baseline PYTHON`` also runs the same measurements, in the same run, in another interpreter
(e.g. a venv with the current main's wheel) and prints the ratios old/new per variant.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import scipy.signal

from fdcontrol.runtime import Cusum
from fdcontrol.runtime.observer import ObserverController

DT = 1e-3
ROOT = Path(__file__).resolve().parent.parent


def random_controller(seed: int = 0) -> ObserverController:
    rng = np.random.default_rng(seed)
    n, nu, ny, nr = 10, 2, 4, 2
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


def best_ns_per_sample(f, samples: int, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - start)
    return best / samples * 1e9


def rust_ns_per_sample() -> tuple[float, float] | None:
    """``(reused, fresh)`` ns/sample of the pure-Rust batch loop, or None if cargo fails."""
    cmd = ["cargo", "bench", "-q", "-p", "fdcontrol-py", "--bench", "controller_run"]
    try:
        out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"(pure-Rust benchmark not run: {exc})")
        return None
    found = re.search(r"ns_per_sample reused=([\d.]+) fresh=([\d.]+)", out)
    return (float(found[1]), float(found[2])) if found else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=7, help="best of this many (fast paths)")
    parser.add_argument("--no-rust", action="store_true", help="skip the cargo benchmark")
    parser.add_argument("--baseline", help="another Python to measure the same way, for ratios")
    parser.add_argument("--json", action="store_true", help="print the ns/sample as JSON only")
    args = parser.parse_args()
    n_samples = args.samples
    baseline = None
    if args.baseline:
        cmd = [args.baseline, __file__, "--json", "--samples", str(n_samples)]
        cmd += ["--repeats", str(args.repeats)]
        baseline = json.loads(subprocess.run(cmd, capture_output=True, check=True).stdout)

    k = random_controller().discretize(DT)
    y = np.random.default_rng(1).standard_normal((n_samples, k.ny))

    def run():
        k.reset()
        return k.run(y)

    run_ns = best_ns_per_sample(run, n_samples, args.repeats)
    u, r = run()

    n_step = min(n_samples, 100_000)

    def steps():
        k.reset()
        for row in y[:n_step]:
            k.step(row)

    step_ns = best_ns_per_sample(steps, n_step, 3)

    cusum = Cusum.calibrated(r, k=0.5, h=5.0)

    def evaluate():
        cusum.reset()
        return cusum.run(r)

    cusum_ns = best_ns_per_sample(evaluate, n_samples, args.repeats)
    alarms = len(evaluate().alarms)

    system = k.to_scipy()
    start = time.perf_counter()
    _, out, _ = scipy.signal.dlsim(system, y)
    dlsim_ns = (time.perf_counter() - start) / n_samples * 1e9
    ref = out[:, : k.nu], out[:, k.nu :]
    agree = max(
        np.linalg.norm(got - want) / np.linalg.norm(want)
        for got, want in zip((u, r), ref, strict=True)
    )

    measured = {"dlsim": dlsim_ns, "run": run_ns, "run+cusum": run_ns + cusum_ns}
    measured |= {"cusum": cusum_ns, "step": step_ns}
    if args.json:
        print(json.dumps(measured))
        return
    rust = None if args.no_rust or baseline else rust_ns_per_sample()

    print(
        f"fdcontrol runtime from Python: random stable controller, white-noise y, n = {k.n}, "
        f"ny = {k.ny}, nu = {k.nu}, "
        f"nr = {k.nr}, ZOH at dt = {DT} s, {n_samples} samples"
    )
    print(f"run vs dlsim: max relative difference of (u, r) = {agree:.1e}; CUSUM alarms {alarms}")
    print()
    print("| variant | ns/sample | dlsim / variant | variant / pure-Rust run |")
    print("|---|---:|---:|---:|")
    rows = [
        ("scipy.signal.dlsim (same discrete system, same y)", dlsim_ns),
        ("DiscreteController.run (Rust batch, GIL released)", run_ns),
        ("DiscreteController.run + Cusum.run", run_ns + cusum_ns),
        ("Cusum.run alone", cusum_ns),
        (f"DiscreteController.step, Python loop ({n_step} samples)", step_ns),
    ]

    reference = rust[0] if rust else None
    if rust:
        rows += [
            ("pure Rust DiscreteController::run, buffers reused", rust[0]),
            ("pure Rust DiscreteController::run, buffers per call", rust[1]),
        ]
    for name, ns in rows:
        vs_rust = f"{ns / reference:.2f}x" if reference else "-"
        print(f"| {name} | {ns:.1f} | {dlsim_ns / ns:.1f}x | {vs_rust} |")
    if baseline:
        print()
        print(f"against {args.baseline} ({sys.executable} is this build), same run:")
        print()
        print("| variant | before ns/sample | after ns/sample | before / after | dlsim / after |")
        print("|---|---:|---:|---:|---:|")
        for key, ns in measured.items():
            old = baseline[key]
            print(f"| {key} | {old:.1f} | {ns:.1f} | {old / ns:.2f}x | {dlsim_ns / ns:.1f}x |")


if __name__ == "__main__":
    main()
