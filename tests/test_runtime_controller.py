"""The sampled controller of eq. (4) through the Rust runtime, checked against scipy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fdcontrol import errors
from fdcontrol.runtime import DiscreteController
from fdcontrol.runtime.observer import ObserverController

MATRICES = ("a", "b_u", "b_y", "c", "d", "c_r", "d_ru", "d_ry")


def random_controller(seed: int, n: int, nu: int, ny: int, nr: int) -> ObserverController:
    """A random controller whose system from y to [u; r] is stable (a + b_u c Hurwitz)."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, n))
    b_u = rng.standard_normal((n, nu))
    c = rng.standard_normal((nu, n)) / np.sqrt(n)
    shift = np.max(np.linalg.eigvals(a + b_u @ c).real) + 1.0
    return ObserverController(
        a=a - shift * np.eye(n),
        b_u=b_u,
        b_y=rng.standard_normal((n, ny)),
        c=c,
        d=rng.standard_normal((nu, ny)),
        c_r=rng.standard_normal((nr, n)),
        d_ru=rng.standard_normal((nr, nu)),
        d_ry=rng.standard_normal((nr, ny)),
    )


def scipy_zoh(k: ObserverController, dt: float) -> dict[str, np.ndarray]:
    """Discrete matrices of eq. (4) with (u, y) held, from scipy's matrix exponential."""
    n, m = k.n, k.nu + k.ny
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = k.a
    aug[:n, n:] = np.hstack([k.b_u, k.b_y])
    e = scipy.linalg.expm(aug * dt)
    return {**k.matrices(), "a": e[:n, :n], "b_u": e[:n, n : n + k.nu], "b_y": e[:n, n + k.nu :]}


def dlsim_reference(m: dict[str, np.ndarray], dt: float, y: np.ndarray, x0=None):
    """scipy.signal.dlsim of the discrete system from y to [u; r], u eliminated in the test."""
    a = m["a"] + m["b_u"] @ m["c"]
    b = m["b_y"] + m["b_u"] @ m["d"]
    c = np.vstack([m["c"], m["c_r"] + m["d_ru"] @ m["c"]])
    d = np.vstack([m["d"], m["d_ry"] + m["d_ru"] @ m["d"]])
    _, out, _ = scipy.signal.dlsim((a, b, c, d, dt), y, x0=x0)
    nu = m["c"].shape[0]
    return out[:, :nu], out[:, nu:]


def rel(x: np.ndarray, ref: np.ndarray) -> float:
    scale = np.linalg.norm(ref)
    return float(np.linalg.norm(x - ref) / scale) if scale > 0 else float(np.linalg.norm(x))


@settings(max_examples=50, deadline=None)
@given(
    n=st.integers(1, 12),
    nu=st.integers(0, 3),
    ny=st.integers(1, 4),
    nr=st.integers(0, 3),
    log_dt=st.floats(-4, -1),
    seed=st.integers(0, 2**32 - 1),
    order=st.sampled_from(["C", "F"]),
)
def test_batch_run_equals_dlsim_on_the_same_discrete_system(n, nu, ny, nr, log_dt, seed, order):
    assume(nu + nr >= 1)
    k = random_controller(seed, n, nu, ny, nr)
    dt = 10.0**log_dt
    runtime = k.discretize(dt)
    y = np.asarray(np.random.default_rng(seed + 1).standard_normal((300, ny)), order=order)
    u, r = runtime.run(y)
    u_ref, r_ref = dlsim_reference(runtime.matrices(), dt, y)
    assert u.shape == (300, nu) and r.shape == (300, nr)
    assert rel(u, u_ref) <= 1e-12
    assert rel(r, r_ref) <= 1e-12


@pytest.fixture(scope="module")
def paper_controller() -> ObserverController:
    from fdcontrol.synthesis.synthesize import synthesize
    from fdcontrol_railway.vehicle import paper_plant

    return synthesize(paper_plant()).controller


