"""The detection comparison over the operating range (docs/evaluation.md, "Detection over
the operating range"): per-sample CUSUM on the fault estimates, CUSUM on the whitened
residual, windowed GLR on the whitened residual; one threshold set each, calibrated over
the grid to the same false-alarm rate, validated on held-out runs at the grid and off it.

    python benchmarks/bench_detectors.py [--quick] [--out DIR] [--controller FILE]

``--out`` also writes the detection controller file (``controller_detection.json``) with
the calibrated CUSUM, and ``detection_study.json``. Without ``--controller``, the controller
``fdcontrol reproduce`` ships (``design_for_rate(paper_plant(), 1e-3)``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from fdcontrol_railway import detection_range as dr
from fdcontrol_railway.rate_design import design_for_rate
from fdcontrol_railway.vehicle import paper_plant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small Monte Carlo (minutes)")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--controller", type=Path, default=None, help="controller file")
    for name, what in (
        ("calibration", "fault-free calibration runs per grid point (default: enough)"),
        ("validation", "held-out fault-free runs per point (default 400)"),
        ("fault", "faulty runs per point, sensor and bias (default 40)"),
    ):
        parser.add_argument(f"--{name}-runs", type=int, default=None, help=what)
    parser.add_argument(
        "--spread", action="store_true", help="only the residual spread over the points (model)"
    )
    args = parser.parse_args()
    started = time.perf_counter()
    if args.controller is not None:
        controller = dr.as_controller(args.controller)
    else:
        controller = design_for_rate(paper_plant(), 1e-3).controller
        print(f"controller designed in {time.perf_counter() - started:.1f} s")
    det_k, _ = dr.detection_controller(controller, dr.operating_plant)
    points = list(dr.GRID) + list(dr.OFF_GRID)
    print("\n| point | σ(r_f3), σ(r_f4) (mm) | σ(w_f3), σ(w_f4) | own filter's innovation (mm) |")
    print("|---|---|---|---|")
    for row in dr.residual_spread(det_k, dr.operating_plant, points):
        s, own = row["std"], row["own_innovation_std"]
        print(
            f"| {row['point']} | {1e3 * s[0]:.3f}, {1e3 * s[1]:.3f} | {s[2]:.3f}, {s[3]:.3f} | "
            f"{1e3 * own[0]:.4f}, {1e3 * own[1]:.4f} |"
        )
    print()
    if args.spread:
        return
    sizes = {"calibration_runs": 60, "validation_runs": 40, "fault_runs": 20} if args.quick else {}
    for name in ("calibration_runs", "validation_runs", "fault_runs"):
        if getattr(args, name) is not None:
            sizes[name] = getattr(args, name)
    result = dr.study(controller, seed=args.seed, progress=print, **sizes)
    filt = result["filter"]
    print(
        f"whitening filter: {filt.n} states at {dr.WHITENING_POINT}, innovation std "
        f"{np.round(filt.innovation_std * 1e3, 4).tolist()} mm; calibration "
        f"{result['calibration_runs']} runs/point, validation {result['validation_runs']}, "
        f"faulty {result['fault_runs']} per case; runs of {result['runs'].samples} samples, "
        f"first {result['runs'].warmup} not monitored, fault at sample {result['runs'].onset}"
    )
    text = "\n".join(dr.tables(result))
    print(text)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = dr.save_detection_controller(
            args.out / "controller_detection.json", result, dr.operating_plant(0.0, 55.0)
        )
        (args.out / "detection_study.md").write_text(text + "\n")
        summary = {
            "held_out": {
                name: [[(e.count, e.rate, e.low, e.high) for e in v.rates] for v in rows]
                for name, rows in result["held_out"].items()
            },
            "h": {name: t.h.tolist() for name, t in result["thresholds"].items()},
            "delays": {
                name: [[str(k[0]), k[1], k[2], f, m] for k, (f, m) in d.items()]
                for name, d in result["delays"].items()
            },
        }
        (args.out / "detection_study.json").write_text(json.dumps(summary))
        print(f"wrote {path}")
    print(f"total {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
