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

from fdcontrol.errors import InputError, ParameterError
from fdcontrol.systems.closed_loop import closed_loop
from fdcontrol.systems.plant import Plant
from fdcontrol.tuning import Gain, Poles, TuningError, tradeoff, tune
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


def test_a_goal_on_chosen_plants_is_imposed_there_only():
    """``plants=(1,)`` (systune's ``Models``): the bound holds on the stiffer plant by AB13DD,
    is left out on the softer one (whose gain stays above it), and the same bound on every
    plant is not met (the softer plant's residual gain does not go below ~0.2425)."""
    plants = [_spring(4.0), _spring(9.0)]
    bound = 0.22
    on_stiff = Gain(("d", "f"), ("e",), bound=bound, plants=(1,))
    tuned = tune(plants, [Gain(("d",), ("z",)), on_stiff], max_iterations=30)
    assert tuned.certified
    soft, stiff = (_residual_gain_ab13dd(p, tuned.controller) for p in plants)
    assert stiff <= bound * (1 + 1e-6)
    assert soft > bound
    reported = [(r.plant, r.value) for r in tuned.reports if r.goal == on_stiff.label]
    assert [p for p, _ in reported] == [1]
    np.testing.assert_allclose(reported[0][1], stiff, rtol=1e-6)
    with pytest.raises(TuningError, match="on plant 0"):
        tune(
            plants, [Gain(("d",), ("z",)), Gain(("d", "f"), ("e",), bound=bound)], max_iterations=30
        )


def test_bad_plant_indices_are_typed_errors_naming_the_goal():
    plants = [_spring(4.0), _spring(9.0)]
    with pytest.raises(InputError, match=r"'residual'.*\[2\] out of range"):
        tune(plants, [Gain(("d",), ("z",)), Gain("f", "e", bound=1.0, name="residual", plants=[2])])
    for bad in ([], [-1], [True], ["0"], 3):
        with pytest.raises(ParameterError, match="plants"):
            Gain(("d",), ("z",), plants=bad)


def test_a_tradeoff_sweep_is_a_continuation_of_tunings_each_certified_by_ab13dd():
    """``tradeoff`` over three bounds on the stiffer plant's residual: the first point is the
    tuning ``tune`` gives for that bound from the same start; each point's ``certified`` is
    what AB13DD says of its controller against its bound, and its reported worst values are
    the tuner's certificates."""
    plants = [_spring(4.0), _spring(9.0)]
    objective = Gain(("d",), ("z",))
    swept = Gain(("d", "f"), ("e",), bound=1.0, plants=(1,), name="residual")
    start = tune(plants, [objective], max_iterations=10).controller
    bounds = [0.24, 0.22, 0.20]
    points = tradeoff(plants, [objective, swept], 1, bounds, start=start, max_iterations=20)
    assert [p.bound for p in points] == bounds
    direct = tune(
        plants,
        [objective, Gain(("d", "f"), ("e",), bound=0.24, plants=(1,), name="residual")],
        start=start,
        max_iterations=20,
    )
    np.testing.assert_allclose(
        points[0].tuned.controller.io_matrices()[0], direct.controller.io_matrices()[0]
    )
    for p in points:
        gain = _residual_gain_ab13dd(plants[1], p.tuned.controller)
        np.testing.assert_allclose(p.value, gain, rtol=1e-6)
        assert p.certified == (gain <= p.bound * (1 + 1e-6))
        assert p.objectives == {objective.label: p.tuned.worst(objective.label)}
    assert all(p.certified for p in points)


def test_a_tradeoff_refuses_what_it_cannot_sweep():
    plants = [_spring(4.0)]
    objective, residual = Gain(("d",), ("z",)), Gain(("d", "f"), ("e",), bound=1.0)
    with pytest.raises(ParameterError, match="index"):
        tradeoff(plants, [objective, residual], 2, [0.5])
    with pytest.raises(ParameterError, match="no bound to sweep"):
        tradeoff(plants, [objective, Poles(alpha=1.0)], 1, [0.5])
    with pytest.raises(ParameterError, match="bounds"):
        tradeoff(plants, [objective, residual], 1, [])
    with pytest.raises(ParameterError, match="bounds"):
        tradeoff(plants, [objective, residual], 1, [0.5, -1.0])
    with pytest.raises(ParameterError, match="objective"):
        tradeoff(plants, [residual], 0, [0.5])
