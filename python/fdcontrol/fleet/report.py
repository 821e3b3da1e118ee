"""The fleet report: ``report.md``, ``findings.json`` and two figures, from a replay's tables.

- ``alarms_per_vehicle_hour.png``: alarms per vehicle-hour of each vehicle, by channel;
- ``alarms_heatmap.png``: vehicle × day, alarms per hour (every channel);
- ``report.md``: the run (controller, partitions, rows, throughput, memory), the failed
  partitions with their errors, the findings (persistent faults of each channel,
  :mod:`fdcontrol.fleet.findings`) and the faults they point at (input and sensor,
  :mod:`fdcontrol.fleet.attribution`), the false-alarm rate outside them, for the fleet and
  per vehicle with their intervals, against the calibration's (the controller file's
  ``provenance.calibration``, when there), and, when the logs hold ``truth.json``, the
  injected faults found or missed.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from fdcontrol.fleet.attribution import attribute, compare_truth
from fdcontrol.fleet.findings import GAP, MIN_ALARMS, SEGMENT, find

__all__ = ["write_report"]


def _rows(out: Path) -> list[dict]:
    import pyarrow.parquet as pq

    return pq.read_table(out / "partitions.parquet").to_pylist()


def _figures(out: Path, rows: list[dict]) -> dict[str, Path]:
    """The two figures (matplotlib, the ``plots`` extra)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "ok" and r["hours"]]
    vehicles = sorted({r["vehicle"] for r in ok})
    dates = sorted({r["date"] for r in ok})
    channels = sorted({c for r in ok for c in json.loads(r["alarms_by_channel"])})
    files = {}
    fig, ax = plt.subplots(figsize=(max(6.0, 0.6 * len(vehicles) + 2), 4.0))
    bottom = np.zeros(len(vehicles))
    for channel in channels:
        rate = np.array(
            [
                sum(
                    json.loads(r["alarms_by_channel"]).get(channel, 0)
                    for r in ok
                    if r["vehicle"] == v
                )
                / sum(r["hours"] for r in ok if r["vehicle"] == v)
                for v in vehicles
            ]
        )
        ax.bar(vehicles, rate, bottom=bottom, label=channel)
        bottom += rate
    ax.set_yscale("symlog", linthresh=10.0)
    ax.set_ylabel("alarms per vehicle-hour")
    ax.set_xlabel("vehicle")
    ax.legend(title="residual")
    ax.set_title("Alarms per vehicle-hour")
    fig.tight_layout()
    files["alarms_per_vehicle_hour"] = out / "alarms_per_vehicle_hour.png"
    fig.savefig(files["alarms_per_vehicle_hour"], dpi=120)
    plt.close(fig)
    grid = np.full((len(vehicles), len(dates)), np.nan)
    for r in ok:
        grid[vehicles.index(r["vehicle"]), dates.index(r["date"])] = r["alarms"] / r["hours"]
    fig, ax = plt.subplots(
        figsize=(max(5.0, 0.8 * len(dates) + 3), max(3.0, 0.35 * len(vehicles) + 1.5))
    )
    shown = np.log10(1.0 + grid)
    image = ax.imshow(shown, aspect="auto", cmap="magma_r")
    ax.set_xticks(range(len(dates)), dates, rotation=45, ha="right")
    ax.set_yticks(range(len(vehicles)), vehicles)
    bar = fig.colorbar(image, ax=ax)
    bar.set_label("log10(1 + alarms per hour)")
    ax.set_title("Alarms per hour, vehicle x day (blank: no data or failed)")
    fig.tight_layout()
    files["alarms_heatmap"] = out / "alarms_heatmap.png"
    fig.savefig(files["alarms_heatmap"], dpi=120)
    plt.close(fig)
    return files


def _g(value, digits: int = 4) -> str:
    return (
        "—"
        if value is None or (isinstance(value, float) and math.isnan(value))
        else f"{value:.{digits}g}"
    )


def _run_lines(rows: list[dict]) -> list[str]:
    ok = [r for r in rows if r["status"] == "ok"]
    total_rows = sum(r["rows"] or 0 for r in ok)
    hours = sum(r["hours"] or 0.0 for r in ok)
    cpu = sum(r["cpu_seconds"] or 0.0 for r in ok)
    peak = max((r["peak_rss_bytes"] or 0 for r in ok), default=0)
    return [
        f"- partitions: {len(rows)} ({len(ok)} replayed, {len(rows) - len(ok)} failed; "
        f"{sum(bool(r['from_earlier_run']) for r in rows)} from an earlier run)",
        f"- rows replayed: {total_rows:,} ({hours:.3g} vehicle-hours), "
        f"{sum(r['alarms'] or 0 for r in ok):,} alarms",
        f"- CPU time in the partitions: {cpu:.1f} s ({total_rows / cpu:,.0f} rows per CPU-second)"
        if cpu > 0
        else "- CPU time in the partitions: —",
        f"- largest peak resident size of a worker during a partition: {peak / 2**20:.0f} MiB",
    ]


