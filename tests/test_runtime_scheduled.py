"""The scheduled runtime (``fdcontrol.runtime.ScheduledDiscreteController`` over ``_core``)
against the numpy reference of ``schedule_reference``: matrices interpolated in the parameter,
the recursion stepped; at and beyond a breakpoint bit for bit that breakpoint's controller."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fdcontrol.errors import InputError, NonFiniteError, ParameterError, ShapeError
from fdcontrol.runtime import ScheduledDiscreteController
from random_systems import random_controller
from schedule_reference import scheduled, step_reference


def _matrices(k: ScheduledDiscreteController) -> list[dict]:
    return [c.matrices() for c in k.controllers]


def test_a_run_is_the_reference_and_counts_the_clamped_samples():
    b = (0.0, 0.15, 0.4)
    k = scheduled(b, dims=(4, 2, 3, 2), seed=3)
    rng = np.random.default_rng(1)
    y = rng.standard_normal((600, 3))
    theta = 0.2 + 0.45 * np.sin(np.arange(600) / 40) + rng.normal(0, 0.01, 600)
    u, r = k.run(y, theta)
    u_ref, r_ref = step_reference(_matrices(k), b, y, theta)
    np.testing.assert_allclose(u, u_ref, rtol=1e-12, atol=1e-12 * np.abs(u_ref).max())
    np.testing.assert_allclose(r, r_ref, rtol=1e-12, atol=1e-12 * np.abs(r_ref).max())
    assert k.clamped == (int(np.sum(theta < 0.0)), int(np.sum(theta > 0.4)))
    assert k.clamped[0] > 0 and k.clamped[1] > 0
    k.reset()
    assert k.clamped == (0, 0)
    np.testing.assert_array_equal(k.state, 0.0)


@pytest.mark.parametrize(("theta", "j"), [(0.0, 0), (-5.0, 0), (0.15, 1), (0.4, 2), (3.0, 2)])
def test_at_and_beyond_a_breakpoint_it_is_that_controller_bit_for_bit(theta, j):
    k = scheduled((0.0, 0.15, 0.4), seed=5)
    y = np.random.default_rng(2).standard_normal((200, 2))
    u, r = k.run(y, np.full(200, theta))
    plain = k.controllers[j].at_dt(k.dt)
    u0, r0 = plain.run(y)
    np.testing.assert_array_equal(u, u0)
    np.testing.assert_array_equal(r, r0)


def test_open_loop_is_the_reference_and_a_breakpoint_its_controllers_open_loop():
    b = (0.0, 0.15, 0.4)
    k = scheduled(b, dims=(4, 2, 3, 2), seed=13)
    rng = np.random.default_rng(7)
    y, u_in = rng.standard_normal((500, 3)), rng.standard_normal((500, 2))
    theta = 0.2 + 0.45 * np.sin(np.arange(500) / 30)
    u, r = k.run_open_loop(y, u_in, theta)
    u_ref, r_ref = step_reference(_matrices(k), b, y, theta, u_in=u_in)
    np.testing.assert_allclose(u, u_ref, rtol=1e-12, atol=1e-12 * np.abs(u_ref).max())
    np.testing.assert_allclose(r, r_ref, rtol=1e-12, atol=1e-12 * np.abs(r_ref).max())
    assert k.clamped == (int(np.sum(theta < 0.0)), int(np.sum(theta > 0.4)))
    # the open loop differs from the closed one: the recorded u is not the controller's
    assert np.abs(r - k.__class__(b, k.controllers).run(y, theta)[1]).max() > 1e-3
    for theta0, j in [(0.15, 1), (-1.0, 0), (9.0, 2)]:
        k.reset()
        u, r = k.run_open_loop(y, u_in, np.full(500, theta0))
        plain = k.controllers[j].at_dt(k.dt)
        u0, r0 = plain.run_open_loop(y, u_in)
        np.testing.assert_array_equal(u, u0)
        np.testing.assert_array_equal(r, r0)
        np.testing.assert_array_equal(k.state, plain.state)


def test_open_loop_with_its_own_control_is_the_closed_run_and_errors_leave_the_state():
    b = (1.0, 2.0, 3.0)
    k, closed = scheduled(b, seed=21), scheduled(b, seed=21)
    rng = np.random.default_rng(9)
    y, theta = rng.standard_normal((300, 2)), rng.uniform(0.5, 3.5, 300)
    u, r = closed.run(y, theta)
    u_own, r_open = k.run_open_loop(y, u, theta)
    np.testing.assert_allclose(u_own, u, rtol=1e-12, atol=1e-12 * np.abs(u).max())
    np.testing.assert_allclose(r_open, r, rtol=1e-12, atol=1e-12 * np.abs(r).max())
    before = k.state
    bad = u.copy()
    bad[7, 0] = np.nan
    with pytest.raises(NonFiniteError, match="u_in"):
        k.run_open_loop(y, bad, theta)
    with pytest.raises(ShapeError, match="u_in"):
        k.run_open_loop(y, u[:10], theta)
    with pytest.raises(ShapeError, match="theta"):
        k.run_open_loop(y, u, theta[:10])
    np.testing.assert_array_equal(k.state, before)


def test_steps_equal_a_run_and_state_carries_over():
    b = (1.0, 2.0)
    a, s = scheduled(b, seed=8), scheduled(b, seed=8)
    rng = np.random.default_rng(4)
    y, theta = rng.standard_normal((50, 2)), rng.uniform(0.5, 2.5, 50)
    u1, r1 = a.run(y[:20], theta[:20])
    u2, r2 = a.run(y[20:], theta[20:])
    for k in range(50):
        u, r = s.step(y[k], theta[k])
        np.testing.assert_array_equal(u, np.vstack([u1, u2])[k])
        np.testing.assert_array_equal(r, np.vstack([r1, r2])[k])
    np.testing.assert_array_equal(a.state, s.state)
    assert a.clamped == s.clamped == (int(np.sum(theta < 1)), int(np.sum(theta > 2)))


def test_a_bad_sample_is_an_error_that_leaves_the_state():
    k = scheduled((0.0, 1.0), seed=1)
    k.run(np.ones((5, 2)), np.full(5, 0.5))
    before = k.state
    theta = np.array([0.1, 0.2, np.nan, 0.3])
    with pytest.raises(NonFiniteError, match=r"`theta` has a non-finite entry NaN at \[2, 0\]"):
        k.run(np.ones((4, 2)), theta)
    np.testing.assert_array_equal(k.state, before)
    assert k.clamped == (0, 0)
    with pytest.raises(NonFiniteError, match="theta"):
        k.step(np.ones(2), np.inf)
    with pytest.raises(ShapeError, match="theta"):
        k.run(np.ones((4, 2)), np.ones(3))
    with pytest.raises(ShapeError, match="y"):
        k.run(np.ones((4, 3)), np.ones(4))
    np.testing.assert_array_equal(k.state, before)


def test_bad_schedules_are_typed_errors_naming_what():
    good = scheduled((0.0, 1.0), seed=2)
    ks = good.controllers
    with pytest.raises(ParameterError, match=r"`breakpoints\[1\]` = 0 is invalid"):
        ScheduledDiscreteController((0.0, 0.0), ks)
    with pytest.raises(ShapeError, match="one per breakpoint"):
        ScheduledDiscreteController((0.0,), ks)
    other = scheduled((0.0,), dims=(2, 1, 2, 1)).controllers[0]
    with pytest.raises(ShapeError, match=r"`controllers\[1\]`"):
        ScheduledDiscreteController((0.0, 1.0), (ks[0], other))
    slow = scheduled((0.0,), dt=0.02).controllers[0]
    with pytest.raises(ParameterError, match=r"controllers\[1\]\.dt"):
        ScheduledDiscreteController((0.0, 1.0), (ks[0], slow))
    with pytest.raises(InputError, match=r"controllers\[0\]"):
        ScheduledDiscreteController((0.0,), ["not a controller"])
    with pytest.raises(InputError, match="breakpoints"):
        ScheduledDiscreteController(("a", "b"), ks)


def test_of_takes_any_scheduled_controller_with_discrete_controllers():
    good = scheduled((0.0, 1.0), seed=2, parameter="load", signal="load_m", unit="1")

    class Like:
        breakpoints = (0.0, 1.0)
        controllers = good.controllers
        parameter, signal, unit = "speed", "v", "m/s"

    k = ScheduledDiscreteController.of(Like())
    assert (k.parameter, k.signal, k.unit, k.breakpoints) == ("speed", "v", "m/s", (0.0, 1.0))
    Like.controllers = (random_controller(1, (3, 1, 2, 1)),) * 2
    with pytest.raises(InputError, match="not discrete"):
        ScheduledDiscreteController.of(Like())
    assert "2 breakpoints" in repr(good)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    m=st.integers(1, 5),
    dims=st.tuples(st.integers(0, 4), st.integers(0, 2), st.integers(1, 3), st.integers(0, 2)),
)
def test_random_schedules_match_the_reference(seed, m, dims):
    rng = np.random.default_rng(seed)
    b = np.cumsum(rng.uniform(0.05, 1.0, m)) - 0.5
    k = scheduled(tuple(b), dims=dims, seed=seed)
    y = rng.standard_normal((40, dims[2]))
    theta = rng.uniform(b[0] - 0.3, b[-1] + 0.3, 40)
    theta[::7] = b[rng.integers(0, m, theta[::7].size)]
    u, r = k.run(y, theta)
    u_ref, r_ref = step_reference(_matrices(k), b, y, theta)
    for got, want in ((u, u_ref.reshape(u.shape)), (r, r_ref.reshape(r.shape))):
        scale = max(np.abs(want).max(initial=0.0), 1e-300)
        assert np.abs(got - want).max(initial=0.0) <= 1e-12 * scale
