"""Benchmark of fdcontrol-replay (not a test): rows per second for the paper controller.

Synthesises the paper's controller (10 states, 4 measurements, 2 controls, 2 residuals) for
the railway plant of Section IV, saves it with its discrete form at the sample time of
fdcontrol's rule, writes a 4-sensor CSV of ``--rows`` rows (default 10^7) in a temporary
directory, builds the release binary, and in the same run times

* ``--passthrough``: the binary's reader and writer alone (parse and format, same columns,
  no controller), and
* the full replay (controller + CUSUM),

both writing to /dev/null, best of ``--repeat`` runs each. Prints rows/s and the controller's
cost relative to the parse-and-format pass. Targets: >= 1e6 rows/s end to end, controller
< 20 % of the passthrough time.

    python benchmarks/bench_replay.py [--rows 10000000] [--repeat 3] [--keep]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import fdcontrol
from fdcontrol.analysis.sampled_loop import choose_sample_time
from fdcontrol.controller_file import CusumSettings, design_provenance, save_controller
from fdcontrol_railway import vehicle as railway

ROOT = Path(__file__).resolve().parent.parent
BINARY = ROOT / "target" / "release" / "fdcontrol-replay"
POOL = 100_000


def write_csv(path: Path, rows: int, dt: float, names: list[str]) -> None:
    """Sensor CSV ``t, <names>``: random measurements from a pool of distinct rows."""
    rng = np.random.default_rng(0)
    scale = np.array([1.0, 1.0, 1e-3, 1e-3])
    pool = [",".join(repr(v) for v in row) for row in (rng.normal(size=(POOL, 4)) * scale).tolist()]
    with open(path, "w") as f:
        f.write(",".join(["t", *names]) + "\n")
        chunk = 100_000
        for first in range(0, rows, chunk):
            f.write(
                "".join(
                    f"{k * dt!r},{pool[k % POOL]}\n" for k in range(first, min(rows, first + chunk))
                )
            )


def best_time(args: list[str], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        out = subprocess.run(args, capture_output=True, text=True)
        elapsed = time.perf_counter() - start
        if out.returncode != 0:
            raise SystemExit(f"{' '.join(map(str, args))} failed:\n{out.stderr}")
        best = min(best, elapsed)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=10_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--keep", action="store_true", help="keep the temporary directory")
    opts = parser.parse_args()

    subprocess.run(
        ["cargo", "build", "--release", "-q", "-p", "fdcontrol-cli"], cwd=ROOT, check=True
    )
    plant = railway.paper_plant()
    design = fdcontrol.synthesize(plant)
    k = design.controller
    dt = choose_sample_time(k.fastest_mode())
    tmp = Path(tempfile.mkdtemp(prefix="bench_replay_"))
    try:
        controller = save_controller(
            tmp / "paper.json",
            k,
            discrete_dt=dt,
            signals={
                "y": list(zip(plant.output_names, plant.output_units, strict=True)),
                "u": list(zip(plant.input_names, plant.input_units, strict=True)),
            },
            cusum=[CusumSettings(sigma=1.0, k=0.5, h=8.0)] * k.nr,
            provenance=design_provenance(design),
        )
        data = tmp / "sensors.csv"
        start = time.perf_counter()
        write_csv(data, opts.rows, dt, list(plant.output_names))
        size = data.stat().st_size
        print(
            f"controller n={k.n} ny={k.ny} nu={k.nu} nr={k.nr}, dt = {dt:g} s; "
            f"{opts.rows} rows, {size / 1e6:.0f} MB written in {time.perf_counter() - start:.1f} s"
        )
        base = [BINARY, "--controller", controller, "--input", data, "--output", "/dev/null", "-q"]
        passthrough = best_time([*base, "--passthrough"], opts.repeat)
        full = best_time(base, opts.repeat)
        cost = (full - passthrough) / passthrough
        print()
        print("| pass | seconds | rows/s | MB/s |")
        print("|---|---:|---:|---:|")
        for name, seconds in (
            ("parse + format only (--passthrough)", passthrough),
            ("full replay", full),
        ):
            rate, mb = opts.rows / seconds, size / seconds / 1e6
            print(f"| {name} | {seconds:.3f} | {rate:,.0f} | {mb:,.0f} |")
        print()
        print(
            f"controller + CUSUM cost: {100 * cost:.1f} % of the parse-and-format pass "
            f"(target < 20 %); end to end {opts.rows / full / 1e6:.2f} M rows/s (target >= 1)"
        )
    finally:
        if opts.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