def test_paper_controller_run_equals_dlsim(paper_controller):
    k = paper_controller
    assert (k.n, k.nu, k.ny, k.nr) == (10, 2, 4, 2)
    dt = 1e-3
    runtime = k.discretize(dt)
    y = 1e-3 * np.random.default_rng(7).standard_normal((5000, k.ny))
    u, r = runtime.run(y)
    u_ref, r_ref = dlsim_reference(runtime.matrices(), dt, y)
    assert rel(u, u_ref) <= 1e-12
    assert rel(r, r_ref) <= 1e-12


def test_paper_sized_random_controller_run_equals_dlsim():
    k = random_controller(11, 10, 2, 4, 2)
    runtime = k.discretize(1e-3)
    y = np.random.default_rng(3).standard_normal((20000, 4))
    u, r = runtime.run(y)
    u_ref, r_ref = dlsim_reference(runtime.matrices(), 1e-3, y)
    assert rel(u, u_ref) <= 1e-12
    assert rel(r, r_ref) <= 1e-12


@pytest.mark.parametrize("dt", [1e-4, 1e-3, 2e-2])
def test_zoh_matrices_equal_scipy_expm(dt):
    k = random_controller(5, 6, 2, 3, 2)
    runtime = k.discretize(dt, "zoh")
    want = scipy_zoh(k, dt)
    for name in MATRICES:
        np.testing.assert_allclose(getattr(runtime, name), want[name], rtol=1e-12, atol=1e-14)
    assert runtime.dt == dt and runtime.method == "zoh"


