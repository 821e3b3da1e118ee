"""Benchmark: Monte-Carlo throughput of the closed loop, runtime against scipy ``dlsim``.

Run: ``python benchmarks/bench_montecarlo.py [--runs 40] [--duration 10] [--workers 2]``.

The loop is the reproduction's runtime design (synthesised first, about 20 s) on the literal
plant, sampled at 1 kHz, fed the Section IV track (one seed per run), fault free: what one
Monte-Carlo run of the CUSUM calibration (:mod:`fdcontrol.detection.calibration`) simulates.
In one process it times

- the runtime (``fdcontrol.systems.simulation.runtime_loop(...).run``, Rust, one thread);
- the runtime over ``--workers`` threads (``residual_runs``; the runtime releases the GIL);
- ``scipy.signal.dlsim`` on the same closed loop written as one discrete state space
  (plant ZOH, discrete controller, algebraic loop ``(I - D d)`` eliminated by hand),

on the same runs, checks that the residuals agree, and prints closed-loop samples per second
per core and the ratio. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.linalg
import scipy.signal

from fdcontrol.analysis.sampled_loop import discrete_controller
from fdcontrol.detection.calibration import residual_runs
from fdcontrol.systems.simulation import runtime_loop
from fdcontrol_railway import track

DT = 1e-3


def closed_loop_ss(plant, k, dt):
    """The sampled-data loop as one discrete system from ``d`` to ``r``."""
    n, nu = plant.n, plant.nu
    aug = np.zeros((n + plant.nd + nu, n + plant.nd + nu))
    aug[:n, :n], aug[:n, n:] = plant.A, np.hstack([plant.Bd, plant.B])
    e = scipy.linalg.expm(aug * dt)
    phi, gam_d, gam_u = e[:n, :n], e[:n, n : n + plant.nd], e[:n, n + plant.nd :]
    ad, bud, byd = discrete_controller(k, dt)
    m = np.linalg.inv(np.eye(plant.ny) - plant.D @ k.d)
    # y = Yx x + Yh xh + Yd d, u = c xh + d y.
    yx, yh, yd = m @ plant.C, m @ plant.D @ k.c, m @ plant.Dd
    ux, uh, ud = k.d @ yx, k.c + k.d @ yh, k.d @ yd
    a = np.block([[phi + gam_u @ ux, gam_u @ uh], [bud @ ux + byd @ yx, ad + bud @ uh + byd @ yh]])
    b = np.vstack([gam_d + gam_u @ ud, bud @ ud + byd @ yd])
    c = np.hstack([k.d_ru @ ux + k.d_ry @ yx, k.c_r + k.d_ru @ uh + k.d_ry @ yh])
    d = k.d_ru @ ud + k.d_ry @ yd
    return a, b, c, d


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    from fdcontrol_railway.reproduce import design_step, plants_step

    plants = plants_step()
    plant, k = plants.plant, design_step(plants, lambda _m: None).design.controller
    n = round(args.duration / DT)
    seeds = range(args.runs)
    tracks = [track.track_velocity(n, DT, seed=s) for s in seeds]
    nf = plant.nf

    start = time.perf_counter()
    rust = []
    for d in tracks:
        loop = runtime_loop(plant, k, DT)
        loop.set_controller_state(np.zeros(loop.nc))
        rust.append(loop.run(d, np.zeros((n, nf)))[5])
    t_rust = time.perf_counter() - start

    start = time.perf_counter()
    list(residual_runs(plant, k, DT, lambda s: tracks[s], seeds, workers=args.workers))
    t_threads = time.perf_counter() - start

    system = (*closed_loop_ss(plant, k, DT), DT)
    start = time.perf_counter()
    ref = [scipy.signal.dlsim(system, d)[1] for d in tracks]
    t_dlsim = time.perf_counter() - start

    scale = max(np.abs(r).max() for r in ref)
    diff = max(np.abs(a - b).max() for a, b in zip(rust, ref, strict=True)) / scale
    samples = args.runs * n
    print(f"closed loop: railway runtime design, dt = {DT} s, {args.runs} runs x {n} samples")
    print(f"(track, fault free); max |r_runtime - r_dlsim| / max |r| = {diff:.2e}")
    print(f"{'implementation':<34} {'seconds':>9} {'samples/s/core':>16}")
    rows = [
        ("scipy.signal.dlsim (1 thread)", t_dlsim, 1),
        ("runtime, 1 thread", t_rust, 1),
        (f"runtime, {args.workers} threads", t_threads, args.workers),
    ]
    for name, seconds, cores in rows:
        print(f"{name:<34} {seconds:>9.3f} {samples / seconds / cores:>16.3g}")
    print(
        f"ratio runtime / dlsim (per core, 1 thread): {t_dlsim / t_rust:.1f}x; "
        f"{args.workers}-thread speed-up over 1 thread: {t_rust / t_threads:.2f}x"
    )


if __name__ == "__main__":
    main()
