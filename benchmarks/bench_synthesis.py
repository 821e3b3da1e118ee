"""Benchmark: synthesize + certify, the engine of today against the engine before it, one run.

Run: ``python benchmarks/bench_synthesis.py [--sizes 10 20 30 40 50 60] [--baseline-max-n 20]``.

Rows: the paper plant (the headline), random regular plants (sensor noise on every
measurement, an effort output) and random singular plants (two noise-free sensors) of each
size. Columns, per engine: seconds, γ certified, the method used. The baseline is the engine
as it was before (LMI (12) through cvxpy, three solves, 1 % back-off:
``method="lmi", backend="cvxpy", backoff=0.01``); it is skipped above ``--baseline-max-n``
states, where it takes minutes or fails. ``ratio`` = baseline seconds / default seconds.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fdcontrol.errors import SynthesisError
from fdcontrol.synthesis.synthesize import synthesize
from fdcontrol.systems.plant import Plant
from fdcontrol_railway.vehicle import paper_plant

BASELINE = {"method": "lmi", "backend": "cvxpy", "backoff": 0.01}
ENGINES = {"default": {}, "LMI (conic)": {"method": "lmi"}, "baseline": BASELINE}


def random_plant(n: int, seed: int, singular: bool = False) -> Plant:
    """A random plant with a few unstable modes, 2 controls, 3 sensors, 2 sensor faults.

    ``singular``: the third sensor (the one without a fault) is noise-free, so ``D21`` has a
    zero row (rank deficient).
    """
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n)) / np.sqrt(n) - 0.3 * np.eye(n)
    dd = 0.1 * rng.standard_normal((3, 2))
    if singular:
        dd[2] = 0.0
    plant = Plant(
        A=a,
        B=rng.standard_normal((n, 2)),
        Bd=rng.standard_normal((n, 2)),
        C=rng.standard_normal((3, n)),
        Dd=dd,
        Cz=rng.standard_normal((2, n)),
        Dz=np.eye(2),
        Df=np.zeros((3, 0)),
        name=f"random n={n}" + (" singular" if singular else ""),
    ).with_sensor_faults([0, 1])
    assert plant.is_stabilizable() and plant.is_detectable()
    return plant


def run(plant: Plant, options: dict) -> tuple[float, str]:
    """(seconds, cell text) of one design."""
    t0 = time.perf_counter()
    try:
        d = synthesize(plant, require_certified=False, **options)
    except SynthesisError as exc:
        return time.perf_counter() - t0, f"failed: {str(exc).splitlines()[0][:50]}"
    seconds = time.perf_counter() - t0
    verdict = f"{d.gamma_verified:.5g}" if d.certified else f"NOT certified {d.gamma_verified:.3g}"
    return seconds, f"{seconds:.2f} s, γ {verdict}, {d.diagnostics.method}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="*", default=[10, 20, 30, 40, 50, 60])
    parser.add_argument("--baseline-max-n", type=int, default=20)
    parser.add_argument("--lmi-max-n", type=int, default=20, help="largest n for LMI (conic)")
    args = parser.parse_args()
    plants = [paper_plant()]
    for n in args.sizes:
        plants += [random_plant(n, seed=n), random_plant(n, seed=n, singular=True)]
    print("| plant | n | " + " | ".join(ENGINES) + " | ratio baseline/default |")
    print("|---|---|" + "---|" * (len(ENGINES) + 1))
    for plant in plants:
        cells, seconds = [], {}
        for name, options in ENGINES.items():
            limit = {"baseline": args.baseline_max_n, "LMI (conic)": args.lmi_max_n}.get(name)
            if limit is not None and plant.n > limit:
                cells.append(f"skipped (n > {limit})")
                continue
            seconds[name], cell = run(plant, options)
            cells.append(cell)
        ratio = f"{seconds['baseline'] / seconds['default']:.1f}x" if "baseline" in seconds else "—"
        print(f"| {plant.name} | {plant.n} | " + " | ".join(cells) + f" | {ratio} |", flush=True)


if __name__ == "__main__":
    main()
