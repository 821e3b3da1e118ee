"""Benchmark: discrete synthesis + certification on the paper plant beside continuous, one run.

Run: ``python benchmarks/bench_discrete.py [--rates 1000] [--repeat 1]``.

Rows, all on ``paper_plant()`` in the same process, for three sets of options: ``alpha =
0.1`` with 1 % back-off (feasibility conditioning); the runtime design's options (``alpha =
0.1``, ``rho = 100``, ``b_u="stabilizing"``, feasibility, 1 % back-off); and no region with
the default options. For each: the continuous design of the plant (LMI (12) with a region,
the default Riccati path without), then at each rate the discrete design of
``plant.discretize(1/rate)`` in delta form (``discrete_form="delta"``, the formulation before
the Tustin form: the baseline) and in Tustin form (``"tustin"``, the default). Columns:
seconds for synthesis (which includes the certification by the H∞ norm of its own time
domain), γ_min, certified norm, method, ``vs cont.`` = seconds / continuous seconds and
``vs delta`` = seconds / delta-form seconds, each of the same options. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol_railway.vehicle import paper_plant

ALPHA = 0.1
REGION = {"alpha": ALPHA, "backoff": 0.01, "conditioning": "feasibility"}
RUNTIME = {**REGION, "rho": 100.0, "b_u": "stabilizing"}
OPTION_SETS = (
    ("alpha = 0.1, 1 % back-off", REGION, {**REGION, "method": "lmi"}),
    ("runtime options: alpha = 0.1, rho = 100, b_u stabilizing", RUNTIME, RUNTIME),
    ("no region, default options", {}, {}),
)


def timed(plant, options: dict, repeat: int) -> tuple[float, object]:
    """Best wall time (s) of ``repeat`` designs, and the last design."""
    best, design = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        design = synthesize(plant, **options)
        best = min(best, time.perf_counter() - t0)
    return best, design


def line(label: str, seconds: float, design, baselines: tuple[float | None, ...]) -> str:
    ratios = "".join("" if b is None else f" {seconds / b:9.2f}" for b in baselines)
    return (
        f"{label:<30} {seconds:8.2f} {design.gamma_min:9.5f} {design.gamma_verified:9.5f} "
        f"{design.diagnostics.method:>20}{ratios}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[1000.0])
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    plant = paper_plant()
    print(
        f"{'design':<30} {'seconds':>8} {'γ_min':>9} {'certified':>9} {'method':>20} "
        f"{'vs cont.':>9} {'vs delta':>9}"
    )
    for title, options, cont_options in OPTION_SETS:
        print(f"-- {title}")
        base, cont = timed(plant, cont_options, args.repeat)
        print(line("continuous", base, cont, ()))
        for rate in args.rates:
            discrete = plant.discretize(1.0 / rate)
            delta_s, delta = timed(discrete, {**options, "discrete_form": "delta"}, args.repeat)
            print(line(f"discrete {rate:g} Hz, delta form", delta_s, delta, (base,)))
            tustin_s, tustin = timed(discrete, {**options, "discrete_form": "tustin"}, args.repeat)
            print(line(f"discrete {rate:g} Hz, Tustin form", tustin_s, tustin, (base, delta_s)))


if __name__ == "__main__":
    main()
