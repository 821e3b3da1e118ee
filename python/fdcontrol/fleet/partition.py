"""The replay of one partition (one vehicle, one day) on a worker: its Parquet files streamed
a record batch at a time through the Rust row loop of ``fdcontrol-replay``
(``fdcontrol._core.replay_columns``), the alarms (and, when asked, the replayed rows) written
as they come to the partition's own Parquet files.

Memory is bounded by the batch size (``batch_rows`` rows of the columns read, one row group's
pages at a time) whatever the partition's size: nothing of a partition is held whole. The
outputs are written under temporary names and renamed when the partition is done, so a
partition interrupted half-way leaves no output that looks finished.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fdcontrol.fleet.schema import Partition, check_schema

if TYPE_CHECKING:
    from pyarrow.parquet import ParquetWriter

__all__ = ["BATCH_ROWS", "alarm_schema", "partition_dir", "replay_partition"]

#: Rows per record batch read (and handed to the runtime at once).
BATCH_ROWS = 1 << 16
#: Read buffer of each column chunk (bytes): pages are read through it, not whole chunks.
READ_BUFFER = 1 << 20


def partition_dir(out: str | Path, partition: Partition) -> Path:
    """``out/partitions/vehicle=ID/date=YYYY-MM-DD``: where a partition's outputs go."""
    return Path(out) / "partitions" / f"vehicle={partition.vehicle}" / f"date={partition.date}"


def alarm_schema():
    """Arrow schema of a partition's alarms (the fleet table adds ``vehicle`` and ``date``)."""
    import pyarrow as pa

    return pa.schema(
        [
            ("channel", pa.string()),
            ("time", pa.timestamp("us", tz="UTC")),
            ("t", pa.float64()),
            ("direction", pa.string()),
            ("statistic", pa.float64()),
            ("sample", pa.int64()),
            ("onset_t", pa.float64()),
            ("onset_time", pa.timestamp("us", tz="UTC")),
        ]
    )


def _column(array) -> tuple[np.ndarray, np.ndarray | None]:
    """A float column of a batch as float64 values and a mask of its nulls (``None``: none)."""
    values = array.to_numpy(zero_copy_only=False).astype(np.float64, copy=False)
    if array.null_count == 0:
        return values, None
    return values, array.is_null().to_numpy(zero_copy_only=False)


class _Load:
    """Running count, sum, minimum and maximum of the ``load`` column, where a file has one."""

    def __init__(self):
        self.count, self.total, self.low, self.high = 0, 0.0, math.inf, -math.inf

    def add(self, values: np.ndarray) -> None:
        values = values[np.isfinite(values)]
        if values.size:
            self.count += values.size
            self.total += float(values.sum())
            self.low, self.high = min(self.low, values.min()), max(self.high, values.max())

    def summary(self) -> dict | None:
        if not self.count:
            return None
        return {"mean": self.total / self.count, "min": float(self.low), "max": float(self.high)}


def _batches(partition: Partition, y_names, u_names, extra, batch_rows: int, load: _Load):
    """``(t, t_missing, [y], [y_missing])`` of every record batch of the partition's files,
    ``y`` the measurements then the ``extra`` columns (:func:`check_schema`), noting the
    ``load`` column in ``load`` when a file has it."""
    import pyarrow.parquet as pq

    for path in partition.files:
        with pq.ParquetFile(path, buffer_size=READ_BUFFER, pre_buffer=False) as f:
            columns = check_schema(path, f.schema_arrow, y_names, u_names, extra)
            has_load = "load" in f.schema_arrow.names
            # each file column once (pyarrow drops a repeated name): a schedule's signal may
            # be a measurement too, and the load both the parameter and the summary's column
            read = list(dict.fromkeys([*columns, *(["load"] if has_load else [])]))
            for batch in f.iter_batches(batch_size=batch_rows, columns=read, use_threads=False):
                values = {name: _column(batch.column(i)) for i, name in enumerate(read)}
                t, t_missing = values[columns[0]]
                ys = [values[name] for name in columns[1:]]
                if has_load:
                    load.add(values["load"][0])
                yield t, t_missing, [y for y, _ in ys], [m for _, m in ys]


def extra_columns(file, options: Sequence[str]) -> list[tuple[str, str]]:
    """The columns the replay of the controller file ``file`` (loaded) reads besides the
    time and the measurements, with what each is for, in ``fdcontrol-replay``'s order: the
    scheduling parameter, then under ``--open-loop`` the recorded controls. (The Rust side,
    ``replay::extra_columns``, decides the same list; a batch that disagrees with it is
    refused there with a message naming the columns.)"""
    extra = []
    if file.schedule is not None:
        extra.append((file.schedule.signal, f"the scheduling parameter {file.schedule.parameter}"))
    if "--open-loop" in options:
        extra += [(s.name, f"the recorded control {s.name} (--open-loop)") for s in file.signals.u]
    return extra


