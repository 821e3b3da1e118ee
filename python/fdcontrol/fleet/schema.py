"""The fleet's logs: Parquet files in Hive partitions ``vehicle=ID/date=YYYY-MM-DD/*.parquet``.

Schema of every file of a partition (``docs/fleet.md``):

=================== ============ ==========================================================
column              type         meaning
=================== ============ ==========================================================
``t``               float64      time, seconds since 00:00 UTC of the partition's date
measurement names   float64/32   one column per measurement of the controller file (its
                                 ``signals.y`` names), in the controller's units
``u`` names         float64/32   the recorded controls: read by ``--open-loop`` (then
                                 required), else optional and kept
``load``            float64/32   the vehicle's load: read by a controller scheduled on it
                                 (then required; its ``schedule.signal``), else optional
=================== ============ ==========================================================

A scheduled controller's parameter column is the file's ``schedule.signal`` (``load`` for the
railway's deployable controller); it is required whatever its name.

Other columns are allowed and not read. A null is a missing value: the replay treats it as
``fdcontrol-replay`` treats an empty cell (``--on-bad-row``), a NaN or infinity as a
non-finite cell. The files of a partition are read in the order of their names, as one
stream: the sample-time rules of the replay (the rate the controller runs at, gaps and
irregular steps, times that go back) hold across them. Each partition is replayed on its own,
from the controller's initial state.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
import re
from dataclasses import dataclass
from pathlib import Path

from fdcontrol.errors import FleetLogError

__all__ = ["OPTIONAL_COLUMNS", "Partition", "check_schema", "discover", "file_digest"]

#: The time column.
TIME = "t"
#: Optional columns besides the recorded controls.
OPTIONAL_COLUMNS = ("load",)
#: What a vehicle's identifier may hold.
VEHICLE_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class Partition:
    """One vehicle's logs of one day: its files (sorted by name) and their sizes and
    modification times (nanoseconds), which identify the data for a resumed run."""

    vehicle: str
    date: str
    files: tuple[str, ...]
    sizes: tuple[int, ...]
    mtimes: tuple[int, ...]

    @property
    def name(self) -> str:
        """``vehicle=ID/date=YYYY-MM-DD``: the partition in messages."""
        return f"vehicle={self.vehicle}/date={self.date}"

    @property
    def bytes(self) -> int:
        """Total size of its files."""
        return sum(self.sizes)

    def midnight(self) -> _dt.datetime:
        """00:00 UTC of its date: the origin of ``t``."""
        return _dt.datetime.fromisoformat(self.date).replace(tzinfo=_dt.timezone.utc)


def _value(part: str, key: str, path: Path) -> str:
    prefix = f"{key}="
    if not part.startswith(prefix):
        raise FleetLogError(
            f"{path}: expected a folder `{prefix}...` (Hive layout vehicle=ID/date=YYYY-MM-DD)"
        )
    return part[len(prefix) :]


def discover(logs: str | os.PathLike[str]) -> list[Partition]:
    """Every partition under ``logs``, sorted by vehicle then date.

    Raises
    ------
    FleetLogError
        ``logs`` is not a folder, holds no partition, or a folder or file does not follow
        the layout (a bad vehicle identifier or date, a partition without Parquet files).
    """
    root = Path(logs)
    if not root.is_dir():
        raise FleetLogError(f"`logs` = {str(logs)!r} is not a folder")
    found = []
    for vdir in sorted(p for p in root.iterdir() if p.is_dir() and "=" in p.name):
        vehicle = _value(vdir.name, "vehicle", vdir)
        if not VEHICLE_ID.match(vehicle):
            raise FleetLogError(
                f"{vdir}: the vehicle identifier {vehicle!r} is not one (letters, digits, "
                "'_', '.', '-', at most 64)"
            )
        for ddir in sorted(p for p in vdir.iterdir() if p.is_dir()):
            date = _value(ddir.name, "date", ddir)
            try:
                if _dt.date.fromisoformat(date).isoformat() != date:
                    raise ValueError(date)
            except ValueError:
                raise FleetLogError(f"{ddir}: {date!r} is not a date YYYY-MM-DD") from None
            files = sorted(ddir.glob("*.parquet"))
            if not files:
                raise FleetLogError(f"{ddir}: no .parquet file in the partition")
            stats = [f.stat() for f in files]
            found.append(
                Partition(
                    vehicle,
                    date,
                    tuple(str(f) for f in files),
                    tuple(s.st_size for s in stats),
                    tuple(s.st_mtime_ns for s in stats),
                )
            )
    if not found:
        raise FleetLogError(
            f"{root}: no partition vehicle=ID/date=YYYY-MM-DD with Parquet files in it"
        )
    return found


def _float_type(field, *, time: bool) -> bool:
    import pyarrow as pa

    if time:
        return pa.types.is_float64(field.type)
    return pa.types.is_float64(field.type) or pa.types.is_float32(field.type)


def check_schema(path: str, schema, y_names, u_names=(), extra=()) -> list[str]:
    """Checks the Arrow ``schema`` of the file ``path`` against the controller's
    measurements ``y_names``, the columns the replay reads besides them ``extra`` (pairs of
    name and what it is: the scheduling parameter, the recorded controls under
    ``--open-loop``) and the recorded controls ``u_names``; returns the columns to read:
    ``t``, the measurements in the controller's order, then the ``extra`` names.

    Raises
    ------
    FleetLogError
        A missing or repeated column, or one of another type (``t`` float64, the
        measurements, controls, extra columns and ``load`` float64 or float32).
    """
    names = list(schema.names)
    required = [
        (TIME, "the time"),
        *((name, "a measurement of the controller") for name in y_names),
        *extra,
    ]
    for name, what in required:
        count = names.count(name)
        if count == 0:
            raise FleetLogError(
                f"{path}: no column `{name}` ({what}) in the file; its columns are {names[:24]}"
            )
        if count > 1:
            raise FleetLogError(f"{path}: the column `{name}` appears {count} times")
    typed = [TIME, *y_names, *(name for name, _ in extra), *u_names, *OPTIONAL_COLUMNS]
    for name in dict.fromkeys(typed):
        if name not in names:
            continue
        field = schema.field(name)
        if not _float_type(field, time=name == TIME):
            wanted = "float64" if name == TIME else "float64 or float32"
            raise FleetLogError(
                f"{path}: the column `{name}` is {field.type}, expected {wanted}"
                + (" (seconds since 00:00 UTC of the partition's date)" if name == TIME else "")
            )
    return [TIME, *y_names, *(name for name, _ in extra)]


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes (the controller file of a run)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
