"""``fdcontrol fleet ...``: the fleet's subcommands, registered through the
``fdcontrol.commands`` entry point (:func:`register`). ``fleet replay`` is the library's; an
application adds its own (the railway's ``fleet simulate``) with :func:`fleet_subcommands`.
"""

from __future__ import annotations

import argparse
import sys

import fdcontrol

#: The attribute of the ``fleet`` parser that holds its subparsers.
_SUBCOMMANDS = "_fdcontrol_fleet_subcommands"


def fleet_subcommands(sub) -> argparse._SubParsersAction:
    """The subparsers of ``fdcontrol fleet`` (made on first use) in the subparsers ``sub`` of
    ``fdcontrol``."""
    fleet = sub.choices.get("fleet")
    if fleet is None:
        fleet = sub.add_parser("fleet", help="fleet logs (Parquet): replay, simulate, report")
        setattr(fleet, _SUBCOMMANDS, fleet.add_subparsers(dest="fleet", required=True))
    return getattr(fleet, _SUBCOMMANDS)


class _Bar:
    """One self-overwriting line on stderr: bar, partitions done, rows, the last partition."""

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.rows = 0

    def __call__(self, done: int, total: int, result) -> None:
        width = 30
        filled = int(width * done / total) if total else width
        self.rows += (result.value or {}).get("rows") or 0
        label = f"vehicle={result.label.get('vehicle')}/date={result.label.get('date')}"
        state = "cached" if result.cached else ("ok" if result.ok else "FAILED")
        self.stream.write(
            f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} partitions, "
            f"{self.rows:,} rows  {label[:40]:<40} {state:<6}"
        )
        self.stream.flush()


def _cmd_replay(args: argparse.Namespace) -> int:
    from fdcontrol.fleet.replay import replay_fleet

    options = list(args.replay_options)
    if options[:1] == ["--"]:
        options = options[1:]
    run = replay_fleet(
        args.controller,
        args.logs,
        args.out,
        scheduler=args.scheduler,
        n_workers=args.workers,
        options=options,
        rows=args.rows,
        retry_failed=args.retry_failed,
        progress=None if args.quiet else _Bar(),
    )
    if not args.quiet:
        print(file=sys.stderr)
    ok = len(run.results) - len(run.failed)
    print(
        f"fdcontrol {fdcontrol.__version__}: fleet replay, {len(run.results)} partitions: "
        f"{ok} replayed, {len(run.failed)} failed "
        f"({sum(r.cached for r in run.results)} from earlier runs)"
    )
    for result in run.failed:
        label = f"vehicle={result.label['vehicle']}/date={result.label['date']}"
        print(f"  FAILED {label}: {result.error}")
    for name, path in run.files.items():
        print(f"  {name:<24} {path}")
    return 1 if run.failed else 0


def add_replay(fleet) -> None:
    """``fdcontrol fleet replay``."""
    p = fleet.add_parser(
        "replay",
        help="replay every partition of a fleet's Parquet logs through a controller file",
        description="Replays the logs LOGS/vehicle=ID/date=YYYY-MM-DD/*.parquet through the "
        "controller file on Dask and writes the alarms table, the per-partition summaries and "
        "the fleet report into OUT (docs/fleet.md). Options of fdcontrol-replay for the rows "
        "(--dt, --method, --time-tolerance, --irregular, --on-bad-row, --open-loop) go after `--`.",
    )
    p.add_argument("--controller", required=True, help="controller file (JSON)")
    p.add_argument("--logs", required=True, help="folder of the Hive partitions")
    p.add_argument("--out", required=True, help="output folder (resumed when it holds a run)")
    p.add_argument(
        "--scheduler",
        default="local",
        help="'local' (embedded LocalCluster, default), 'serial' (in this process), or the "
        "address tcp://host:port of a running Dask scheduler",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="workers of the embedded cluster (default: cores)"
    )
    p.add_argument(
        "--rows", action="store_true", help="also write each partition's replayed rows (Parquet)"
    )
    p.add_argument(
        "--retry-failed", action="store_true", help="replay again the partitions that failed"
    )
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.add_argument("replay_options", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    p.set_defaults(func=_cmd_replay)


def register(sub) -> None:
    """Adds ``fdcontrol fleet replay`` to the ``fdcontrol`` subparsers ``sub``."""
    add_replay(fleet_subcommands(sub))
