"""A hard residual bound in a multi-plant tune, met on every plant by an independent norm.

Two mass-spring plants of different stiffness, one controller: the objective is the control
channel d -> z, the hard goal ``Gain(("d", "f"), ("e",), bound=...)``. The delivered
controller's residual channel is closed again from the signal equations
(:func:`fdcontrol.systems.closed_loop.closed_loop`) on each plant and its H∞ norm computed by
SLICOT AB13DD (slycot), not by the tuner's Hamiltonian certificate.
"""

from __future__ import annotations

import numpy as np
import pytest

from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.plant import Plant
from fdcontrol.tuning import Gain, tune
from spec_builders import spring as _spring

slycot = pytest.importorskip("slycot")

#: Below the objective-only design's residual gain on the stiffer plant (0.2479), so the bound
#: binds; asked for 0.24 the tuner stops at 0.2425 on the softer plant, so it is near the edge.
BOUND = 0.245


def _residual_gain_ab13dd(plant: Plant, controller) -> float:
    """‖T_e,(d,f)‖∞ of ``controller`` on ``plant`` by SLICOT AB13DD."""
    a, b, c, d = closed_loop(plant, controller).block("e", "df")
    n = a.shape[0]
    gpeak, _ = slycot.ab13dd("C", "I", "S", "D", n, b.shape[1], c.shape[0], a, np.eye(n), b, c, d)
    return float(gpeak)


def test_a_hard_residual_bound_holds_on_every_plant_of_a_multi_plant_tune():
    plants = [_spring(4.0), _spring(9.0)]
    free = tune(plants, [Gain(("d",), ("z",))], max_iterations=20)
    free_gains = [_residual_gain_ab13dd(p, free.controller) for p in plants]
    assert max(free_gains) > BOUND  # without the goal the bound is broken on some plant

    goal = Gain(("d", "f"), ("e",), bound=BOUND)
    tuned = tune(plants, [Gain(("d",), ("z",)), goal], max_iterations=30)
    assert tuned.certified
    gains = [_residual_gain_ab13dd(p, tuned.controller) for p in plants]
    assert all(g <= BOUND * (1 + 1e-6) for g in gains), gains
    # the tuner's per-plant report is the independent norm
    reported = [r.value for r in tuned.reports if r.goal == goal.label]
    np.testing.assert_allclose(reported, gains, rtol=1e-6)
    # every plant's closed loop is stable (AB13DD's norm is of a stable system)
    for p in plants:
        assert np.max(closed_loop(p, tuned.controller).poles().real) < 0