def test_rk4_matrices_equal_the_closed_form_of_one_rk4_step():
    k = random_controller(6, 5, 2, 3, 1)
    dt = 0.05
    ha = k.a * dt
    eye = np.eye(k.n)
    taylor = eye + ha / 2 + ha @ ha / 6 + ha @ ha @ ha / 24
    runtime = k.discretize(dt, "rk4")
    np.testing.assert_allclose(runtime.a, eye + ha @ taylor, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(runtime.b_u, dt * taylor @ k.b_u, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(runtime.b_y, dt * taylor @ k.b_y, rtol=1e-13, atol=1e-15)
    assert runtime.method == "rk4"
    # The output equations are unchanged by the discretisation.
    for name in ("c", "d", "c_r", "d_ru", "d_ry"):
        np.testing.assert_array_equal(getattr(runtime, name), getattr(k, name))


def test_state_carries_over_between_calls_and_step_equals_run():
    k = random_controller(8, 4, 2, 3, 2).discretize(0.01)
    y = np.random.default_rng(0).standard_normal((50, 3))
    u_all, r_all = k.run(y)
    k.reset()
    u1, r1 = k.run(y[:17])
    u2, r2 = k.run(y[17:])
    np.testing.assert_array_equal(np.vstack([u1, u2]), u_all)
    np.testing.assert_array_equal(np.vstack([r1, r2]), r_all)
    k.reset()
    for i in range(50):
        ui, ri = k.step(y[i])
        np.testing.assert_array_equal(ui, u_all[i])
        np.testing.assert_array_equal(ri, r_all[i])
    # The state after the samples is the dlsim state propagated the same way.
    a, b, *_ = k.io_matrices()
    x = np.zeros(k.n)
    for i in range(50):
        x = a @ x + b @ y[i]
    np.testing.assert_allclose(k.state, x, rtol=1e-12, atol=1e-14)


def test_set_state_starts_from_the_given_state():
    k = random_controller(9, 4, 1, 2, 1).discretize(0.01)
    x0 = np.array([0.5, -1.0, 2.0, 0.25])
    y = np.random.default_rng(1).standard_normal((40, 2))
    k.set_state(x0)
    np.testing.assert_array_equal(k.state, x0)
    u, r = k.run(y)
    u_ref, r_ref = dlsim_reference(k.matrices(), k.dt, y, x0=x0)
    assert rel(u, u_ref) <= 1e-12 and rel(r, r_ref) <= 1e-12
    k.reset()
    np.testing.assert_array_equal(k.state, np.zeros(4))


def test_memory_orders_and_integer_input_give_identical_results():
    k = random_controller(10, 3, 1, 2, 1).discretize(0.01)
    base = np.random.default_rng(2).integers(-5, 5, size=(30, 2))
    want = k.run(base.astype(np.float64))
    wide = np.zeros((30, 5))
    wide[:, ::2][:, :2] = base
    for y in (np.asfortranarray(base, dtype=np.float64), wide[:, ::2][:, :2], base, base.tolist()):
        k.reset()
        got = k.run(y)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)
            assert g.flags.c_contiguous and g.flags.writeable


def test_outputs_are_new_arrays_not_views_of_the_input():
    k = random_controller(12, 2, 1, 1, 1).discretize(0.01)
    y = np.ones((10, 1))
    u, r = k.run(y)
    assert not np.shares_memory(u, y) and not np.shares_memory(r, y)
    assert not np.shares_memory(u, r)
    u[:] = 7.0
    np.testing.assert_array_equal(y, np.ones((10, 1)))


def test_to_scipy_is_the_discrete_system_from_y_to_u_and_r():
    k = random_controller(13, 4, 2, 3, 2).discretize(0.02)
    sys = k.to_scipy()
    assert sys.dt == 0.02
    y = np.random.default_rng(4).standard_normal((60, 3))
    _, out, _ = scipy.signal.dlsim(sys, y)
    u, r = k.run(y)
    assert rel(np.hstack([u, r]), out) <= 1e-12


def test_constructor_from_discrete_matrices_equals_discretize():
    k = random_controller(14, 5, 2, 2, 1)
    via_discretize = k.discretize(0.01)
    direct = DiscreteController(**scipy_zoh(k, 0.01), dt=0.01, method="zoh")
    y = np.random.default_rng(5).standard_normal((80, 2))
    for a, b in zip(via_discretize.run(y), direct.run(y), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-13)
    assert (direct.n, direct.nu, direct.ny, direct.nr, direct.dt) == (5, 2, 2, 1, 0.01)
    assert "DiscreteController(n=5" in repr(direct)


def test_matrix_attributes_are_read_only_copies():
    m = scipy_zoh(random_controller(15, 3, 1, 2, 1), 0.01)
    k = DiscreteController(**m, dt=0.01)
    with pytest.raises(ValueError, match="read-only"):
        k.a[0, 0] = 1.0
    m["a"][0, 0] = 99.0
    assert k.a[0, 0] != 99.0
    assert k.method is None
    state = k.state
    state[:] = 5.0
    np.testing.assert_array_equal(k.state, np.zeros(3))


def test_a_failed_run_leaves_the_state_unchanged():
    k = random_controller(16, 3, 1, 2, 1).discretize(0.01)
    y = np.random.default_rng(6).standard_normal((20, 2))
    k.run(y[:5])
    before = k.state
    bad = y.copy()
    bad[12, 1] = np.inf
    with pytest.raises(errors.NonFiniteError, match=r"`y` has a non-finite entry inf at \[12, 1\]"):
        k.run(bad)
    np.testing.assert_array_equal(k.state, before)
    with pytest.raises(errors.NonFiniteError):
        k.step(np.array([np.nan, 0.0]))
    np.testing.assert_array_equal(k.state, before)


def test_empty_batch_returns_empty_series():
    k = random_controller(17, 2, 1, 2, 3).discretize(0.01)
    u, r = k.run(np.zeros((0, 2)))
    assert u.shape == (0, 1) and r.shape == (0, 3)
    np.testing.assert_array_equal(k.state, np.zeros(2))


def test_existing_continuous_to_scipy_is_unchanged():
    k = random_controller(18, 3, 1, 2, 1)
    sys = k.to_scipy()
    assert sys.dt is None
    for got, want in zip((sys.A, sys.B, sys.C, sys.D), k.io_matrices(), strict=True):
        np.testing.assert_array_equal(got, want)


def _sorted(z: np.ndarray) -> np.ndarray:
    return np.sort_complex(np.round(np.asarray(z, dtype=complex), 12))


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 8), log_dt=st.floats(-4, -1.5), seed=st.integers(0, 2**32 - 1))
def test_discrete_poles_of_a_zoh_controller_without_feedback_are_e_to_the_s_dt(n, log_dt, seed):
    """With ``Ĉ = 0`` the held control does not feed the state, so the poles of the ZOH are
    ``z = e^{s dt}`` for the eigenvalues ``s`` of ``Â`` and the fastest mode is ``max |s|``."""
    dt = 10.0**log_dt
    k = random_controller(seed, n, 1, 2, 1)
    speed = np.max(np.abs(np.linalg.eigvals(k.a)))
    k = k.replace(c=np.zeros_like(k.c), a=k.a * min(1.0, 1.0 / (speed * dt)))  # |s dt| <= 1
    s = scipy.linalg.eigvals(k.a)
    discrete = k.discretize(dt)
    np.testing.assert_allclose(_sorted(discrete.poles()), _sorted(np.exp(s * dt)), atol=1e-9)
    assert discrete.fastest_mode() == pytest.approx(float(np.max(np.abs(s))), rel=1e-8)
    assert discrete.fastest_mode() == pytest.approx(k.fastest_mode(), rel=1e-8)


