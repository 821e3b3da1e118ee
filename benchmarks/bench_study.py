"""Wall time of a 16-subset sensor-study sweep: serial against a 2-worker Dask LocalCluster.

Both runs design the same 16 subsets (the paper's deflection sensors Zl, Zr plus one or two
of the other eight candidates, deflection-fault hypothesis, sensor noise modelled, default
synthesis options) with no result store, in this one process; the LocalCluster's start-up
is timed apart from its sweep. The tables must agree. Prints a table and the ratio.

    python benchmarks/bench_study.py [--workers 2]
"""

from __future__ import annotations

import argparse
import itertools
import os
import time

from fdcontrol_railway.studies.sensor_study import StudyConfig, run_study


def subsets() -> tuple[tuple[str, ...], ...]:
    """Zl, Zr and one or two more candidates: 8 + the first 8 of 28, in catalogue order."""
    others = ["Z3l''", "Z3r''", "Z3c''", "theta'", "Z1l''", "Z1r''", "Zl'", "Zr'"]
    threes = [("Zl", "Zr", a) for a in others]
    fours = [("Zl", "Zr", a, b) for a, b in itertools.combinations(others, 2)][:8]
    return tuple(threes + fours)


def _values(rows) -> list:
    return [
        (r.planned.sensors, r.status, r.result.value["gamma_verified"] if r.result.ok else None)
        for r in rows
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    from distributed import Client

    from fdcontrol.sweep import local_cluster

    config = StudyConfig(subsets=subsets(), hypotheses=("deflection",), include_paper=False)
    t0 = time.perf_counter()
    serial = run_study(config, scheduler="serial")
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    with local_cluster(args.workers) as cluster, Client(cluster) as client:
        t_start = time.perf_counter() - t0
        t1 = time.perf_counter()
        parallel = run_study(config, scheduler=client)
        t_sweep = time.perf_counter() - t1
    t_total = time.perf_counter() - t0
    same = _values(serial) == _values(parallel)
    task_s = sum(r.result.seconds for r in serial)
    n = len(serial)
    print(f"sensor-study sweep, {n} subsets, {os.cpu_count()} cores; tables equal: {same}")
    print(f"{'run':<34} {'wall s':>8} {'s/design':>9} {'speed-up':>9}")
    print(f"{'serial (in process)':<34} {t_serial:8.2f} {t_serial / n:9.3f} {1.0:9.2f}")
    rows = (
        (f"LocalCluster {args.workers} workers, sweep only", t_sweep),
        (f"LocalCluster {args.workers} workers, with start", t_total),
    )
    for name, t in rows:
        print(f"{name:<34} {t:8.2f} {t / n:9.3f} {t_serial / t:9.2f}")
    print(f"cluster start-up {t_start:.2f} s; sum of per-task times (serial) {task_s:.2f} s")
    print(f"ratio serial / LocalCluster (sweep only): {t_serial / t_sweep:.2f}")


if __name__ == "__main__":
    main()
