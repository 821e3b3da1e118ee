"""Benchmark: the delayed-input norm of the operating-range grid, sweep against Padé models.

Run: ``python benchmarks/bench_delayed_norm.py``.

For the nominal weighted design (empty vehicle, 55 m/s) at every (load, speed) point of
:mod:`fdcontrol_railway.studies.operating_range`: γ with independent track inputs (level set), the
delayed-input norm by the refined sweep (:func:`fdcontrol.analysis.delayed_norm.
delayed_input_norm`) and the level-set norms of the loop with ``[N/N]`` Padé models of the
delay (:func:`~fdcontrol.analysis.delayed_norm.pade_input_norm`), each timed. The Padé
columns converging to the sweep is the cross-check; nothing is asserted.
"""

from __future__ import annotations

import time

from fdcontrol.analysis.delayed_norm import pade_input_norm
from fdcontrol.weighted.design import certify_weighted, synthesize_weighted, weighted_loop
from fdcontrol_railway import track
from fdcontrol_railway.studies.operating_range import LOADS, SPEEDS, loaded_plant
from fdcontrol_railway.weighting import delayed_weighted_norm, railway_weighted_plant

#: Padé orders of the cross-check.
ORDERS = (2, 4, 8, 16, 32)


def timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def row(controller, load: float, speed: float) -> tuple[str, float]:
    """One table row and ``|Padé N=32 / sweep − 1|``."""
    aug = railway_weighted_plant(loaded_plant(load), speed).augmented
    gamma = certify_weighted(aug, controller).gamma_verified
    sweep, t_sweep = timed(delayed_weighted_norm, aug, controller, speed)
    loop = weighted_loop(aug, controller)
    tau = track.front_rear_delay(speed)
    pades, t_pade = [], 0.0
    for n in ORDERS:
        value, t_pade = timed(
            pade_input_norm, loop.A, loop.B, loop.C, loop.D, lead=0, lag=1, delay=tau, order=n
        )
        pades.append(value)
    text = (
        f"| +{100 * load:.0f} % | {speed:g} | {gamma:.5g} | {sweep.norm:.7g} | "
        f"{sweep.norm / gamma:.3f} | "
        + " | ".join(f"{v:.7g}" for v in pades)
        + f" | {t_sweep:.3f} | {t_pade:.3f} |"
    )
    return text, abs(pades[-1] / sweep.norm - 1)


def main() -> None:
    controller = synthesize_weighted(railway_weighted_plant(loaded_plant(0.0))).controller
    print(
        "| load | speed | γ independent | delayed (sweep) | ratio | "
        + " | ".join(f"Padé N={n}" for n in ORDERS)
        + " | sweep s | Padé N=32 s |"
    )
    print("|---" * (7 + len(ORDERS)) + "|")
    worst = 0.0
    for load in LOADS:
        for speed in SPEEDS:
            text, gap = row(controller, load, speed)
            print(text)
            worst = max(worst, gap)
    print(f"largest |Padé N=32 / sweep − 1| over the grid: {worst:.2e}")


if __name__ == "__main__":
    main()
