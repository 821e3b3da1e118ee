"""Benchmark of fdcontrol-replay (not a test): rows per second for the paper controller.

Synthesises the paper's controller (10 states, 4 measurements, 2 controls, 2 residuals) for
the railway plant of Section IV, saves it with its discrete form at the sample time of
fdcontrol's rule, writes a 4-sensor CSV of ``--rows`` rows (default 10^7) in a temporary
directory, builds the release binary, and in the same run times

* ``--passthrough``: the binary's reader and writer alone (parse and format, same columns,
  no controller), and
* the full replay (controller + CUSUM),

* ``--parse-only`` (a hidden benchmark aid): reading and checking every row alone, the floor
  of any replay,

all writing to /dev/null, best of ``--repeat`` runs each, wall time and CPU time (user +
system, which a loaded machine inflates less). With ``--baseline BINARY`` (e.g. the current
main's build) the same three passes of that binary are timed in the same run, interleaved with
this build's, and the ratios printed. Prints rows/s and the controller's cost relative to the
parse-and-format pass. Targets: >= 2.5e6 rows/s end to end, bit-exact.

``--callgrind ROWS`` also counts the instructions of each pass (and of the baseline's) on the
first ROWS rows under ``valgrind --tool=callgrind``: on a shared machine, where wall and even
CPU time move with the load, the instruction count is the repeatable measure.

    python benchmarks/bench_replay.py [--rows 10000000] [--repeat 3] [--baseline BIN] [--keep]
        [--callgrind 200000]
"""

from __future__ import annotations

import argparse
import hashlib
import re
import resource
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


def timed(args: list) -> tuple[float, float]:
    """``(wall, cpu)`` seconds of one run of ``args`` (cpu: the child's user + system time)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run(args, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, args))} failed:\n{out.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def digest(args: list) -> str:
    """SHA-256 of what ``args`` writes to stdout, read as it streams."""
    sha = hashlib.sha256()
    with subprocess.Popen(args, stdout=subprocess.PIPE) as child:
        while chunk := child.stdout.read(1 << 20):
            sha.update(chunk)
    return sha.hexdigest()


def instructions(args: list) -> int:
    """Instructions executed by one run of ``args`` (callgrind's ``I refs``)."""
    cmd = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *map(str, args)]
    out = subprocess.run(cmd, capture_output=True, text=True)
    found = re.search(r"I\s+refs:\s+([\d,]+)", out.stderr)
    if out.returncode != 0 or not found:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{out.stderr}")
    return int(found[1].replace(",", ""))


def best_times(passes: dict[str, list], repeat: int) -> dict[str, tuple[float, float]]:
    """Best wall and best CPU time of each pass, the passes interleaved in every round."""
    best = {name: (float("inf"), float("inf")) for name in passes}
    for _ in range(repeat):
        for name, args in passes.items():
            wall, cpu = timed(args)
            best[name] = (min(best[name][0], wall), min(best[name][1], cpu))
    return best


def count_instructions(tmp: Path, data: Path, passes: dict[str, list], rows: int) -> None:
    """Prints the instructions per row of every pass on the first ``rows`` rows of ``data``."""
    head = tmp / "head.csv"
    with open(data) as src, open(head, "w") as dst:
        for _, line in zip(range(rows + 1), src, strict=False):
            dst.write(line)
    print()
    print(f"instructions per row (valgrind --tool=callgrind, first {rows} rows, start-up included)")
    print()
    print("| pass | instructions / row |")
    print("|---|---:|")
    counted = {}
    for name, args in passes.items():
        on_head = [head if a == data else a for a in args]
        counted[name] = instructions(on_head) / rows
        print(f"| {name} | {counted[name]:,.0f} |")
    for name in list(counted):
        old = counted.get("baseline: " + name.split(" (")[0])
        if old is not None:
            print(f"{name}: baseline / this build = {old / counted[name]:.2f}x (instructions)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=10_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--keep", action="store_true", help="keep the temporary directory")
    parser.add_argument("--baseline", help="another fdcontrol-replay binary to time alike")
    parser.add_argument(
        "--callgrind", type=int, metavar="ROWS", help="count instructions on the first ROWS rows"
    )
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
        tail = ["--controller", controller, "--input", data, "--output", "/dev/null", "-q"]
        passes = {
            "parse only (--parse-only): the floor": [BINARY, *tail, "--parse-only"],
            "parse + format only (--passthrough)": [BINARY, *tail, "--passthrough"],
            "full replay": [BINARY, *tail],
        }
        if opts.baseline:
            passes["baseline: parse only"] = [opts.baseline, *tail, "--parse-only"]
            passes["baseline: parse + format only"] = [opts.baseline, *tail, "--passthrough"]
            passes["baseline: full replay"] = [opts.baseline, *tail]
            to_stdout = [*tail[:-3], "-o", "-", "-q"]
            same = digest([BINARY, *to_stdout]) == digest([opts.baseline, *to_stdout])
            print(f"output byte-identical to the baseline's: {same}")
        best = best_times(passes, opts.repeat)
        print()
        print("| pass | wall s | rows/s (wall) | CPU s | rows/s (CPU) | MB/s (wall) |")
        print("|---|---:|---:|---:|---:|---:|")
        for name, (wall, cpu) in best.items():
            rate, cpu_rate, mb = opts.rows / wall, opts.rows / cpu, size / wall / 1e6
            print(
                f"| {name} | {wall:.3f} | {rate:,.0f} | {cpu:.3f} | {cpu_rate:,.0f} | {mb:,.0f} |"
            )
        full, passthrough = best["full replay"][0], best["parse + format only (--passthrough)"][0]
        cost = (full - passthrough) / passthrough
        floor = best["parse only (--parse-only): the floor"][0]
        print()
        print(
            f"controller + CUSUM cost: {100 * cost:.1f} % of the parse-and-format pass; "
            f"end to end {opts.rows / full / 1e6:.2f} M rows/s (target >= 2.5); the floor "
            f"(parse only) {opts.rows / floor / 1e6:.2f} M rows/s"
        )
        if opts.baseline:
            for name in (
                "full replay",
                "parse + format only (--passthrough)",
                "parse only (--parse-only): the floor",
            ):
                old_name = "baseline: " + name.split(" (")[0]
                wall, cpu = (best[old_name][i] / best[name][i] for i in (0, 1))
                print(f"{name}: baseline / this build = {wall:.2f}x (wall), {cpu:.2f}x (CPU)")
        if opts.callgrind:
            count_instructions(tmp, data, passes, opts.callgrind)
    finally:
        if opts.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
