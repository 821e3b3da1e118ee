"""Fleet replay throughput and memory (docs/fleet.md): the same partitions replayed in this
process, on a LocalCluster of 1 worker and of 2 workers, and by fdcontrol-replay on one
partition as CSV; then the peak resident size of a worker on a small and on a big partition.

Wall times on a shared machine say little; every table also gives CPU time: rows per
CPU-second of the partition tasks (the per-worker throughput), with the in-process replay of
the same partitions in the same run as the baseline and the ratios printed, and the load
average when each run ended. Nothing is asserted.

The big partition is the first file of the first partition written again and again, each copy
with its time stamps continued (one sample after the previous copy's last), uncompressed, in
row groups of 250,000 rows, until it holds ``--big-gb`` GB: one valid stream at the
controller's rate, replayed through the same controller file (its schedule on the ``load``
column, every residual and CUSUM) as a real log. Where two copies join, the measurements jump,
which the detector sees as a fault (the alarms are written as for any log, streamed to the
partition's alarms file).

    python benchmarks/bench_fleet.py --logs FLEET --controller FLEET/controller.json \\
        [--big-gb 4] [--binary target/release/fdcontrol-replay]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from fdcontrol.fleet.replay import replay_fleet
from fdcontrol.fleet.schema import discover
from fdcontrol.sweep import local_cluster


def _load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def _run(controller, logs, scheduler, workers=None) -> dict:
    out = Path(tempfile.mkdtemp(prefix="bench_fleet_"))
    try:
        if scheduler == "local":
            from distributed import Client

            with local_cluster(workers) as cluster, Client(cluster) as client:
                t0 = time.perf_counter()
                run = replay_fleet(controller, logs, out, scheduler=client, report=False)
                wall = time.perf_counter() - t0
                load = _load()
        else:
            t0 = time.perf_counter()
            run = replay_fleet(controller, logs, out, scheduler="serial", report=False)
            wall = time.perf_counter() - t0
            load = _load()
        values = [r.value for r in run.results if r.ok]
        rows = sum(v["rows"] for v in values)
        cpu = sum(v["cpu_seconds"] for v in values)
        return {
            "rows": rows,
            "wall": wall,
            "cpu": cpu,
            "peak": max(v["peak_rss_bytes"] or 0 for v in values),
            "failed": len(run.failed),
            "alarms": sum(v["alarms"] for v in values),
            "load": load,
        }
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _timed_partition(controller, partition, out) -> dict:
    """One partition's replay with the CPU seconds of the thread that ran it (the replay reads
    its batches in this thread and the Rust row loop starts none) beside the process's."""
    from fdcontrol.fleet.partition import replay_partition

    t0 = time.thread_time()
    summary = replay_partition(controller, partition, out)
    return {
        "rows": summary["rows"],
        "cpu": summary["cpu_seconds"],
        "thread_cpu": time.thread_time() - t0,
    }


def _cap_arrow_threads() -> None:
    """A worker's Arrow thread pools at one thread each (CPU and I/O)."""
    pa.set_cpu_count(1)
    pa.set_io_thread_count(1)


def _contention_run(controller, partitions, how: str) -> dict:
    """The partitions replayed by ``how``: ``serial`` (this process), ``processes`` (2 plain
    processes, no Dask), ``dask`` (a 2-worker :func:`~fdcontrol.sweep.local_cluster`, as the
    fleet replay makes it: the workers' statistical profiler off), ``dask-profile`` (the same
    with distributed's default, the profiler on), ``dask-arrow1`` (``dask``'s workers with
    their Arrow pools at 1 thread)."""
    import dask

    out = tempfile.mkdtemp(prefix="bench_fleet_c_")
    try:
        t0 = time.perf_counter()
        if how == "serial":
            values = [_timed_partition(controller, p, out) for p in partitions]
        elif how == "processes":
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(2, mp_context=context) as pool:
                t0 = time.perf_counter()
                futures = [pool.submit(_timed_partition, controller, p, out) for p in partitions]
                values = [f.result() for f in futures]
        else:
            from distributed import Client, LocalCluster

            if how == "dask-profile":
                with dask.config.set({"distributed.worker.profile.enabled": True}):
                    cluster = LocalCluster(
                        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
                    )
            else:
                cluster = local_cluster(2)
            with cluster, Client(cluster) as client:
                profiling = client.run(
                    lambda dask_worker: "profile" in dask_worker.periodic_callbacks
                )
                if any(profiling.values()) != (how == "dask-profile"):
                    raise RuntimeError(f"{how}: the workers' profiler is {profiling}")
                if how == "dask-arrow1":
                    client.run(_cap_arrow_threads)
                t0 = time.perf_counter()
                futures = [
                    client.submit(_timed_partition, controller, p, out, pure=False)
                    for p in partitions
                ]
                values = client.gather(futures)
        wall = time.perf_counter() - t0
        return {
            "rows": sum(v["rows"] for v in values),
            "cpu": sum(v["cpu"] for v in values),
            "thread_cpu": sum(v["thread_cpu"] for v in values),
            "wall": wall,
        }
    finally:
        shutil.rmtree(out, ignore_errors=True)