class _Writers:
    """The partition's alarms (and rows) Parquet writers, opened on first use."""

    def __init__(self, dest: Path, partition: Partition, r_names: list[str]):
        self.dest, self.r_names = dest, r_names
        self.origin = np.datetime64(partition.date, "us")
        self.alarms: ParquetWriter | None = None
        self.rows: ParquetWriter | None = None
        self.alarm_count = 0

    def _times(self, seconds: np.ndarray):
        import pyarrow as pa

        finite = np.isfinite(seconds)
        us = np.round(np.where(finite, seconds, 0.0) * 1e6).astype(np.int64)
        return pa.array(self.origin + us.astype("timedelta64[us]"), mask=~finite).cast(
            pa.timestamp("us", tz="UTC")
        )

    def emit(self, kind: str, columns: dict) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if kind == "rows":
            table = pa.table(columns)
            if self.rows is None:
                self.rows = pq.ParquetWriter(self.dest / "rows.parquet.tmp", table.schema)
            self.rows.write_table(table)
            return
        names = np.array(self.r_names, dtype=object)[columns["channel"]]
        onset = columns["onset_t"]
        table = pa.table(
            {
                "channel": pa.array(names, pa.string()),
                "time": self._times(columns["t"]),
                "t": columns["t"],
                "direction": pa.array(np.where(columns["up"], "up", "down"), pa.string()),
                "statistic": columns["statistic"],
                "sample": columns["sample"],
                "onset_t": pa.array(onset, mask=np.isnan(onset)),
                "onset_time": self._times(onset),
            },
            schema=alarm_schema(),
        )
        self._alarm_writer().write_table(table)
        self.alarm_count += table.num_rows

    def _alarm_writer(self):
        import pyarrow.parquet as pq

        if self.alarms is None:
            self.alarms = pq.ParquetWriter(self.dest / "alarms.parquet.tmp", alarm_schema())
        return self.alarms

    def close(self, report: dict | None, rows: bool) -> None:
        """Closes the writers; on success (``report``) renames the files into place."""
        import pyarrow as pa

        if report is not None:
            self._alarm_writer()
            if rows and self.rows is None:
                fields = [(c, pa.float64()) for c in report["columns"] if c != "alarm"]
                if report["monitored"]:
                    fields.append(("alarm", pa.bool_()))
                import pyarrow.parquet as pq

                self.rows = pq.ParquetWriter(self.dest / "rows.parquet.tmp", pa.schema(fields))
        for name, writer in (("alarms", self.alarms), ("rows", self.rows)):
            if writer is None:
                continue
            writer.close()
            tmp = self.dest / f"{name}.parquet.tmp"
            if report is None:
                tmp.unlink(missing_ok=True)
            else:
                os.replace(tmp, self.dest / f"{name}.parquet")


def _reset_peak_rss() -> bool:
    """Resets this process's peak resident size (Linux ``clear_refs`` 5); ``False`` if not
    possible."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def _peak_rss() -> int | None:
    """This process's peak resident size since the last reset (bytes), if known."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def replay_partition(
    controller: str,
    partition: Partition,
    out: str,
    options: tuple[str, ...] = (),
    rows: bool = False,
    batch_rows: int = BATCH_ROWS,
) -> dict:
    """Replays ``partition`` through the controller file ``controller`` with
    ``fdcontrol-replay``'s row options ``options`` and writes its alarms (and, when ``rows``,
    its replayed rows, the replay CSV's columns) under :func:`partition_dir`. Returns its
    summary: the replay's numbers (rows, skipped, held, irregular steps, span, sample time,
    alarms per channel and the first of each, warnings, the summary text) and the cost (wall
    and CPU seconds, peak resident bytes of the worker process during the replay).

    Raises
    ------
    FleetLogError
        A file of the partition does not follow the schema.
    ReplayError
        The replay stopped (the message is ``fdcontrol-replay``'s on the same data as CSV).
    """
    from fdcontrol import _core
    from fdcontrol.controller_file import load_controller

    started, cpu = time.perf_counter(), time.process_time()
    measured = _reset_peak_rss()
    file = load_controller(controller)
    y_names = [s.name for s in file.signals.y]
    u_names = [s.name for s in file.signals.u]
    r_names = [s.name for s in file.signals.r]
    dest = partition_dir(out, partition)
    dest.mkdir(parents=True, exist_ok=True)
    writers = _Writers(dest, partition, r_names)
    load, report = _Load(), None
    try:
        report = _core.replay_columns(
            controller,
            partition.name,
            _batches(partition, y_names, u_names, extra_columns(file, options), batch_rows, load),
            writers.emit,
            list(options),
            rows,
        )
    finally:
        writers.close(report, rows)
    seconds = time.perf_counter() - started
    span = report["span"]
    return {
        "vehicle": partition.vehicle,
        "date": partition.date,
        "files": len(partition.files),
        "bytes": partition.bytes,
        **{k: report[k] for k in ("rows", "skipped", "held", "irregular", "first_irregular")},
        "span": span,
        "hours": 0.0 if span is None else (span[1] - span[0]) / 3600.0,
        "dt": report["dt"],
        "controller": report["controller"],
        "monitored": report["monitored"],
        "channels": report["channels"],
        "alarms": writers.alarm_count,
        "load": load.summary(),
        "warnings": report["warnings"],
        "text": report["text"],
        "seconds": seconds,
        "cpu_seconds": time.process_time() - cpu,
        "rows_per_second": report["rows"] / seconds if seconds > 0 else None,
        "peak_rss_bytes": _peak_rss() if measured else None,
        "alarms_file": str((dest / "alarms.parquet").relative_to(out)),
        "rows_file": str((dest / "rows.parquet").relative_to(out)) if rows else None,
    }
