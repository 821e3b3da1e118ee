"""``fdcontrol fleet replay``: every partition of a fleet's logs replayed on Dask, then the
fleet's tables and report.

Each partition is one task of :func:`fdcontrol.sweep.run_sweep`
(:func:`~fdcontrol.fleet.partition.replay_partition` on a worker): an embedded
``LocalCluster`` by default, an existing scheduler (``tcp://host:port``), a ``Client`` the
caller made (a dask-jobqueue cluster's), or ``"serial"`` in this process. The manifest
``OUT/manifest.jsonl`` keeps each partition's summary as it finishes, keyed by the controller
file's content, the partition's files (names, sizes, modification times), the options and
the output folder: a run started again replays only the partitions not yet done (or whose
files changed), and a failing partition is a row with its error while the others go on.

The outputs in ``OUT``:

- ``alarms.parquet``: every alarm (vehicle, date, channel, time, direction, statistic, t,
  sample, onset);
- ``partitions.parquet``: one row per partition (its numbers, or its error);
- ``partitions/vehicle=ID/date=D/alarms.parquet`` (and ``rows.parquet`` with ``--rows``);
- ``report.md`` and its figures (:mod:`fdcontrol.fleet.report`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from fdcontrol.errors import FleetLogError, ParameterError
from fdcontrol.fleet.partition import BATCH_ROWS, alarm_schema, partition_dir, replay_partition
from fdcontrol.fleet.schema import Partition, discover, file_digest
from fdcontrol.sweep import SweepTask, TaskResult, run_sweep

__all__ = ["FleetRun", "replay_fleet", "write_tables"]

#: The manifest of a run, in its output folder.
MANIFEST = "manifest.jsonl"


@dataclass(frozen=True)
class FleetRun:
    """A finished fleet replay: each partition's result, in partition order, and the files
    written."""

    partitions: list[Partition]
    results: list[TaskResult]
    files: dict[str, Path]

    @property
    def failed(self) -> list[TaskResult]:
        return [r for r in self.results if not r.ok]


def _tasks(controller: str, partitions, out: str, options, rows: bool, batch_rows: int):
    digest = file_digest(controller)
    return [
        SweepTask(
            args=(controller, p, out, tuple(options), rows, batch_rows),
            kwargs={},
            label={"vehicle": p.vehicle, "date": p.date, "controller_sha256": digest},
        )
        for p in partitions
    ]


def _digest_task(task: SweepTask) -> SweepTask:
    """The task keyed by the controller's content, not only its path."""
    return SweepTask(args=(*task.args, task.label["controller_sha256"]), label=task.label)


def replay_partition_keyed(
    controller: str,
    partition: Partition,
    out: str,
    options: tuple[str, ...],
    rows: bool,
    batch_rows: int,
    controller_sha256: str,
) -> dict:
    """:func:`replay_partition`, its task keyed also by the controller file's SHA-256 (a
    controller file rewritten in place replays again); refuses a file that changed since."""
    if file_digest(controller) != controller_sha256:
        raise FleetLogError(f"{controller}: the controller file changed during the run")
    return replay_partition(controller, partition, out, options, rows, batch_rows)


