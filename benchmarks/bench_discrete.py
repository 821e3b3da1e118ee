"""Benchmark: discrete synthesis + certification on the paper plant beside continuous, one run.

Run: ``python benchmarks/bench_discrete.py [--rates 1000] [--repeat 1]``.

Rows, all on ``paper_plant()`` in the same process: the continuous design by LMI (12) with
``alpha = 0.1`` (the reproduction's pole bound, without its ``rho``) and 1 % back-off, and for
each rate the discrete design of ``plant.discretize(1/rate)`` by the discrete LMI with the
same ``alpha`` (``|z| <= e^(-alpha dt)``) and back-off; then, without pole region, the
continuous default (Riccati) beside the discrete LMI. Columns: seconds for synthesis (which
includes the certification by the H∞ norm of its own time domain), γ_min, certified norm, and
``ratio`` = discrete seconds / continuous seconds of the same options. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

from fdcontrol.design.synthesis import synthesize
from fdcontrol.paper.railway import paper_plant

ALPHA = 0.1
REGION = {"alpha": ALPHA, "backoff": 0.01, "conditioning": "feasibility"}


def timed(plant, options: dict, repeat: int) -> tuple[float, object]:
    """Best wall time (s) of ``repeat`` designs, and the last design."""
    best, design = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        design = synthesize(plant, **options)
        best = min(best, time.perf_counter() - t0)
    return best, design


def line(label: str, seconds: float, design, baseline: float | None) -> str:
    ratio = "" if baseline is None else f"{seconds / baseline:8.2f}"
    return (
        f"{label:<34} {seconds:9.2f} {design.gamma_min:10.5f} {design.gamma_verified:10.5f} "
        f"{design.time_domain:>10} {ratio}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[1000.0])
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    plant = paper_plant()
    print(f"{'design':<34} {'seconds':>9} {'γ_min':>10} {'certified':>10} {'domain':>10} ratio")
    for title, options, cont_options in (
        ("alpha = 0.1, 1 % back-off", REGION, {**REGION, "method": "lmi"}),
        ("no region, default options", {}, {}),
    ):
        print(f"-- {title}")
        base, cont = timed(plant, cont_options, args.repeat)
        print(line("continuous (" + cont.method + ")", base, cont, None))
        for rate in args.rates:
            seconds, disc = timed(plant.discretize(1.0 / rate), options, args.repeat)
            print(line(f"discrete {rate:g} Hz ({disc.method})", seconds, disc, base))


if __name__ == "__main__":
    main()
