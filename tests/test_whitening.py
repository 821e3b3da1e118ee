"""The loop model of the residual and its innovations filter (fdcontrol.detection.whitening),
checked against the Rust runtime's simulation and against the loop's frequency response."""

from __future__ import annotations

import numpy as np
import pytest

from detection_cases import observer_controller
from fdcontrol.analysis.discrete_norms import dfreqresp
from fdcontrol.detection.whitening import (
    innovations_filter,
    residual_loop,
    unit_density_variance,
    whitened_controller,
)
from fdcontrol.errors import ParameterError, ShapeError
from fdcontrol.runtime import DiscreteController
from fdcontrol.systems.simulation import runtime_loop
from fdcontrol_railway.detection_range import operating_plant

DT = 1e-3


@pytest.fixture(scope="module")
def case():
    """The loaded vehicle with an observer designed for the empty one: a coloured residual."""
    plant = operating_plant(0.4, 50.0)
    return plant, observer_controller(operating_plant(0.0, 30.0), DT)


def _recursion(loop, d, f):
    x, out = np.zeros(loop.n), []
    for dk, fk in zip(d, f, strict=True):
        out.append(loop.c @ x + loop.d_d @ dk + loop.d_f @ fk)
        x = loop.a @ x + loop.b_d @ dk + loop.b_f @ fk
    return np.array(out)


def test_residual_loop_is_the_runtime_loop(case):
    plant, k = case
    rng = np.random.default_rng(1)
    d, f = rng.standard_normal((300, plant.nd)), rng.standard_normal((300, plant.nf)) * 1e-3
    r = runtime_loop(plant, k, DT).run(d, f)[5]
    mine = _recursion(residual_loop(plant, k), d, f)
    np.testing.assert_allclose(mine, r, rtol=1e-9, atol=1e-12 * np.abs(r).max())


def test_residual_loop_of_a_controller_with_feedback_is_the_runtime_loop(case):
    plant, k = case
    rng = np.random.default_rng(2)
    m = k.matrices()
    m["c"] = 10.0 * rng.standard_normal(m["c"].shape)
    m["d"] = 100.0 * rng.standard_normal(m["d"].shape)
    m["d_ru"] = 1e-6 * rng.standard_normal(m["d_ru"].shape)
    k2 = DiscreteController(**m, dt=DT)
    d, f = rng.standard_normal((50, plant.nd)), rng.standard_normal((50, plant.nf))
    r = runtime_loop(plant, k2, DT).run(d, f)[5]
    mine = _recursion(residual_loop(plant, k2), d, f)
    np.testing.assert_allclose(mine, r, rtol=1e-8, atol=1e-10 * np.abs(r).max())


def _whitened_spectrum(loops, filt, theta):
    """``W S W^H`` at the frequencies ``theta`` (rad/sample), ``S`` the loops' average."""
    q = unit_density_variance(DT)
    w = dfreqresp(filt.a, filt.b, filt.c, filt.d, theta)
    total = 0.0
    for lp in loops:
        g = dfreqresp(lp.a, lp.b_d, lp.c, lp.d_d, theta)
        wg = w @ g
        total = total + q * wg @ np.conj(np.swapaxes(wg, 1, 2)) / len(loops)
    return total


def test_the_filter_whitens_the_residual_at_every_frequency(case):
    plant, k = case
    loop = residual_loop(plant, k)
    filt = innovations_filter(loop)
    theta = np.concatenate([[0.0], np.geomspace(1e-4, np.pi, 60)])
    spectrum = _whitened_spectrum([loop], filt, theta)
    # flat to 2e-4 (the raw spectrum spans three decades): the same matrix at every
    # frequency, unit diagonal (ε normalised per channel)
    np.testing.assert_allclose(spectrum, np.broadcast_to(spectrum[-1], spectrum.shape), atol=2e-4)
    np.testing.assert_allclose(np.diag(spectrum[-1]).real, 1.0, rtol=2e-4)
    # the raw residual is not flat: the observer was made for another load
    raw = dfreqresp(loop.a, loop.b_d, loop.c, loop.d_d, theta)
    power = np.array([abs(g[0] @ g[0].conj()) for g in raw])
    assert power.max() > 100 * power.min()