def replay_fleet(
    controller: str | os.PathLike[str],
    logs: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    scheduler: object = "local",
    n_workers: int | None = None,
    options: Sequence[str] = (),
    rows: bool = False,
    retry_failed: bool = False,
    batch_rows: int = BATCH_ROWS,
    progress: Callable[[int, int, TaskResult], None] | None = None,
    report: bool = True,
) -> FleetRun:
    """Replays every partition of ``logs`` through ``controller`` into ``out`` (see the
    module); returns the run. ``options`` are ``fdcontrol-replay``'s row options (``--dt``,
    ``--method``, ``--time-tolerance``, ``--irregular``, ``--on-bad-row``, ``--open-loop``).

    Raises
    ------
    FleetLogError
        ``logs`` does not follow the layout (a partition whose *files* are bad is a failed
        row instead).
    ParameterError
        A bad scheduler, worker count or batch size.
    """
    if isinstance(batch_rows, bool) or not isinstance(batch_rows, int) or batch_rows < 1:
        raise ParameterError(f"`batch_rows` must be an integer >= 1, got {batch_rows!r}")
    controller, out_dir = str(Path(controller).resolve()), Path(out).resolve()
    from fdcontrol.controller_file import load_controller

    load_controller(controller)  # a bad controller file stops here, not once per partition
    partitions = discover(logs)
    out_dir.mkdir(parents=True, exist_ok=True)
    tasks = [
        _digest_task(t)
        for t in _tasks(controller, partitions, str(out_dir), options, rows, batch_rows)
    ]
    results = run_sweep(
        replay_partition_keyed,
        tasks,
        store=out_dir / MANIFEST,
        scheduler=scheduler,
        n_workers=n_workers,
        retry_failed=retry_failed,
        progress=progress,
    )
    files = write_tables(out_dir, partitions, results)
    if report:
        from fdcontrol.fleet.report import write_report

        files.update(write_report(out_dir, logs=Path(logs), controller=controller))
    return FleetRun(partitions, results, files)


def _row(partition: Partition, result: TaskResult) -> dict:
    """One row of ``partitions.parquet``."""
    # A finished partition's summary is a dict (replay_partition's); a failed one's is None.
    v = result.value if isinstance(result.value, dict) else {}
    channels = v.get("channels") or []
    return {
        "vehicle": partition.vehicle,
        "date": partition.date,
        "status": "ok" if result.ok else "failed",
        "error": result.error,
        "files": len(partition.files),
        "bytes": partition.bytes,
        "rows": v.get("rows"),
        "hours": v.get("hours"),
        "t_first": (v.get("span") or [None, None])[0],
        "t_last": (v.get("span") or [None, None])[1],
        "dt": v.get("dt"),
        "skipped": v.get("skipped"),
        "held": v.get("held"),
        "irregular": v.get("irregular"),
        "alarms": v.get("alarms"),
        "load": (v.get("load") or {}).get("mean"),
        "alarms_by_channel": json.dumps({c["name"]: c["up"] + c["down"] for c in channels}),
        "warnings": json.dumps(v.get("warnings") or []),
        "seconds": result.seconds,
        "cpu_seconds": v.get("cpu_seconds"),
        "rows_per_second": v.get("rows_per_second"),
        "peak_rss_bytes": v.get("peak_rss_bytes"),
        "from_earlier_run": result.cached,
    }


def write_tables(out: Path, partitions: list[Partition], results: list[TaskResult]) -> dict:
    """``partitions.parquet`` (a row per partition) and ``alarms.parquet`` (the partitions'
    alarms with ``vehicle`` and ``date``, copied a row group at a time)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = [_row(p, r) for p, r in zip(partitions, results, strict=True)]
    summary_path = out / "partitions.parquet"
    pq.write_table(pa.Table.from_pylist(rows), summary_path.with_suffix(".tmp"))
    os.replace(summary_path.with_suffix(".tmp"), summary_path)
    schema = pa.schema([("vehicle", pa.string()), ("date", pa.date32()), *alarm_schema()])
    alarms_path = out / "alarms.parquet"
    tmp = alarms_path.with_suffix(".tmp")
    with pq.ParquetWriter(tmp, schema) as writer:
        for p, r in zip(partitions, results, strict=True):
            path = partition_dir(out, p) / "alarms.parquet"
            if not r.ok or not path.exists():
                continue
            with pq.ParquetFile(path) as f:
                for i in range(f.num_row_groups):
                    part = f.read_row_group(i)
                    n = part.num_rows
                    vehicle = pa.array([p.vehicle] * n, pa.string())
                    date = pa.array([p.midnight().date()] * n, pa.date32())
                    columns = [vehicle, date, *part.columns]
                    writer.write_table(pa.Table.from_arrays(columns, schema=schema))
    os.replace(tmp, alarms_path)
    return {"partitions": summary_path, "alarms": alarms_path}