def test_discrete_poles_are_those_of_the_runtime_state_recursion():
    """The runtime's state map with ``y = 0``, read column by column from ``step`` (state
    ``e_i`` in, ``M e_i`` out), has the eigenvalues :meth:`DiscreteController.poles` gives."""
    k = random_controller(21, 5, 2, 3, 2).discretize(0.05)
    columns = []
    for i in range(k.n):
        k.set_state(np.eye(k.n)[i])
        k.step(np.zeros(k.ny))
        columns.append(k.state)
    recursion = np.column_stack(columns)
    z = scipy.linalg.eigvals(recursion)
    np.testing.assert_allclose(_sorted(k.poles()), _sorted(z), atol=1e-10)
    rate = np.max(np.abs(np.log(z.astype(complex)))) / k.dt
    assert k.fastest_mode() == pytest.approx(rate, rel=1e-10)


def test_a_static_discrete_controller_has_no_poles_and_fastest_mode_zero():
    k = DiscreteController(
        a=np.zeros((0, 0)),
        b_u=np.zeros((0, 1)),
        b_y=np.zeros((0, 2)),
        c=np.zeros((1, 0)),
        d=np.ones((1, 2)),
        c_r=np.zeros((1, 0)),
        d_ru=np.zeros((1, 1)),
        d_ry=np.zeros((1, 2)),
        dt=0.01,
    )
    assert k.poles().size == 0
    assert k.fastest_mode() == 0.0


@pytest.mark.parametrize("dt", [None, 1e-2])
def test_a_state_scale_keeps_the_map_from_y_to_u_and_r(dt):
    k = random_controller(5, 4, 2, 3, 1)
    k = k if dt is None else k.discretize(dt)
    scale = np.array([1e3, -2.0, 0.5, 7e-4])
    scaled = k.with_state_scale(scale)
    s_point = 0.7j if dt is None else np.exp(0.7j)

    def tf(m: ObserverController | DiscreteController) -> np.ndarray:
        a, b, c, d = m.io_matrices()
        return c @ np.linalg.solve(s_point * np.eye(a.shape[0]) - a, b) + d

    np.testing.assert_allclose(tf(scaled), tf(k), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(scaled.matrices()["b_y"], scale[:, None] * k.matrices()["b_y"])
    assert scaled.dt == k.dt
    with pytest.raises(ValueError, match="scale"):
        k.with_state_scale(np.array([1.0, 0.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="scale"):
        k.with_state_scale(np.ones(3))