#: The contention runs, with what each row of their table says.
CONTENTION = {
    "serial": "in process (baseline)",
    "processes": "2 plain processes, no Dask",
    "dask": "local_cluster, 2 workers (profiler off)",
    "dask-profile": "LocalCluster, 2 workers, profiler on (distributed's default)",
    "dask-arrow1": "local_cluster, 2 workers, Arrow pools 1 thread",
}


def contention(controller, partitions, repeats: int) -> None:
    """Each way of :data:`CONTENTION` ``repeats`` times, in a rotated order each round; per
    way the median over rounds of rows per CPU-second of the process and of the task's thread,
    each against the same round's in-process run (median, min and max of the ratio)."""
    import statistics

    ways = list(CONTENTION)
    seen: dict[str, list[dict]] = {w: [] for w in ways}
    for r in range(repeats):
        for way in ways[r % len(ways) :] + ways[: r % len(ways)]:
            seen[way].append(_contention_run(controller, partitions, way))
    print(
        "\n| run | rounds | rows per CPU-s (process) | vs in process | rows per CPU-s (task "
        "thread) | vs in process | wall (s) |"
    )
    print("|---|---|---|---|---|---|---|")
    for way in ways:
        runs = seen[way]
        process = [x["rows"] / x["cpu"] for x in runs]
        thread = [x["rows"] / x["thread_cpu"] for x in runs]
        base_p = [x["rows"] / x["cpu"] for x in seen["serial"]]
        base_t = [x["rows"] / x["thread_cpu"] for x in seen["serial"]]
        rp = [a / b for a, b in zip(process, base_p, strict=True)]
        rt = [a / b for a, b in zip(thread, base_t, strict=True)]
        print(
            f"| {CONTENTION[way]} | {len(runs)} | {statistics.median(process):,.0f} | "
            f"{statistics.median(rp):.2f} ({min(rp):.2f}–{max(rp):.2f}) | "
            f"{statistics.median(thread):,.0f} | {statistics.median(rt):.2f} "
            f"({min(rt):.2f}–{max(rt):.2f}) | {statistics.median(x['wall'] for x in runs):.1f} |"
        )
    print(f"\nload average at the end {_load()}")


