"""The discrete-time plant: Plant.discretize (ZOH on u, d and f), dt, PBH in discrete time, and
the continuous-time consumers that refuse it."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from fdcontrol import errors
from fdcontrol.analysis import sampled_loop_matrix
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems import simulate_open_loop
from fdcontrol.systems.plant import Plant


def _plant(rng, n=4, nu=2, nd=2, nf=1, ny=3, nz=2) -> Plant:
    r = rng.standard_normal
    return Plant(
        r((n, n)) - 2 * np.eye(n),
        r((n, nu)),
        r((n, nd)),
        r((n, nf)),
        r((ny, n)),
        r((ny, nu)),
        r((ny, nd)),
        r((ny, nf)),
        r((nz, n)),
        r((nz, nu)),
        r((nz, nd)),
        name="p",
    )


def test_discretize_is_the_zoh_of_every_input_against_scipy():
    p = _plant(np.random.default_rng(0))
    dt = 0.01
    q = p.discretize(dt)
    assert q.dt == dt and q.is_discrete and not p.is_discrete
    # scipy's ZOH of the state equation with all three inputs held (an independent expm).
    b = np.hstack([p.B, p.Bd, p.Bf])
    ad, bd, *_ = scipy.signal.cont2discrete((p.A, b, np.eye(p.n), 0 * b[: p.n]), dt, "zoh")
    np.testing.assert_allclose(q.A, ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.hstack([q.B, q.Bd, q.Bf]), bd, rtol=1e-11, atol=1e-14)
    for key in ("C", "D", "Dd", "Df", "Cz", "Dz", "Dzd"):
        np.testing.assert_array_equal(getattr(q, key), getattr(p, key))
    assert q.input_names == p.input_names and q.name == p.name


def test_discrete_plant_is_the_exact_per_sample_map_for_held_inputs():
    # Integrate the continuous plant finely over one sample with held u, d, f.
    p = _plant(np.random.default_rng(1))
    dt = 0.05
    q = p.discretize(dt)
    x0, u, d, f = np.ones(4), np.array([1.0, -2.0]), np.array([0.5, 0.1]), np.array([3.0])
    w = p.B @ u + p.Bd @ d + p.Bf @ f
    exact = scipy.linalg.expm(p.A * dt) @ x0 + np.linalg.solve(
        p.A, (scipy.linalg.expm(p.A * dt) - np.eye(4)) @ w
    )
    np.testing.assert_allclose(q.A @ x0 + q.B @ u + q.Bd @ d + q.Bf @ f, exact, rtol=1e-10)


def test_dt_survives_derivation_pickle_and_repr():
    q = _plant(np.random.default_rng(2)).discretize(1e-3)
    assert q.select_sensors([0, 1]).dt == 1e-3
    assert q.without_faults().dt == 1e-3
    assert pickle.loads(pickle.dumps(q)).dt == 1e-3
    assert "dt=0.001" in repr(q)
    assert q.replace(dt=None).dt is None


@pytest.mark.parametrize("dt", [0.0, -1.0, np.inf, np.nan, "1", True])
def test_bad_sample_times_are_parameter_errors(dt):
    p = _plant(np.random.default_rng(3))
    with pytest.raises(errors.ParameterError, match="dt"):
        p.discretize(dt)
    with pytest.raises(errors.ParameterError, match="dt"):
        Plant(p.A, p.B, p.Bd, p.Bf, p.C, Cz=p.Cz, dt=dt)


def test_discretizing_a_discrete_plant_is_refused():
    q = _plant(np.random.default_rng(4)).discretize(0.1)
    with pytest.raises(errors.TimebaseError, match="already discrete"):
        q.discretize(0.1)


def test_pbh_uses_the_unit_circle_in_discrete_time():
    # Mode 0.5 is stable in discrete time (unstable in continuous time); 1.5 is unstable.
    A = np.diag([0.5, 1.5])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    stable_uncontrollable = Plant(A, B, np.zeros((2, 0)), np.zeros((2, 0)), C, Cz=C, dt=0.1)
    assert stable_uncontrollable.unstabilizable_modes() == []
    assert stable_uncontrollable.uncontrollable_modes() == [0.5]
    assert Plant(A, B, np.zeros((2, 0)), np.zeros((2, 0)), C, Cz=C).unstabilizable_modes() == [0.5]
    unstable = Plant(np.diag([1.5, 0.5]), B, np.zeros((2, 0)), np.zeros((2, 0)), C, Cz=C, dt=0.1)
    assert unstable.unstabilizable_modes() == [1.5]
    assert not unstable.is_stabilizable()
    # 1.5 is seen by C = [1, 0]; 0.5 is not, and is stable
    assert unstable.undetectable_modes() == []


def test_continuous_time_consumers_refuse_a_discrete_plant():
    p = _plant(np.random.default_rng(5))
    q = p.discretize(0.01)
    k = ObserverController(
        a=-np.eye(2),
        b_u=np.zeros((2, 2)),
        b_y=np.zeros((2, 3)),
        c=np.zeros((2, 2)),
        d=np.zeros((2, 3)),
        c_r=np.zeros((1, 2)),
        d_ru=np.zeros((1, 2)),
        d_ry=np.zeros((1, 3)),
    )
    with pytest.raises(errors.TimebaseError, match="discrete"):
        simulate_open_loop(q, np.zeros((5, 2)), None, None, 0.01)
    with pytest.raises(errors.TimebaseError, match="discrete"):
        sampled_loop_matrix(q, k, 0.01)
    with pytest.raises(errors.TimebaseError):
        q.require_continuous("this routine")
    p.require_continuous("this routine")
