"""Figures of ``fdcontrol evaluate``: delay and missed-detection probability against fault
size (log axes), the operating curve (delay against false-alarm rate) and the isolation
matrix. Each function writes one PNG and returns its path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fdcontrol_railway.figures import _pyplot, write_figure


def delay_vs_size(path: Path, detections: list[dict], units: dict[str, str]) -> Path:
    """Median and 95th-percentile delay (s) and P(miss) against size, one line per model and
    sensor; log-log for the delays."""
    plt = _pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    groups = sorted({(d["model"], d["sensor"]) for d in detections})
    for model, sensor in groups:
        rows = sorted(
            (d for d in detections if (d["model"], d["sensor"]) == (model, sensor)),
            key=lambda d: d["size"],
        )
        size = np.array([d["size"] for d in rows])
        med = np.array([np.nan if d["median_delay"] is None else d["median_delay"] for d in rows])
        p95 = np.array([np.nan if d["p95_delay"] is None else d["p95_delay"] for d in rows])
        label = f"{model}, sensor {sensor}"
        (line,) = ax.loglog(size, np.maximum(med, 1e-4), "o-", label=label)
        ax.loglog(size, np.maximum(p95, 1e-4), "--", color=line.get_color())
        bx.semilogx(size, [d["missed_probability"] for d in rows], "o-", label=label)
    ax.set_xlabel(f"fault size ({', '.join(f'{m}: {u}' for m, u in units.items())})")
    ax.set_ylabel("detection delay (s): median (solid), 95th pct (dashed)")
    bx.set_xlabel("fault size")
    bx.set_ylabel("missed-detection probability")
    ax.grid(True, which="both", alpha=0.3)
    bx.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return write_figure(fig, path)


def operating_curve(path: Path, rows: list[dict], target: float, title: str) -> Path:
    """Median delay (s) against the false-alarm rate (/h/channel), log axes."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    far = np.array([max(r["false_alarm_rate"], 1e-3) for r in rows])
    med = np.array([np.nan if r["median_delay"] is None else r["median_delay"] for r in rows])
    p95 = np.array([np.nan if r["p95_delay"] is None else r["p95_delay"] for r in rows])
    ax.loglog(far, np.maximum(med, 1e-4), "o-", label="median delay")
    ax.loglog(far, np.maximum(p95, 1e-4), "s--", label="95th percentile")
    ax.axvline(target, color="k", lw=0.8, ls=":", label="calibration target")
    ax.set_xlabel("false-alarm rate (alarms / hour / channel; 1e-3 = none seen)")
    ax.set_ylabel("detection delay (s)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return write_figure(fig, path)


def isolation_matrix(
    path: Path, matrix: np.ndarray, sensors: list[str], channels: list[str]
) -> Path:
    """Fraction of runs in which each residual channel alarmed first, per faulty sensor."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 4))
    im = ax.imshow(matrix, vmin=0, vmax=1, cmap="Blues")
    for (i, j), v in np.ndenumerate(matrix):
        ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=9)
    ax.set_xticks(range(len(channels)), channels)
    ax.set_yticks(range(len(sensors)), sensors)
    ax.set_xlabel("residual channel that alarmed first")
    ax.set_ylabel("faulty sensor")
    fig.colorbar(im, ax=ax)
    return write_figure(fig, path)
