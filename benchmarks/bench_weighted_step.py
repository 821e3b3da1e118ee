"""Benchmark: the reproduction's weighted step, each loop simulated once, against the former
sequence that simulated passive, literal and weighted a second time for the figure.

Run: ``python benchmarks/bench_weighted_step.py [--repeat 3]``.

Rows, same process, same designs (the literal design is ``reproduce``'s runtime design):

* ``former``: :func:`~fdcontrol_railway.weighting.weighted_railway_design` with every
  :func:`~fdcontrol_railway.practical.practical` making its own scenario run, then
  :func:`~fdcontrol_railway.weighting.time_responses` of passive, literal and weighted
  again for the figure (seven runs);
* ``now``: :func:`~fdcontrol_railway.weighting.weighted_step` (four runs, the figure
  drawn from them);
* the three runs the step no longer makes, timed alone (Rust runtime, 10 s at 1 kHz).

Nothing is asserted; best of ``--repeat`` on this machine's 2 shared cores.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from fdcontrol_railway import weighting as wr
from fdcontrol_railway.practical import Limits, Scenario, practical
from fdcontrol_railway.reproduce import design_step, plants_step
from fdcontrol_railway.studies.weighted_report import FIGURE, time_figure
from fdcontrol_railway.vehicle import paper_plant


def former_step(out_dir: Path, literal) -> None:
    """The step as it was: the peaks' runs inside ``practical``, the figure's runs again."""
    scenario, limits = Scenario(noise=wr.sensor_noise()), Limits()
    printed = paper_plant("printed")
    designs = []
    for rows in ("printed", "kinematic"):
        plant = paper_plant(rows)
        design = wr.synthesize_weighted(wr.railway_weighted_plant(plant, scenario.speed))
        design.channel_norms()
        practical(plant, design.controller, scenario, limits)
        designs.append(design)
    practical(printed, literal, scenario, limits)
    practical(printed, None, scenario, limits)
    controllers = {"passive": None, "paper-literal": literal, "weighted": designs[0].controller}
    time_figure(out_dir / FIGURE, wr.time_responses(printed, controllers, scenario))


def best_of(repeat: int, run) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    literal = design_step(plants_step(), lambda _m: None).design.controller
    out = Path(tempfile.mkdtemp())
    former = best_of(args.repeat, lambda: former_step(out, literal))
    now = best_of(args.repeat, lambda: wr.weighted_step(out, literal))
    printed = paper_plant("printed")
    weighted = wr.synthesize_weighted(wr.railway_weighted_plant(printed)).controller
    again = {"passive": None, "paper-literal": literal, "weighted": weighted}
    scenario = Scenario(noise=wr.sensor_noise())
    removed = best_of(args.repeat, lambda: wr.time_responses(printed, again, scenario))
    print("| step | scenario runs | best s |")
    print("|---|---|---|")
    print(f"| former (peaks, then the figure's runs again) | 7 | {former:.2f} |")
    print(f"| now (each loop once) | 4 | {now:.2f} |")
    print(f"| the three runs no longer made (alone) | 3 | {removed:.3f} |")
    print(f"ratio former / now: {former / now:.2f}")


if __name__ == "__main__":
    main()
