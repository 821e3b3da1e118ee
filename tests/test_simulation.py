"""Plant and closed-loop simulation through the Rust runtime, checked against scipy: the exact
ZOH recursion (scipy's matrix exponential) and solve_ivp at tight tolerance for RK4."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from fdcontrol import errors
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.plant import Plant
from fdcontrol.systems.simulation import (
    OpenLoopSimulation,
    Simulation,
    simulate,
    simulate_open_loop,
    time_rms,
)
from reference_zoh import expm_zoh


def make_pair(seed: int = 0):
    """A stable loop with feedthrough everywhere (D, d, Dd, Df, Dz, Dzd, d_ru, d_ry non-zero)."""
    rng = np.random.default_rng(seed)
    n, nu, nd, nf, ny, nz, nk, nr = 3, 1, 2, 1, 2, 2, 2, 2
    plant = Plant(
        A=rng.standard_normal((n, n)) - 3 * np.eye(n),
        B=rng.standard_normal((n, nu)),
        Bd=rng.standard_normal((n, nd)),
        Bf=rng.standard_normal((n, nf)),
        C=rng.standard_normal((ny, n)),
        D=0.2 * rng.standard_normal((ny, nu)),
        Dd=0.1 * rng.standard_normal((ny, nd)),
        Df=rng.standard_normal((ny, nf)),
        Cz=rng.standard_normal((nz, n)),
        Dz=rng.standard_normal((nz, nu)),
        Dzd=rng.standard_normal((nz, nd)),
    )
    controller = ObserverController(
        a=rng.standard_normal((nk, nk)) - 2 * np.eye(nk),
        b_u=rng.standard_normal((nk, nu)),
        b_y=0.3 * rng.standard_normal((nk, ny)),
        c=0.3 * rng.standard_normal((nu, nk)),
        d=0.3 * rng.standard_normal((nu, ny)),
        c_r=rng.standard_normal((nr, nk)),
        d_ru=rng.standard_normal((nr, nu)),
        d_ry=rng.standard_normal((nr, ny)),
    )
    return plant, controller


def inputs(plant, n_samples: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((n_samples, plant.nd))
    f = np.zeros((n_samples, plant.nf))
    f[n_samples // 2 :] = 1.0
    return d, f


def loop_outputs(p, k, x, xh, d, f):
    """y, u, r, z at one instant: the algebraic loop of (3) and (4) solved exactly."""
    y = np.linalg.solve(np.eye(p.ny) - p.D @ k.d, p.C @ x + p.D @ k.c @ xh + p.Dd @ d + p.Df @ f)
    u = k.c @ xh + k.d @ y
    r = k.c_r @ xh + k.d_ru @ u + k.d_ry @ y
    z = p.Cz @ x + p.Dzd @ d + p.Dz @ u
    return y, u, r, z


def zoh_reference(p, k, d, f, dt, x0, xh0):
    """The sampled-data loop written out: plant ZOH with [d, u, f] held, controller ZOH."""
    phi, gam = expm_zoh(p.A, np.hstack([p.Bd, p.B, p.Bf]), dt)
    ad, bk = expm_zoh(k.a, np.hstack([k.b_u, k.b_y]), dt)
    x, xh = np.array(x0, float), np.array(xh0, float)
    rows = {name: [] for name in ("x", "xhat", "z", "y", "u", "r")}
    for dk, fk in zip(d, f, strict=True):
        y, u, r, z = loop_outputs(p, k, x, xh, dk, fk)
        for name, v in zip(rows, (x, xh, z, y, u, r), strict=True):
            rows[name].append(v)
        x = phi @ x + gam @ np.concatenate([dk, u, fk])
        xh = ad @ xh + bk @ np.concatenate([u, y])
    return {name: np.array(v) for name, v in rows.items()}


def ivp_reference(p, k, d, f, dt, x0, xh0):
    """The continuous closed loop integrated by DOP853 at rtol = atol = 1e-12, d and f held."""
    n = p.n

    def rhs(_t, s, dk, fk):
        x, xh = s[:n], s[n:]
        y, u, _, _ = loop_outputs(p, k, x, xh, dk, fk)
        return np.concatenate(
            [p.A @ x + p.B @ u + p.Bd @ dk + p.Bf @ fk, k.a @ xh + k.b_u @ u + k.b_y @ y]
        )

    s = np.concatenate([x0, xh0]).astype(float)
    states = []
    for dk, fk in zip(d, f, strict=True):
        states.append(s)
        sol = scipy.integrate.solve_ivp(
            rhs, (0.0, dt), s, method="DOP853", rtol=1e-12, atol=1e-12, args=(dk, fk)
        )
        s = sol.y[:, -1]
    return np.array(states)


def check_fourth_order(coarse, fine, ref):
    """RK4 at step dt (``coarse``) and dt/2 (``fine``, every other row) against ``ref``.

    The error of a fourth-order method drops 16-fold when the step is halved, and is then
    predicted by Richardson's estimate ``16/15 |coarse - fine|``; both are checked, so the
    tolerance is the integrator's own expected error rather than a guess.
    """
    fine = fine[::2]
    err_coarse, err_fine = np.abs(coarse - ref).max(), np.abs(fine - ref).max()
    estimate = 16 / 15 * np.abs(coarse - fine).max()
    assert 10 < err_coarse / err_fine < 24
    assert 0.5 * estimate < err_coarse < 2 * estimate
    assert err_coarse < 1e-4 * np.abs(ref).max()


def rel(x, ref):
    return float(np.linalg.norm(x - ref) / np.linalg.norm(ref))


def test_zoh_loop_equals_the_exact_recursion():
    plant, k = make_pair()
    d, f = inputs(plant, 400)
    x0, xh0 = np.array([0.3, -0.2, 0.1]), np.array([0.05, -0.1])
    sim = simulate(plant, k, d, f, 0.01, x0=x0, xhat0=xh0)
    want = zoh_reference(plant, k, d, f, 0.01, x0, xh0)
    assert isinstance(sim, Simulation)
    for name in ("x", "xhat", "z", "y", "u", "r"):
        assert getattr(sim, name).shape == want[name].shape
        assert rel(getattr(sim, name), want[name]) <= 1e-11, name
    np.testing.assert_allclose(sim.t, 0.01 * np.arange(400), rtol=1e-15)
    np.testing.assert_array_equal(sim.x[0], x0)


def test_rk4_loop_matches_solve_ivp_with_fourth_order_error():
    plant, k = make_pair(2)
    dt, n_samples = 0.04, 100
    d, f = inputs(plant, n_samples, seed=3)
    x0, xh0 = np.array([1.0, -0.5, 0.2]), np.array([0.3, 0.1])
    want = ivp_reference(plant, k, d, f, dt, x0, xh0)
    coarse = simulate(plant, k, d, f, dt, method="rk4", x0=x0, xhat0=xh0)
    fine = simulate(
        plant,
        k,
        np.repeat(d, 2, axis=0),
        np.repeat(f, 2, axis=0),
        dt / 2,
        method="rk4",
        x0=x0,
        xhat0=xh0,
    )
    check_fourth_order(np.hstack([coarse.x, coarse.xhat]), np.hstack([fine.x, fine.xhat]), want)
    # Outputs at t_k follow from the states at t_k exactly as in eqs. (2)-(4).
    for i in (0, 37, 99):
        y, u, r, z = loop_outputs(plant, k, coarse.x[i], coarse.xhat[i], d[i], f[i])
        for got, ref in ((coarse.y, y), (coarse.u, u), (coarse.r, r), (coarse.z, z)):
            np.testing.assert_allclose(got[i], ref, rtol=1e-12, atol=1e-13)
    assert coarse.xhat.shape == (n_samples, 2)


def test_discrete_controller_is_used_as_is_and_left_untouched():
    plant, k = make_pair(4)
    d, f = inputs(plant, 50)
    runtime = k.discretize(0.01)
    runtime.set_state(np.array([1.0, 2.0]))
    a = simulate(plant, k, d, f, 0.01)
    b = simulate(plant, runtime, d, f, 0.01)
    for name in ("x", "xhat", "z", "y", "u", "r"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(runtime.state, [1.0, 2.0])


def test_missing_d_or_f_means_zero():
    plant, k = make_pair(5)
    d, f = inputs(plant, 60)
    both = simulate(plant, k, d, np.zeros_like(f), 0.01)
    no_f = simulate(plant, k, d, None, 0.01)
    np.testing.assert_array_equal(both.y, no_f.y)
    no_d = simulate(plant, k, None, f, 0.01)
    np.testing.assert_array_equal(simulate(plant, k, np.zeros_like(d), f, 0.01).r, no_d.r)


def test_open_loop_zoh_equals_the_exact_recursion():
    plant, _ = make_pair(6)
    rng = np.random.default_rng(7)
    d, u, f = (rng.standard_normal((300, m)) for m in (plant.nd, plant.nu, plant.nf))
    x0 = np.array([0.1, 0.2, -0.3])
    sim = simulate_open_loop(plant, d, u, f, 0.02, x0=x0)
    phi, gam = expm_zoh(plant.A, np.hstack([plant.Bd, plant.B, plant.Bf]), 0.02)
    x = x0.copy()
    xs = []
    for i in range(300):
        xs.append(x)
        x = phi @ x + gam @ np.concatenate([d[i], u[i], f[i]])
    xs = np.array(xs)
    assert isinstance(sim, OpenLoopSimulation)
    assert rel(sim.x, xs) <= 1e-11
    y = xs @ plant.C.T + d @ plant.Dd.T + u @ plant.D.T + f @ plant.Df.T
    z = xs @ plant.Cz.T + d @ plant.Dzd.T + u @ plant.Dz.T
    assert rel(sim.y, y) <= 1e-11 and rel(sim.z, z) <= 1e-11


def test_open_loop_rk4_matches_solve_ivp_and_passive_plant_takes_no_u():
    plant, _ = make_pair(8)
    dt = 0.05
    d = np.random.default_rng(9).standard_normal((80, plant.nd))
    x0 = np.array([1.0, 0.0, -1.0])
    sim = simulate_open_loop(plant, d, None, None, dt, method="rk4", x0=x0)
    x, xs = x0.copy(), []
    for dk in d:
        xs.append(x)
        sol = scipy.integrate.solve_ivp(
            lambda _t, s, dk=dk: plant.A @ s + plant.Bd @ dk,
            (0, dt),
            x,
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
        )
        x = sol.y[:, -1]
    fine = simulate_open_loop(
        plant, np.repeat(d, 2, axis=0), None, None, dt / 2, method="rk4", x0=x0
    )
    check_fourth_order(sim.x, fine.x, np.array(xs))


def test_bad_inputs_name_the_argument():
    plant, k = make_pair(10)
    d, f = inputs(plant, 20)
    cases = [
        (lambda: simulate("plant", k, d, f, 0.01), errors.InputError, "`plant`"),
        (lambda: simulate(plant, "k", d, f, 0.01), errors.InputError, "`controller`"),
        (lambda: simulate(plant, k, d, f, 0.01, method="euler"), errors.ParameterError, "method"),
        (lambda: simulate(plant, k, None, None, 0.01), errors.InputError, "`d` or `f`"),
        (lambda: simulate(plant, k, d[:, :1], f, 0.01), errors.ShapeError, r"`d`.*\(N, 2\)"),
        (lambda: simulate(plant, k, d, f[:5], 0.01), errors.ShapeError, r"`f`.*\(20, 1\)"),
        (lambda: simulate(plant, k, d[0], f, 0.01), errors.ShapeError, "`d`"),
        (lambda: simulate(plant, k, d, f, 0.0), errors.ParameterError, "`dt`"),
        (lambda: simulate(plant, k, d, f, -1.0, method="rk4"), errors.ParameterError, "`dt`"),
        (lambda: simulate(plant, k, d, f, "fast"), errors.InputError, "`dt`"),
        (lambda: simulate(plant, k, d, f, 0.01, x0=[1.0]), errors.ShapeError, r"`x0`.*\(3,\)"),
        (lambda: simulate(plant, k, d, f, 0.01, xhat0=np.ones(3)), errors.ShapeError, "`xhat0`"),
        (lambda: simulate(plant, k, d, f.astype(complex), 0.01), errors.InputError, "`f`"),
        (
            lambda: simulate(plant, k.discretize(0.01), d, f, 0.02),
            errors.ParameterError,
            "samples every 0.01",
        ),
        (
            lambda: simulate(plant, k.discretize(0.01), d, f, 0.01, method="rk4"),
            errors.ParameterError,
            "DiscreteController",
        ),
        (
            lambda: simulate(
                plant,
                k.replace(b_y=np.ones((2, 3)), d=np.ones((1, 3)), d_ry=np.ones((2, 3))),
                d,
                f,
                0.01,
            ),
            errors.ShapeError,
            "ny of the plant",
        ),
        (
            lambda: simulate_open_loop(plant, d, None, f, 0.01, method="x"),
            errors.ParameterError,
            "method",
        ),
        (lambda: simulate_open_loop(plant, None, None, None, 0.01), errors.InputError, "`d`"),
        (
            lambda: simulate_open_loop(plant, d, np.ones((19, 1)), f, 0.01),
            errors.ShapeError,
            r"`u`.*\(20, 1\)",
        ),
        (lambda: simulate_open_loop(plant, d, None, f, np.inf), errors.ParameterError, "`dt`"),
        (
            lambda: simulate_open_loop(plant, d, None, f, 0.01, x0=np.ones(2)),
            errors.ShapeError,
            "`x0`",
        ),
    ]
    for call, cls, match in cases:
        with pytest.raises(cls, match=match):
            call()


def test_non_finite_samples_name_series_sample_and_channel():
    plant, k = make_pair(11)
    d, f = inputs(plant, 30)
    d[17, 1] = np.nan
    for method in ("zoh", "rk4"):
        with pytest.raises(
            errors.NonFiniteError, match=r"`d` has a non-finite entry NaN at \[17, 1\]"
        ):
            simulate(plant, k, d, f, 0.01, method=method)
    with pytest.raises(errors.NonFiniteError, match=r"`d`.*\[17, 1\]"):
        simulate_open_loop(plant, d, None, f, 0.01)
    with pytest.raises(errors.NonFiniteError, match="`x0`"):
        simulate(plant, k, None, f, 0.01, x0=[0.0, np.inf, 0.0])


def test_singular_algebraic_loop_is_reported():
    plant, k = make_pair(12)
    # D d = [[.5, .5], [.5, .5]]: I - D d has rank 1.
    plant = plant.replace(D=np.ones((2, 1)))
    k = k.replace(d=np.array([[0.5, 0.5]]))
    with pytest.raises(errors.SingularMatrixError, match="I - D"):
        simulate(plant, k, None, np.zeros((5, 1)), 0.01)


def test_time_rms_is_amplitude_over_root_two_for_whole_sine_periods():
    """Closed forms: a sine of amplitude A over whole periods has RMS A/√2, a constant c |c|."""
    t = np.arange(1000) / 1000.0
    series = np.column_stack([3.0 * np.sin(2 * np.pi * 5 * t), np.full(t.size, -2.0)])
    np.testing.assert_allclose(time_rms(series), [3.0 / np.sqrt(2.0), 2.0], rtol=1e-12)
    assert time_rms(np.zeros((4, 0))).shape == (0,)
