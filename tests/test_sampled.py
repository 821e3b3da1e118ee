"""Sampled-data loop (plant ZOH + discretised controller) and the sample-time rule."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from fdcontrol import _core, errors
from fdcontrol.analysis.sampled_loop import (
    SAMPLES_RULE,
    choose_sample_time,
    discrete_controller,
    sampled_loop_matrix,
    spectral_radius,
)
from fdcontrol.runtime.observer import ObserverController
from fdcontrol.systems.closed_loop import LOOP_RCOND, closed_loop
from fdcontrol.systems.plant import Plant


def _stable_pair(seed: int):
    rng = np.random.default_rng(seed)
    n, nk, nu, ny = 3, 2, 1, 2
    plant = Plant(
        A=rng.standard_normal((n, n)) - 3 * np.eye(n),
        B=rng.standard_normal((n, nu)),
        Bd=rng.standard_normal((n, 1)),
        C=rng.standard_normal((ny, n)),
        D=0.2 * rng.standard_normal((ny, nu)),
        Df=np.zeros((ny, 1)),
        Cz=np.eye(n),
    )
    controller = ObserverController(
        a=rng.standard_normal((nk, nk)) - 2 * np.eye(nk),
        b_u=rng.standard_normal((nk, nu)),
        b_y=0.3 * rng.standard_normal((nk, ny)),
        c=0.3 * rng.standard_normal((nu, nk)),
        d=0.3 * rng.standard_normal((nu, ny)),
        c_r=np.zeros((1, nk)),
        d_ru=np.zeros((1, nu)),
        d_ry=np.zeros((1, ny)),
    )
    return plant, controller


def _zoh(a, b, dt):
    ad, bd, *_ = scipy.signal.cont2discrete(
        (a, b, np.eye(a.shape[0]), np.zeros((a.shape[0], b.shape[1]))), dt
    )
    return ad, bd


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_loop_matrix_matches_scipy_built_recursion(seed):
    plant, k = _stable_pair(seed)
    dt = 0.01
    phi, gam = _zoh(plant.A, plant.B, dt)
    ad, bk = _zoh(k.a, np.hstack([k.b_u, k.b_y]), dt)
    bud, byd = bk[:, : k.nu], bk[:, k.nu :]
    # Propagate each basis state one sample by the recursion written out in full.
    n, nk = plant.n, k.n
    want = np.zeros((n + nk, n + nk))
    for j in range(n + nk):
        state = np.eye(n + nk)[:, j]
        x, xh = state[:n], state[n:]
        u = np.linalg.solve(np.eye(k.nu) - k.d @ plant.D, k.c @ xh + k.d @ plant.C @ x)
        y = plant.C @ x + plant.D @ u
        want[:, j] = np.concatenate([phi @ x + gam @ u, ad @ xh + bud @ u + byd @ y])
    np.testing.assert_allclose(sampled_loop_matrix(plant, k, dt), want, rtol=1e-10, atol=1e-12)


def test_sampled_poles_converge_to_continuous_ones_at_first_order():
    plant, k = _stable_pair(4)
    cont = np.sort_complex(closed_loop(plant, k).poles())

    def error(dt):
        z = np.linalg.eigvals(sampled_loop_matrix(plant, k, dt))
        s = np.sort_complex(np.log(z.astype(complex)) / dt)
        return np.max(np.abs(s - cont))

    e1, e2 = error(1e-3), error(5e-4)
    assert e1 < 0.05 * np.max(np.abs(cont))
    assert e1 / e2 == pytest.approx(2.0, rel=0.1)  # the hold delays u by dt/2 on average
    assert spectral_radius(plant, k, 1e-3) < 1.0


@pytest.mark.parametrize(
    ("fastest", "dt"),
    [(0.0, 1e-3), (10.0, 1e-3), (50.0, 1e-3), (120.0, 2e-4), (1e3, 5e-5), (1.2e4, 2e-6)],
)
def test_sample_time_rule(fastest, dt):
    assert choose_sample_time(fastest) == pytest.approx(dt)
    assert fastest * choose_sample_time(fastest) <= 0.05 + 1e-12


def test_sample_time_rule_rejects_bad_input():
    with pytest.raises(errors.ParameterError, match="fastest_mode"):
        choose_sample_time(float("nan"))
    with pytest.raises(errors.ParameterError, match="fastest_mode"):
        choose_sample_time("fast")
    with pytest.raises(errors.ParameterError, match="rule"):
        choose_sample_time(1.0, rule=0.0)
    with pytest.raises(errors.ParameterError, match="dt_max"):
        choose_sample_time(1.0, dt_max=0.0)


def test_loop_matrix_rejects_a_controller_of_another_plant():
    plant, k = _stable_pair(0)
    other = k.replace(b_y=np.zeros((k.n, 3)), d=np.zeros((k.nu, 3)), d_ry=np.zeros((k.nr, 3)))
    with pytest.raises(errors.ShapeError, match="ny"):
        sampled_loop_matrix(plant, other, 0.01)


def test_the_constants_have_one_home_in_the_core():
    assert SAMPLES_RULE is _core.SAMPLES_RULE and SAMPLES_RULE == 0.05
    assert LOOP_RCOND is _core.ALGEBRAIC_LOOP_RCOND and LOOP_RCOND == 1e-12


@pytest.mark.parametrize("seed", [0, 3])
def test_discrete_controller_is_the_runtime_discretisation_bit_for_bit(seed):
    _, k = _stable_pair(seed)
    ad, bud, byd = discrete_controller(k, 0.01)
    runtime = k.discretize(0.01, "zoh")
    for got, ref in ((ad, runtime.a), (bud, runtime.b_u), (byd, runtime.b_y)):
        np.testing.assert_array_equal(got, ref)
    want_ad, want_bd = _zoh(k.a, np.hstack([k.b_u, k.b_y]), 0.01)
    np.testing.assert_allclose(np.hstack([bud, byd]), want_bd, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(ad, want_ad, rtol=1e-10, atol=1e-13)