def test_the_filter_of_several_loops_whitens_their_average_spectrum():
    plants = [operating_plant(0.0, 70.0), operating_plant(0.4, 50.0)]
    k = observer_controller(operating_plant(0.0, 30.0), DT)
    loops = [residual_loop(p, k) for p in plants]
    filt = innovations_filter(loops)
    assert filt.n == sum(lp.n for lp in loops)
    theta = np.concatenate([[0.0], np.geomspace(1e-4, np.pi, 40)])
    spectrum = _whitened_spectrum(loops, filt, theta)
    np.testing.assert_allclose(spectrum, np.broadcast_to(spectrum[-1], spectrum.shape), atol=2e-4)
    for one in ([loops[0]], [loops[1]]):  # neither loop alone is white through it
        single = _whitened_spectrum(one, filt, theta)[:, 0, 0].real
        assert single.max() - single.min() > 0.05


def test_innovation_variance_is_below_the_residual_variance(case):
    plant, k = case
    loop = residual_loop(plant, k)
    filt = innovations_filter(loop)
    raw_std = np.sqrt(np.diag(loop.covariance(unit_density_variance(DT))))
    assert np.all(filt.innovation_std < raw_std)


@pytest.mark.parametrize("keep", [False, True])
def test_folded_controller_runs_the_filter_on_the_residual(case, keep):
    plant, k = case
    filt = innovations_filter(residual_loop(plant, k))
    folded = whitened_controller(k, filt, keep_estimates=keep)
    assert folded.n == k.n + filt.n and folded.nr == (2 if keep else 1) * k.nr
    rng = np.random.default_rng(3)
    d = rng.standard_normal((400, plant.nd))
    f = np.zeros((400, plant.nf))
    f[200:, 0] = 1e-3
    _, _, _, _, u0, r0 = runtime_loop(plant, k, DT).run(d, f)[:6]
    out = runtime_loop(plant, folded, DT).run(d, f)
    u1, r1 = out[4], out[5]
    np.testing.assert_array_equal(u1, u0)  # the control path is untouched
    eps = filt.apply(r0)
    mine = np.hstack([r0, eps]) if keep else eps
    np.testing.assert_allclose(r1, mine, rtol=1e-8, atol=1e-8 * np.abs(mine).max())


def test_bad_inputs_are_typed_errors(case):
    plant, k = case
    with pytest.raises(ParameterError, match="DiscreteController"):
        residual_loop(plant, "not a controller")
    small = DiscreteController(
        a=np.zeros((1, 1)),
        b_u=np.zeros((1, 1)),
        b_y=np.zeros((1, 1)),
        c=np.zeros((1, 1)),
        d=np.zeros((1, 1)),
        c_r=np.zeros((1, 1)),
        d_ru=np.zeros((1, 1)),
        d_ry=np.ones((1, 1)),
        dt=DT,
    )
    with pytest.raises(ShapeError, match="nu = 1"):
        residual_loop(plant, small)
    loop = residual_loop(plant, k)
    with pytest.raises(ParameterError, match="empty"):
        innovations_filter([])
    with pytest.raises(ParameterError, match="variance"):
        innovations_filter(loop, variance=-1.0)
    unstable = type(loop)(**{**loop.__dict__, "a": 1.01 * np.eye(loop.n)})
    with pytest.raises(ParameterError, match="unstable"):
        innovations_filter(unstable)
    silent = type(loop)(**{**loop.__dict__, "d_d": np.zeros_like(loop.d_d)})
    with pytest.raises(ParameterError, match="white feedthrough"):
        innovations_filter(silent)
    filt = innovations_filter(loop)
    other = DiscreteController(**k.matrices(), dt=2 * DT)
    with pytest.raises(ParameterError, match="does not fit"):
        whitened_controller(other, filt)