def _binary(binary, controller, partition) -> dict:
    """fdcontrol-replay on the partition written as CSV (the time, the measurements and a
    schedule's parameter column)."""
    from fdcontrol.controller_file import load_controller

    file = load_controller(controller)
    names = ["t", *(s.name for s in file.signals.y)]
    if file.schedule is not None and file.schedule.signal not in names:
        names.append(file.schedule.signal)
    folder = Path(tempfile.mkdtemp(prefix="bench_fleet_csv_"))
    try:
        table = pa.concat_tables(pq.read_table(f, columns=names) for f in partition.files)
        csv = folder / "in.csv"
        pacsv.write_csv(table, csv)
        t0, c0 = time.perf_counter(), os.times()
        subprocess.run(
            [binary, "-c", controller, "-i", str(csv), "-o", str(folder / "out.csv"), "-q"],
            check=True,
        )
        c1 = os.times()
        return {
            "rows": table.num_rows,
            "wall": time.perf_counter() - t0,
            "cpu": (c1.children_user - c0.children_user)
            + (c1.children_system - c0.children_system),
        }
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _big_partition(source, root: Path, gigabytes: float) -> Path:
    """A partition of about ``gigabytes`` GB: ``source``'s first file repeated, its time
    shifted so that the copies follow one another."""
    base = pq.read_table(source.files[0])
    n = base.num_rows
    t = base.column("t")
    span = float(t[n - 1].as_py() - t[0].as_py()) * n / (n - 1)
    folder = root / f"vehicle={source.vehicle}big" / f"date={source.date}"
    folder.mkdir(parents=True)
    t0 = base.column("t").to_numpy()
    written, i = 0, 0
    while written < gigabytes * 1e9:
        shifted = base.set_column(0, "t", pa.array(t0 + i * span))
        path = folder / f"part-{i:04d}.parquet"
        pq.write_table(shifted, path, row_group_size=250_000, compression="none")
        written += path.stat().st_size
        i += 1
    return folder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", required=True)
    ap.add_argument("--controller", required=True)
    ap.add_argument("--binary", default="target/release/fdcontrol-replay")
    ap.add_argument("--big-gb", type=float, default=0.0)
    ap.add_argument(
        "--contention",
        type=int,
        default=0,
        metavar="ROUNDS",
        help="only the contention table: in process, 2 plain processes and 2-worker "
        "LocalClusters (as the fleet replay makes them, profiler on, Arrow pools at 1 thread), "
        "ROUNDS rounds",
    )
    args = ap.parse_args()
    controller = str(Path(args.controller).resolve())
    partitions = discover(args.logs)
    print(f"{len(partitions)} partitions, {os.cpu_count()} cores, load average {_load()}")
    if args.contention > 0:
        contention(controller, partitions, args.contention)
        return
    runs = {
        "in process (baseline)": _run(controller, args.logs, "serial"),
        "LocalCluster, 1 worker": _run(controller, args.logs, "local", 1),
        "LocalCluster, 2 workers": _run(controller, args.logs, "local", 2),
    }
    base = runs["in process (baseline)"]
    per_cpu0 = base["rows"] / base["cpu"]
    print(
        "\n| run | rows | wall (s) | rows/s (wall) | task CPU (s) | rows per CPU-s | vs baseline "
        "| load average at the end |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, r in runs.items():
        per_cpu = r["rows"] / r["cpu"]
        print(
            f"| {name} | {r['rows']:,} | {r['wall']:.1f} | {r['rows'] / r['wall']:,.0f} | "
            f"{r['cpu']:.1f} | {per_cpu:,.0f} | {per_cpu / per_cpu0:.2f} | {r['load']} |"
        )
    two, one = runs["LocalCluster, 2 workers"], runs["LocalCluster, 1 worker"]
    print(f"\n2 workers vs 1: wall speed-up {one['wall'] / two['wall']:.2f} (load {_load()})")
    if Path(args.binary).exists():
        b = _binary(args.binary, controller, partitions[0])
        print(
            f"fdcontrol-replay on {partitions[0].name} as CSV: {b['rows']:,} rows, "
            f"{b['rows'] / b['wall']:,.0f} rows/s wall, {b['rows'] / b['cpu']:,.0f} rows per "
            f"CPU-s ({b['rows'] / b['cpu'] / per_cpu0:.2f} of the Parquet baseline's)"
        )
    if args.big_gb > 0:
        root = Path(tempfile.mkdtemp(prefix="bench_fleet_big_"))
        try:
            small = root / "small"
            folder = partitions[0].files[0]
            (small / f"vehicle={partitions[0].vehicle}" / f"date={partitions[0].date}").mkdir(
                parents=True
            )
            shutil.copy(
                folder, small / f"vehicle={partitions[0].vehicle}" / f"date={partitions[0].date}"
            )
            big = root / "big"
            t0 = time.perf_counter()
            _big_partition(partitions[0], big, args.big_gb)
            print(f"\nwrote the {args.big_gb:g} GB partition in {time.perf_counter() - t0:.0f} s")
            print(
                "\n| partition | bytes | rows | files | alarms | peak RSS of the worker (MiB) "
                "| rows per CPU-s | wall (s) | load average at the end |"
            )
            print("|---|---|---|---|---|---|---|---|---|")
            for name, logs in (("one file", small), (f"{args.big_gb:g} GB", big)):
                (part,) = discover(logs)
                r = _run(controller, logs, "local", 1)
                print(
                    f"| {name} | {part.bytes / 1e9:.2f} GB | {r['rows']:,} | {len(part.files)} | "
                    f"{r['alarms']:,} | {r['peak'] / 2**20:.0f} | {r['rows'] / r['cpu']:,.0f} | "
                    f"{r['wall']:.0f} | {r['load']} |"
                )
        finally:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