def _partition_table(rows: list[dict]) -> list[str]:
    lines = [
        "| vehicle | date | load | rows | hours | alarms | per hour | skipped | held "
        "| irregular | status |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        per_hour = r["alarms"] / r["hours"] if r["status"] == "ok" and r["hours"] else None
        lines.append(
            f"| {r['vehicle']} | {r['date']} | {_g(r.get('load'), 3)} | {r['rows'] or '—'} | "
            f"{_g(r['hours'], 3)} | "
            f"{r['alarms'] if r['alarms'] is not None else '—'} | {_g(per_hour, 3)} | "
            f"{r['skipped'] if r['skipped'] is not None else '—'} | "
            f"{r['held'] if r['held'] is not None else '—'} | "
            f"{r['irregular'] if r['irregular'] is not None else '—'} | {r['status']} |"
        )
    return lines


def _mean_load(rows: list[dict], vehicle: str) -> float | None:
    loads = [r["load"] for r in rows if r["vehicle"] == vehicle and r.get("load") is not None]
    return sum(loads) / len(loads) if loads else None


def _provenance(controller: str | None) -> dict:
    if not controller:
        return {}
    from fdcontrol.controller_file import load_controller

    return load_controller(controller).provenance or {}


def _estimate_doc(e) -> dict:
    """A ``RateEstimate`` as JSON; its exposure is in channel-hours."""
    return asdict(e)


def _fault_lines(faults) -> list[str]:
    lines = [
        "| vehicle | date | sensor | fault input | onset (s) | first alarm (s) | on | also "
        "| by | alarms |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {f.vehicle} | {f.date} | {f.sensor or '—'} | {f.fault} | {f.onset:.3f} | "
        f"{f.first_alarm:.3f} | {', '.join(f.channels)} | {', '.join(f.also) or '—'} | "
        f"{f.rule} | {f.alarms} |"
        for f in faults
    ] or ["| — | | | | | | | | | |"]
    return lines


def _truth_lines(truth: dict) -> list[str]:
    lines = ["", "## Injected faults (truth.json)", ""]
    lines += [
        "| vehicle | date | sensor | model | size | onset (s) | found | on | also | delay (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {t['vehicle']} | {t['date']} | {t['sensor']} | {t['model']} | {t['size']:g} | "
        f"{t['onset']:.3f} | {'yes' if t['found'] else '**no**'} | "
        f"{', '.join(t.get('found_on') or []) or '—'} | "
        f"{', '.join(t.get('also_on') or []) or '—'} | {_g(t['delay'], 3)} |"
        for t in truth["faults"]
    ]
    return [
        *lines,
        "",
        f"Unexpected faults: {len(truth['unexpected'])}. "
        + (
            "The faults found are exactly the injected ones."
            if truth["exact"]
            else "The faults found are **not** exactly the injected ones."
        ),
    ]


def write_report(
    out: Path,
    *,
    logs: Path | None = None,
    controller: str | None = None,
    min_alarms: int = MIN_ALARMS,
    gap: float = GAP,
    figures: bool = True,
) -> dict[str, Path]:
    """Writes ``report.md``, ``findings.json`` and the figures into ``out`` from its tables;
    ``logs/truth.json``, when there, is compared with the faults found; ``controller``'s
    ``provenance``: ``calibration`` (``false_alarm_rate``, ``validated``: per channel
    ``rate``, ``low``, ``high``) with the false-alarm rate, ``fault_sensors`` (fault input to
    sensor) names the faults' sensors. Returns the files written."""
    out = Path(out)
    rows = _rows(out)
    found = find(out, rows, min_alarms=min_alarms, gap=gap)
    provenance = _provenance(controller)
    faults = attribute(found.findings, provenance.get("fault_sensors"), gap=gap)
    estimate = found.rate_estimate()
    per_vehicle = {v: found.vehicle_estimate(v) for v in sorted(found.per_vehicle)}
    truth_path = None if logs is None else Path(logs) / "truth.json"
    truth = (
        compare_truth(faults, json.loads(truth_path.read_text())["faults"])
        if truth_path is not None and truth_path.exists()
        else None
    )
    calibration = provenance.get("calibration")
    false_alarms: dict = _estimate_doc(estimate)
    # Per channel: the fleet's rate inside the channel's validated interval; and the
    # calibration's target inside the fleet's interval (only with a calibration).
    within_calibration: list[bool] = []
    calibration_within_fleet = False
    if calibration is not None:
        validated = calibration.get("validated") or []
        within_calibration = [bool(v["low"] <= estimate.rate <= v["high"]) for v in validated]
        calibration_within_fleet = bool(
            estimate.low <= calibration["false_alarm_rate"] <= estimate.high
        )
        false_alarms["within_calibration"] = within_calibration
        false_alarms["calibration_within_fleet"] = calibration_within_fleet
    result = {
        "findings": [asdict(f) for f in found.findings],
        "faults": [asdict(f) for f in faults],
        "rule": {"min_alarms": min_alarms, "gap": gap, "segment": SEGMENT},
        "false_alarms": false_alarms,
        "false_alarms_per_channel": {
            c: {"count": n, "channel_hours": h} for c, (n, h) in found.per_channel.items()
        },
        "false_alarms_per_vehicle": {v: _estimate_doc(e) for v, e in per_vehicle.items()},
        "calibration": calibration,
        "truth": truth,
    }
    files = {"findings": out / "findings.json"}
    files["findings"].write_text(json.dumps(result, indent=2, allow_nan=True))
    if figures:
        files.update(_figures(out, rows))
    lines = ["# Fleet replay", "", *_run_lines(rows), ""]
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines += ["## Failed partitions", "", "| vehicle | date | error |", "|---|---|---|"]
        lines += [f"| {r['vehicle']} | {r['date']} | {r['error']} |" for r in failed]
        lines.append("")
    lines += [
        "## Faults: what the findings point at",
        "",
        "The findings of a partition that overlap in time are one event; its faults are the "
        "inputs whose estimate (`r_*`) has a finding in it (*by* estimate) and those with "
        "whitened findings only that no fault of the event preceded (*by* earliest); the "
        "other inputs' whitened channels it raised are listed as *also* (docs/fleet.md).",
        "",
        *_fault_lines(faults),
        "",
        "## Findings: persistent alarms of each residual",
        "",
        f"A finding is a burst of at least {min_alarms} alarms of one residual, each within "
        f"{gap:g} s of the previous one; its onset is Page's estimate at its first alarm.",
        "",
        "| vehicle | date | residual | onset (s) | first alarm (s) | last alarm (s) | alarms |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {f.vehicle} | {f.date} | {f.channel} | {f.onset:.3f} | {f.first_alarm:.3f} | "
        f"{f.last_alarm:.3f} | {f.alarms} |"
        for f in found.findings
    ] or ["| — | | | | | | |"]
    lines += [
        "",
        "## False alarms (before each channel's first finding)",
        "",
        f"{found.false_alarms} alarms in {found.exposure_hours:.3g} channel-hours: "
        f"{_g(estimate.rate)} per hour per channel, 95 % interval [{_g(estimate.low)}, "
        f"{_g(estimate.high)}] (Fay–Feuer, `run_rate`, the vehicles as runs; dispersion "
        f"{_g(estimate.dispersion, 3)}).",
        "",
        "| residual | false alarms | channel-hours | per hour |",
        "|---|---|---|---|",
        *(
            f"| {c} | {n} | {h:.3g} | {_g(n / h if h else None)} |"
            for c, (n, h) in sorted(found.per_channel.items())
        ),
        "",
        f"Per vehicle, 95 % interval from its {SEGMENT:g}-second pieces as runs (`run_rate`):",
        "",
        "| vehicle | mean load | false alarms | channel-hours | per hour per channel | "
        "95 % interval |",
        "|---|---|---|---|---|---|",
        *(
            f"| {v} | {_g(_mean_load(rows, v), 3)} | {e.count} | {e.exposure_hours:.3g} | "
            f"{_g(e.rate)} | [{_g(e.low)}, {_g(e.high)}] |"
            for v, e in per_vehicle.items()
        ),
    ]
    if calibration is not None:
        v = calibration.get("validated") or []
        intervals = "; ".join(f"{_g(e['rate'])} [{_g(e['low'])}, {_g(e['high'])}]" for e in v)
        lines += [
            "",
            f"Calibration (the controller file's): target {_g(calibration['false_alarm_rate'])} "
            f"per hour per channel, validated {intervals}. The fleet's rate is within the "
            f"validated interval of {sum(within_calibration)} of "
            f"{len(v)} channels; the target is "
            f"{'inside' if calibration_within_fleet else 'outside'} "
            "the fleet's interval.",
        ]
    if truth is not None:
        lines += _truth_lines(truth)
    lines += ["", "## Partitions", "", *_partition_table(rows), ""]
    if figures:
        lines += [
            "![alarms per vehicle-hour](alarms_per_vehicle_hour.png)",
            "",
            "![vehicle x day](alarms_heatmap.png)",
            "",
        ]
    files["report"] = out / "report.md"
    files["report"].write_text("\n".join(lines))
    return files
