"""The detection comparison over the operating range (docs/evaluation.md, "Detection over
the operating range"): per-sample CUSUM on the fault estimates, CUSUM on the whitened
residual, windowed GLR on the whitened residual; one threshold set each, calibrated over
the grid to the same false-alarm rate, validated on held-out runs at the grid and off it.

    python benchmarks/bench_detectors.py [--quick] [--out DIR]

``--out`` also writes the detection controller file (``controller_detection.json``) with
the calibrated CUSUM, and ``detection_study.json``. Develops against the controller
``fdcontrol reproduce`` ships (``design_for_rate(paper_plant(), 1e-3)``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from fdcontrol_railway import detection_range as dr
from fdcontrol_railway.rate_design import design_for_rate
from fdcontrol_railway.vehicle import paper_plant


def _ms(samples, dt) -> str:
    return "-" if samples is None else f"{1e3 * samples * dt:.0f}"


def tables(result: dict) -> list[str]:
    """The markdown tables of a study."""
    dt, lines = result["runs"].dt, []
    lines += ["| test | channels | k (σ) | h (σ, or GLR log-likelihood) |", "|---|---|---|---|"]
    for name, det in result["tests"].items():
        k = getattr(det, "k", None)
        ks = "-" if k is None else ", ".join(f"{v:.3g}" for v in k)
        hs = ", ".join(f"{v:.4g}" for v in result["thresholds"][name].h)
        lines.append(f"| {name} | {list(det.channels)} | {ks} | {hs} |")
    lines += ["", "Held-out false alarms/h per channel (95 % interval), worst channel:", ""]
    names = list(result["tests"])
    lines += ["| point | on grid | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for i, point in enumerate(result["grid"] + result["off_grid"]):
        cells = []
        for name in names:
            v = result["held_out"][name][i]
            w = v.worst
            cells.append(f"{w.rate:.3g} [{w.low:.3g}, {w.high:.3g}]")
        on = "yes" if point in result["grid"] else "no"
        lines.append(f"| {point} | {on} | " + " | ".join(cells) + " |")
    lines += ["", "Delay (ms) median / 95th percentile, P(miss), per bias and sensor:", ""]
    head = "| point | sensor | bias (mm) | " + " | ".join(names) + " |"
    lines += [head, "|---|---|---|" + "---|" * len(names)]
    keys = list(result["delays"][names[0]])
    for key in keys:
        point, sensor, size = key
        cells = []
        for name in names:
            found, missed = result["delays"][name][key]
            med = float(np.median(found)) if found else None
            p95 = float(np.percentile(found, 95)) if found else None
            n = len(found) + missed
            cells.append(f"{_ms(med, dt)} / {_ms(p95, dt)}, {missed / n:.2f}")
        lines.append(f"| {point} | {sensor} | {1e3 * size:g} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small Monte Carlo (minutes)")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    started = time.perf_counter()
    controller = design_for_rate(paper_plant(), 1e-3).controller
    print(f"controller designed in {time.perf_counter() - started:.1f} s")
    sizes = {"calibration_runs": 60, "validation_runs": 40, "fault_runs": 20} if args.quick else {}
    result = dr.study(controller, seed=args.seed, progress=print, **sizes)
    filt = result["filter"]
    print(
        f"whitening filter: {filt.n} states at {dr.WHITENING_POINT}, innovation std "
        f"{np.round(filt.innovation_std * 1e3, 4).tolist()} mm; calibration "
        f"{result['calibration_runs']} runs/point, validation {result['validation_runs']}, "
        f"faulty {result['fault_runs']} per case; runs of {result['runs'].samples} samples, "
        f"first {result['runs'].warmup} not monitored, fault at sample {result['runs'].onset}"
    )
    text = "\n".join(tables(result))
    print(text)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = dr.save_detection_controller(
            args.out / "controller_detection.json", result, dr.operating_plant(0.0, 55.0)
        )
        (args.out / "detection_study.md").write_text(text + "\n")
        print(f"wrote {path}")
    print(f"total {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
