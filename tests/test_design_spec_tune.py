"""The spec's ``[tune]`` (fdcontrol.design_spec.tuned_points): each breakpoint's weighted
design tuned on the plants at ``θ`` and ``θ ± spread``, checked by a closed-loop variance
computed here (scipy's Lyapunov solver on the loop rebuilt from the signal equations), the
worker processes against the in-process tuning, and the records against the same norms."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from fdcontrol.design_spec import design_with_tuning, load_spec, tuned_points
from fdcontrol.systems.closed_loop import closed_loop
from spec_builders import spring

SPEC = """
name = "springs"
[plant]
builder = "spec_builders:spring"
[operating]
parameter = "stiffness"
breakpoints = [4.0, 9.0]
{tune}
[weights]
u = 0.1
noise = [0.05, 0.05]
[[goals]]
kind = "variance"
name = "z1"
inputs = ["d"]
outputs = ["z1"]
[[goals]]
kind = "variance"
name = "e"
inputs = ["d"]
outputs = ["e_f_position"]
bound = {bound}
[[goals]]
kind = "poles"
alpha = 0.0
"""
SPREAD = 2.0


def _variance_rms(stiffness: float, controller) -> float:
    """RMS of ``e`` for the unit one-sided density on ``d`` (half the squared H2 norm)."""
    a, b, c, d = closed_loop(spring(stiffness), controller).block("e", "d")
    assert np.max(np.linalg.eigvals(a).real) < 0 and not np.any(d)
    p = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
    return math.sqrt(float(np.trace(c @ p @ c.T)) / 2)


def _spec(tmp_path, tune: str, bound: float):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC.format(tune=tune, bound=bound))
    return load_spec(path)


def _worst_over_spread(schedule, theta: float) -> float:
    k = schedule.at(theta)  # the breakpoint's controller, run on the plants it may meet
    return max(_variance_rms(theta + o, k) for o in (-SPREAD, 0.0, SPREAD))


@pytest.fixture(scope="module")
def designs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune")
    weighted, records = design_with_tuning(_spec(tmp, "", 1.0))
    assert records == []
    # a bound the weighted design breaks at θ ± spread on both breakpoints
    bound = 0.9 * min(_worst_over_spread(weighted, t) for t in (4.0, 9.0))
    tuned_spec = _spec(tmp, f"[tune]\nspread = {SPREAD}\niterations = 12", bound)
    return weighted, bound, tuned_spec, design_with_tuning(tuned_spec)


def test_tuning_lowers_the_residual_error_on_the_plants_beside_each_breakpoint(designs):
    weighted, _, _, (tuned, records) = designs
    for theta in (4.0, 9.0):
        before, after = _worst_over_spread(weighted, theta), _worst_over_spread(tuned, theta)
        assert after < 0.97 * before, (theta, before, after)
    assert [r.theta for r in records] == [4.0, 9.0]
    assert all(r.spread == SPREAD and 1 <= r.iterations <= 12 for r in records)


def test_the_records_are_the_worst_values_over_the_three_plants(designs):
    weighted, bound, _, (tuned, records) = designs
    for r in records:
        rows = {goal: (start, end, b) for goal, start, end, b in r.rows}
        start, end, b = rows["e"]
        assert b == bound
        np.testing.assert_allclose(start, _worst_over_spread(weighted, r.theta), rtol=1e-6)
        np.testing.assert_allclose(end, _worst_over_spread(tuned, r.theta), rtol=1e-6)


def test_worker_processes_give_the_in_process_tuning(designs):
    *_, spec, (tuned, _) = designs
    alone, _ = tuned_points(spec, (9.0,), workers=1)
    for got, want in zip(tuned.controllers[1].io_matrices(), alone[0].io_matrices(), strict=True):
        np.testing.assert_array_equal(got, want)
